"""The transfer chute on both engines: one feed schedule, the native engine in YADE parity mode and
a real YADE scene (``yadeext study ... --engine yade``, the parity test).

    sched = feed_schedule(study)                          # every sphere: time, position, radius, material, velocity
    nat = run_point_native_schedule(study, sched)         # native engine, YADE's physics, the same feed
    yad = run_point_yade(study, out_dir, schedule=sched)  # YADE 2023.02a in a subprocess, the same feed

**The feed.** The native study's Inflow places particles at random against the spheres already in
its box, so its feed depends on the engine's state. Both engines instead replay one schedule made
before either runs (feed_schedule): a single layer of spheres resting on the feeding belt and moving
at belt speed, inserted at the inflow box's upstream end, just before the pulley (the burden at belt
speed, as the issue asks for the parity case), sizes by mass from the components' size distributions.
In the belt's frame nothing moves before the pulley, so no new sphere meets an old one on either
engine (the largest overlap a new sphere meets is measured on both: ``insertion_overlap_max_fraction``,
of its radius). Each sphere is inserted at a chunk time, on both engines after the same step. Why not
YADE's sphere factories: a factory draws its own sizes and places, so the two engines would see
different feeds (and the native engine has no factory of YADE's kind). Why one layer: a deeper burden
dropped from a box settles differently on the two engines, and a schedule made for it met spheres that
had bounced (overlaps up to 2 radii on YADE in a first version).

**Belts on YADE.** YADE has no moving-surface facet: its belt facets carry the belt's velocity in
their state (the contact law reads it) and are put back after every step (yade/flow_worker.py).
The head pulley's facets turn under a RotationEngine at V / R_p, and the native side of a cross-check
turns its mesh the same way (Device(pulley="turning")); the native studies turn only the pulley's
surface (Scene.set_surface_rotation), which YADE can mimic with per-facet velocities (flow_worker's
surface_rotations) -- a parity run pairing those two read -8.7 % (SE 4.1 %), so the cross-check keeps
the like-for-like turning mesh. Imposed speed: YADE has no drive.

**Physics.** Only what YADE runs: Hertz-Mindlin with mu_d = mu_s, no rolling resistance (or YADE's
own moment law), no adhesion (DMT, one gamma for every pair, is YADE's; JKR is not in YADE, and the
verification extension adds it for sphere-sphere pairs only, while the chute's cohesion acts on the
liners too). The native engine runs in YADE parity mode: damping "yade" for every pair, leapfrog,
R* = r against walls. One known difference remains: YADE gives a sphere one contact per facet it
touches on a shared edge (the pulley's 240 panels, the arcs' panels), the native engine one contact.

What YADE's run records: the flow series (fed, out, spilled, hold-up, particles per chunk), the
sinks' records, the blockage verdict and the cost. Not recorded on YADE: liner loads and wear,
exit velocity, the trajectory check (the native run has them).
"""
import math
import os
import time

import numpy as np

from yadeext.description.yade_profile import UnsupportedPhysicsError, check_supported
from yadeext.equipment import blockage as blockage_mod
from yadeext.equipment import scene_setup as ss
from yadeext.equipment.flow import run_flow
from yadeext.equipment.transfer_chute import Device
from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod

__all__ = ["feed_schedule", "ScheduledInflow", "chute_description", "check_yade_runnable",
           "set_parity_physics", "parity_device", "interaction_entry", "yade_flow", "next_diameter", "check_runnable_on_yade", "description_materials", "run_point_native_schedule", "run_point_yade", "flow_summary", "report_yade", "G"]

G = 9.81


def next_diameter(streams, q, comp, rate_kg_s, rng):
    """The next diameter of component q's stream (streams[q], refilled with 0.25 s of the component's feed by
    mass, lab.psd.sample_diameters, when empty); the caller drops it (streams[q] = streams[q][1:]) once placed."""
    if not len(streams[q]):
        streams[q] = np.asarray(psd_mod.sample_diameters(
            comp.psd, total_mass_kg=rate_kg_s * comp.mass_fraction * 0.25, density_kg_m3=comp.density_kg_m3, rng=rng,
            fines=comp.fines, min_diameter_m=comp.min_diameter_m).diameters_m, float)
    return float(streams[q][0])


def feed_schedule(study, dev=None, gap_fraction=0.02, max_backlog_s=0.05):
    """The chute's feed as one schedule both engines replay: a single layer of spheres resting on the
    feeding belt (centre height = radius) and moving with it at belt speed, inserted at the inflow box's
    upstream end (the box's x and y; its height is not used). Sizes by mass from each component's size
    distribution (lab.psd.sample_diameters, batches of 0.25 s of feed, the components by mass fraction,
    the study's seed); each chunk's spheres are placed at random in the band of belt that passed the
    insertion line during the chunk, clear of every sphere already there by gap_fraction of their radii
    (in the belt's frame nothing moves, so the layer never overlaps itself on either engine). Returns
    {"t_s", "centers", "radii", "materials", "velocities", "masses_kg", "mass_rate_kg_s", "chunk_s",
    "chunk_steps", "dt_s", "duration_s", "backlog_kg"}; every sphere is inserted at a chunk time (the
    study's run.chunk_s rounded to whole steps of the chute's dt). A feed rate a single layer cannot
    carry is an error naming the fields."""
    dev = dev or parity_device(study)
    p, g = study["geometry"], dev.geo
    V = p["belt_speed_m_s"]
    lo, hi = g.inflow_box
    x_in = float(lo[0])
    hw = 0.5 * p["belt_width_m"]
    comps = [c for c, _ in ss.feed_components(study)]
    rate = float(study["feed"]["mass_rate_kg_s"])
    rng = np.random.default_rng(study["feed"]["seed"])
    k_chunk = max(1, int(round(study["run"]["chunk_s"] / dev.dt)))
    chunk = k_chunk * dev.dt
    n_chunks = int(round(study["run"]["duration_s"] / chunk))
    band = V * chunk
    streams = [np.zeros(0) for _ in comps]
    fed = [0.0] * len(comps)
    # placed spheres in the belt's frame (xi = x - V t): only those within reach of the band are kept
    px, py, pr = np.zeros(0), np.zeros(0), np.zeros(0)
    rows = {"t_s": [], "centers": [], "radii": [], "materials": [], "velocities": []}
    backlog = 0.0
    for k in range(n_chunks):     # no insertion at the end of the last chunk: the run stops there
        t = k * chunk
        xi_lo = x_in - V * t          # the band: centres at x in [x_in, x_in + band) now
        reach = 2.0 * dev.d_max * (1.0 + gap_fraction)
        keep = px < xi_lo + band + reach
        px, py, pr = px[keep], py[keep], pr[keep]
        backlog = 0.0
        for q, c in enumerate(comps):
            target = rate * t * c.mass_fraction
            while fed[q] < target:
                d = next_diameter(streams, q, c, rate, rng)
                r = 0.5 * d
                if hw - r * (1 + gap_fraction) <= -hw + r * (1 + gap_fraction):
                    raise ValueError("%s: geometry.belt_width_m = %g does not hold a %.4g m particle"
                                     % (study["path"], p["belt_width_m"], d))
                spot = None
                for _ in range(40):
                    x = xi_lo + rng.random() * band
                    y = -hw + r * (1 + gap_fraction) + rng.random() * (2 * hw - 2 * r * (1 + gap_fraction))
                    # spheres resting on the belt: centre distance^2 = h^2 + (r_i - r_j)^2
                    dist2 = (px - x) ** 2 + (py - y) ** 2 + (pr - r) ** 2
                    if not len(pr) or np.all(dist2 >= ((pr + r) * (1 + gap_fraction)) ** 2):
                        spot = (x, y)
                        break
                if spot is None:       # the band is full: the rest waits for the next chunk
                    backlog += target - fed[q]
                    break
                px, py, pr = np.append(px, spot[0]), np.append(py, spot[1]), np.append(pr, r)
                rows["t_s"].append(t)
                rows["centers"].append([spot[0] + V * t, spot[1], r])
                rows["radii"].append(r)
                rows["materials"].append(c.material)
                rows["velocities"].append([V, 0.0, 0.0])
                streams[q] = streams[q][1:]
                fed[q] += c.density_kg_m3 * math.pi / 6.0 * d ** 3
        if backlog > rate * max_backlog_s:
            raise ValueError("%s: feed.mass_rate_kg_s = %g is more than one layer of particles on a %g m wide belt "
                             "at belt_speed_m_s = %g carries (%.3g kg waiting at t = %.3f s): the engine cross-check "
                             "feeds a single layer at belt speed; lower the rate or widen the belt"
                             % (study["path"], rate, p["belt_width_m"], V, backlog, t))
    dens = {c.material: c.density_kg_m3 for c in comps}
    rows["masses_kg"] = [dens[m] * math.pi / 6.0 * (2.0 * r) ** 3 for m, r in zip(rows["materials"], rows["radii"])]
    rows.update(mass_rate_kg_s=rate, chunk_s=chunk, chunk_steps=k_chunk, dt_s=dev.dt, duration_s=n_chunks * chunk,
                insertion_x_m=x_in, gap_fraction=gap_fraction, backlog_kg=backlog)
    return rows


class ScheduledInflow:
    """A feed schedule as run_flow's inflow on the native engine (the attributes Device reads)."""

    def __init__(self, schedule):
        self.s = schedule
        self.rate = schedule["mass_rate_kg_s"]
        self.order = np.argsort(np.asarray(schedule["t_s"]), kind="stable")
        self.next = 0
        self.fed_kg = [0.0]
        self.backlog_kg = 0.0
        self.insertion_overlap_max_fraction = 0.0

    def due_kg(self, t):
        return self.rate * max(0.0, t)

    def insert(self, scene, t):
        s, o = self.s, self.order
        k0 = self.next
        half = 0.5 * scene.dt
        while self.next < len(o) and s["t_s"][o[self.next]] <= t + half:
            self.next += 1
        take = o[k0:self.next]
        if not len(take):
            return np.zeros(0, dtype=np.int64)
        x = np.asarray(s["centers"], float)[take]
        r = np.asarray(s["radii"], float)[take]
        if scene.num_spheres:
            from scipy.spatial import cKDTree
            old_x, old_r = scene.positions, scene.radii
            tree = cKDTree(old_x)
            for xi, ri in zip(x, r):
                for j in tree.query_ball_point(xi, ri + float(old_r.max())):
                    gap = np.linalg.norm(old_x[j] - xi) - old_r[j] - ri
                    if gap < 0:
                        self.insertion_overlap_max_fraction = max(self.insertion_overlap_max_fraction, -gap / ri)
        self.fed_kg[0] += float(np.sum(np.asarray(s["masses_kg"])[take]))
        return scene.add_spheres(x, r, [s["materials"][i] for i in take],
                                 velocities=np.asarray(s["velocities"], float)[take])


def interaction_entry(a, b, kw):
    """One pair's contact as a scene description's interaction (materials, restitution, friction, rolling,
    adhesion with its surface energy per surface), from the engine keywords of a study's pair: shared by
    every equipment scene mapped to YADE."""
    it = {"materials": [a, b], "restitution": kw["restitution"], "friction_static": kw["friction_static"],
          "friction_dynamic": kw.get("friction_dynamic", kw["friction_static"]),
          "rolling_model": kw.get("rolling_model", "none"), "rolling_friction": kw.get("rolling_friction", 0.0)}
    if it["rolling_model"] == "C":
        it["rolling_damping"] = kw.get("rolling_damping", 0.0)
    if it["rolling_model"] == "none":
        it["rolling_friction"] = 0.0
    model = kw.get("adhesion_model", "none")
    if model != "none":
        gamma = kw["surface_energy"] if kw.get("surface_energy_convention") == "per_surface" else 0.5 * kw["surface_energy"]
        it["adhesion"] = {"model": model, "surface_energy": gamma}
    return it


def description_materials(study):
    """(the liner's card, the description's materials): every feed component's and the liner's name, density,
    Young's modulus and Poisson ratio, as the study's cards give them."""
    comps = ss.feed_components(study)
    liner = mat_mod.load_material(study["feed"]["liner"])
    mats = []
    for card in [c for _, c in comps] + [liner]:
        m = card.scene_material()
        mats.append({"name": card.name, "density": m["density"], "young_modulus": m["young_modulus"],
                     "poisson_ratio": m["poisson_ratio"]})
    return liner, mats


def chute_description(study, dev, schedule):
    """The chute as a backend-neutral scene description: the materials, every pair's contact, every
    wall as a mesh, the schedule's spheres (their materials and sizes; the flow inserts them)."""
    liner, mats = description_materials(study)
    inters = []
    for s in dev.record["interactions"]:
        a, b = s["pair"].split("__")
        inters.append(interaction_entry(a, b, s["parameters"]))
    walls = [{"type": "mesh", "vertices": np.asarray(v, float).tolist(), "triangles": np.asarray(t, int).tolist(),
              "material": liner.name} for _, v, t, _ in dev.geo.walls]
    n = len(schedule["radii"])
    if not n:
        raise ValueError("%s: the feed schedule is empty (feed.mass_rate_kg_s and run.duration_s give no particle)"
                         % study["path"])
    return {"gravity": [0.0, 0.0, -G], "dt": dev.dt, "materials": mats, "interactions": inters,
            "spheres": {"centers": schedule["centers"], "radii": schedule["radii"], "materials": schedule["materials"],
                        "velocities": schedule["velocities"]},
            "walls": walls, "run": {"steps": 1, "record_every": 1}, "name": study["name"]}


def check_yade_runnable(study, dev=None):
    """Raise UnsupportedPhysicsError naming what YADE lacks for this study's physics (mu_d != mu_s,
    rolling model A/C, JKR, ...), checked on the study's interactions before anything runs; returns the
    Device (native, not run)."""
    # the pulley's mesh turns on both engines (YADE's RotationEngine; the studies' native runs turn only its
    # surface: a parity run with that on the native side and per-facet velocities on YADE's read -8.7 %)
    dev = dev or Device(study, pulley="turning")
    feed = dev.record["materials"][:-1]          # the last is the liner
    check_runnable_on_yade(study, feed, lambda stand_in: chute_description(study, dev, stand_in))
    return dev


def check_runnable_on_yade(study, feed_materials, describe):
    """UnsupportedPhysicsError naming what YADE lacks, before anything runs: the scene described (describe(spheres))
    with one stand-in sphere per feed material, so that every pair that can meet is checked."""
    from yadeext.description import scene_description as sd
    n = len(feed_materials)
    stand_in = {"centers": [[0.0, 0.0, 1.0 + i] for i in range(n)], "radii": [0.01] * n,
                "materials": list(feed_materials), "velocities": [[0.0, 0.0, 0.0]] * n}
    try:
        check_supported(sd.validated(describe(stand_in)))
    except UnsupportedPhysicsError as e:
        raise UnsupportedPhysicsError("%s: YADE cannot run this study's physics: %s (YADE runs Hertz-Mindlin with "
                                      "mu_d = mu_s, no rolling or its own moment law, DMT at most; set "
                                      "[interactions.defaults] and the pairs accordingly)" % (study["path"], e)) from None


def set_parity_physics(study, dev):
    """The device's pairs with YADE's damping (Thornton's polynomial, as Ip2_FrictMat_FrictMat_MindlinPhys)
    and the time step for it: YADE's dashpot for a low restitution is about twice EDEM's (e = 0.1: beta_n
    1.134 vs 0.59), so its stability limit is lower; dt is recomputed with damping "yade" (the chute's
    Device computed it for "edem": a parity run on that dt threw lumps 0.54 of a radius into each other)."""
    for s in dev.record["interactions"]:
        a, b = s["pair"].split("__")
        s["parameters"] = dict(s["parameters"], damping_model="yade")
        dev.scene.set_interaction(a, b, **s["parameters"])
    comps = ss.feed_components(study)
    liner = mat_mod.load_material(study["feed"]["liner"])
    r_min = 0.5 * min(float(c.psd.sizes_m[0]) for c, _ in comps)
    dev.dt, dev.time_step = ss.time_step(study, comps, liner, dev.record["interactions"], r_min)
    dev.scene.dt = dev.dt
    dev.scene.wall_radius_factor = 1.0
    dev.scene.integrator = "leapfrog"
    dev.parity = "yade"
    return dev


def parity_device(study):
    """The chute's Device with YADE's physics (check_yade_runnable, set_parity_physics): the one both
    engines' runs of a point are built from."""
    return set_parity_physics(study, check_yade_runnable(study))


def flow_summary(study, series, duration_s):
    """The common keys of an equipment summary from a flow series (rows with t_s, mass_fed_kg,
    mass_out_kg, mass_spilled_kg, hold_up_kg, particles): rates over the steady window (the run's
    second half, as Device.summarise), hold-up, the blockage verdict."""
    t = np.array([r["t_s"] for r in series])
    mi = np.array([r["mass_fed_kg"] for r in series])
    mo = np.array([r["mass_out_kg"] for r in series])
    h = np.array([r["hold_up_kg"] for r in series])
    blocked, onset, _ = blockage_mod.detect(t, mi, mo, h, study["blockage"])
    k0 = int(np.searchsorted(t, 0.5 * duration_s))
    span = t[-1] - t[k0] if len(t) > k0 + 1 else 0.0
    rate_in = (mi[-1] - mi[k0]) / span if span > 0 else float("nan")
    rate_out = (mo[-1] - mo[k0]) / span if span > 0 else float("nan")
    return {"particles": int(max(r["particles"] for r in series)) if series else 0,
            "simulated_s": float(t[-1]) if len(t) else 0.0, "mass_in_kg": float(mi[-1]) if len(mi) else 0.0,
            "mass_out_kg": float(mo[-1]) if len(mo) else 0.0, "mass_flow_in_kg_s": rate_in,
            "mass_flow_out_kg_s": rate_out, "steady_window_s": [float(t[k0]) if len(t) > k0 else None,
                                                                float(t[-1]) if len(t) else None],
            "outflow_over_inflow": rate_out / rate_in if rate_in and rate_in > 0 else None,
            "hold_up_kg": float(h[-1]) if len(h) else 0.0,
            "hold_up_mean_kg": float(np.mean(h[k0:])) if len(h) > k0 else None,
            "blocked": bool(blocked), "blockage_onset_s": onset,
            "spilled_kg": float(series[-1]["mass_spilled_kg"]) if series else 0.0}


def run_point_native_schedule(study, schedule=None, dev=None, progress=None, extra=None):
    """One point on the native engine in YADE parity mode, fed by the schedule (feed_schedule);
    returns the device's summary (Device.summarise) with the schedule's insertion overlap. Any parity
    device with a sample/summarise Device interface runs here (the roller screen's too); extra(row), if
    given, adds fields to each chunk's row."""
    dev = dev or parity_device(study)
    if getattr(dev, "parity", None) != "yade":
        raise ValueError("run_point_native_schedule: the device must come from parity_device(study)")
    schedule = schedule or feed_schedule(study, dev)
    if abs(schedule["dt_s"] - dev.dt) > 1e-15 * dev.dt:
        raise ValueError("run_point_native_schedule: the schedule was made for dt = %g s, the device has %g s"
                         % (schedule["dt_s"], dev.dt))
    feed = ScheduledInflow(schedule)
    dev.inflow = feed
    dev.inflows = [feed]
    scene = dev.scene
    series = []
    psteps = [0.0, scene.steps]

    def on_chunk(t, log):
        psteps[0] += scene.num_spheres * (scene.steps - psteps[1])
        psteps[1] = scene.steps
        row = dev.sample(t, log)
        if extra:
            extra(row)
        series.append(row)
        if progress:
            progress(t, log)
    t0 = time.perf_counter()
    log = run_flow(scene, schedule["duration_s"], schedule["chunk_s"], inflows=dev.inflows, sinks=dev.sinks,
                   meters=dev.meters, progress=on_chunk, initial_mass_kg=0.0)
    wall = time.perf_counter() - t0
    out = dev.summarise(series, log, wall, psteps[0])
    out.update(engine="native", parity="yade", feed="schedule", dt_s=dev.dt, steps=int(scene.steps - dev.steps0),
               seconds_per_step=wall / max(1, scene.steps - dev.steps0),
               insertion_overlap_max_fraction=feed.insertion_overlap_max_fraction, series=series)
    return out


def yade_flow_spec(study, dev, schedule):
    """(description, flow spec) of the chute for yade_runner.run_yade_flow."""
    desc = chute_description(study, dev, schedule)
    labels = [w[0] for w in dev.geo.walls]
    belts = [{"wall": labels.index(k), "velocity": list(v)} for k, v in dev.geo.surface_velocity.items()]
    pl = dev.geo.pulley
    # the pulley as the native Device runs it: a turning mesh (RotationEngine) or a still one whose
    # surface turns (flow_worker's surface_rotations)
    turning = [{"wall": labels.index("head_pulley"), "center": list(pl["center"]), "axis": list(pl["axis"]),
                "angular_speed_rad_s": pl["angular_speed_rad_s"]}]
    kind = "rotations" if getattr(dev, "pulley_motion", "surface") == "turning" else "surface_rotations"
    sinks = [{"name": s.name, "lo": s.lo.tolist(), "hi": s.hi.tolist()} for s in dev.sinks]
    flow = {"duration_s": schedule["duration_s"], "chunk_steps": schedule["chunk_steps"], "belts": belts,
            kind: turning, "sinks": sinks, "hold_up_x_range": list(dev.geo.chute_x_range),
            "schedule": {k: schedule[k] for k in ("t_s", "centers", "radii", "materials", "velocities")}}
    return desc, flow


def yade_flow(study, desc, flow, timeout=None, progress=False):
    """yade_runner.run_yade_flow on the study's thread count, YADE's progress lines to stderr when asked."""
    import sys
    from yadeext.yade.yade_runner import run_yade_flow
    on_line = (lambda line: sys.stderr.write(line)) if progress else None    # noqa: E731
    return run_yade_flow(desc, flow, threads=study["run"]["threads"], timeout=timeout, on_line=on_line,
                         quiet=not progress)


def run_point_yade(study, out_dir=None, progress=True, write_outputs=True, schedule=None, dev=None, timeout=None):
    """One point on YADE (a real YADE scene in a subprocess), fed by the schedule; returns its summary
    (also out_dir/summary.json and timeseries.csv when out_dir is given). UnsupportedPhysicsError
    before anything runs if YADE lacks the study's physics."""
    from yadeext.util import write_json_atomic, write_rows_csv
    dev = dev or parity_device(study)
    schedule = schedule or feed_schedule(study, dev)
    desc, flow = yade_flow_spec(study, dev, schedule)
    res = yade_flow(study, desc, flow, timeout=timeout, progress=progress)
    series = [{"t_s": r["t_s"], "mass_fed_kg": r["mass_fed_kg"], "mass_out_kg": r["removed_kg"]["outflow"],
               "mass_spilled_kg": r["removed_kg"]["spill"],
               "mass_carry_back_kg": r["removed_kg"].get("carry_back", 0.0), "hold_up_kg": r["hold_up_kg"],
               "mass_in_system_kg": r["mass_in_system_kg"], "particles": r["particles"]} for r in res["series"]]
    out = flow_summary(study, series, schedule["duration_s"])
    last = series[-1] if series else None
    out.update(engine="yade", feed="schedule", dt_s=res["dt"], steps=res["steps"], wall_time_s=res["wall_time_s"],
               particle_steps_per_s=res["particle_steps_per_s"], seconds_per_step=res["seconds_per_step"],
               yade_version=res["yade_version"], threads=res["threads"],
               insertion_overlap_max_fraction=res["insertion_overlap_max_fraction"],
               inserted=res["inserted"], scheduled=res["scheduled"],
               feed_due_kg=schedule["mass_rate_kg_s"] * schedule["duration_s"],
               carry_back_kg=last["mass_carry_back_kg"] if last else 0.0,
               mass_balance_error_kg=(last["mass_fed_kg"] - last["mass_out_kg"] - last["mass_spilled_kg"]
                                      - last["mass_carry_back_kg"] - last["mass_in_system_kg"]) if last else 0.0,
               not_recorded_on_yade=["liners", "exit_velocity_m_s", "trajectory", "build_up_kg", "VTK"],
               series=series)
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        if write_outputs:
            from yadeext.equipment import transfer_chute as tc
            write_rows_csv(os.path.join(out_dir, "timeseries.csv"), series)
            tc.plot_flows(os.path.join(out_dir, "flows.png"), series, out, study)
        write_json_atomic(os.path.join(out_dir, "summary.json"), {k: v for k, v in out.items() if k != "series"},
                          indent=1)
    return out


def report_yade(study, summary):
    """report.md of a study run on YADE: what ran, the flow numbers, what YADE's variant does differently."""
    from yadeext.equipment.shared import yade_report_head
    what = ("What YADE's variant does (docs/equipment.md, \"The chute on both engines\"): the feed is a single layer "
            "of spheres inserted resting on the feeding belt at belt speed just before the pulley, from a schedule "
            "made before the run (the native study's random inflow box is not used); the belts are facets carrying "
            "the belt's velocity in their state, put back every step (YADE has no moving-surface facet); the head "
            "pulley's facets turn under a RotationEngine at V/R (imposed speed), as the native side's mesh; sinks erase what enters their box. "
            "Physics: Hertz-Mindlin with one friction coefficient, no rolling resistance, no adhesion. Not recorded "
            "on YADE: liner loads and wear, exit velocity, the CEMA trajectory check, VTK.")
    lines = yade_report_head(study, summary["nominal"], "transfer chute study", "geometry/transfer_chute.toml", what,
                             ("particles", "simulated_s", "wall_time_s", "particle_steps_per_s", "seconds_per_step",
                              "dt_s", "mass_in_kg", "mass_out_kg", "mass_flow_in_kg_s", "mass_flow_out_kg_s",
                              "outflow_over_inflow", "hold_up_kg", "hold_up_mean_kg", "blocked", "blockage_onset_s",
                              "spilled_kg", "feed_due_kg", "mass_balance_error_kg", "insertion_overlap_max_fraction"))
    lines += ["", "Blockage rule (fixed in the study file): %s." % study["blockage"].describe(), "",
              "Plot: nominal/flows.png; time series: nominal/timeseries.csv."]
    if "sweep" in summary:
        lines += ["", "Sweep: sweep.csv, sweep_blockage.png (%d points)." % len(summary["sweep"]["by_design"])]
    return "\n".join(lines) + "\n"
