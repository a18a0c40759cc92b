"""The repose rigs as a table: RIGS maps each rig kind to its builder, its parameter file, the
parameter that holds the poured cloud (wall height) and its measuring function.

* ``cylinder_lift`` (cylinder_lift.py): a tube on a base plate, lifted; the cone left on the plate.
* ``box`` (box.py): a box whose gate lifts; the wedge left inside.
* ``drained`` (drained.py): a box whose floor slot opens; the two slopes left beside the slot.

Every rig has a catch floor ``catch_depth_m`` below the base, large enough for what leaves the rig
(spillage and drained material come to rest there instead of falling for ever, which would keep the
kinetic energy from settling); measurements only use particles on the rig. The defaults scale with
the largest particle diameter d_max; they are read from geometry/<kind>.toml (RIG_DEFAULTS) and
justified in docs/repose_tests.md. Every size given in d_max (a parameter ``<size>_dmax``) may be
given in metres instead (``<size>_m``, exactly one of the two): check_parameters turns it into the
d_max value for the test's particles, and the built rig's parameters hold both. A new rig (or an equipment geometry measured like one) is one new
module beside these and one entry in RIGS (docs/adding_a_rig.md); nothing else names the kinds.

    rig = build_rig("cylinder_lift", d_max_m=0.0325, wall_material="steel", overrides={...})
"""
from collections.abc import Mapping

from yadeext.lab.rigs import box, cylinder_lift, drained
from yadeext.lab.rigs.base import (GEOMETRY_DIR, Rig, RigKind, WallHeight, load_parameter_file, mesh_wall,
                                   plane_wall, rectangle_wall, tube_mesh)
from yadeext.util import Fields

__all__ = ["RIGS", "RIG_KINDS", "RIG_DEFAULTS", "Rig", "RigKind", "WallHeight", "GEOMETRY_DIR", "build_rig",
           "build", "rig_parameters", "check_parameters", "metre_alternatives", "other_unit", "without_resized",
           "measure_angle", "load_parameter_file", "tube_mesh",
           "mesh_wall", "plane_wall", "rectangle_wall"]

RIGS = {
    "cylinder_lift": RigKind("cylinder_lift", cylinder_lift.build, cylinder_lift.measure, "cylinder_lift.toml",
                             WallHeight("tube_height_ratio", "tube_height_m")),
    "box": RigKind("box", box.build, box.measure, "box.toml", WallHeight("box_height_ratio", "box_height_m")),
    "drained": RigKind("drained", drained.build, drained.measure, "drained.toml",
                       WallHeight("box_height_ratio", "box_height_m"), check=drained.check),
}

# the kinds, as the table holds them now (a live view: an entry added later is in it)
RIG_KINDS = RIGS.keys()

# parameters that are integers (every other one is a float)
_INTEGER_PARAMETERS = ("segments",)

_TABLES = {}


def _table(kind):
    """{name: (default, (lo, hi), doc)} of a kind, read once from its parameter file."""
    entry = RIGS[kind]
    path = entry.parameter_path()
    if _TABLES.get(kind, (None,))[0] != path:
        _TABLES[kind] = (path, load_parameter_file(path))
    return _TABLES[kind][1]


class _Defaults(Mapping):
    """RIG_DEFAULTS[kind] = {name: (default, (lo, hi), doc)}, read from the kinds' parameter files."""

    def __getitem__(self, kind):
        if kind not in RIGS:
            raise KeyError(kind)
        return _table(kind)

    def __iter__(self):
        return iter(RIGS)

    def __len__(self):
        return len(RIGS)


RIG_DEFAULTS = _Defaults()


def metre_alternatives(kind):
    """{"<size>_m": "<size>_dmax"}: the sizes of a kind that may be given in metres."""
    return {name[:-len("_dmax")] + "_m": name for name in _table(kind) if name.endswith("_dmax")}


def other_unit(name):
    """The same rig size in the other unit: ``<size>_m`` <-> ``<size>_dmax`` (any kind's sizes, as
    metre_alternatives gives them); None for a name that is not such a size."""
    for kind in RIGS:
        for m_name, d_name in metre_alternatives(kind).items():
            if name == m_name:
                return d_name
            if name == d_name:
                return m_name
    return None


def without_resized(rig, resizing):
    """``rig`` (a test file's [rig] table) without the sizes ``resizing`` (a study's or a [quick]
    override of it) gives in the other unit: a size given as ``<size>_m`` there drops the table's
    ``<size>_dmax`` and the other way round, so an override replaces a size whichever unit each side
    uses (merged as they are, the two would be refused as given twice). The other entries are kept."""
    if not isinstance(rig, Mapping) or not isinstance(resizing, Mapping):
        return rig
    drop = {other_unit(k) for k in resizing} - {None}
    return {k: v for k, v in rig.items() if k not in drop}


def check_parameters(kind, overrides=None, fields=None, prefix="", d_max_m=None):
    """The one check of a rig's parameters: kind, unknown names, ranges (from its parameter file) and
    the kind's own rules; errors through ``fields`` (default: ValueError naming "rig") with the field
    ``prefix`` + name. Returns the resolved parameters (defaults filled in), dimensionless: a size given
    in metres (``<size>_m``, needs ``d_max_m``) is turned into its ``<size>_dmax`` and checked against
    that range; ``sizes_given_in`` records {size_dmax parameter: "m" or "dmax" (or "default")}."""
    fields = fields or Fields("rig")
    if kind not in RIGS:
        fields.fail("kind", "must be one of %s, got %r" % (list(RIGS), kind))
    overrides = dict(overrides or {})
    table = _table(kind)
    in_m = metre_alternatives(kind)
    unknown = set(overrides) - set(table) - set(in_m)
    if unknown:
        raise fields.error("%s: unknown field %r (allowed: %s)" % (fields.where, prefix + sorted(unknown)[0],
                                                                  sorted(set(table) | set(in_m))))
    given_in = {}
    for m_name, d_name in in_m.items():
        if m_name in overrides and d_name in overrides:
            fields.fail(prefix + m_name, "and %s are both given; give the size once, in metres (%s) or in "
                        "multiples of d_max (%s)" % (prefix + d_name, prefix + m_name, prefix + d_name))
        if m_name not in overrides:
            given_in[d_name] = "dmax" if d_name in overrides else "default"
            continue
        default, (lo, hi), doc = table[d_name]
        if d_max_m is None:
            raise ValueError("%s: %s is in metres: check_parameters needs the particles' d_max_m to convert it"
                             % (fields.where, prefix + m_name))
        v = fields.number(prefix + m_name, overrides.pop(m_name), 0.0, None, lo_open=True,
                          allowed="(0, inf) m")
        if not lo <= v / d_max_m <= hi:
            fields.fail(prefix + m_name, "= %g m is %.4g d_max (d_max = %g m); allowed [%g, %g] d_max = [%.4g, %.4g] m "
                        "(%s)" % (v, v / d_max_m, d_max_m, lo, hi, lo * d_max_m, hi * d_max_m, doc))
        overrides[d_name] = v / d_max_m
        given_in[d_name] = "m"
    p = {}
    for name, (default, (lo, hi), doc) in table.items():
        p[name] = fields.number(prefix + name, overrides.get(name, default), lo, hi,
                                integer=name in _INTEGER_PARAMETERS, allowed="[%g, %g] (%s)" % (lo, hi, doc))
    problem = RIGS[kind].check(p) if RIGS[kind].check is not None else None
    if problem is not None:
        fields.fail(prefix + problem[0], problem[1])
    p["sizes_given_in"] = given_in
    return p


def rig_parameters(kind, d_max_m, overrides=None, where="rig"):
    """check_parameters with errors naming ``where``, plus d_max_m: what a builder takes."""
    fields = Fields(where)
    d_max_m = fields.number("d_max_m", d_max_m, 0.0, None, lo_open=True)
    p = check_parameters(kind, overrides, fields, d_max_m=d_max_m)
    p["d_max_m"] = d_max_m
    return p


def _with_metres(rig):
    """Every <size>_dmax of the rig also in metres (<size>_m), as the builder used it."""
    d = rig.parameters["d_max_m"]
    for d_name in metre_alternatives(rig.kind).values():
        rig.parameters.setdefault(d_name[:-len("_dmax")] + "_m", rig.parameters[d_name] * d)
    return rig


def build(kind, d_max_m, wall_material, parameters):
    """The rig of checked parameters (check_parameters) for particles up to d_max_m."""
    return _with_metres(RIGS[kind].build(dict(parameters, d_max_m=float(d_max_m)), wall_material))


def build_rig(kind, d_max_m, wall_material, overrides=None, where="rig"):
    """Check the overrides (errors name ``where`` and the field) and build the rig of `kind`."""
    p = rig_parameters(kind, d_max_m, overrides, where)
    return _with_metres(RIGS[kind].build(p, wall_material))


def measure_angle(rig, centres, radii, settings, d_mean_m):
    """Angle of the slope the rig left, with the test's [measure] settings: (summary, [(file suffix,
    title note, AngleResult), ...]); ValueError when there is no slope to measure."""
    return RIGS[rig.kind].measure(rig, centres, radii, settings, d_mean_m)

