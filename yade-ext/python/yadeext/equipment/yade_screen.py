"""The roller screen on both engines (issue 16 item 5): one feed schedule, the native engine in YADE parity
mode and a real YADE scene, both with imposed shaft speeds.

    dev = parity_device(study)                       # imposed speeds, YADE's physics, the native Device
    sched = feed_schedule(study, dev)                # every sphere: time, position, radius, material, velocity
    nat = run_point_native(study, sched, dev)        # native engine
    yad = run_point_yade(study, sched, parity_device(study))   # YADE 2023.02a in a subprocess

**Shafts.** YADE has no torque-limited drive: both engines turn every shaft's mesh at the geometry's rpm
(YADE: a RotationEngine on the shaft's facets; native: Scene.set_rotation, the mesh turns, as
roller_screen.Device(drives=False) builds it). The torque each shaft resists is read on both engines at
the end of every chunk (native: Scene.wall_torque; YADE: the flow worker's torque record, the sum over
the shaft's facets of (pos - axis point) x F + T of the step just done), so both sample the same
instants of their own runs.

**The feed.** The native study's Inflow places particles at random against those already in its box, so
its feed depends on the engine's state. Both engines instead replay one schedule made before either runs:
at every chunk time a batch of spheres placed at random in the study's inflow box, moving with the feed
velocity, each clear (by gap_fraction of the radii) of the batch and of where every earlier sphere would
be in free flight (x0 + v t + g t^2 / 2), and not below an earlier one in its path: in free flight an
earlier sphere moves away from a later one along g (it has fallen for longer), so a new sphere placed above
an earlier one, or beside its path, never meets it in flight. A new sphere can then meet an old one only
where the old has landed and piled back up into the box; both engines measure that overlap
(``insertion_overlap_max_fraction``, of the new sphere's radius) and the test bounds it. Sizes by mass
from each component's size distribution (lab.psd.sample_diameters, batches of 0.25 s of feed).

**Physics.** Only what YADE runs: Hertz-Mindlin with mu_d = mu_s, no rolling resistance, no adhesion;
the native engine in YADE parity mode (damping "yade" for every pair and the time step for it, leapfrog,
R* = r against walls). The side walls are planes on both (YADE: utils.wall), frictionless when the
geometry says so. Known difference: YADE gives a sphere one contact per facet it touches on a shared
edge (the discs' and hub's 24-gon panels), the native engine one contact.

Recorded on both: fed, undersize, overflow and spilled mass per chunk, the sinks' particles (time, mass,
diameter), the shafts' torques; not on YADE: bearing loads, pegged spheres, VTK.
"""
import math
import os

import numpy as np

from yadeext.equipment import roller_screen as rs
from yadeext.equipment import scene_setup as ss
from yadeext.equipment.yade_chute import (check_runnable_on_yade, description_materials, interaction_entry, next_diameter,
                                          run_point_native_schedule, yade_flow)
from yadeext.lab import materials as mat_mod

__all__ = ["parity_device", "feed_schedule", "screen_description", "yade_flow_spec", "run_point_native",
           "run_point_yade", "window_figures", "yade_summary", "run_study_point", "report_yade"]

SIDE_MATERIAL = "side_wall_frictionless"


def _pairs(dev):
    """The device's real material pairs [(a, b, parameters)] (the record's note on the side walls aside)."""
    names = set(dev.scene_material_names)
    out = []
    for s in dev.record["interactions"]:
        a, b = s["pair"].split("__")
        if a in names and b in names:
            out.append((a, b, s["parameters"]))
    return out


def parity_device(study):
    """roller_screen.Device with imposed shaft speeds and YADE's physics (damping "yade" for every pair and
    the time step for it, leapfrog, R* = r against walls); UnsupportedPhysicsError naming what YADE lacks
    before anything runs."""
    dev = rs.Device(study, drives=False)
    comps = ss.feed_components(study)
    liner = mat_mod.load_material(study["feed"]["liner"])
    dev.scene_material_names = [card.name for _, card in comps] + [liner.name]
    dev.liner_name = liner.name
    pairs = _pairs(dev)
    for a, b, kw in pairs:
        dev.scene.set_interaction(a, b, **dict(kw, damping_model="yade"))
    dev.side_pairs = []
    if study["geometry"]["side_walls_frictionless"]:
        for _, card in comps:
            kw = next(k for a, b, k in pairs if {a, b} == {card.name, liner.name})
            side = {"restitution": kw["restitution"], "friction_static": 0.0, "friction_dynamic": 0.0}
            dev.scene.set_interaction(card.name, SIDE_MATERIAL, damping_model="yade", **side)
            dev.side_pairs.append((card.name, SIDE_MATERIAL, side))
    dev.parity_pairs = [(a, b, dict(kw, damping_model="yade")) for a, b, kw in pairs]
    r_min = 0.5 * min(float(c.psd.sizes_m[0]) for c, _ in comps)
    src = [{"pair": "%s__%s" % (a, b), "parameters": kw} for a, b, kw in dev.parity_pairs]
    dev.dt, dev.time_step = ss.time_step(study, comps, liner, src, r_min)
    dev.scene.dt = dev.dt
    dev.scene.wall_radius_factor = 1.0
    dev.scene.integrator = "leapfrog"
    dev.parity = "yade"
    check_runnable_on_yade(study, [card.name for _, card in comps],
                           lambda stand_in: screen_description(study, dev, stand_in))
    return dev


def feed_schedule(study, dev, gap_fraction=0.05, max_backlog_s=0.05, tries=40):
    """The screen's feed as one schedule both engines replay (module docstring). Returns {"t_s", "centers",
    "radii", "materials", "velocities", "masses_kg", "mass_rate_kg_s", "chunk_s", "chunk_steps", "dt_s",
    "duration_s", "backlog_kg"}; every sphere is inserted at a chunk time (run.chunk_s rounded to whole
    steps of dt). A feed rate the box cannot take is an error naming the fields."""
    g = dev.geo
    lo, hi = (np.asarray(b, float) for b in g.inflow_box)
    vel = np.asarray(g.inflow_velocity, float)
    grav = np.asarray(dev.scene.gravity, float)
    g_hat = grav / float(np.sqrt((grav * grav).sum()))
    comps = [c for c, _ in ss.feed_components(study)]
    rate = float(study["feed"]["mass_rate_kg_s"])
    rng = np.random.default_rng(study["feed"]["seed"])
    k_chunk = max(1, int(round(study["run"]["chunk_s"] / dev.dt)))
    chunk = k_chunk * dev.dt
    n_chunks = int(round(study["run"]["duration_s"] / chunk))
    streams = [np.zeros(0) for _ in comps]
    fed = [0.0] * len(comps)
    x0, t0, rr = np.zeros((0, 3)), np.zeros(0), np.zeros(0)      # every sphere placed: start, time, radius
    rows = {"t_s": [], "centers": [], "radii": [], "materials": [], "velocities": []}
    backlog = 0.0
    reach = dev.d_max * (1.0 + gap_fraction)
    for k in range(n_chunks):        # no insertion at the end of the last chunk: the run stops there
        t = k * chunk
        dtau = (t - t0)[:, None]
        where = x0 + vel[None, :] * dtau + 0.5 * grav[None, :] * (dtau * dtau)
        near = np.all((where > lo - reach) & (where < hi + reach), axis=1)
        px, pr = where[near], rr[near]
        backlog = 0.0
        for q, c in enumerate(comps):
            target = rate * t * c.mass_fraction
            while fed[q] < target:
                r = 0.5 * next_diameter(streams, q, c, rate, rng)
                pad = r * (1.0 + gap_fraction)
                if np.any(hi - lo <= 2.0 * pad):
                    raise ValueError("%s: the inflow box (geometry inflow_length_m, inflow_height_m, slice_width_slots) "
                                     "does not hold a %.4g m particle" % (study["path"], 2 * r))
                spot = None
                for _ in range(tries):
                    x = lo + pad + rng.random(3) * (hi - lo - 2.0 * pad)
                    if not len(pr):
                        spot = x
                        break
                    d = px - x
                    reach2 = ((pr + r) * (1.0 + gap_fraction)) ** 2
                    along = d @ g_hat          # not in a scene: a test of a draw, not a placed value
                    side2 = (d * d).sum(axis=1) - along * along
                    # clear now, and never met in free flight: an earlier sphere moves away from a new one along
                    # g (it has fallen longer), so one above the new sphere must be clear of its path sideways
                    if np.all((d * d).sum(axis=1) >= reach2) and np.all((along >= 0.0) | (side2 >= reach2)):
                        spot = x
                        break
                if spot is None:        # the box is full: the rest waits for the next chunk
                    backlog += target - fed[q]
                    break
                px, pr = np.vstack([px, spot[None, :]]), np.append(pr, r)
                x0, t0, rr = np.vstack([x0, spot[None, :]]), np.append(t0, t), np.append(rr, r)
                rows["t_s"].append(t)
                rows["centers"].append(spot.tolist())
                rows["radii"].append(r)
                rows["materials"].append(c.material)
                rows["velocities"].append(vel.tolist())
                streams[q] = streams[q][1:]
                fed[q] += c.density_kg_m3 * math.pi / 6.0 * (2 * r) * (2 * r) * (2 * r)
        if backlog > rate * max_backlog_s:
            raise ValueError("%s: feed.mass_rate_kg_s = %g is more than the inflow box takes in free flight (%.3g kg "
                             "waiting at t = %.3f s): lower the rate or enlarge geometry inflow_length_m / "
                             "inflow_height_m" % (study["path"], rate, backlog, t))
    dens = {c.material: c.density_kg_m3 for c in comps}
    rows["masses_kg"] = [dens[m] * math.pi / 6.0 * (2 * r) * (2 * r) * (2 * r)
                         for m, r in zip(rows["materials"], rows["radii"])]
    rows.update(mass_rate_kg_s=rate, chunk_s=chunk, chunk_steps=k_chunk, dt_s=dev.dt, duration_s=n_chunks * chunk,
                gap_fraction=gap_fraction, backlog_kg=backlog)
    return rows


def screen_description(study, dev, schedule):
    """The screen as a backend-neutral scene description: materials, every pair's contact (the side walls'
    frictionless pairs included), the shafts' meshes first (wall i = shaft i), the other meshes, the side
    planes, and the schedule's spheres (the flow inserts them)."""
    liner, mats = description_materials(study)
    side = liner.name
    if dev.side_pairs:
        side = SIDE_MATERIAL
        m = liner.scene_material()
        mats.append({"name": SIDE_MATERIAL, "density": m["density"], "young_modulus": m["young_modulus"],
                     "poisson_ratio": m["poisson_ratio"]})
    inters = [interaction_entry(a, b, kw) for a, b, kw in dev.parity_pairs + dev.side_pairs]
    walls = [{"type": "mesh", "vertices": np.asarray(sh["vertices"], float).tolist(),
              "triangles": np.asarray(sh["triangles"], int).tolist(), "material": liner.name} for sh in dev.geo.shafts]
    walls += [{"type": "mesh", "vertices": np.asarray(v, float).tolist(), "triangles": np.asarray(t, int).tolist(),
               "material": liner.name} for _, v, t in dev.geo.walls]
    # YADE's plane is two facets of half_size about its point: one that covers the chute, the deck and the sinks
    ext = _extent(dev)
    walls += [{"type": "plane", "point": list(map(float, p)), "normal": list(map(float, n)), "material": side,
               "half_size": ext} for p, n in dev.geo.side_planes]
    if not len(schedule["radii"]):
        raise ValueError("%s: the feed schedule is empty (feed.mass_rate_kg_s and run.duration_s give no particle)"
                         % study["path"])
    return {"gravity": list(map(float, dev.scene.gravity)), "dt": dev.dt, "materials": mats, "interactions": inters,
            "spheres": {"centers": schedule["centers"], "radii": schedule["radii"], "materials": schedule["materials"],
                        "velocities": schedule["velocities"]},
            "walls": walls, "run": {"steps": 1, "record_every": 1}, "name": study["name"]}


def _extent(dev):
    """A half size about the side planes' points (x = z = 0) that covers every mesh with a margin of 1 m."""
    v = np.vstack([sh["vertices"] for sh in dev.geo.shafts] + [w[1] for w in dev.geo.walls])
    return float(np.max(np.abs(v[:, [0, 2]]))) + 1.0


def yade_flow_spec(study, dev, schedule, torque_every_steps=10):
    """(description, flow spec) of the screen for yade_runner.run_yade_flow; YADE reads the shafts' torques
    every torque_every_steps steps (a Python sum over each shaft's facets: every step would double YADE's
    cost), an unbiased sample of the time mean the native engine integrates every step."""
    desc = screen_description(study, dev, schedule)
    shafts = [{"wall": i, "center": list(map(float, sh["center"])), "axis": [0.0, 1.0, 0.0]}
              for i, sh in enumerate(dev.geo.shafts)]
    flow = {"duration_s": schedule["duration_s"], "chunk_steps": schedule["chunk_steps"], "belts": [],
            "rotations": [dict(s, angular_speed_rad_s=dev.omega0) for s in shafts],
            "torques": shafts, "torque_every_steps": torque_every_steps,
            "sinks": [{"name": s.name, "lo": s.lo.tolist(), "hi": s.hi.tolist()} for s in dev.sinks],
            "hold_up_x_range": [-1e3, 1e3],
            "schedule": {k: schedule[k] for k in ("t_s", "centers", "radii", "materials", "velocities")}}
    return desc, flow


def window_figures(series, t0_s, t1_s, n_shafts):
    """Over the window [t0, t1] of a flow series (rows with t_s, mass_fed_kg, mass_undersize_kg,
    mass_overflow_kg and either torque_impulse_shaft_<i>_N_m_s (native: the time integral, every step) or
    torque_shaft_<i>_N_m with torque_readings (YADE: each chunk's mean of its readings)): the feed, undersize,
    overflow and total outflow rates [kg/s] and each shaft's mean resisting torque [N m] over the window."""
    t = np.array([r["t_s"] for r in series])
    k0 = int(np.argmin(np.abs(t - t0_s)))
    k1 = int(np.argmin(np.abs(t - t1_s)))
    span = t[k1] - t[k0]
    if not span > 0:
        raise ValueError("window_figures: the window [%g, %g] s holds no samples" % (t0_s, t1_s))

    def rate(key):
        return (series[k1][key] - series[k0][key]) / span
    out = {"feed_kg_s": rate("mass_fed_kg"), "undersize_kg_s": rate("mass_undersize_kg"),
           "overflow_kg_s": rate("mass_overflow_kg")}
    out["outflow_kg_s"] = out["undersize_kg_s"] + out["overflow_kg_s"]
    rows = series[k0 + 1:k1 + 1]
    if "torque_impulse_shaft_0_N_m_s" in series[k0]:     # native: the exact time mean over the window
        out["torque_mean_N_m"] = [(series[k1]["torque_impulse_shaft_%d_N_m_s" % i]
                                   - series[k0]["torque_impulse_shaft_%d_N_m_s" % i]) / span for i in range(n_shafts)]
    else:                                                   # YADE: the mean of the readings in the window's chunks
        w = np.array([r["torque_readings"] for r in rows], float)
        out["torque_mean_N_m"] = [float(np.sum(w * np.array([r["torque_shaft_%d_N_m" % i] for r in rows])) / np.sum(w))
                                  for i in range(n_shafts)]
    out["torque_total_mean_N_m"] = float(sum(out["torque_mean_N_m"]))
    return out


def run_point_native(study, schedule, dev):
    """One point on the native engine in YADE parity mode, fed by the schedule (yade_chute's scheduled run);
    returns the Device's summary with the per-chunk series, each row with every shaft's torque impulse, and
    the schedule's insertion overlap."""
    if getattr(dev, "parity", None) != "yade":
        raise ValueError("run_point_native: the device must come from parity_device(study)")
    scene = dev.scene
    shaft_walls = [dev.wall_ids[sh["label"]] for sh in dev.geo.shafts]

    def impulses(row):
        # the time integral of each shaft's resisting torque (about +y, as Device.shaft_loads), every step
        for i, w in enumerate(shaft_walls):
            row["torque_impulse_shaft_%d_N_m_s" % i] = -float(scene.wall_impulse(w)["torque_N_m_s"][1])
    return run_point_native_schedule(study, schedule, dev, extra=impulses)


def run_point_yade(study, schedule, dev, timeout=None, progress=False):
    """One point on YADE (a real YADE scene in a subprocess), fed by the schedule: the flow series in the
    native Device's row names (torques as resisting torques about +y), mass balance, the sinks' records
    and the cost."""
    desc, flow = yade_flow_spec(study, dev, schedule)
    res = yade_flow(study, desc, flow, timeout=timeout, progress=progress)
    n = len(dev.geo.shafts)
    series = []
    for r in res["series"]:
        row = {"t_s": r["t_s"], "mass_fed_kg": r["mass_fed_kg"], "mass_undersize_kg": r["removed_kg"]["undersize"],
               "mass_overflow_kg": r["removed_kg"]["overflow"], "mass_spilled_kg": r["removed_kg"]["spill"],
               "mass_in_system_kg": r["mass_in_system_kg"], "particles": r["particles"]}
        for i in range(n):
            tq = r["torque_N_m"][str(i)]
            row["torque_shaft_%d_N_m" % i] = -tq if tq is not None else float("nan")
        row["torque_readings"] = r["torque_readings"]
        series.append(row)
    last = series[-1] if series else None
    return {"engine": "yade", "feed": "schedule", "dt_s": res["dt"], "steps": res["steps"],
            "wall_time_s": res["wall_time_s"], "particle_steps_per_s": res["particle_steps_per_s"],
            "seconds_per_step": res["seconds_per_step"], "yade_version": res["yade_version"],
            "threads": res["threads"], "insertion_overlap_max_fraction": res["insertion_overlap_max_fraction"],
            "inserted": res["inserted"], "scheduled": res["scheduled"],
            "particles": int(max(r["particles"] for r in series)) if series else 0,
            "mass_in_kg": last["mass_fed_kg"] if last else 0.0,
            "mass_balance_error_kg": (last["mass_fed_kg"] - last["mass_undersize_kg"] - last["mass_overflow_kg"]
                                      - last["mass_spilled_kg"] - last["mass_in_system_kg"]) if last else 0.0,
            "sinks": res["sinks"], "series": series,
            "not_recorded_on_yade": ["bearing loads", "pegged spheres", "VTK"]}


def yade_summary(study, dev, schedule, res):
    """A YADE run's summary: the common study keys (particles, simulated_s, particle_steps_per_s,
    mass_in_kg, mass_out_kg, mass_flow_in_kg_s, mass_flow_out_kg_s) and, over the steady window (the run's
    second half, as the native Device's), the undersize and overflow rates, the screening figures and the
    partition curve from the sinks' records, each shaft's mean resisting torque (the mean of YADE's readings;
    no p99: they are taken every few steps, the native one's at chunk ends) and the mass balance."""
    T = schedule["duration_s"]
    series = res["series"]
    n = len(dev.geo.shafts)
    win = window_figures(series, 0.5 * T, T, n) if len(series) > 1 else None
    sinks = res["sinks"]

    def sunk(name):
        s = sinks[dev.under.name if name == "under" else dev.over.name]
        t = np.asarray(s["times_s"], float)
        k = t >= 0.5 * T
        return np.asarray(s["diameters_m"], float)[k], np.asarray(s["masses_kg"], float)[k]
    du, wu = sunk("under")
    do, wo = sunk("over")
    g = dev.geo
    rows = rs.partition_curve(du, wu, do, wo, rs.size_edges(g.cut_size_m, dev.d_max))
    shafts = [{"shaft": i, "x_m": sh["x_m"], "discs": len(sh["disc_y_m"]),
               "torque_mean_N_m": win["torque_mean_N_m"][i] if win else None} for i, sh in enumerate(g.shafts)]
    last = series[-1] if series else None
    out = {k: v for k, v in res.items() if k != "series"}
    out.update({"simulated_s": float(last["t_s"]) if last else 0.0,
                "mass_out_kg": (last["mass_undersize_kg"] + last["mass_overflow_kg"]) if last else 0.0,
                "mass_flow_in_kg_s": win["feed_kg_s"] if win else float("nan"),
                "mass_flow_out_kg_s": win["outflow_kg_s"] if win else float("nan"),
                "mass_flow_undersize_kg_s": win["undersize_kg_s"] if win else float("nan"),
                "mass_flow_overflow_kg_s": win["overflow_kg_s"] if win else float("nan"),
                "steady_window_s": [0.5 * T, T], "cut_size_m": g.cut_size_m, "slice_width_m": g.width_m,
                "arrangement": "interleaved" if g.parameters["interleaved"] else "aligned",
                "drives": "imposed speed", "d_max_m": dev.d_max, "spilled_kg": last["mass_spilled_kg"] if last else 0.0,
                "feed_due_kg": schedule["mass_rate_kg_s"] * T,
                **rs.screening_figures(du, wu, do, wo, g.cut_size_m), "partition_curve": rows,
                "d50_partition_m": rs.d50_of_partition(rows), "shafts": shafts,
                "torque_mean_all_N_m": float(np.mean(win["torque_mean_N_m"])) if win else None})
    return out


def run_study_point(study, out_dir=None, progress=True, write_outputs=True, timeout=None):
    """`yadeext study <roller screen study> --engine yade`: the study's screen as a real YADE scene with
    imposed shaft speeds, fed by the schedule; summary.json (yade_summary), and with write_outputs the
    time series (timeseries.csv) and flows.png, partition.png. UnsupportedPhysicsError before anything runs
    if YADE lacks the study's physics."""
    from yadeext.util import write_json_atomic, write_rows_csv
    dev = parity_device(study)
    schedule = feed_schedule(study, dev)
    res = run_point_yade(study, schedule, dev, timeout=timeout, progress=progress)
    out = yade_summary(study, dev, schedule, res)
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        if write_outputs:
            write_rows_csv(os.path.join(out_dir, "timeseries.csv"), res["series"])
            rs.plot_flows(os.path.join(out_dir, "flows.png"), res["series"], out, study)
            rs.plot_partition(os.path.join(out_dir, "partition.png"), [("YADE", out)])
        write_json_atomic(os.path.join(out_dir, "summary.json"), out, indent=1)
    return out


def report_yade(study, summary):
    """report.md of a roller screen study run on YADE: what ran, the numbers, what YADE's variant lacks."""
    from yadeext.equipment.shared import fmt_value, yade_report_head
    n = summary["nominal"]
    what = ("What YADE's variant does (docs/equipment.md, \"The roller screen on both engines\"): every shaft's "
            "facets turn under a RotationEngine at the geometry's rpm (imposed speed: YADE has no torque-limited "
            "drive, so nothing locks); the feed is one schedule of free-falling batches in the inflow box made "
            "before the run; sinks erase what enters their box; the side walls are planes. Physics: Hertz-Mindlin "
            "with one friction coefficient, no rolling resistance, no adhesion. Torques are YADE's readings every "
            "10 steps. Not recorded on YADE: bearing loads, p99 torques, pegged spheres, VTK.")
    lines = yade_report_head(study, n, "roller screen", "geometry/roller_screen.toml", what,
                             ("particles", "simulated_s", "wall_time_s", "particle_steps_per_s", "seconds_per_step",
                              "dt_s", "mass_in_kg", "mass_out_kg", "mass_flow_in_kg_s", "mass_flow_out_kg_s",
                              "mass_flow_undersize_kg_s", "mass_flow_overflow_kg_s", "undersize_recovery",
                              "misplaced_fines_in_overflow", "misplaced_coarse_in_undersize", "d50_partition_m",
                              "torque_mean_all_N_m", "spilled_kg", "feed_due_kg", "mass_balance_error_kg",
                              "insertion_overlap_max_fraction"))
    lines += ["", "| shaft | mean resisting torque [N m] |", "|---|---|"]
    lines += ["| %d | %s |" % (d["shaft"], fmt_value(d["torque_mean_N_m"])) for d in n.get("shafts", [])]
    lines += ["", "Plots: nominal/flows.png, nominal/partition.png; time series: nominal/timeseries.csv."]
    return "\n".join(lines) + "\n"
