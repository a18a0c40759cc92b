"""A hood-and-spoon transfer chute between a feeding belt's head pulley and a receiving belt.

Geometry from geometry/transfer_chute.toml (every number an assumption with its range: TR-113K-04's
drawings are not public). Frame: x along the feeding belt, y across, z up; the belt's top on the head
pulley at (0, 0); the pulley's axis along y through (0, -R_p).

* feeding belt: a flat strip x in [-feed_length, 0] moving at the belt speed (Scene.set_surface_velocity),
  an end plate at its start, the inflow box above its first `inflow_length`;
* head pulley: a cylinder of flat panels (their inscribed circle is the pulley) whose surface turns at
  V / R_p (Scene.set_surface_rotation: the mesh stays put), the belt's wrap;
* hood: a circular arc placed on the CEMA trajectory of the burden's centre line (equipment/trajectory.py):
  the stream meets it at x = impact_x at impact_angle to its surface; the arc runs from hood_upstream
  degrees before the impact point to where its tangent is vertical (the hood's exit);
* spoon: a circular arc whose vertical entry is drop_to_spoon below and spoon_entry_offset behind the hood's
  exit, turning the stream by spoon_exit_deg towards +x; its lip is exit_gap above the receiving belt;
* receiving belt: a flat strip at the lip's height minus exit_gap, moving at its own speed, from behind the
  spoon to receiving_length past the lip, where the outflow sink takes what falls off its end;
* side walls at y = +- belt_width / 2 over the whole length (the simulated slice): over the feeding belt
  and past the spoon's lip they move with their belt (they stand for the rest of the burden), in the
  chute they are its still side plates; a real chute's skirts and a troughed belt are not modelled (flat
  belts, said in a study's report).

What is approximate: no belt troughing or belt sag; the pulley is the belt's wrap (no separate belt
mesh); no front wall below the hood (material that leaves the spoon forward meets only the side walls and
the receiving belt); the hood and spoon are single arcs.
"""
import math
import os
from dataclasses import dataclass, field

import numpy as np

from yadeext.core import crmath

from yadeext.equipment.shared import axis_rectangle, pyplot, report_inputs, save_figure
from yadeext.equipment.trajectory import discharge, trajectory_z
from yadeext.lab.rigs.base import GEOMETRY_DIR, checked_parameters

__all__ = ["PARAMETER_FILE", "ChuteGeometry", "parameters", "build_geometry", "arc_strip", "cylinder_strip"]

PARAMETER_FILE = os.path.join(GEOMETRY_DIR, "transfer_chute.toml")


def parameters(overrides=None, where="geometry"):
    """The chute's parameters: defaults from geometry/transfer_chute.toml, overridden and checked
    (unknown names and values outside the range are errors naming `where` and the field)."""
    return checked_parameters(PARAMETER_FILE, overrides, where)


def arc_strip(center_xz, radius, theta0_deg, theta1_deg, half_width, segments):
    """A circular arc in the x-z plane (centre, radius, from theta0 to theta1, angles from +x towards +z)
    extruded across y in [-half_width, half_width]: (vertices, triangles)."""
    th = crmath.radians(np.linspace(theta0_deg, theta1_deg, int(segments) + 1))
    x = center_xz[0] + radius * crmath.cos(th)
    z = center_xz[1] + radius * crmath.sin(th)
    n = len(th)
    v = np.vstack([np.column_stack([x, np.full(n, -half_width), z]), np.column_stack([x, np.full(n, half_width), z])])
    tris = []
    for i in range(n - 1):
        tris += [[i, i + 1, n + i + 1], [i, n + i + 1, n + i]]
    return v, np.array(tris)


def cylinder_strip(center_xz, radius, half_width, segments):
    """A closed cylinder of `segments` flat panels about the y axis through center_xz, whose inscribed
    circle has `radius` (no sphere outside radius pokes through a panel); a panel is centred on the top."""
    rc = radius / crmath.cos(math.pi / segments)
    v, t = arc_strip(center_xz, rc, 90.0 + 180.0 / segments, 90.0 + 180.0 / segments + 360.0, half_width, segments)
    return v, t


@dataclass
class ChuteGeometry:
    parameters: dict
    release: dict                       # CEMA discharge of the burden's centre line
    walls: list                         # [(label, vertices, triangles, role)]; role: belt / pulley / liner / side
    surface_velocity: dict              # label -> (vx, vy, vz)
    pulley: dict                        # centre, axis, angular speed
    inflow_box: tuple                   # (lo, hi)
    sink_box: tuple                     # outflow: off the receiving belt's end
    spill_box: tuple                    # anything that falls below the receiving belt
    carry_back_box: tuple               # under the feeding belt, behind the pulley: carry-back (scraped off)
    chute_x_range: tuple                # hold-up: what is downstream of the pulley's top and before the sink
    exit_window: tuple                  # (x0, x1): the receiving belt just past the lip
    points: dict = field(default_factory=dict)   # named points (impact, hood exit, spoon lip, ...)

    @property
    def bounds(self):
        v = np.vstack([w[1] for w in self.walls])
        return v.min(axis=0), v.max(axis=0)


def build_geometry(p, burden_centre_height_m, d_max_m):
    """The chute of checked parameters `p` (parameters()) for a burden whose centre line is
    burden_centre_height_m above the belt and particles up to d_max_m."""
    hw = 0.5 * p["belt_width_m"]
    V, Rp = p["belt_speed_m_s"], p["pulley_radius_m"]
    rel = discharge(V, Rp, burden_centre_height_m)
    seg = lambda length: max(4, int(math.ceil(p["arc_segments_per_m"] * length)))   # noqa: E731
    walls, vel = [], {}
    # feeding belt, its end plate, the pulley
    L = p["feed_length_m"]
    v, t = axis_rectangle((-L, -hw, 0.0), (0.0, hw, 0.0), 2)
    walls.append(("feed_belt", v, t, "belt"))
    vel["feed_belt"] = (V, 0.0, 0.0)
    v, t = axis_rectangle((-L, -hw, 0.0), (-L, hw, p["inflow_height_m"] + 2 * d_max_m), 0)
    walls.append(("feed_end_plate", v, t, "side"))
    v, t = cylinder_strip((0.0, -Rp), Rp, hw, int(p["pulley_segments"]))
    walls.append(("head_pulley", v, t, "pulley"))
    pulley = {"center": (0.0, 0.0, -Rp), "axis": (0.0, 1.0, 0.0), "angular_speed_rad_s": V / Rp}
    # hood on the trajectory: impact point, the stream's direction there, the hood's tangent beta below it
    xi = p["impact_x_m"]
    if xi <= rel["x0_m"]:
        raise ValueError("geometry: impact_x_m = %g must lie downstream of the release point x = %.3f m"
                         % (xi, rel["x0_m"]))
    zi = float(trajectory_z(xi, rel))
    ti = (xi - rel["x0_m"]) / rel["vx0_m_s"]
    vx, vz = rel["vx0_m_s"], rel["vz0_m_s"] - 9.81 * ti
    phi = crmath.arctan2(vz, vx)                             # the stream's direction (< 0: downwards)
    phi_s = phi - crmath.radians(p["impact_angle_deg"])    # the hood's tangent, steeper than the stream
    if phi_s <= -math.pi / 2:
        raise ValueError("geometry: impact_angle_deg = %g: the stream already falls at %.1f deg below the "
                         "horizontal at impact_x_m = %g; the hood's tangent would pass the vertical (lower "
                         "impact_angle_deg or impact_x_m)" % (p["impact_angle_deg"], -crmath.degrees(phi), xi))
    Rh = p["hood_radius_m"]
    cx, cz = xi + Rh * crmath.sin(phi_s), zi - Rh * crmath.cos(phi_s)   # the centre: the surface's inward normal
    theta_i = crmath.degrees(phi_s) + 90.0                 # the impact point's angle on the arc, in (0, 90)
    theta_top = theta_i + p["hood_upstream_deg"]
    v, t = arc_strip((cx, cz), Rh, theta_top, 0.0, hw, seg(Rh * crmath.radians(theta_top)))
    walls.append(("hood", v, t, "liner"))
    hood_top_z = cz + Rh * max(crmath.sin(crmath.radians(min(theta_top, 90.0))), crmath.sin(crmath.radians(theta_top)))
    xe, ze = cx + Rh, cz                                 # the hood's exit: its tangent is vertical
    # spoon: vertical entry behind the hood's exit, turning towards +x
    Rs = p["spoon_radius_m"]
    s0x, s0z = xe - p["spoon_entry_offset_m"], ze - p["drop_to_spoon_m"]
    scx, scz = s0x + Rs, s0z
    th_end = 180.0 + p["spoon_exit_deg"]
    v, t = arc_strip((scx, scz), Rs, 180.0, th_end, hw, seg(Rs * crmath.radians(p["spoon_exit_deg"])))
    walls.append(("spoon", v, t, "liner"))
    lip_x, lip_z = scx + Rs * crmath.cos(crmath.radians(th_end)), scz + Rs * crmath.sin(crmath.radians(th_end))
    # a back plate from the spoon's entry up to the hood's exit height keeps what the hood sends back
    # inside the spoon (it starts where the spoon does: behind it the receiving belt catches carry-back)
    v, t = axis_rectangle((s0x, -hw, s0z), (s0x, hw, max(ze, s0z + 0.5 * Rs)), 0)
    walls.append(("back_plate", v, t, "liner"))
    # receiving belt
    z_rb = lip_z - p["exit_gap_m"]
    x_rb0 = min(s0x, -Rp) - 0.2
    x_rb1 = lip_x + p["receiving_length_m"]
    v, t = axis_rectangle((x_rb0, -hw, z_rb), (x_rb1, hw, z_rb), 2)
    walls.append(("receiving_belt", v, t, "belt"))
    vel["receiving_belt"] = (p["receiving_belt_speed_m_s"], 0.0, 0.0)
    # side walls over everything, in three sections: over the feeding belt and over the receiving belt past
    # the lip they move with their belt (the slice's walls stand for the rest of the burden, which moves with
    # it: still walls there slowed the burden to ~2.5 m/s on a 3.5 m/s belt in a 0.2 m slice), in between
    # they are the chute's own still side plates
    z_lo = z_rb - 2 * d_max_m
    z_hi = max(hood_top_z, p["inflow_height_m"] + 2 * d_max_m, ze) + 2 * d_max_m
    x_cut = lip_x + d_max_m
    sections = (("feed", -L - 0.05, 0.0, (V, 0.0, 0.0)), ("chute", 0.0, x_cut, None),
                ("receiving", x_cut, x_rb1 + 0.05, (p["receiving_belt_speed_m_s"], 0.0, 0.0)))
    for sgn, side in ((-1, "left"), (1, "right")):
        for name, x0, x1, sv in sections:
            label = "side_wall_%s_%s" % (name, side)
            v, t = axis_rectangle((x0, sgn * hw, z_lo), (x1, sgn * hw, z_hi), 1)
            walls.append((label, v, t, "side"))
            if sv is not None and sv[0] != 0.0:
                vel[label] = sv
    gap = 0.5 * d_max_m
    inflow = ((-L + gap, -hw + gap, gap), (-L + p["inflow_length_m"], hw - gap, p["inflow_height_m"]))
    if inflow[1][0] <= inflow[0][0] + d_max_m or inflow[1][2] <= inflow[0][2] + d_max_m or hw - gap <= -hw + gap + d_max_m:
        raise ValueError("geometry: the inflow box (inflow_length_m, inflow_height_m, belt_width_m) must hold a "
                         "%.3f m particle" % d_max_m)
    sink = ((x_rb1, -hw - 1.0, z_rb - 5.0), (x_rb1 + 5.0, hw + 1.0, z_hi + 5.0))
    spill = ((-L - 5.0, -hw - 5.0, z_rb - 20.0), (x_rb1 + 5.0, hw + 5.0, z_rb - 3 * d_max_m))
    # carry-back: what sticks to the pulley past its bottom and comes up its back (x < 0, below the
    # belt) is taken off as a scraper would; without it a sticky lump rides into the nip between the
    # turning pulley and the belt's underside and is crushed there (seen: a 20 % overlap at gamma 5 J/m^2)
    carry = ((-L - 1.0, -hw - 1.0, z_rb + 2 * d_max_m), (-0.5 * d_max_m, hw + 1.0, -0.5 * d_max_m))
    points = {"impact": (xi, zi), "hood_centre": (cx, cz), "hood_exit": (xe, ze), "spoon_entry": (s0x, s0z),
              "spoon_centre": (scx, scz), "spoon_lip": (lip_x, lip_z), "receiving_belt_z": z_rb,
              "stream_angle_at_impact_deg": crmath.degrees(phi), "hood_top_z": hood_top_z}
    return ChuteGeometry(parameters=dict(p), release=rel, walls=walls, surface_velocity=vel, pulley=pulley,
                         inflow_box=inflow, sink_box=sink, spill_box=spill, carry_back_box=carry, chute_x_range=(0.0, x_rb1),
                         exit_window=(lip_x + 0.1, lip_x + 0.1 + max(0.2, 0.5 * p["receiving_length_m"])),
                         points=points)


# ------------------------------------------------------------------------------------ the device

# what summary.json's "nominal" holds beyond the common keys (docs/equipment.md)
OUTPUT_KEYS = {
    "hold_up_kg": "mass downstream of the pulley's top and before the sink at the end (x in the chute range)",
    "hold_up_mean_kg": "its mean over the steady window (the run's second half)",
    "blocked": "the blockage rule's verdict (blockage_rule)", "blockage_onset_s": "start of the blocked run, or null",
    "outflow_over_inflow": "mass_flow_out_kg_s / mass_flow_in_kg_s over the steady window",
    "build_up_kg": "mass at rest (< 0.1 m/s) on the liners at the end (above the receiving belt)",
    "exit_velocity_m_s": "mean x velocity of the material on the receiving belt just past the spoon's lip (steady window)",
    "receiving_belt_speed_m_s": "for comparison", "exit_velocity_over_belt": "their ratio",
    "trajectory": "CEMA discharge (release angle, point) and the stream's measured centre line against it",
    "liners": "per liner (hood, spoon, back plate): peak and mean normal pressure [Pa], EDEM wear index "
              "sum F_n s [N m], Rocky shear work [J], impact energy [J]",
    "spilled_kg": "mass that fell below the receiving belt (out of the chute's slice)",
    "carry_back_kg": "mass carried round the pulley to its back, below the feeding belt (taken off there as by a "
                     "scraper; sticky ore's carry-back)",
    "feed_due_kg": "mass the inflow should have fed (rate x time); mass_in_kg below it means the inflow box "
                   "had no room (feed_backlog_kg waiting): enlarge it",
}


def _burden_centre_height_m(study, comps, V, width):
    """Centre of the burden above the belt: half its depth Q / (rho_bulk V W), rho_bulk = 0.6 x the feed's
    solid density (a loose-poured solid fraction), at least one mean radius (a single layer)."""
    rho = 1.0 / sum(c.mass_fraction / c.density_kg_m3 for c, _ in comps)
    depth = study["feed"]["mass_rate_kg_s"] / (0.6 * rho * V * width)
    d50 = sum(c.mass_fraction * c.psd.d50_m for c, _ in comps)
    return max(0.5 * depth, 0.5 * d50), depth


class Device:
    """The chute as a running scene: walls, belts, pulley, inflow, sinks, and its per-chunk samples."""

    def __init__(self, study, pulley="surface"):
        """pulley: "surface" (the mesh stays, its surface turns: Scene.set_surface_rotation; the studies)
        or "turning" (the mesh turns: Scene.set_rotation; as YADE's RotationEngine turns its facets, for
        the engine cross-check)."""
        from yadeext.equipment import scene_setup as ss
        if pulley not in ("surface", "turning"):
            raise ValueError("Device: pulley must be 'surface' or 'turning', got %r" % (pulley,))
        self.pulley_motion = pulley
        from yadeext.equipment.flow import Inflow, Sink
        self.study = study
        p = study["geometry"]
        self.scene, comps, liner, sources = ss.build_scene(study)
        d_max = max(float(c.psd.d_max_m) for c, _ in comps)
        self.d50 = sum(c.mass_fraction * c.psd.d50_m for c, _ in comps)
        self.d_max = d_max
        h, depth = _burden_centre_height_m(study, comps, p["belt_speed_m_s"], p["belt_width_m"])
        self.geo = g = build_geometry(p, h, d_max)
        self.burden_depth_m = depth
        s = self.scene
        self.wall_ids = {}
        for label, v, t, role in g.walls:
            self.wall_ids[label] = s.add_mesh(v, t, liner.name)
        for label, vel in g.surface_velocity.items():
            s.set_surface_velocity(self.wall_ids[label], vel)
        pl = g.pulley
        # the pulley's surface turns while its mesh stays put (a body of revolution): no neighbour rebuild per
        # skin of rotation and no corner kicks (a turning 240-panel mesh rebuilt the lists every ~16 steps)
        turn = s.set_surface_rotation if pulley == "surface" else s.set_rotation
        turn(self.wall_ids["head_pulley"], pl["center"], pl["axis"], pl["angular_speed_rad_s"])
        r_min = 0.5 * min(float(c.psd.sizes_m[0]) for c, _ in comps)
        self.dt, self.time_step = ss.time_step(study, comps, liner, sources, r_min)
        s.dt = self.dt
        s.threads = study["run"]["threads"]
        s.max_overlap_fraction = study["run"]["max_overlap_fraction"]
        s.set_wall_loads(True)
        lo, hi = g.inflow_box
        self.inflow = Inflow(lo, hi, study["feed"]["mass_rate_kg_s"], [c for c, _ in comps],
                             velocity=(p["belt_speed_m_s"], 0.0, 0.0), seed=study["feed"]["seed"], batch_s=0.25)
        self.sink = Sink(*g.sink_box, name="outflow")
        self.spill = Sink(*g.spill_box, name="spill")
        self.carry_back = Sink(*g.carry_back_box, name="carry_back")
        self.inflows, self.sinks, self.meters = [self.inflow], [self.sink, self.spill, self.carry_back], []
        self.t0, self.steps0 = s.time, s.steps
        self.record = {"interactions": sources, "materials": [card.name for _, card in comps] + [liner.name]}
        self._flight = []        # (x, z, mass) of spheres in flight before the hood, per sample
        self._exit = []          # mean exit velocity per sample

    def _in_chute(self, x):
        lo, hi = self.geo.chute_x_range
        return (x[:, 0] > lo) & (x[:, 0] < hi)

    def sample(self, t, log):
        s, g = self.scene, self.geo
        x = s.positions if s.num_spheres else np.zeros((0, 3))
        m = s.masses if s.num_spheres else np.zeros(0)
        v = s.velocities if s.num_spheres else np.zeros((0, 3))
        hold = float(m[self._in_chute(x)].sum()) if len(m) else 0.0
        # the stream in flight between the pulley and the hood, for the CEMA comparison
        xi = g.points["impact"][0]
        fl = (x[:, 0] > g.release["x0_m"] + self.d_max) & (x[:, 0] < 0.85 * xi) & (x[:, 2] > -g.parameters["pulley_radius_m"])
        self._flight.append((t, x[fl, 0].copy(), x[fl, 2].copy(), m[fl].copy()))
        z_rb = g.points["receiving_belt_z"]
        ex = (x[:, 0] > g.exit_window[0]) & (x[:, 0] < g.exit_window[1]) & (x[:, 2] < z_rb + 2 * self.d_max)
        vx = float(np.average(v[ex, 0], weights=m[ex])) if np.any(ex) else float("nan")
        self._exit.append((t, vx, float(m[ex].sum())))
        return {"t_s": t - self.t0, "mass_fed_kg": float(sum(self.inflow.fed_kg)), "mass_out_kg": self.sink.removed_kg,
                "mass_spilled_kg": self.spill.removed_kg, "mass_carry_back_kg": self.carry_back.removed_kg,
                "hold_up_kg": hold,
                "mass_in_system_kg": float(m.sum()), "particles": int(s.num_spheres),
                "backlog_kg": float(self.inflow.backlog_kg), "exit_velocity_m_s": vx,
                "pulley_torque_N_m": float(np.dot(s.wall_torque(self.wall_ids["head_pulley"]), (0, 1, 0))),  # not in a scene
                "hood_force_N": float(np.linalg.norm(s.wall_force(self.wall_ids["hood"])))}  # not in a scene

    def _trajectory_check(self, t_from):
        g = self.geo
        xs = [a for (t, a, _, _) in self._flight if t - self.t0 >= t_from]
        zs = [b for (t, _, b, _) in self._flight if t - self.t0 >= t_from]
        out = {"cema": g.release, "burden_centre_height_m": g.release["z0_m"] + g.parameters["pulley_radius_m"]
               - g.parameters["pulley_radius_m"], "burden_depth_m": self.burden_depth_m}
        if not xs or not sum(len(a) for a in xs):
            out.update(samples=0, note="no material in flight between the pulley and the hood in the steady window")
            return out
        x, z = np.concatenate(xs), np.concatenate(zs)
        edges = np.linspace(x.min(), x.max(), 9)
        rows = []
        for a, b in zip(edges[:-1], edges[1:]):
            k = (x >= a) & (x < b)
            if k.sum() >= 5:
                xm = 0.5 * (a + b)
                rows.append((xm, float(np.median(z[k])), float(trajectory_z(xm, g.release))))
        dev = np.array([r[1] - r[2] for r in rows]) if rows else np.zeros(0)
        out.update(samples=int(len(x)), bins=[{"x_m": r[0], "z_median_m": r[1], "z_cema_m": r[2]} for r in rows],
                   rms_deviation_m=float(np.sqrt(np.mean(dev * dev))) if len(dev) else None,
                   max_deviation_m=float(np.max(np.abs(dev))) if len(dev) else None,
                   rms_deviation_d50=float(np.sqrt(np.mean(dev * dev)) / self.d50) if len(dev) else None)
        return out

    def summarise(self, series, log, wall_s, particle_steps):
        from yadeext.equipment import blockage as bl
        st, g, s = self.study, self.geo, self.scene
        rule = st["blockage"]
        t = np.array([r["t_s"] for r in series])
        mi = np.array([r["mass_fed_kg"] for r in series])
        mo = np.array([r["mass_out_kg"] for r in series])
        h = np.array([r["hold_up_kg"] for r in series])
        blocked, onset, _ = bl.detect(t, mi, mo, h, rule)
        T = st["run"]["duration_s"]
        k0 = int(np.searchsorted(t, 0.5 * T))
        span = t[-1] - t[k0] if len(t) > k0 + 1 else 0.0
        rate_in = (mi[-1] - mi[k0]) / span if span > 0 else float("nan")
        rate_out = (mo[-1] - mo[k0]) / span if span > 0 else float("nan")
        ex = [(tt - self.t0, v, m) for tt, v, m in self._exit if tt - self.t0 >= 0.5 * T and m > 0 and math.isfinite(v)]
        v_exit = float(np.average([e[1] for e in ex], weights=[e[2] for e in ex])) if ex else None
        # build-up: at rest on the liners at the end
        x = s.positions if s.num_spheres else np.zeros((0, 3))
        m = s.masses if s.num_spheres else np.zeros(0)
        v = s.velocities if s.num_spheres else np.zeros((0, 3))
        z_rb = g.points["receiving_belt_z"]
        rest = self._in_chute(x) & (np.linalg.norm(v, axis=1) < 0.1) & (x[:, 2] > z_rb + 2 * self.d_max)
        liners = {}
        for label, _, _, role in g.walls:
            if role not in ("liner", "belt", "pulley"):
                continue
            L = s.wall_loads(self.wall_ids[label])
            liners[label] = {"peak_normal_pressure_Pa": float(np.max(L["normal_pressure_Pa"])),
                             "mean_normal_pressure_Pa": float(np.sum(L["normal_impulse_N_s"]) / (np.sum(L["area_m2"]) * L["time_s"]))
                             if L["time_s"] > 0 else 0.0,
                             "wear_index_edem_N_m": float(np.sum(L["normal_sliding_N_m"])),
                             "shear_work_rocky_J": float(np.sum(L["shear_work_J"])),
                             "impact_energy_J": float(np.sum(L["impact_energy_J"]))}
        Vr = g.parameters["receiving_belt_speed_m_s"]
        return {"particles": int(max(r["particles"] for r in series)) if series else 0,
                "particles_final": int(s.num_spheres), "simulated_s": float(t[-1]) if len(t) else 0.0,
                "wall_time_s": wall_s, "particle_steps_per_s": particle_steps / wall_s if wall_s > 0 else None,
                "mass_in_kg": float(mi[-1]) if len(mi) else 0.0, "mass_out_kg": float(mo[-1]) if len(mo) else 0.0,
                "mass_flow_in_kg_s": rate_in, "mass_flow_out_kg_s": rate_out,
                "steady_window_s": [float(t[k0]) if len(t) > k0 else None, float(t[-1]) if len(t) else None],
                "outflow_over_inflow": rate_out / rate_in if rate_in and rate_in > 0 else None,
                "hold_up_kg": float(h[-1]) if len(h) else 0.0,
                "hold_up_mean_kg": float(np.mean(h[k0:])) if len(h) > k0 else None,
                "blocked": bool(blocked), "blockage_onset_s": onset,
                "build_up_kg": float(m[rest].sum()) if len(m) else 0.0,
                "exit_velocity_m_s": v_exit, "receiving_belt_speed_m_s": Vr,
                "exit_velocity_over_belt": (v_exit / Vr) if (v_exit is not None and Vr > 0) else None,
                "spilled_kg": float(self.spill.removed_kg), "carry_back_kg": float(self.carry_back.removed_kg),
                "feed_due_kg": float(self.inflow.due_kg(s.time)), "feed_backlog_kg": float(self.inflow.backlog_kg),
                "mass_balance_error_kg": float(mi[-1] - mo[-1] - self.spill.removed_kg - self.carry_back.removed_kg
                                               - (float(m.sum()) if len(m) else 0.0))
                if len(mi) else 0.0,
                "trajectory": self._trajectory_check(0.5 * T), "liners": liners, "points": g.points,
                "d50_m": self.d50, "d_max_m": self.d_max}

    def plots(self, out_dir, series, summary):
        plot_flows(os.path.join(out_dir, "flows.png"), series, summary, self.study)
        plot_side_view(os.path.join(out_dir, "side_view.png"), self, summary)
        plot_liner_loads(os.path.join(out_dir, "liner_wear.png"), self)


def build_device(study):
    return Device(study)


def headline(nominal):
    """The nominal run's verdict in a few words (the CLI's summary line)."""
    return ("BLOCKED from %.2f s" % nominal["blockage_onset_s"]) if nominal["blocked"] else "no blockage"


# ------------------------------------------------------------------------------------ plots

def plot_flows(path, series, summary, study):
    plt = pyplot()
    t = np.array([r["t_s"] for r in series])
    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    ax[0].plot(t, [r["mass_fed_kg"] for r in series], label="fed (inflow)")
    ax[0].plot(t, [r["mass_out_kg"] for r in series], label="out (end of the receiving belt)")
    ax[0].plot(t, [r["hold_up_kg"] for r in series], label="hold-up M(t) in the chute")
    ax[0].set_ylabel("mass [kg]")
    ax[0].legend(loc="upper left")
    ax[0].set_title("%s: %s" % (study["name"], "BLOCKED from %.2f s" % summary["blockage_onset_s"]
                                if summary["blocked"] else "no blockage (rule: see report)"))
    w = study["blockage"].window_s
    mi = np.array([r["mass_fed_kg"] for r in series])
    mo = np.array([r["mass_out_kg"] for r in series])
    j = np.searchsorted(t, t - w)
    span = np.maximum(t - t[j], 1e-12)
    ax[1].plot(t, (mi - mi[j]) / span, label="inflow rate (%.2f s window)" % w)
    ax[1].plot(t, (mo - mo[j]) / span, label="outflow rate")
    ax[1].set_ylabel("mass flow [kg/s]")
    ax[1].set_xlabel("time [s]")
    ax[1].legend(loc="upper left")
    if summary["blocked"]:
        for a in ax:
            a.axvline(summary["blockage_onset_s"], color="r", ls="--")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_side_view(path, dev, summary):
    plt = pyplot()
    s, g = dev.scene, dev.geo
    fig, ax = plt.subplots(figsize=(9, 7))
    for label, v, t, role in g.walls:
        if role == "side" and label.startswith("side_wall"):
            continue
        half = v[:, 1] <= v[:, 1].min() + 1e-9
        pts = v[half]
        ax.plot(pts[:, 0], pts[:, 2], "-", color="0.3" if role != "belt" else "tab:blue", lw=1.5)
    if s.num_spheres:
        x, vel = s.positions, s.velocities
        sc = ax.scatter(x[:, 0], x[:, 2], s=4, c=np.linalg.norm(vel, axis=1), cmap="viridis")
        fig.colorbar(sc, ax=ax, label="speed [m/s]")
    xs = np.linspace(g.release["x0_m"], g.points["impact"][0] * 1.1, 50)
    ax.plot(xs, trajectory_z(xs, g.release), "r--", label="CEMA trajectory of the burden's centre line")
    ax.plot(*g.points["impact"], "rx")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (along the feeding belt)")
    ax.set_ylabel("z [m]")
    ax.set_title("side view at t = %.2f s (all y)" % summary["simulated_s"])
    ax.legend(loc="lower left")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_liner_loads(path, dev):
    plt = pyplot()
    s, g = dev.scene, dev.geo
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for label, v, t, role in g.walls:
        if role != "liner":
            continue
        L = s.wall_loads(dev.wall_ids[label])
        xc = v[t].mean(axis=1)[:, 0]
        order = np.argsort(xc)
        area = L["area_m2"]
        ax[0].plot(xc[order], L["normal_pressure_Pa"][order], ".-", label=label)
        ax[1].plot(xc[order], (L["normal_sliding_N_m"] / area)[order], ".-", label=label)
    ax[0].set_ylabel("mean normal pressure [Pa]")
    ax[1].set_ylabel("EDEM wear index F_n s / area [N/m]")
    ax[1].set_xlabel("x of the triangle's centre [m]")
    for a in ax:
        a.legend()
    ax[0].set_title("liner loads (per triangle; relative wear between designs, no sourced K)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


# ------------------------------------------------------------------------------------ sweep

def sweep_table(rows):
    out = []
    for r in rows:
        p = r["point"]
        if "failed" in r:      # the run stopped on a physics guard: listed, not counted
            out.append({"design": p["design"], "fraction": p["fraction"],
                        "surface_energy_J_m2": p["surface_energy_J_m2"] if p["surface_energy_J_m2"] is not None else "",
                        "realisation": p["realisation"], "blocked": "", "blockage_onset_s": "",
                        "outflow_over_inflow": None, "hold_up_kg": None, "build_up_kg": None, "exit_velocity_m_s": None,
                        "hold_up_mean_kg": None, "spoon_wear_index_N_m_per_t": None, "particles": None,
                        "wall_time_s": None, "failed": r["failed"]})
            continue
        out.append({"design": p["design"], "fraction": p["fraction"],
                    "surface_energy_J_m2": p["surface_energy_J_m2"] if p["surface_energy_J_m2"] is not None else "",
                    "realisation": p["realisation"], "blocked": int(r["blocked"]),
                    "blockage_onset_s": r["blockage_onset_s"] if r["blockage_onset_s"] is not None else "",
                    "outflow_over_inflow": r["outflow_over_inflow"], "hold_up_kg": r["hold_up_kg"],
                    "build_up_kg": r["build_up_kg"], "exit_velocity_m_s": r["exit_velocity_m_s"],
                    "hold_up_mean_kg": r["hold_up_mean_kg"],
                    "spoon_wear_index_N_m_per_t": (r["liners"]["spoon"]["wear_index_edem_N_m"] / (1e-3 * r["mass_out_kg"])
                                                   if r.get("liners", {}).get("spoon") and r["mass_out_kg"] > 0 else None),
                    "particles": r["particles"], "wall_time_s": r["wall_time_s"], "failed": ""})
    out.sort(key=lambda d: (d["design"], d["fraction"], str(d["surface_energy_J_m2"]), d["realisation"]))
    return out


def sweep_summary(study, table):
    """Per design and surface energy, the blocked share at each fraction and where blockage begins
    (the smallest fraction at which most realisations blocked)."""
    out = {}
    for design in sorted({r["design"] for r in table}):
        per = {}
        for g_ in sorted({str(r["surface_energy_J_m2"]) for r in table}):
            rows = [r for r in table if r["design"] == design and str(r["surface_energy_J_m2"]) == g_]
            fr = sorted({r["fraction"] for r in rows})
            share = {f: float(np.mean([r["blocked"] for r in rows if r["fraction"] == f and r["blocked"] != ""] or [np.nan]))
                     for f in fr}
            onset = next((f for f in fr if share[f] > 0.5), None)
            per[g_ or "study"] = {"blocked_share": {"%g" % f: share[f] for f in fr}, "blockage_begins_at_fraction": onset,
                                  "outflow_over_inflow_mean": {"%g" % f: float(np.nanmean(
                                      [r["outflow_over_inflow"] if r["outflow_over_inflow"] is not None else np.nan
                                       for r in rows if r["fraction"] == f])) for f in fr}}
        out[design] = per
    def mean_of(design, key):
        v = [r[key] for r in table if r["design"] == design and isinstance(r.get(key), (int, float))]
        return float(np.mean(v)) if v else None
    designs = {d: {k: mean_of(d, k) for k in ("hold_up_mean_kg", "outflow_over_inflow", "build_up_kg",
                                               "spoon_wear_index_N_m_per_t", "blocked")}
               for d in sorted({r["design"] for r in table})}
    failed = [{k: r[k] for k in ("design", "fraction", "surface_energy_J_m2", "realisation", "failed")}
              for r in table if r.get("failed")]
    return {"component": study["sweep"]["component"], "by_design": out, "design_means": designs, "failed": failed}


def sweep_plots(out_dir, study, table):
    plt = pyplot()
    designs = sorted({r["design"] for r in table})
    fig, axes = plt.subplots(1, len(designs), figsize=(6 * len(designs), 4.5), squeeze=False)
    for ax, design in zip(axes[0], designs):
        for g_ in sorted({str(r["surface_energy_J_m2"]) for r in table}):
            rows = [r for r in table if r["design"] == design and str(r["surface_energy_J_m2"]) == g_]
            fr = sorted({r["fraction"] for r in rows})
            ratio = [np.nanmean([r["outflow_over_inflow"] if r["outflow_over_inflow"] is not None else np.nan
                                 for r in rows if r["fraction"] == f]) for f in fr]
            blocked = [np.mean([r["blocked"] for r in rows if r["fraction"] == f and r["blocked"] != ""] or [np.nan])
                       for f in fr]
            line, = ax.plot(fr, ratio, "o-", label="gamma %s J/m2" % (g_ or "(study)"))
            for f, b, rr in zip(fr, blocked, ratio):
                if b > 0:
                    ax.annotate("%d%% blocked" % round(100 * b), (f, rr), fontsize=7, color=line.get_color())
        ax.set_xlabel("%s mass fraction" % study["sweep"]["component"])
        ax.set_ylabel("outflow / inflow (steady window)")
        ax.set_title(design)
        ax.set_ylim(0, 1.2)
        ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "sweep_blockage.png"))
    plt.close(fig)


# ------------------------------------------------------------------------------------ report

def report(study, summary):
    n = summary["nominal"]
    g = study["geometry"]
    lines = report_inputs(study, summary, "transfer chute study", "geometry/transfer_chute.toml", "TR-113K-04")
    f = study["feed"]
    lines += ["", "Feed: %g kg/s into a %.2f m slice (%s), components %s, fines policy %s, size scale %g, seed %d." % (
        f["mass_rate_kg_s"], g["belt_width_m"], "reduced width: a real belt is 1.0-1.6 m wide" if g["belt_width_m"] < 1.0
        else "full width", ", ".join("%s %.0f %% (PSD: %s)" % (c["material"], 100 * c["mass_fraction"], c["psd_card"])
                                     for c in f["components"]), f["fines"], f["size_scale"], f["seed"]), "",
              "| pair | from | μ_s | μ_d | e | rolling | adhesion |", "|---|---|---|---|---|---|---|"]
    from yadeext.equipment import scene_setup as ss
    for s in n["interactions"]:
        kw = s["parameters"]
        lines.append("| %s | %s | %g | %g | %g | %s %g | %s |" % (
            s["pair"], s["from"] + ("; " + s["source"] if "source" in s else ""), kw["friction_static"],
            kw["friction_dynamic"], kw["restitution"], kw.get("rolling_model", "none"), kw.get("rolling_friction", 0.0),
            ss.adhesion_text(kw)))
    lines += ["", "Seed caveats: Table 6 makes canga–canga the least cohesive pair (adhesive distance 0.1 mm vs 8 mm "
              "hematite–canga) and Table 1 gives canga 0.042 % Mn, so a blockage onset with the canga fraction in "
              "this study comes from the assumed cohesion (one surface energy for every pair) and the size "
              "distributions and frictions, not from the seed's cohesion numbers. Table 6 has no canga–steel row "
              "(conflict 8): the study file gives it as an explicit assumption.", "",
              "## Nominal run", "",
              "| quantity | value |", "|---|---|"]
    def fmt(v):
        return "n/a" if v is None else ("%.4g" % v if isinstance(v, float) else str(v))
    for k in ("particles", "simulated_s", "wall_time_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg",
              "mass_flow_in_kg_s", "mass_flow_out_kg_s", "outflow_over_inflow", "hold_up_kg", "hold_up_mean_kg",
              "blocked", "blockage_onset_s", "build_up_kg", "exit_velocity_m_s", "receiving_belt_speed_m_s",
              "exit_velocity_over_belt", "spilled_kg", "carry_back_kg", "feed_due_kg", "feed_backlog_kg", "mass_balance_error_kg"):
        lines.append("| %s | %s |" % (k, fmt(n[k])))
    tr = n["trajectory"]
    lines += ["", "Blockage rule (fixed in the study file before the sweep): %s." % n["blockage_rule"], "",
              "**Discharge trajectory vs CEMA.** V²/(gR) = %.2f (%s), release %.1f° from the top; the stream's "
              "measured centre line (median height of the material in flight, %d samples) deviates from CEMA's by "
              "%s m RMS (%s d50), at most %s m. The measured line is the median of a burden %.3f m deep, the CEMA "
              "line that of its centre." % (tr["cema"]["ratio"], tr["cema"]["regime"], tr["cema"]["release_angle_deg"],
                                            tr.get("samples", 0), fmt(tr.get("rms_deviation_m")),
                                            fmt(tr.get("rms_deviation_d50")), fmt(tr.get("max_deviation_m")),
                                            tr["burden_depth_m"]), "",
              "| liner | peak pressure [Pa] | mean pressure [Pa] | EDEM wear index Σ F_n s [N m] | Rocky shear work [J] | impact energy [J] |",
              "|---|---|---|---|---|---|"]
    for k, L in n["liners"].items():
        lines.append("| %s | %.4g | %.4g | %.4g | %.4g | %.4g |" % (k, L["peak_normal_pressure_Pa"], L["mean_normal_pressure_Pa"],
                                                            L["wear_index_edem_N_m"], L["shear_work_rocky_J"],
                                                            L["impact_energy_J"]))
    lines += ["", "Wear: with no sourced Archard K for hematite on a liner, only ratios between designs are "
              "meaningful (docs/equipment.md).", "",
              "Plots: nominal/flows.png (mass in, out, hold-up, rates), nominal/side_view.png (the final state with "
              "the CEMA line), nominal/liner_wear.png. ParaView: nominal/vtk/spheres.pvd and walls.pvd (per-triangle "
              "normal_pressure_Pa, shear_stress_Pa, normal_sliding_N_m, shear_work_J, impact_energy_J)."]
    if "sweep" in summary:
        sw = summary["sweep"]
        lines += ["", "## Sweep", "", "%s mass fraction × surface energy, %d feed realisations per point (sweep.csv, "
                  "sweep_blockage.png)." % (sw["component"], study["sweep"]["realisations"]), ""]
        for design, per in sw["by_design"].items():
            lines += ["### %s" % design, "", "| surface energy [J/m²] | blocked share per fraction | outflow/inflow per fraction | blockage begins at |",
                      "|---|---|---|---|"]
            for g_, d in per.items():
                lines.append("| %s | %s | %s | %s |" % (
                    g_, ", ".join("%s: %.0f %%" % (k, 100 * v) for k, v in d["blocked_share"].items()),
                    ", ".join("%s: %.2f" % (k, v) for k, v in d["outflow_over_inflow_mean"].items()),
                    fmt(d["blockage_begins_at_fraction"]) if d["blockage_begins_at_fraction"] is not None else "not in the range"))
            lines.append("")
        if sw.get("failed"):
            lines += ["Points whose run stopped on a physics guard (not counted above):", ""]
            lines += ["* %s, fraction %g, surface energy %s, realisation %d: %s" % (
                f["design"], f["fraction"], f["surface_energy_J_m2"], f["realisation"], f["failed"]) for f in sw["failed"]]
            lines.append("")
        if study["redesign"]:
            lines += ["Redesign (written in the study file before it was run): %s Expected: %s"
                      % (study["redesign"]["change"], study["redesign"]["expected"]), ""]
            dm = sw.get("design_means", {})
            if "nominal" in dm and "redesign" in dm:
                lines += ["Observed, mean over every sweep point of each design:", "",
                          "| design | hold-up (steady window) [kg] | outflow / inflow | build-up [kg] | spoon wear index [N m per t out] | blocked share |",
                          "|---|---|---|---|---|---|"]
                for d in ("nominal", "redesign"):
                    m = dm[d]
                    lines.append("| %s | %s | %s | %s | %s | %s |" % (d, fmt(m["hold_up_mean_kg"]), fmt(m["outflow_over_inflow"]),
                                                              fmt(m["build_up_kg"]), fmt(m["spoon_wear_index_N_m_per_t"]),
                                                              fmt(m["blocked"])))
                a, b = dm["nominal"], dm["redesign"]
                if a["hold_up_mean_kg"] is not None and b["hold_up_mean_kg"] is not None:
                    lines += ["", "Hold-up %s with the redesign (%s -> %s kg); blocked share %s -> %s. This is one "
                              "sweep's means at the realisations run, not a test of significance."
                              % ("lower" if b["hold_up_mean_kg"] < a["hold_up_mean_kg"] else "not lower",
                                 fmt(a["hold_up_mean_kg"]), fmt(b["hold_up_mean_kg"]), fmt(a["blocked"]), fmt(b["blocked"])), ""]
    full_w = 1.2
    if n.get("particle_steps_per_s"):
        steps_per_s = 1.0 / n["dt_s"]
        scale = full_w / g["belt_width_m"]
        lines += ["## Cost", "", "%.3g particle-steps/s on %d thread(s); dt %.3g s. A full 1.2 m belt holds ~%.1f× the "
                  "particles of this slice: about %.0f s of wall time per simulated second at this speed "
                  "(extrapolated, not run)." % (n["particle_steps_per_s"], study["run"]["threads"], n["dt_s"], scale,
                                                scale * n["particles"] * steps_per_s / n["particle_steps_per_s"])]
    lines += ["", "## What is approximate", "", "Flat belts (no troughing), a slice between two side walls, single-arc "
              "hood and spoon, no front wall below the hood, no air drag, spheres for lumps (rolling resistance stands "
              "in for shape), one surface energy for every pair; the geometry is assumed, not TR-113K-04's."]
    return "\n".join(lines) + "\n"
