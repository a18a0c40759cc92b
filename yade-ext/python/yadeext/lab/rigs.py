"""Parametric rigs of the three repose tests: walls (scene-description dicts), the fill region,
the wall motion of the "act" stage and where the angle is measured.

All lengths in m, speeds in m/s; z is up, the base plate / box floor is at z = 0.

* ``cylinder_lift``: an open steel tube (``segments`` flat panels) standing on a square base
  plate, lifted vertically; the heap left on the plate is a cone around the tube axis.
* ``box``: a box (back wall at x = 0, side walls, floor) whose front gate at x = length lifts;
  the floor runs on past the gate by ``runout_m`` so the slumped material leaves the box; the
  slope left inside is a wedge rising from the gate towards the back wall.
* ``drained``: a box whose floor has a slot across its whole width at its centre, closed by a
  door plate just under the floor; the door slides away across the width (y), the material drains, and
  the slope left on either side of the slot is the drained angle (a V-shaped trough).

Every rig has a catch floor ``catch_depth_m`` below the base, large enough for what leaves
the rig (spillage and drained material come to rest there instead of falling for ever, which
would keep the kinetic energy from settling); measurements only use particles on the rig.
The defaults scale with the largest particle diameter d_max; they are read from
geometry/<kind>.toml (``RIG_DEFAULTS``) and justified in docs/repose_tests.md.
"""
import math
import os
import tomllib
from dataclasses import dataclass, field

import numpy as np

from yadeext.core.geometry_primitives import rectangle_mesh

__all__ = ["Rig", "RIG_KINDS", "RIG_DEFAULTS", "build_rig", "rig_parameters"]

RIG_KINDS = ("cylinder_lift", "box", "drained")

# Rig parameters live in geometry/<kind>.toml (default, allowed range, doc line per parameter), so
# the folder holds the rigs' numbers and this module only their construction.
GEOMETRY_DIR = os.environ.get("YADEEXT_GEOMETRY_DIR") or os.path.normpath(
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "..", "geometry"))


def _load_defaults(kind, directory=None):
    path = os.path.join(directory or GEOMETRY_DIR, kind + ".toml")
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except FileNotFoundError:
        raise ValueError("rig %r: parameter file %s is missing" % (kind, path)) from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError("%s: not valid TOML: %s" % (path, e)) from None
    if set(raw) != {"parameters"} or not isinstance(raw["parameters"], dict) or not raw["parameters"]:
        raise ValueError("%s: must hold only [parameters.<name>] tables" % path)
    table = {}
    for name, entry in raw["parameters"].items():
        f = "%s: parameters.%s" % (path, name)
        if not isinstance(entry, dict) or set(entry) != {"default", "range", "doc"}:
            raise ValueError("%s: needs exactly the keys default, range, doc" % f)
        lo_hi = entry["range"]
        if (not isinstance(lo_hi, list) or len(lo_hi) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in lo_hi)
                or not lo_hi[0] < lo_hi[1]):
            raise ValueError("%s.range: must be [lo, hi] with lo < hi, got %r" % (f, lo_hi))
        d = entry["default"]
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not lo_hi[0] <= d <= lo_hi[1]:
            raise ValueError("%s.default: must be a number in %r, got %r" % (f, lo_hi, d))
        table[name] = (d, (float(lo_hi[0]), float(lo_hi[1])), str(entry["doc"]))
    return table


RIG_DEFAULTS = {kind: _load_defaults(kind) for kind in RIG_KINDS}


@dataclass
class Rig:
    kind: str
    parameters: dict               # resolved SI values (+ the inputs)
    walls: list                    # scene-description wall dicts (material filled in)
    wall_labels: list
    fill_region: dict              # {"shape": "cylinder", "axis_xy", "radius", "z0"} or {"shape": "box", "lo", "hi"}
    fill_height_m: float
    act_stage: dict                # staged-run stage (name, duration_s, translations)
    measure: dict                  # how/where the angle is measured (see repose.measure_angle)
    bulk_region: dict              # region for the fill's bulk density
    bounds: tuple = field(default=((0, 0, 0), (0, 0, 0)))  # lo, hi of the whole rig (for plots)


def rig_parameters(kind, d_max_m, overrides=None, where="rig"):
    """Resolve defaults (scaled by d_max) and overrides into SI values; errors name the field."""
    if kind not in RIG_DEFAULTS:
        raise ValueError("%s: kind must be one of %s, got %r" % (where, list(RIG_KINDS), kind))
    if not (isinstance(d_max_m, (int, float)) and d_max_m > 0 and math.isfinite(d_max_m)):
        raise ValueError("%s: d_max_m must be > 0, got %r" % (where, d_max_m))
    overrides = dict(overrides or {})
    table = RIG_DEFAULTS[kind]
    unknown = set(overrides) - set(table)
    if unknown:
        raise ValueError("%s: unknown field %r (allowed: %s)" % (where, sorted(unknown)[0], sorted(table)))
    p = {}
    for name, (default, (lo, hi), doc) in table.items():
        v = overrides.get(name, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError("%s: field %r must be a number in [%g, %g] (%s), got %r"
                             % (where, name, lo, hi, doc, v))
        if not lo <= v <= hi:
            raise ValueError("%s: field %r = %r is outside the allowed range [%g, %g] (%s)"
                             % (where, name, v, lo, hi, doc))
        if name == "segments" and not float(v).is_integer():
            raise ValueError("%s: field %r must be an integer, got %r" % (where, name, v))
        p[name] = int(v) if name == "segments" else float(v)
    p["d_max_m"] = float(d_max_m)
    return p


def _mesh_wall(vertices, triangles, material):
    return {"type": "mesh", "vertices": np.asarray(vertices, float).tolist(),
            "triangles": np.asarray(triangles, int).tolist(), "material": material}


def _plane_wall(point, normal, half_size, material):
    return {"type": "plane", "point": list(map(float, point)), "normal": list(map(float, normal)),
            "half_size": float(half_size), "material": material}


def _rect(center, u, w, material):
    v, t = rectangle_mesh(center, u, w)
    return _mesh_wall(v, t, material)


def tube_mesh(radius, z0, z1, segments):
    """An open vertical tube of `segments` flat panels whose inscribed circle has `radius`
    (so no particle inside radius can poke through a panel), axis through the origin."""
    rc = radius / math.cos(math.pi / segments)  # circumradius of the polygon
    a = 2 * math.pi * np.arange(segments) / segments
    ring = np.stack([rc * np.cos(a), rc * np.sin(a)], axis=1)
    v = np.vstack([np.column_stack([ring, np.full(segments, z0)]),
                   np.column_stack([ring, np.full(segments, z1)])])
    tris = []
    for i in range(segments):
        j = (i + 1) % segments
        tris += [[i, j, segments + j], [i, segments + j, segments + i]]
    return v, np.array(tris)


def build_rig(kind, d_max_m, wall_material, overrides=None, where="rig"):
    """Build the rig of `kind` for particles up to d_max_m; see the module docstring."""
    p = rig_parameters(kind, d_max_m, overrides, where)
    d = p["d_max_m"]
    mat = wall_material
    if kind == "cylinder_lift":
        D = p["inner_diameter_dmax"] * d
        R = 0.5 * D
        H_fill = p["fill_height_ratio"] * D
        H_tube = p["tube_height_ratio"] * H_fill
        half = p["base_half_size_ratio"] * D
        lift = H_tube + p["lift_clearance_dmax"] * d
        v_lift = p["lift_speed_m_s"]
        catch_z = -p["catch_depth_ratio"] * D
        tv, tt = tube_mesh(R, 0.0, H_tube, p["segments"])
        walls = [_plane_wall((0, 0, 0), (0, 0, 1), half, mat), _mesh_wall(tv, tt, mat),
                 _plane_wall((0, 0, catch_z), (0, 0, 1), 6 * half, mat)]
        labels = ["base_plate", "cylinder", "catch_floor"]
        p.update(inner_diameter_m=D, fill_height_m=H_fill, tube_height_m=H_tube,
                 base_half_size_m=half, lift_distance_m=lift, catch_floor_z_m=catch_z)
        return Rig(kind, p, walls, labels,
                   fill_region={"shape": "cylinder", "axis_xy": [0.0, 0.0], "radius": R, "z0": 0.0},
                   fill_height_m=H_fill,
                   # lifted until its bottom is lift_clearance above the fill's top (at most its height)
                   act_stage={"name": "lift", "duration_s": lift / v_lift,
                              "translations": [{"wall": 1, "velocity": [0.0, 0.0, v_lift]}],
                              "clear_particles": {"wall_bottom_z_m": 0.0,
                                                  "clearance_m": p["lift_clearance_dmax"] * d}},
                   measure={"kind": "cone", "axis_xy": [0.0, 0.0], "base_z": 0.0, "r_max_m": half},
                   bulk_region={"shape": "cylinder", "axis_xy": [0.0, 0.0], "radius": R,
                                "z0": 0.0, "z1": None},
                   bounds=((-half, -half, catch_z), (half, half, lift + H_tube)))
    if kind == "box":
        L, W = p["length_dmax"] * d, p["width_dmax"] * d
        H_fill = p["fill_height_ratio"] * L
        H = p["box_height_ratio"] * H_fill
        run = p["runout_ratio"] * L
        lift = H + p["gate_clearance_dmax"] * d
        v = p["gate_speed_m_s"]
        catch_z = -p["catch_depth_ratio"] * L
        walls = [
            _rect((0.5 * (L + run), 0.5 * W, 0.0), (0.5 * (L + run), 0, 0), (0, 0.5 * W, 0), mat),  # floor
            _rect((0.0, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),                  # back wall
            _rect((0.5 * L, 0.0, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),                  # side y = 0
            _rect((0.5 * L, W, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),                    # side y = W
            _rect((L, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),                    # gate
            _plane_wall((0.5 * (L + run), 0.5 * W, catch_z), (0, 0, 1), L + run + W, mat)]
        labels = ["floor", "back_wall", "side_wall_y0", "side_wall_y1", "gate", "catch_floor"]
        p.update(length_m=L, width_m=W, fill_height_m=H_fill, box_height_m=H, runout_m=run,
                 gate_lift_m=lift, catch_floor_z_m=catch_z)
        return Rig(kind, p, walls, labels,
                   fill_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
                   fill_height_m=H_fill,
                   act_stage={"name": "open_gate", "duration_s": lift / v,
                              "translations": [{"wall": 4, "velocity": [0.0, 0.0, v]}],
                              "clear_particles": {"wall_bottom_z_m": 0.0,
                                                  "clearance_m": p["gate_clearance_dmax"] * d}},
                   measure={"kind": "wedge", "origin": [L, 0.0, 0.0], "direction": [-1.0, 0.0, 0.0],
                            "width_axis": [0.0, 1.0, 0.0], "base_z": 0.0, "x_range_m": [0.0, L],
                            "width_m": W},
                   bulk_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
                   bounds=((0, 0, catch_z), (L + run, W, H + lift)))
    # drained
    L, W = p["length_dmax"] * d, p["width_dmax"] * d
    H_fill = p["fill_height_ratio"] * L
    H = p["box_height_ratio"] * H_fill
    s = p["slot_width_dmax"] * d
    if s > L - 4 * d:
        raise ValueError("%s: field 'slot_width_dmax' = %g leaves less than 2 d_max of floor on each side of "
                         "the slot in a box of length_dmax = %g" % (where, p["slot_width_dmax"], p["length_dmax"]))
    xa, xb = 0.5 * (L - s), 0.5 * (L + s)
    door_gap = 0.02 * d        # under the floor by more than any contact overlap, so a sphere on the floor never touches it
    door_len = s + 2 * d       # overlaps the floor by d on each side: no crack at the slot edges
    # the door slides across the width (y), under a side wall: symmetric in x, so neither slope
    # sees the door drag its bottom layer towards it
    travel = W + 2 * d         # its near edge (at y = -d) ends d beyond the far side wall
    v = p["door_speed_m_s"]
    catch_z = -p["catch_depth_ratio"] * L
    walls = [
        _rect((0.5 * xa, 0.5 * W, 0.0), (0.5 * xa, 0, 0), (0, 0.5 * W, 0), mat),                 # floor left
        _rect((0.5 * (xb + L), 0.5 * W, 0.0), (0.5 * (L - xb), 0, 0), (0, 0.5 * W, 0), mat),     # floor right
        _rect((0.5 * L, 0.5 * W, -door_gap), (0.5 * door_len, 0, 0), (0, 0.5 * W + d, 0), mat),  # door
        _rect((0.0, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),
        _rect((L, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),
        _rect((0.5 * L, 0.0, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),
        _rect((0.5 * L, W, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),
        _plane_wall((0.5 * L, 0.5 * W, catch_z), (0, 0, 1), 2 * L, mat)]
    labels = ["floor_left", "floor_right", "door", "end_wall_x0", "end_wall_x1", "side_wall_y0",
              "side_wall_y1", "catch_floor"]
    p.update(length_m=L, width_m=W, fill_height_m=H_fill, box_height_m=H, slot_width_m=s,
             slot_x_m=[xa, xb], door_travel_m=travel, catch_floor_z_m=catch_z)
    return Rig(kind, p, walls, labels,
               fill_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
               fill_height_m=H_fill,
               # walls do not touch each other: the door passes under the side wall y = W
               act_stage={"name": "open_door", "duration_s": travel / v,
                          "translations": [{"wall": 2, "velocity": [0.0, v, 0.0]}]},
               measure={"kind": "trough", "slot_x_m": [xa, xb], "length_m": L, "width_m": W,
                        "base_z": 0.0},
               bulk_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
               bounds=((0, 0, catch_z), (L, W, H)))
