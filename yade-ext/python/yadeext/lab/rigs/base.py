"""What every rig shares: the Rig a builder returns, the RigKind a table entry holds, the parameter
files (geometry/<kind>.toml: default, allowed range and doc line per parameter) and the wall helpers.

All lengths in m, speeds in m/s; z is up, the base plate / box floor is at z = 0. A rig's defaults
scale with the largest particle diameter d_max.
"""
import math
import os
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from yadeext.core import crmath

from yadeext.core.geometry_primitives import rectangle_mesh
from yadeext.util import Fields, read_toml

__all__ = ["Rig", "RigKind", "WallHeight", "GEOMETRY_DIR", "load_parameter_file", "checked_parameters", "heights", "mesh_wall",
           "plane_wall", "rectangle_wall", "tube_mesh"]

# Rig parameters live in geometry/<kind>.toml, so the folder holds the rigs' numbers and the rig
# modules only their construction.
GEOMETRY_DIR = os.environ.get("YADEEXT_GEOMETRY_DIR") or os.path.normpath(
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "..", "..", "geometry"))


@dataclass
class Rig:
    kind: str
    parameters: dict               # resolved SI values (+ the inputs)
    walls: list                    # scene-description wall dicts (material filled in)
    wall_labels: list
    fill_region: dict              # {"shape": "cylinder", "axis_xy", "radius", "z0"} or {"shape": "box", "lo", "hi"}
    fill_height_m: float
    act_stage: dict                # staged-run stage (name, duration_s, translations)
    measure: dict                  # where the angle is measured (read by the kind's measuring function)
    bulk_region: dict              # region for the fill's bulk density
    bounds: tuple = field(default=((0, 0, 0), (0, 0, 0)))  # lo, hi of the whole rig (for plots)


@dataclass(frozen=True)
class WallHeight:
    """The parameter that sets a rig's wall height as a multiple of the fill height (``ratio``) and the
    resolved height it gives (``height``, m): raised when the poured cloud would top the walls."""
    ratio: str
    height: str


@dataclass(frozen=True)
class RigKind:
    """One entry of the rig table (yadeext.lab.rigs.RIGS).

    build(p, wall_material) -> Rig, p the checked parameters (SI where the names say so) with d_max_m;
    measure(rig, centres, radii, settings, d_mean_m) -> (summary dict, [(file suffix, title note,
    AngleResult), ...]) from the test's [measure] settings; parameter_file: its geometry/<kind>.toml;
    wall_height: which parameter holds the poured cloud; check(p) -> None or (parameter, why it is
    refused): rules between the checked parameters, or None if the kind has none."""
    name: str
    build: Callable
    measure: Callable
    parameter_file: str
    wall_height: WallHeight
    check: Optional[Callable] = None

    def parameter_path(self):
        return (self.parameter_file if os.path.isabs(self.parameter_file)
                else os.path.join(GEOMETRY_DIR, self.parameter_file))


def load_parameter_file(path):
    """The parameter table of a rig's file: {name: (default, (lo, hi), doc)}; errors name the file and
    the entry."""
    raw = read_toml(path, "rig parameter file")
    if set(raw) != {"parameters"} or not isinstance(raw["parameters"], dict) or not raw["parameters"]:
        raise ValueError("%s: must hold only [parameters.<name>] tables" % path)
    fields = Fields(path, arguments=True)  # "<file>: parameters.<name>.default = ..."
    table = {}
    for name, entry in raw["parameters"].items():
        f = "parameters." + name
        if not isinstance(entry, dict) or set(entry) != {"default", "range", "doc"}:
            fields.fail(f + ":", "needs exactly the keys default, range, doc")
        lo_hi = entry["range"]
        if (not isinstance(lo_hi, list) or len(lo_hi) != 2
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in lo_hi)
                or not lo_hi[0] < lo_hi[1]):
            fields.fail(f + ".range:", "must be [lo, hi] with lo < hi, got %r" % (lo_hi,))
        fields.number(f + ".default", entry["default"], lo_hi[0], lo_hi[1])
        table[name] = (entry["default"], (float(lo_hi[0]), float(lo_hi[1])), str(entry["doc"]))
    return table


def checked_parameters(path, overrides=None, where="geometry", integers=()):
    """The parameters of a parameter file (load_parameter_file), overridden and checked: unknown names
    and values outside the range are errors naming `where`, the field and its allowed range (with the
    file's doc line); names in `integers` must be whole numbers. Used by every equipment kind."""
    table = load_parameter_file(path)
    f = Fields(where)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(table))
    if unknown:
        raise ValueError("%s: unknown field %r (allowed: %s)" % (where, unknown[0], sorted(table)))
    return {name: f.number(name, overrides.get(name, d), lo, hi, integer=name in integers,
                           allowed="[%g, %g] (%s)" % (lo, hi, doc))
            for name, (d, (lo, hi), doc) in table.items()}


def heights(p, size_m, wall_ratio):
    """The fill height (fill_height_ratio x the rig's size), the walls' height (p[wall_ratio] x the fill
    height) and the catch floor's z (catch_depth_ratio x the size below the base), m."""
    fill_m = p["fill_height_ratio"] * size_m
    return fill_m, p[wall_ratio] * fill_m, -p["catch_depth_ratio"] * size_m


def mesh_wall(vertices, triangles, material):
    return {"type": "mesh", "vertices": np.asarray(vertices, float).tolist(),
            "triangles": np.asarray(triangles, int).tolist(), "material": material}


def plane_wall(point, normal, half_size, material):
    return {"type": "plane", "point": list(map(float, point)), "normal": list(map(float, normal)),
            "half_size": float(half_size), "material": material}


def rectangle_wall(center, u, w, material):
    v, t = rectangle_mesh(center, u, w)
    return mesh_wall(v, t, material)


def tube_mesh(radius, z0, z1, segments):
    """An open vertical tube of `segments` flat panels whose inscribed circle has `radius`
    (so no particle inside radius can poke through a panel), axis through the origin."""
    rc = radius / crmath.cos(math.pi / segments)  # circumradius of the polygon
    a = 2 * math.pi * np.arange(segments) / segments
    ring = np.stack([rc * crmath.cos(a), rc * crmath.sin(a)], axis=1)  # crmath: same vertices on every machine
    v = np.vstack([np.column_stack([ring, np.full(segments, z0)]),
                   np.column_stack([ring, np.full(segments, z1)])])
    tris = []
    for i in range(segments):
        j = (i + 1) % segments
        tris += [[i, j, segments + j], [i, segments + j, segments + i]]
    return v, np.array(tris)
