"""A roller (disc) screen: n shafts carrying discs, fed by a chute, in a slice of the deck's width.

Geometry from geometry/roller_screen.toml (every number an assumption with its range: PN-2030KN-10's
drawings are not public). Frame: the deck's. x along the deck (downhill, the material's direction), y
across, z normal to the deck; the shafts' axes in z = 0 along y, shaft i at x = i S; gravity tilted by the
deck slope, g = 9.81 (sin a, 0, -cos a), so the geometry stays axis-aligned.

* shafts: per shaft ONE mesh wall holding its hub (a tube of d_h over the slice) and its discs (closed
  cylinders: rim panels and two flat faces, inscribed circle D). Interleaved (staggered): disc pitch
  p = 2 (g + t), the odd shafts' discs offset by p / 2, S = (D + d_h) / 2 + g; aligned: p = g + t, every
  shaft's discs in the same planes, S = D + g. The cut size is d_c = g in both (docs/equipment.md). Each
  shaft turns about +y (its top moving +x): a torque-limited drive (Scene.set_drive, linear motor curve,
  locking below drive_stall_speed_fraction x the no-load speed) or an imposed speed (Scene.set_rotation,
  the mesh turns as under YADE's RotationEngine);
* slice: the deck's width is cut to W = k (g + t) between two side planes on mirror planes of both
  arrangements (a disc's or a slot's mid-plane), frictionless by default (they stand for the rest of the
  width: the engine has no periodic boundary); a disc centred on a side plane is kept whole, its outer
  half never touched;
* feed chute: a plate at feed_chute_angle_deg to the deck ending above the first shaft's axis, a back
  plate at its top, the inflow box over its upper end (particles start down the chute at
  feed_velocity_m_s), a dam from the chute's end down to the first shaft's axis, in its plane (nothing
  passes upstream of the first shaft);
* sinks: under the deck (z below the discs by 2 d_max), split at the last shaft's axis by a plate: what
  falls upstream of it is the undersize (through the deck), downstream of it the overflow (off the deck's
  end).

Outputs (OUTPUT_KEYS): undersize recovery, misplaced fines and coarse, the partition curve per size class,
per shaft the resisting torque (mean, p99, series) and the bearing load (the spheres' resultant on the
shaft's mesh: the force its two bearings carry together, without the shaft's own weight), the drives'
locking events per tonne fed, and the spheres pegged in the gaps.
"""
import os
from dataclasses import dataclass, field

import numpy as np

from yadeext.core import crmath
from yadeext.equipment.shared import axis_rectangle, fmt_value, pyplot, report_inputs, save_figure
from yadeext.lab.rigs.base import GEOMETRY_DIR, checked_parameters

__all__ = ["PARAMETER_FILE", "OUTPUT_KEYS", "ScreenGeometry", "parameters", "build_geometry", "disc_mesh",
           "partition_curve", "screening_figures", "build_device"]

PARAMETER_FILE = os.path.join(GEOMETRY_DIR, "roller_screen.toml")
G = 9.81
_INTEGERS = ("n_shafts", "interleaved", "disc_segments", "slice_width_slots", "side_walls_frictionless",
             "torque_limited")


def parameters(overrides=None, where="geometry"):
    """The screen's parameters: defaults from geometry/roller_screen.toml, overridden and checked (unknown
    names, values outside the range and non-integers where a count or a switch is meant are errors naming
    `where`, the field and the allowed range); then the arrangement's own conditions."""
    p = checked_parameters(PARAMETER_FILE, overrides, where, integers=_INTEGERS)
    if not p["hub_diameter_m"] < p["disc_diameter_m"]:
        raise ValueError("%s: field 'hub_diameter_m': must be below disc_diameter_m = %g, got %g"
                         % (where, p["disc_diameter_m"], p["hub_diameter_m"]))
    if p["interleaved"] and not p["disc_diameter_m"] > p["hub_diameter_m"] + 2.0 * p["gap_m"]:
        raise ValueError("%s: field 'disc_diameter_m': interleaved discs must overlap the next shaft's "
                         "(disc_diameter_m > hub_diameter_m + 2 gap_m = %g), got %g"
                         % (where, p["hub_diameter_m"] + 2.0 * p["gap_m"], p["disc_diameter_m"]))
    return p


def spacing(p):
    """(shaft spacing S, disc pitch along a shaft p_d, the odd shafts' disc offset) of the arrangement."""
    g, t, D, dh = p["gap_m"], p["disc_thickness_m"], p["disc_diameter_m"], p["hub_diameter_m"]
    if p["interleaved"]:
        return 0.5 * (D + dh) + g, 2.0 * (g + t), g + t
    return D + g, g + t, 0.0


def _ring(n, radius):
    """(cos, sin) x radius of n polygon corners whose inscribed circle has `radius`; a panel is centred
    on the top (+z), as cylinder_strip's."""
    th = 0.5 * np.pi + np.pi / n + 2.0 * np.pi * np.arange(n) / n
    rc = radius / crmath.cos(np.pi / n)
    return rc * crmath.cos(th), rc * crmath.sin(th)


def disc_mesh(center_xz, y0, y1, radius, segments):
    """A closed cylinder about the y axis through center_xz from y0 to y1 (rim panels and two flat end
    faces, fans about their centres), inscribed radius `radius`: (vertices, triangles)."""
    n = int(segments)
    c, s = _ring(n, radius)
    x, z = center_xz[0] + c, center_xz[1] + s
    v = np.vstack([np.column_stack([x, np.full(n, y0), z]), np.column_stack([x, np.full(n, y1), z]),
                   [[center_xz[0], y0, center_xz[1]], [center_xz[0], y1, center_xz[1]]]])
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [[i, j, n + j], [i, n + j, n + i], [2 * n, j, i], [2 * n + 1, n + i, n + j]]
    return v, np.array(tris)


def _join(parts):
    vs, ts, off = [], [], 0
    for v, t in parts:
        vs.append(v)
        ts.append(t + off)
        off += len(v)
    return np.vstack(vs), np.vstack(ts)


@dataclass
class ScreenGeometry:
    parameters: dict
    shafts: list              # [{label, center, x_m, vertices, triangles, disc_y_m}]
    walls: list               # other walls: [(label, vertices, triangles)]
    side_planes: list         # [(point, normal)]
    inflow_box: tuple
    inflow_velocity: tuple
    under_box: tuple          # undersize sink
    over_box: tuple           # overflow sink
    spill_box: tuple          # anything thrown back over the feed chute's back plate
    cut_size_m: float
    shaft_spacing_m: float
    disc_pitch_m: float
    width_m: float
    points: dict = field(default_factory=dict)


def build_geometry(p, d_max_m, where="geometry"):
    """The screen of checked parameters `p` (parameters()) for particles up to d_max_m; an error names
    `where` (the study file's geometry) and the fields."""
    S, pitch, offset = spacing(p)
    g, t, D, dh = p["gap_m"], p["disc_thickness_m"], p["disc_diameter_m"], p["hub_diameter_m"]
    n, seg = int(p["n_shafts"]), int(p["disc_segments"])
    W = p["slice_width_slots"] * (g + t)
    R = 0.5 * D
    shafts = []
    for i in range(n):
        xc = i * S
        y0 = offset if (p["interleaved"] and i % 2) else 0.0
        # every disc whose mid-plane lies in [0, W] (one on a side plane is kept whole: its outer half is
        # beyond the wall, never touched)
        k0 = int(np.ceil((-y0 - 1e-9) / pitch))
        ys = [y0 + k * pitch for k in range(k0, k0 + int(W / pitch) + 3) if -1e-9 <= y0 + k * pitch <= W + 1e-9]
        parts = [disc_mesh((xc, 0.0), -d_max_m, W + d_max_m, 0.5 * dh, seg)]
        parts += [disc_mesh((xc, 0.0), y - 0.5 * t, y + 0.5 * t, R, seg) for y in ys]
        v, tr = _join(parts)
        shafts.append({"label": "shaft_%d" % i, "center": (xc, 0.0, 0.0), "x_m": xc, "vertices": v,
                       "triangles": tr, "disc_y_m": ys})
    x_last = (n - 1) * S
    z_sink = -R - 2.0 * d_max_m
    walls = []
    # feed chute: its end B above the first shaft's axis, rising backwards at the chute angle
    beta = crmath.radians(p["feed_chute_angle_deg"])
    xb, zb = 0.0, R + 0.5 * d_max_m
    L = p["feed_chute_length_m"]
    xa, za = xb - L * crmath.cos(beta), zb + L * crmath.sin(beta)
    v = np.array([[xa, -d_max_m, za], [xb, -d_max_m, zb], [xb, W + d_max_m, zb], [xa, W + d_max_m, za]])
    walls.append(("feed_chute", v, np.array([[0, 1, 2], [0, 2, 3]])))
    top = za + p["inflow_height_m"] + 2.0 * d_max_m
    v, tr = axis_rectangle((xa, -d_max_m, za - d_max_m), (xa, W + d_max_m, top), 0)
    walls.append(("chute_back_plate", v, tr))
    # the dam under the chute's end: in the first shaft's axis plane, from the axis up to the chute, so that
    # nothing passes upstream of the first shaft (a dam a gap g before the first discs left an opening of
    # R + g - d_h/2 = 97 mm beside the hub between them: 18 % of a first undersize was coarse). The first
    # shaft's upstream half turns behind it; its surface leaves the dam at the top (moving +x: no nip) and
    # enters it at the axis inside the hub
    v, tr = axis_rectangle((xb, -d_max_m, 0.0), (xb, W + d_max_m, zb), 0)
    walls.append(("dam", v, tr))
    # the splitter under the last shaft's axis: upstream of it undersize, downstream overflow
    v, tr = axis_rectangle((x_last, -d_max_m, z_sink - 0.5), (x_last, W + d_max_m, -0.5 * dh - 0.25 * d_max_m), 0)
    walls.append(("splitter", v, tr))
    gap_box = 0.5 * d_max_m
    inflow = ((xa + gap_box, gap_box, za + gap_box),
              (xa + p["inflow_length_m"], W - gap_box, za + p["inflow_height_m"]))
    if inflow[1][0] <= inflow[0][0] + d_max_m or inflow[1][2] <= inflow[0][2] + d_max_m or \
            inflow[1][1] <= inflow[0][1] + d_max_m:
        raise ValueError("%s: fields 'inflow_length_m', 'inflow_height_m', 'slice_width_slots': the inflow box "
                         "(%.3f x %.3f x %.3f m) must hold a %.3f m particle with half of it to spare on every side"
                         % (where, p["inflow_length_m"], W, p["inflow_height_m"], d_max_m))
    if p["inflow_length_m"] >= L:
        raise ValueError("%s: field 'inflow_length_m': must be below feed_chute_length_m = %g, got %g"
                         % (where, L, p["inflow_length_m"]))
    vf = p["feed_velocity_m_s"]
    vel = (vf * crmath.cos(beta), 0.0, -vf * crmath.sin(beta))
    big = 50.0
    under = ((-R - big, -big, z_sink - big), (x_last, W + big, z_sink))
    over = ((x_last, -big, z_sink - big), (x_last + big, W + big, z_sink))
    spill = ((xa - big, -big, za - big), (xa - d_max_m, W + big, top + big))
    planes = [((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)), ((0.0, W, 0.0), (0.0, -1.0, 0.0))]
    points = {"chute_end": (xb, zb), "chute_top": (xa, za), "x_last_m": x_last, "z_sink_m": z_sink,
              "deck_length_m": x_last + D}
    return ScreenGeometry(parameters=dict(p), shafts=shafts, walls=walls, side_planes=planes, inflow_box=inflow,
                          inflow_velocity=vel, under_box=under, over_box=over, spill_box=spill, cut_size_m=g,
                          shaft_spacing_m=S, disc_pitch_m=pitch, width_m=W, points=points)


# ------------------------------------------------------------------------------------ screening figures

def partition_curve(d_under_m, m_under_kg, d_over_m, m_over_kg, edges_m):
    """Per size class [edges[k], edges[k+1]) the mass in the undersize and the overflow and the partition
    number (the share of the class's mass reporting to the overflow; None for an empty class)."""
    du, mu = np.asarray(d_under_m, float), np.asarray(m_under_kg, float)
    do, mo = np.asarray(d_over_m, float), np.asarray(m_over_kg, float)
    rows = []
    for a, b in zip(edges_m[:-1], edges_m[1:]):
        u = float(mu[(du >= a) & (du < b)].sum())
        o = float(mo[(do >= a) & (do < b)].sum())
        rows.append({"d_lo_m": float(a), "d_hi_m": float(b), "undersize_kg": u, "overflow_kg": o,
                     "partition_to_overflow": o / (u + o) if u + o > 0 else None})
    return rows


def screening_figures(d_under_m, m_under_kg, d_over_m, m_over_kg, cut_size_m):
    """Undersize recovery (fines in the undersize / fines in both products), misplaced fines (fines'
    share of the overflow) and misplaced coarse (coarse share of the undersize); fines: d < cut_size_m."""
    du, mu = np.asarray(d_under_m, float), np.asarray(m_under_kg, float)
    do, mo = np.asarray(d_over_m, float), np.asarray(m_over_kg, float)
    fu, fo = float(mu[du < cut_size_m].sum()), float(mo[do < cut_size_m].sum())
    cu = float(mu.sum()) - fu
    return {"undersize_recovery": fu / (fu + fo) if fu + fo > 0 else None,
            "misplaced_fines_in_overflow": fo / float(mo.sum()) if mo.sum() > 0 else None,
            "misplaced_coarse_in_undersize": cu / float(mu.sum()) if mu.sum() > 0 else None,
            "fines_in_undersize_kg": fu, "fines_in_overflow_kg": fo, "coarse_in_undersize_kg": cu,
            "coarse_in_overflow_kg": float(mo.sum()) - fo}


def d50_of_partition(rows):
    """The size at which the partition curve crosses 0.5 (linear between class centres), or None."""
    pts = [(0.5 * (r["d_lo_m"] + r["d_hi_m"]), r["partition_to_overflow"]) for r in rows
           if r["partition_to_overflow"] is not None and np.isfinite(r["d_hi_m"])]
    for (d0, p0), (d1, p1) in zip(pts[:-1], pts[1:]):
        if p0 < 0.5 <= p1:
            return float(d0 + (0.5 - p0) * (d1 - d0) / (p1 - p0))
    return None


def size_edges(cut_size_m, d_max_m):
    """Partition classes: 0.1 d_c wide from 0.5 d_c to 1.5 d_c, then 1.5-2, 2-3 d_c and above."""
    e = [0.0] + [cut_size_m * f for f in (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.5, 2.0, 3.0)]
    return [x for x in e if x < d_max_m * 1.0001] + [np.inf]


# ------------------------------------------------------------------------------------ the device

OUTPUT_KEYS = {
    "cut_size_m": "the geometric cut size d_c = gap_m (the largest sphere an opening passes; docs/equipment.md)",
    "undersize_recovery": "fines (d < d_c) reaching the undersize sink / fines reaching either sink, steady window",
    "misplaced_fines_in_overflow": "mass share of fines in the overflow (off the deck's end), steady window",
    "misplaced_coarse_in_undersize": "mass share of d >= d_c in the undersize (through the deck), steady window",
    "partition_curve": "per size class: mass to the undersize and the overflow and the partition number to the "
                       "overflow (steady window)",
    "d50_partition_m": "where the partition curve crosses 0.5 (null if it does not in the classes)",
    "shafts": "per shaft: resisting torque (the spheres' moment about the axis against the rotation) mean and p99 "
              "[N m] over the chunk-end samples of the steady window, bearing load (|resultant force of the spheres "
              "on the shaft's mesh| = the load its two bearings share, without the shaft's own weight) mean and p99 "
              "[N], mean force vector, and with a drive its speed and locking events",
    "torque_p99_max_N_m": "the largest per-shaft p99 torque", "bearing_load_p99_max_N": "the largest per-shaft p99 "
                                                                                         "bearing load",
    "locking_events": "stall events of all drives over the run (Scene.drive_events)",
    "locking_events_per_t": "locking events per tonne fed (the slice's feed)",
    "pegged_mean": "mean number of spheres pegged in the gaps (centre below the disc tips, speed < 0.02 m/s, "
                   "d >= 0.9 d_c) over the steady window's samples", "pegged_max": "their largest number",
    "pegged_final": "at the end",
    "mass_balance_error_kg": "fed - undersize - overflow - spilled - in the system (exact: 0 to round-off)",
}


class Device:
    """The screen as a running scene: shafts (drives or imposed speeds), side planes, chute, inflow, sinks."""

    def __init__(self, study, drives=None):
        """drives: None (the geometry's torque_limited switch), True or False (override: the YADE
        cross-check runs imposed speeds on both engines)."""
        from yadeext.equipment import scene_setup as ss
        from yadeext.equipment.flow import Inflow, Sink
        self.study = study
        p = study["geometry"]
        self.scene, comps, liner, sources = ss.build_scene(study)
        d_max = max(float(c.psd.d_max_m) for c, _ in comps)
        self.d_max = d_max
        from yadeext.equipment.scene_setup import StudyError
        try:
            self.geo = g = build_geometry(p, d_max, where="%s: geometry" % study["path"])
        except ValueError as e:
            raise StudyError(str(e)) from None
        s = self.scene
        a = crmath.radians(p["deck_slope_deg"])
        s.gravity = (G * crmath.sin(a), 0.0, -G * crmath.cos(a))
        self.wall_ids = {}
        self.omega0 = p["rpm"] * 2.0 * np.pi / 60.0
        self.driven = bool(p["torque_limited"]) if drives is None else bool(drives)
        W = g.width_m
        for sh in g.shafts:
            w = s.add_mesh(sh["vertices"], sh["triangles"], liner.name)
            self.wall_ids[sh["label"]] = w
            if self.driven:
                s.set_drive(w, sh["center"], (0.0, 1.0, 0.0), p["drive_inertia_kg_m2_per_m"] * W,
                            p["drive_stall_torque_N_m_per_m"] * W, self.omega0, initial_speed_rad_s=self.omega0,
                            stall_speed_fraction=p["drive_stall_speed_fraction"])
            else:
                s.set_rotation(w, sh["center"], (0.0, 1.0, 0.0), self.omega0)
        for label, v, t in g.walls:
            self.wall_ids[label] = s.add_mesh(v, t, liner.name)
        side_mat = liner.name
        if p["side_walls_frictionless"]:
            side_mat = "side_wall_frictionless"
            s.add_material(side_mat, **liner.scene_material())
            for c, card in comps:
                kw = next(x["parameters"] for x in sources if x["pair"] == "__".join(sorted((card.name, liner.name))))
                s.set_interaction(card.name, side_mat, restitution=kw["restitution"], friction_static=0.0,
                                  friction_dynamic=0.0)
        for pt, nrm in g.side_planes:
            s.add_plane(pt, nrm, side_mat)
        r_min = 0.5 * min(float(c.psd.sizes_m[0]) for c, _ in comps)
        self.dt, self.time_step = ss.time_step(study, comps, liner, sources, r_min)
        s.dt = self.dt
        s.threads = study["run"]["threads"]
        s.max_overlap_fraction = study["run"]["max_overlap_fraction"]
        lo, hi = g.inflow_box
        self.inflow = Inflow(lo, hi, study["feed"]["mass_rate_kg_s"], [c for c, _ in comps],
                             velocity=g.inflow_velocity, seed=study["feed"]["seed"], batch_s=0.25)
        self.under = Sink(*g.under_box, name="undersize")
        self.over = Sink(*g.over_box, name="overflow")
        self.spill = Sink(*g.spill_box, name="spill")
        self.inflows, self.sinks, self.meters = [self.inflow], [self.under, self.over, self.spill], []
        self.t0, self.steps0 = s.time, s.steps
        self.record = {"interactions": sources + ([{"pair": "feed__side_wall_frictionless",
                                                    "from": "roller_screen: the slice's mirror planes",
                                                    "parameters": {"friction_static": 0.0, "friction_dynamic": 0.0,
                                                                   "restitution": "the feed-liner pair's"}}]
                                                  if p["side_walls_frictionless"] else []),
                       "materials": [card.name for _, card in comps] + [liner.name]}

    def shaft_loads(self):
        """Per shaft: (resisting torque about +y [N m], the spheres' resultant force on the mesh [N] (3))."""
        s = self.scene
        out = []
        for sh in self.geo.shafts:
            w = self.wall_ids[sh["label"]]
            tq = np.asarray(s.wall_torque(w), float)
            out.append((-float(tq[1]), np.asarray(s.wall_force(w), float)))
        return out

    def pegged(self):
        """Spheres pegged in the gaps: centre below the disc tips and above the sinks, between the first and
        the last shaft, speed < 0.02 m/s, d >= 0.9 d_c."""
        s, g = self.scene, self.geo
        if not s.num_spheres:
            return 0
        x, v, r = s.positions, s.velocities, s.radii
        R = 0.5 * g.parameters["disc_diameter_m"]
        sp = np.sqrt((v * v).sum(axis=1))
        k = ((x[:, 2] < R) & (x[:, 2] > -R) & (x[:, 0] > -R) & (x[:, 0] < g.points["x_last_m"] + R)
             & (sp < 0.02) & (2.0 * r >= 0.9 * g.cut_size_m))
        return int(k.sum())

    def sample(self, t, log):
        s = self.scene
        m = s.masses if s.num_spheres else np.zeros(0)
        row = {"t_s": t - self.t0, "mass_fed_kg": float(sum(self.inflow.fed_kg)),
               "mass_undersize_kg": self.under.removed_kg, "mass_overflow_kg": self.over.removed_kg,
               "mass_spilled_kg": self.spill.removed_kg, "mass_in_system_kg": float(m.sum()),
               "particles": int(s.num_spheres), "backlog_kg": float(self.inflow.backlog_kg), "pegged": self.pegged()}
        for i, (tq, f) in enumerate(self.shaft_loads()):
            row["torque_shaft_%d_N_m" % i] = tq
            row["bearing_load_shaft_%d_N" % i] = float(np.sqrt((f * f).sum()))
            row["force_x_shaft_%d_N" % i] = float(f[0])
            row["force_z_shaft_%d_N" % i] = float(f[2])
            if self.driven:
                row["omega_shaft_%d_rad_s" % i] = float(s.drive_state(self.wall_ids["shaft_%d" % i])["omega"])
        return row

    def _sunk(self, sink, t_from):
        t = np.asarray(sink.times_s, float)
        k = t - self.t0 >= t_from
        return np.asarray(sink.diameters_m, float)[k], np.asarray(sink.masses_kg, float)[k]

    def summarise(self, series, log, wall_s, particle_steps):
        st, g, s = self.study, self.geo, self.scene
        T = st["run"]["duration_s"]
        t = np.array([r["t_s"] for r in series])
        mi = np.array([r["mass_fed_kg"] for r in series])
        mu = np.array([r["mass_undersize_kg"] for r in series])
        mo = np.array([r["mass_overflow_kg"] for r in series])
        k0 = int(np.searchsorted(t, 0.5 * T))
        span = t[-1] - t[k0] if len(t) > k0 + 1 else 0.0
        rate = lambda a: (a[-1] - a[k0]) / span if span > 0 else float("nan")   # noqa: E731
        du, wu = self._sunk(self.under, 0.5 * T)
        do, wo = self._sunk(self.over, 0.5 * T)
        figs = screening_figures(du, wu, do, wo, g.cut_size_m)
        rows = partition_curve(du, wu, do, wo, size_edges(g.cut_size_m, self.d_max))
        win = series[k0:] if len(series) > k0 else []
        shafts = []
        for i, sh in enumerate(g.shafts):
            tq = np.array([r["torque_shaft_%d_N_m" % i] for r in win]) if win else np.zeros(0)
            bl = np.array([r["bearing_load_shaft_%d_N" % i] for r in win]) if win else np.zeros(0)
            d = {"shaft": i, "x_m": sh["x_m"], "discs": len(sh["disc_y_m"]),
                 "torque_mean_N_m": float(np.mean(tq)) if len(tq) else None,
                 "torque_p99_N_m": float(np.percentile(tq, 99)) if len(tq) else None,
                 "torque_max_N_m": float(np.max(tq)) if len(tq) else None,
                 "bearing_load_mean_N": float(np.mean(bl)) if len(bl) else None,
                 "bearing_load_p99_N": float(np.percentile(bl, 99)) if len(bl) else None,
                 "force_mean_x_N": float(np.mean([r["force_x_shaft_%d_N" % i] for r in win])) if win else None,
                 "force_mean_z_N": float(np.mean([r["force_z_shaft_%d_N" % i] for r in win])) if win else None}
            if self.driven:
                om = np.array([r["omega_shaft_%d_rad_s" % i] for r in win]) if win else np.zeros(0)
                ev = [e for e in s.drive_events() if e["wall"] == self.wall_ids[sh["label"]]]
                d.update(omega_mean_rad_s=float(np.mean(om)) if len(om) else None,
                         omega_min_rad_s=float(np.min(om)) if len(om) else None,
                         locking_events=sum(1 for e in ev if e["kind"] == "stall"),
                         locked_at_end=bool(s.drive_state(self.wall_ids[sh["label"]])["stalled"]),
                         event_times_s=[float(e["time"] - self.t0) for e in ev if e["kind"] == "stall"])
            shafts.append(d)
        fed_t = float(mi[-1]) / 1000.0 if len(mi) else 0.0
        n_lock = sum(d.get("locking_events", 0) for d in shafts) if self.driven else None
        m_end = float(s.masses.sum()) if s.num_spheres else 0.0
        peg = [r["pegged"] for r in win]

        def top(key):
            v = [d[key] for d in shafts if d[key] is not None]
            return float(max(v)) if v else None
        return {"particles": int(max(r["particles"] for r in series)) if series else 0,
                "particles_final": int(s.num_spheres), "simulated_s": float(t[-1]) if len(t) else 0.0,
                "wall_time_s": wall_s, "particle_steps_per_s": particle_steps / wall_s if wall_s > 0 else None,
                "particle_steps": particle_steps,
                "mass_in_kg": float(mi[-1]) if len(mi) else 0.0,
                "mass_out_kg": float(mu[-1] + mo[-1]) if len(mu) else 0.0,
                "mass_flow_in_kg_s": rate(mi), "mass_flow_out_kg_s": rate(mu + mo) if len(mu) else float("nan"),
                "mass_flow_undersize_kg_s": rate(mu), "mass_flow_overflow_kg_s": rate(mo),
                "steady_window_s": [float(t[k0]) if len(t) > k0 else None, float(t[-1]) if len(t) else None],
                "cut_size_m": g.cut_size_m, "shaft_spacing_m": g.shaft_spacing_m, "disc_pitch_m": g.disc_pitch_m,
                "slice_width_m": g.width_m, "deck_length_m": g.points["deck_length_m"],
                "arrangement": "interleaved" if g.parameters["interleaved"] else "aligned",
                "drives": "torque-limited" if self.driven else "imposed speed",
                **figs, "partition_curve": rows, "d50_partition_m": d50_of_partition(rows),
                "shafts": shafts, "torque_p99_max_N_m": top("torque_p99_N_m"),
                "torque_mean_all_N_m": float(np.mean([d["torque_mean_N_m"] for d in shafts]))
                if shafts and shafts[0]["torque_mean_N_m"] is not None else None,
                "bearing_load_p99_max_N": top("bearing_load_p99_N"),
                "locking_events": n_lock,
                "locking_events_per_t": (n_lock / fed_t if fed_t > 0 else None) if n_lock is not None else None,
                "pegged_mean": float(np.mean(peg)) if peg else None, "pegged_max": int(max(peg)) if peg else None,
                "pegged_final": self.pegged(),
                "spilled_kg": self.spill.removed_kg, "feed_due_kg": float(self.inflow.due_kg(s.time)),
                "feed_backlog_kg": float(self.inflow.backlog_kg),
                "mass_balance_error_kg": float(mi[-1] - self.under.removed_kg - self.over.removed_kg
                                               - self.spill.removed_kg - m_end) if len(mi) else 0.0,
                "d_max_m": self.d_max, "shaft_weight_in_bearing_load": False}

    def plots(self, out_dir, series, summary):
        plot_flows(os.path.join(out_dir, "flows.png"), series, summary, self.study)
        plot_partition(os.path.join(out_dir, "partition.png"), [("this run", summary)])
        plot_torques(os.path.join(out_dir, "shaft_torques.png"), series, summary)
        plot_side_view(os.path.join(out_dir, "side_view.png"), self, summary)


def build_device(study):
    return Device(study)


def headline(nominal):
    """The nominal run's figures in a few words (the CLI's summary line)."""
    rec = nominal["undersize_recovery"]
    rec = "n/a" if rec is None else "%.2f" % rec
    if nominal.get("engine") == "yade":       # imposed speeds, torques read every few steps: means only
        return "undersize recovery %s, mean shaft torque %s N m (YADE, imposed speeds)" % (
            rec, _fmt(nominal["torque_mean_all_N_m"]))
    return "undersize recovery %s, p99 shaft torque %s N m, %s locking events" % (
        rec, _fmt(nominal["torque_p99_max_N_m"]), _fmt(nominal["locking_events"]))


# ------------------------------------------------------------------------------------ plots

def plot_flows(path, series, summary, study):
    plt = pyplot()
    t = np.array([r["t_s"] for r in series])
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for key, lab in (("mass_fed_kg", "fed"), ("mass_undersize_kg", "undersize (through the deck)"),
                     ("mass_overflow_kg", "overflow (off the end)"), ("mass_in_system_kg", "on the screen")):
        ax.plot(t, [r[key] for r in series], label=lab)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("mass [kg]")
    ax.set_title("%s (%s, %s)" % (study["name"], summary["arrangement"], summary["drives"]))
    ax.legend(loc="upper left")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_partition(path, labelled):
    """Partition curves [(label, summary)] against the size relative to the cut size."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, sm in labelled:
        rows = [r for r in sm["partition_curve"] if r["partition_to_overflow"] is not None]
        dc = sm["cut_size_m"]
        xs = [0.5 * (r["d_lo_m"] + min(r["d_hi_m"], 1.25 * sm["d_max_m"])) / dc for r in rows]
        ax.plot(xs, [r["partition_to_overflow"] for r in rows], "o-", label=label)
    ax.axvline(1.0, color="0.5", ls="--")
    ax.set_xlabel("sphere diameter / cut size (class centre)")
    ax.set_ylabel("partition number to the overflow")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    ax.set_title("partition curve (steady window)")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_torques(path, series, summary):
    plt = pyplot()
    t = np.array([r["t_s"] for r in series])
    n = len(summary["shafts"])
    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    for i in range(n):
        ax[0].plot(t, [r["torque_shaft_%d_N_m" % i] for r in series], lw=0.7, label="shaft %d" % i)
    ax[0].set_ylabel("resisting torque [N m]")
    ax[0].set_xlabel("time [s]")
    ax[0].legend(fontsize=7, ncol=4)
    x = np.arange(n)
    ax[1].bar(x - 0.2, [d["torque_mean_N_m"] or 0 for d in summary["shafts"]], 0.4, label="mean torque [N m]")
    ax[1].bar(x + 0.2, [d["torque_p99_N_m"] or 0 for d in summary["shafts"]], 0.4, label="p99 torque [N m]")
    ax[1].set_xlabel("shaft")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def plot_side_view(path, dev, summary):
    plt = pyplot()
    s, g = dev.scene, dev.geo
    fig, ax = plt.subplots(figsize=(10, 5))
    R = 0.5 * g.parameters["disc_diameter_m"]
    for sh in g.shafts:
        ax.add_patch(plt.Circle((sh["x_m"], 0.0), R, fill=False, color="0.3"))
        ax.add_patch(plt.Circle((sh["x_m"], 0.0), 0.5 * g.parameters["hub_diameter_m"], fill=False, color="0.6"))
    for label, v, t in g.walls:
        ax.plot(v[:, 0], v[:, 2], "-", color="0.2")
    if s.num_spheres:
        x = s.positions
        ax.scatter(x[:, 0], x[:, 2], s=6, c=2000 * s.radii, cmap="viridis")
    ax.set_aspect("equal")
    ax.set_xlabel("x along the deck [m]")
    ax.set_ylabel("z normal to the deck [m]")
    ax.set_title("side view at t = %.2f s (colour: diameter in mm)" % summary["simulated_s"])
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


# ------------------------------------------------------------------------------------ sweep (designs x realisations)

_TABLE_KEYS = ("undersize_recovery", "misplaced_fines_in_overflow", "misplaced_coarse_in_undersize",
               "torque_p99_max_N_m", "torque_mean_all_N_m", "bearing_load_p99_max_N", "locking_events",
               "locking_events_per_t", "pegged_mean", "mass_flow_in_kg_s", "mass_flow_undersize_kg_s",
               "mass_flow_overflow_kg_s", "particles", "wall_time_s")
# the redesign's metrics and the seed's figure for each (seed §4/§5: ~50 % lower loads on shafts and bearings,
# ~91 % fewer locking and overload events)
COMPARED = (("torque_p99_max_N_m", -0.50), ("bearing_load_p99_max_N", -0.50), ("locking_events_per_t", -0.91),
            ("undersize_recovery", None))


def sweep_table(rows):
    out = []
    for r in rows:
        p = r["point"]
        d = {"design": p["design"], "realisation": p["realisation"], "failed": r.get("failed", "")}
        for k in _TABLE_KEYS:
            d[k] = None if "failed" in r else r.get(k)
        out.append(d)
    out.sort(key=lambda d: (d["design"], d["realisation"]))
    return out


def _mean_se(v):
    v = [x for x in v if isinstance(x, (int, float)) and np.isfinite(x)]
    if not v:
        return None, None, 0
    return float(np.mean(v)), (float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1 else None), len(v)


def sweep_summary(study, table):
    """Per design the mean and standard error over the feed realisations of every metric, and the
    redesign's relative change against the nominal design beside the seed's figure."""
    designs = sorted({r["design"] for r in table})
    by = {}
    for d in designs:
        rows = [r for r in table if r["design"] == d and not r["failed"]]
        by[d] = {k: dict(zip(("mean", "se", "n"), _mean_se([r[k] for r in rows]))) for k in _TABLE_KEYS}
    comp = {}
    if "nominal" in by and "redesign" in by:
        for k, seed in COMPARED:
            a, b = by["nominal"][k], by["redesign"][k]
            ch = se = None
            if a["mean"] not in (None, 0.0) and b["mean"] is not None:
                ch = b["mean"] / a["mean"] - 1.0
                if a["se"] is not None and b["se"] is not None:
                    # first-order SE of the ratio's change (independent feeds per design)
                    ch_se = (b["mean"] / a["mean"]) * float(np.sqrt((a["se"] / a["mean"]) * (a["se"] / a["mean"])
                                                                    + ((b["se"] / b["mean"]) * (b["se"] / b["mean"])
                                                                       if b["mean"] else 0.0)))
                    se = ch_se
            # the pre-registered reading: lower / higher when the difference of the means exceeds twice its
            # standard error (independent feeds per design), else no difference
            diff = dse = None
            verdict = "n/a"
            if a["mean"] is not None and b["mean"] is not None:
                diff = b["mean"] - a["mean"]
                if a["se"] is not None and b["se"] is not None:
                    dse = float(np.sqrt(a["se"] * a["se"] + b["se"] * b["se"]))
                    verdict = ("lower" if diff < -2.0 * dse else "higher" if diff > 2.0 * dse else "no difference")
            comp[k] = {"nominal": a["mean"], "redesign": b["mean"], "relative_change": ch, "relative_change_se": se,
                       "difference": diff, "difference_se": dse, "verdict_2se": verdict,
                       "seed_relative_change": seed}
    failed = [{k: r[k] for k in ("design", "realisation", "failed")} for r in table if r["failed"]]
    return {"by_design": by, "redesign_vs_nominal": comp, "failed": failed,
            "realisations": study["sweep"]["realisations"]}


def sweep_plots(out_dir, study, table):
    plt = pyplot()
    designs = sorted({r["design"] for r in table})
    keys = [("torque_p99_max_N_m", "p99 shaft torque (largest shaft) [N m]"),
            ("bearing_load_p99_max_N", "p99 bearing load (largest shaft) [N]"),
            ("locking_events_per_t", "locking events per tonne fed"),
            ("undersize_recovery", "undersize recovery")]
    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 4))
    for ax, (k, lab) in zip(axes, keys):
        for j, d in enumerate(designs):
            v = [r[k] for r in table if r["design"] == d and isinstance(r[k], (int, float))]
            if v:
                ax.bar(j, np.mean(v), 0.6, alpha=0.5)
                ax.plot([j] * len(v), v, "ko", ms=4)
        ax.set_xticks(range(len(designs)))
        ax.set_xticklabels(designs)
        ax.set_title(lab, fontsize=9)
    fig.tight_layout()
    save_figure(fig, os.path.join(out_dir, "designs.png"))
    plt.close(fig)


# ------------------------------------------------------------------------------------ report

_fmt = fmt_value


def report(study, summary):
    n = summary["nominal"]
    g = study["geometry"]
    lines = report_inputs(study, summary, "roller screen study", "geometry/roller_screen.toml", "PN-2030KN-10")
    f = study["feed"]
    lines += ["", "Feed: %g kg/s into a %.3f m slice of a %.1f m deck (%.0f t/h at full width), components %s, "
              "fines policy %s, size scale %g, seed %d." % (
                  f["mass_rate_kg_s"], n["slice_width_m"], g["full_width_m"],
                  3.6 * f["mass_rate_kg_s"] * g["full_width_m"] / n["slice_width_m"],
                  ", ".join("%s %.0f %% (PSD: %s)" % (c["material"], 100 * c["mass_fraction"], c["psd_card"])
                            for c in f["components"]), f["fines"], f["size_scale"], f["seed"]), "",
              "## Nominal run (%s discs, %s)" % (n["arrangement"], n["drives"]), "", "| quantity | value |", "|---|---|"]
    for k in ("particles", "simulated_s", "wall_time_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg",
              "mass_flow_in_kg_s", "mass_flow_undersize_kg_s", "mass_flow_overflow_kg_s", "cut_size_m",
              "shaft_spacing_m", "disc_pitch_m", "deck_length_m", "undersize_recovery", "misplaced_fines_in_overflow",
              "misplaced_coarse_in_undersize", "d50_partition_m", "torque_p99_max_N_m", "torque_mean_all_N_m",
              "bearing_load_p99_max_N", "locking_events", "locking_events_per_t", "pegged_mean", "pegged_max",
              "spilled_kg", "feed_backlog_kg", "mass_balance_error_kg"):
        lines.append("| %s | %s |" % (k, _fmt(n.get(k))))
    lines += ["", "| shaft | discs | torque mean [N m] | torque p99 [N m] | bearing load mean [N] | bearing load p99 [N] "
              "| locking events |", "|---|---|---|---|---|---|---|"]
    for d in n["shafts"]:
        lines.append("| %d | %d | %s | %s | %s | %s | %s |" % (d["shaft"], d["discs"], _fmt(d["torque_mean_N_m"]),
                                                           _fmt(d["torque_p99_N_m"]), _fmt(d["bearing_load_mean_N"]),
                                                           _fmt(d["bearing_load_p99_N"]), _fmt(d.get("locking_events"))))
    lines += ["", "Bearing load = the spheres' resultant force on the shaft's mesh (both bearings together); the "
              "shaft's own weight is not included. Torque and load percentiles are over the chunk-end samples "
              "(every %g s) of the steady window (the run's second half)." % study["run"]["chunk_s"], "",
              "Plots: nominal/flows.png, nominal/partition.png, nominal/shaft_torques.png, nominal/side_view.png; "
              "series: nominal/timeseries.csv."]
    if "sweep" in summary:
        sw = summary["sweep"]
        lines += ["", "## Designs side by side (%d feed realisations each; designs.png, sweep.csv)" % sw["realisations"], ""]
        if study["redesign"]:
            lines += ["Redesign (written in the study file before it was run): %s" % study["redesign"]["change"], "",
                      "Expected (pre-registered): %s" % study["redesign"]["expected"], ""]
        lines += ["| metric | " + " | ".join(sw["by_design"]) + " |", "|---|" + "---|" * len(sw["by_design"])]
        for k in _TABLE_KEYS:
            lines.append("| %s | %s |" % (k, " | ".join(
                "%s ± %s" % (_fmt(v[k]["mean"]), _fmt(v[k]["se"])) for v in sw["by_design"].values())))
        if sw["redesign_vs_nominal"]:
            lines += ["", "| metric | nominal | redesign | change | SE of the change | redesign vs nominal (2 SE rule) "
                      "| the seed's change |", "|---|---|---|---|---|---|---|"]
            for k, c in sw["redesign_vs_nominal"].items():
                lines.append("| %s | %s | %s | %s | %s | %s | %s |" % (
                    k, _fmt(c["nominal"]), _fmt(c["redesign"]),
                    "n/a" if c["relative_change"] is None else "%+.0f %%" % (100 * c["relative_change"]),
                    "n/a" if c["relative_change_se"] is None else "%.0f %%" % (100 * c["relative_change_se"]),
                    c.get("verdict_2se", "n/a"),
                    "n/a" if c["seed_relative_change"] is None else "%+.0f %%" % (100 * c["seed_relative_change"])))
            lines += ["", "The seed's figures are plant records (locking/overload events, loads 'captured by the DEM "
                      "model') of a redesign whose geometry is not public; this compares two assumed geometries with "
                      "the seed's direction and size, it does not reproduce the seed's screen."]
        if sw.get("failed"):
            lines += ["", "Points whose run stopped on a physics guard (not counted): "
                      + "; ".join("%s r%d: %s" % (x["design"], x["realisation"], x["failed"]) for x in sw["failed"])]
    if n.get("particle_steps_per_s"):
        scale = g["full_width_m"] / n["slice_width_m"]
        lines += ["", "## Cost", "", "%.3g particle-steps/s on %d thread(s), dt %.3g s. The full %.1f m deck holds "
                  "~%.1f× this slice's particles: about %.0f s of wall time per simulated second at this speed "
                  "(extrapolated, not run)." % (n["particle_steps_per_s"], study["run"]["threads"], n["dt_s"],
                                                g["full_width_m"], scale,
                                                scale * n["particles"] / n["dt_s"] / n["particle_steps_per_s"])]
    lines += ["", "## What is approximate", "", "A slice between frictionless mirror planes (no periodic boundary), "
              "polygonal discs (their turning corners are lobes a real disc lacks), spheres for lumps (rolling "
              "resistance stands in for shape), no breakage (a lump a drive cannot pass stays whole: a real one may "
              "break), linear motor curves, the shafts' weight left out of the bearing loads; the geometry is "
              "assumed, not PN-2030KN-10's."]
    return "\n".join(lines) + "\n"
