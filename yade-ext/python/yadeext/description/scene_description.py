"""Backend-neutral DEM scene description ("one scene description, two engines").

A scene is a plain JSON-able dict; no engine is imported here.  Format::

    {"gravity": [0, 0, -9.81], "dt": 1e-6,
     "materials": [{"name": "glass", "density": 2800, "young_modulus": 48e9,
                    "poisson_ratio": 0.2}],
     "interactions": [{"materials": ["glass", "glass"], "restitution": 0.5,
                       "friction_static": 0.3, "friction_dynamic": 0.3,
                       "rolling_model": "none", "rolling_friction": 0.0,
                       "adhesion": {"model": "dmt", "surface_energy": 0.5}}],  # optional
     "spheres": {"centers": [[x, y, z], ...], "radii": [...],
                 "materials": ["glass", ...],
                 "velocities": [[vx, vy, vz], ...],          # optional, default 0
                 "angular_velocities": [[wx, wy, wz], ...],  # optional, default 0
                 "blocked_dofs": ["", "xyzXYZ", ...]},       # optional, default ""
     "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                "material": "steel", "half_size": 1.0},
               {"type": "mesh", "vertices": [[...], ...], "triangles": [[i, j, k], ...],
                "material": "steel"}],
     "run": {"steps": 1000, "record_every": 1}}

Optional top-level keys: "name" (str), "meta" (any JSON-able dict, ignored by engines).

Conventions (SI units throughout):
  * restitution in (0, 1]; friction coefficients >= 0 (Coulomb mu, not an angle).
  * rolling_model is one of the engine's registered rolling models (yadeext.models.ROLLING):
    "none", "A" (EDEM type A, constant torque), "C" (EPSD) or
    "yade" (YADE's Mindlin moment law: constant rolling stiffness, cap eta R_mean |F_n|);
    rolling_friction must be 0 when rolling_model is "none".  "yade" takes
    rolling_friction = eta (>= 0; 0: no cap) and "rolling_stiffness" = k_r [N m/rad] > 0
    (required for "yade", refused for the other models); YADE runs it as
    Ip2_FrictMat_FrictMat_MindlinPhys(krot=k_r, eta=eta) +
    Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True).  Normalised output has
    "rolling_stiffness" only for "yade".  Model "C" may carry "rolling_damping" eta_r >= 0
    (EPSD viscous rolling damping, fraction of critical; default 0; refused for the other
    models); normalised output has it only for "C".
  * "tangential_model" (optional): one of the engine's registered tangential models
    (yadeext.models.TANGENTIAL): "mindlin" (the default) or "mindlin_rescale" (the stored
    tangential force scaled by a(t)/a(t-dt) as a contact unloads, LAMMPS mindlin_rescale/force;
    docs/models.md).  Normalised output has the key only when it is not "mindlin" (so a default
    description, and every hash of it, is what it was before the key existed).  YADE has no
    rescaling: its runner raises UnsupportedPhysicsError for "mindlin_rescale".
  * Adhesion: the optional interaction keys listed in ADHESION_KEYS are part of the
    neutral format (for engines that have adhesion); "adhesion_model" is one of
    ADHESION_MODELS.  Neither runner maps these flat keys (both raise
    UnsupportedPhysicsError for anything but adhesion_model "none"); every model is given
    through the adhesion block below.
  * Adhesion block: an interaction may carry one of
        "adhesion": {"model": "dmt", "surface_energy": gamma}
        "adhesion": {"model": "jkr", "surface_energy": gamma}
        "adhesion": {"model": "constant", "adhesive_distance": d_a, "force_fraction": f}
        "adhesion": {"model": "linear", "adhesive_distance": d_a, "stiffness_fraction": f}
    model is one of ADHESION_BLOCK_MODELS, the engine's registered adhesion models
    (yadeext.models.ADHESION: "none", "jkr", "dmt", "constant", "linear"); each model takes
    exactly the keys shown (all required): the registry's parameters of the model, with its work of
    adhesion w given as the per-surface energy gamma = w/2 (JKR's break is always displacement
    control here).  "dmt" and "jkr" need
    surface_energy gamma > 0 [J/m^2], the energy of ONE free surface (work of adhesion
    w = 2 gamma; YADE's Ip2_FrictMat_FrictMat_MindlinPhys.gamma, EDEM's and LAMMPS's
    convention), so the DMT pull-off force is F_ad = 4 pi R* gamma = 2 pi R* w (JKR:
    1.5 pi w R* = 3 pi gamma R*).  "constant" and "linear" are the Rocky-style
    adhesive-distance models (docs/models.md): the attraction acts while the surface gap
    g = -delta is below adhesive_distance d_a in (0, 1] m, touching or not.  "constant":
    F = force_fraction x m_ref |g_vec| (m_ref the smaller mass of the two spheres, the
    sphere's own mass against a wall; |g_vec| the scene's gravity, 9.81 m/s^2 if zero),
    force_fraction in [0, 1e3].  "linear": F = k_c (d_a - g) across the gap and k_c d_a
    in contact, k_c = stiffness_fraction x (4/3) E* sqrt(R* d_a) (the Hertz secant
    stiffness at an overlap of d_a), stiffness_fraction in [0, 1e3].  These are the engine's
    set_interaction(adhesion_model=..., adhesive_distance=..., adhesive_force_fraction /
    adhesive_stiffness_fraction=...).  The native runner maps every model (JKR and the
    adhesive-distance models only with parity=None); YADE runs "dmt" only (it has no JKR
    and no adhesive-distance law: yade_runner raises UnsupportedPhysicsError).  {"model":
    "none"} is the same as no block.  The block and the flat keys (other than
    adhesion_model "none") are mutually exclusive.  Normalised output always has the
    block, with its keys as floats: {"model": "none"}, {"model": "dmt"|"jkr",
    "surface_energy": float}, {"model": "constant", "adhesive_distance": float,
    "force_fraction": float} or {"model": "linear", "adhesive_distance": float,
    "stiffness_fraction": float}.
  * Every pair of materials that can meet (sphere-sphere, sphere-wall) needs exactly
    one "interactions" entry (order of the two names is irrelevant).
  * A plane wall is a finite square of half-width half_size centred on "point",
    one-sided behaviour is not implied (engines treat both sides as solid surface).
  * blocked_dofs: letters from "xyzXYZ" (translations x,y,z; rotations X,Y,Z), each
    at most once.

`validate(desc)` raises ValueError naming the offending field and the allowed range;
on success it returns a normalised deep copy (all optional fields filled in, numbers
as float/int, lists instead of arrays), a Description: the layers below (the runners) take a
Description as it is (`validated`), so a description is checked once.  A deep copy of a
Description is a plain dict again (it is made to be edited), validated again where it is used.
`load(path)` reads JSON and validates.  `check_interaction` is the one check of an interaction
entry, for other inputs that carry interactions (a repose-test file names its own fields).
"""

import copy
import json
import math

from yadeext import models
from yadeext.util import Checked, Fields, or_list

__all__ = ["validate", "validated", "Description", "load", "loads", "dump", "dumps", "material_pairs_needed",
           "interaction_for", "check_interaction", "flat_adhesion_keys", "UnsupportedPhysicsError", "ADHESION_KEYS",
           "ADHESION_MODELS", "ADHESION_BLOCK_MODELS", "ADHESION_FRACTION_KEYS", "ROLLING_MODELS",
           "adhesion_of"]

# the engine's registered models (yadeext.models), in enum order
ROLLING_MODELS = models.ROLLING.names
ADHESION_MODELS = models.ADHESION.names          # the flat "adhesion_model" key (no runner maps it)
ADHESION_BLOCK_MODELS = models.ADHESION.names    # the "adhesion" block's "model"
# optional numeric adhesion parameters (all >= 0)
ADHESION_KEYS = ("adhesion_model", "surface_energy", "adhesive_distance",
                 "adhesive_fraction", "cohesion_energy_density")
# how the block names an engine parameter (AdhesionParams): w as the per-surface energy gamma = w/2;
# the JKR break control is not in the description (always "displacement")
_BLOCK_KEY_OF_PARAMETER = {"work_of_adhesion": "surface_energy", "break_control": None}
# each block key's range and its meaning, as the errors print it
_BLOCK_KEY_RULES = {
    "surface_energy": dict(lo=0.0, lo_open=True, allowed="(0, inf) J/m^2, per surface (w = 2 gamma)"),
    "adhesive_distance": dict(lo=0.0, lo_open=True, hi=1.0,
                              allowed="(0, 1] m (the surface gap below which the attraction acts)"),
    "force_fraction": dict(lo=0.0, hi=1e3, allowed="[0, 1e3] (x the particle's weight)"),
    "stiffness_fraction": dict(lo=0.0, hi=1e3, allowed="[0, 1e3] (x the Hertz secant stiffness at an "
                                                        "overlap of adhesive_distance)"),
}


def _block_keys(model):
    """The keys of an adhesion block of `model`, in the registry's parameter order."""
    keys = [_BLOCK_KEY_OF_PARAMETER.get(p, p) for p in models.ADHESION.parameters(model)]
    return ["model"] + [k for k in keys if k is not None]


# the adhesive-distance models' fraction key (the engine's set_interaction keyword)
ADHESION_FRACTION_KEYS = {"constant": ("force_fraction", "adhesive_force_fraction"),
                          "linear": ("stiffness_fraction", "adhesive_stiffness_fraction")}


class UnsupportedPhysicsError(ValueError):
    """The description asks for physics an engine (or YADE, for a parity run) cannot reproduce."""


class Description(Checked):
    """A validated, normalised scene description: what validate returns and the runners take as is
    (as long as it is not edited: util.Checked)."""


_TOP_KEYS = {"gravity", "dt", "materials", "interactions", "spheres", "walls", "run",
             "name", "meta"}
_MAT_KEYS = {"name", "density", "young_modulus", "poisson_ratio"}
_INTER_KEYS = {"materials", "restitution", "friction_static", "friction_dynamic",
               "rolling_model", "rolling_friction", "rolling_stiffness", "rolling_damping", "adhesion",
               "tangential_model"} | set(ADHESION_KEYS)
_SPH_KEYS = {"centers", "radii", "materials", "velocities", "angular_velocities",
             "blocked_dofs"}
_PLANE_KEYS = {"type", "point", "normal", "material", "half_size"}
_MESH_KEYS = {"type", "vertices", "triangles", "material"}
_RUN_KEYS = {"steps", "record_every"}


_FIELDS = Fields("scene description")


def _err(field, msg):
    _FIELDS.fail(field, msg)


def _tolist(x):
    tl = getattr(x, "tolist", None)
    return tl() if callable(tl) else x


def _num(x, field, lo=None, hi=None, lo_open=False, hi_open=False, rng=None, fields=_FIELDS):
    """Finite real number in [lo, hi] (open ends as requested)."""
    return fields.number(field, x, lo, hi, lo_open=lo_open, hi_open=hi_open, allowed=rng)


def _int(x, field, lo=None, hi=None):
    return _FIELDS.integer(field, x, lo, hi)


def _vec3(v, field):
    v = _tolist(v)
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        _err(field, "must be a list of 3 finite real numbers, got %r" % (v,))
    return [_num(c, "%s[%d]" % (field, i)) for i, c in enumerate(v)]


def _vec3_list(v, field, n=None):
    v = _tolist(v)
    if not isinstance(v, (list, tuple)):
        _err(field, "must be a list of [x, y, z] triples")
    if n is not None and len(v) != n:
        _err(field, "must have one entry per sphere (%d), got %d" % (n, len(v)))
    return [_vec3(p, "%s[%d]" % (field, i)) for i, p in enumerate(v)]


def _check_keys(d, allowed, field, fields=_FIELDS):
    if not isinstance(d, dict):
        fields.fail(field, "must be a dict (JSON object), got %s" % type(d).__name__)
    extra = sorted(set(d) - set(allowed))
    if extra:
        fields.fail(field, "unknown key(s) %s; allowed keys: %s" % (extra, sorted(allowed)))


def _require(d, key, field, fields=_FIELDS):
    if key not in d:
        fields.fail("%s.%s" % (field, key) if field else key, "is required")
    return d[key]


def _norm(v):
    return math.sqrt(sum(c * c for c in v))


def validate(desc):
    """Check a scene description; return a normalised deep copy.

    Raises ValueError("scene description: field '<path>': <what is allowed>").
    """
    _check_keys(desc, _TOP_KEYS, "<scene>")
    out = {}
    if "name" in desc:
        if not isinstance(desc["name"], str):
            _err("name", "must be a string")
        out["name"] = desc["name"]
    if "meta" in desc:
        if not isinstance(desc["meta"], dict):
            _err("meta", "must be a dict")
        try:
            json.dumps(desc["meta"])
        except (TypeError, ValueError) as e:
            _err("meta", "must be JSON-serialisable (%s)" % e)
        out["meta"] = copy.deepcopy(desc["meta"])

    out["gravity"] = _vec3(desc.get("gravity", [0.0, 0.0, 0.0]), "gravity")
    out["dt"] = _num(_require(desc, "dt", ""), "dt", lo=0.0, lo_open=True, hi=1.0)

    # --- materials
    mats = _tolist(_require(desc, "materials", ""))
    if not isinstance(mats, (list, tuple)) or not mats:
        _err("materials", "must be a non-empty list of material dicts")
    out["materials"] = []
    names = set()
    for i, m in enumerate(mats):
        f = "materials[%d]" % i
        _check_keys(m, _MAT_KEYS, f)
        name = _require(m, "name", f)
        if not isinstance(name, str) or not name:
            _err(f + ".name", "must be a non-empty string")
        if name in names:
            _err(f + ".name", "duplicate material name %r" % name)
        names.add(name)
        out["materials"].append({
            "name": name,
            "density": _num(_require(m, "density", f), f + ".density", lo=0.0, lo_open=True),
            "young_modulus": _num(_require(m, "young_modulus", f), f + ".young_modulus",
                                  lo=0.0, lo_open=True),
            "poisson_ratio": _num(_require(m, "poisson_ratio", f), f + ".poisson_ratio",
                                  lo=-1.0, lo_open=True, hi=0.5),
        })

    # --- interactions
    inters = _tolist(desc.get("interactions", []))
    if not isinstance(inters, (list, tuple)):
        _err("interactions", "must be a list of interaction dicts")
    out["interactions"] = []
    seen_pairs = {}
    for i, it in enumerate(inters):
        f = "interactions[%d]" % i
        _check_keys(it, _INTER_KEYS, f)
        pair = _tolist(_require(it, "materials", f))
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            _err(f + ".materials", "must be a list of two material names")
        for j, nm in enumerate(pair):
            if nm not in names:
                _err("%s.materials[%d]" % (f, j),
                     "unknown material %r; defined: %s" % (nm, sorted(names)))
        key = frozenset(pair)
        if key in seen_pairs:
            _err(f + ".materials", "pair %s already defined in interactions[%d]"
                 % (list(pair), seen_pairs[key]))
        seen_pairs[key] = i
        o = {"materials": [pair[0], pair[1]]}
        o.update(check_interaction({k: v for k, v in it.items() if k != "materials"}, _FIELDS, f))
        out["interactions"].append(o)

    # --- spheres
    sph = _require(desc, "spheres", "")
    _check_keys(sph, _SPH_KEYS, "spheres")
    centers = _vec3_list(_require(sph, "centers", "spheres"), "spheres.centers")
    n = len(centers)
    if n < 1:
        _err("spheres.centers", "must contain at least one sphere")
    radii = _tolist(_require(sph, "radii", "spheres"))
    if not isinstance(radii, (list, tuple)) or len(radii) != n:
        _err("spheres.radii", "must be a list of %d positive numbers (one per center)" % n)
    radii = [_num(r, "spheres.radii[%d]" % i, lo=0.0, lo_open=True) for i, r in enumerate(radii)]
    smats = _tolist(_require(sph, "materials", "spheres"))
    if isinstance(smats, str):
        smats = [smats] * n
    if not isinstance(smats, (list, tuple)) or len(smats) != n:
        _err("spheres.materials", "must be a list of %d material names (one per center)" % n)
    for i, nm in enumerate(smats):
        if nm not in names:
            _err("spheres.materials[%d]" % i, "unknown material %r; defined: %s"
                 % (nm, sorted(names)))
    vel = _vec3_list(sph["velocities"], "spheres.velocities", n) if "velocities" in sph \
        else [[0.0, 0.0, 0.0] for _ in range(n)]
    avel = _vec3_list(sph["angular_velocities"], "spheres.angular_velocities", n) \
        if "angular_velocities" in sph else [[0.0, 0.0, 0.0] for _ in range(n)]
    if "blocked_dofs" in sph:
        bd = _tolist(sph["blocked_dofs"])
        if not isinstance(bd, (list, tuple)) or len(bd) != n:
            _err("spheres.blocked_dofs", "must be a list of %d strings (one per center)" % n)
        for i, s in enumerate(bd):
            if not isinstance(s, str) or any(c not in "xyzXYZ" for c in s) \
                    or len(set(s)) != len(s):
                _err("spheres.blocked_dofs[%d]" % i,
                     "must be a string of distinct letters from 'xyzXYZ', got %r" % (s,))
        bd = list(bd)
    else:
        bd = [""] * n
    out["spheres"] = {"centers": centers, "radii": radii, "materials": list(smats),
                      "velocities": vel, "angular_velocities": avel, "blocked_dofs": bd}

    # --- walls
    walls = _tolist(desc.get("walls", []))
    if not isinstance(walls, (list, tuple)):
        _err("walls", "must be a list of wall dicts")
    out["walls"] = []
    for i, w in enumerate(walls):
        f = "walls[%d]" % i
        if not isinstance(w, dict):
            _err(f, "must be a dict")
        typ = w.get("type")
        if typ == "plane":
            _check_keys(w, _PLANE_KEYS, f)
            nrm = _vec3(_require(w, "normal", f), f + ".normal")
            ln = _norm(nrm)
            if not ln > 0:
                _err(f + ".normal", "must be a non-zero vector")
            o = {"type": "plane", "point": _vec3(_require(w, "point", f), f + ".point"),
                 "normal": [c / ln for c in nrm],
                 "half_size": _num(_require(w, "half_size", f), f + ".half_size",
                                   lo=0.0, lo_open=True)}
        elif typ == "mesh":
            _check_keys(w, _MESH_KEYS, f)
            verts = _vec3_list(_require(w, "vertices", f), f + ".vertices")
            if len(verts) < 3:
                _err(f + ".vertices", "must contain at least 3 vertices")
            tris = _tolist(_require(w, "triangles", f))
            if not isinstance(tris, (list, tuple)) or not tris:
                _err(f + ".triangles", "must be a non-empty list of [i, j, k] index triples")
            otris = []
            for k, t in enumerate(tris):
                t = _tolist(t)
                ft = "%s.triangles[%d]" % (f, k)
                if not isinstance(t, (list, tuple)) or len(t) != 3:
                    _err(ft, "must be a list of 3 vertex indices")
                t = [_int(c, "%s[%d]" % (ft, q), 0, len(verts) - 1) for q, c in enumerate(t)]
                a, b, c = (verts[q] for q in t)
                ab = [b[q] - a[q] for q in range(3)]
                ac = [c[q] - a[q] for q in range(3)]
                cr = [ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2],
                      ab[0] * ac[1] - ab[1] * ac[0]]
                scale = max(_norm(ab), _norm(ac), 1e-300)
                if _norm(cr) <= 1e-12 * scale * scale:
                    _err(ft, "degenerate (zero-area) triangle %s" % t)
                otris.append(t)
            o = {"type": "mesh", "vertices": verts, "triangles": otris}
        else:
            _err(f + ".type", "must be 'plane' or 'mesh', got %r" % (typ,))
        mat = _require(w, "material", f)
        if mat not in names:
            _err(f + ".material", "unknown material %r; defined: %s" % (mat, sorted(names)))
        o["material"] = mat
        out["walls"].append(o)

    # --- every pair of materials that can meet needs an interaction entry
    for a, b in material_pairs_needed(out):
        if frozenset((a, b)) not in seen_pairs:
            _err("interactions", "no entry for material pair [%r, %r], which can come into "
                 "contact in this scene" % (a, b))

    # --- run
    run = desc.get("run", {})
    _check_keys(run, _RUN_KEYS, "run")
    out["run"] = {"steps": _int(run.get("steps", 1000), "run.steps", 0),
                  "record_every": _int(run.get("record_every", 1), "run.record_every", 1)}
    return Description(out).seal()


def validated(desc):
    """``desc`` itself if it is a Description as validated (not edited since), else validate(desc)."""
    return desc if isinstance(desc, Description) and desc.intact() else validate(desc)


def check_interaction(it, fields=_FIELDS, field="interaction"):
    """The one check of an interaction entry's contact parameters (every key of the format but
    "materials"): errors through ``fields`` (a Fields: the input's name and error class) naming
    ``field``.<key> and the allowed range. Returns the normalised entry (without "materials")."""
    _check_keys(it, _INTER_KEYS - {"materials"}, field, fields)
    f = field
    mu_s = _num(_require(it, "friction_static", f, fields), f + ".friction_static", lo=0.0, fields=fields)
    mu_d = _num(it.get("friction_dynamic", mu_s), f + ".friction_dynamic", lo=0.0, fields=fields)
    rm = it.get("rolling_model", "none")
    if rm not in ROLLING_MODELS:
        fields.fail(f + ".rolling_model", "must be one of %s, got %r" % (list(ROLLING_MODELS), rm))
    reads = models.ROLLING.parameters(rm)
    mu_r = _num(it.get("rolling_friction", 0.0), f + ".rolling_friction", lo=0.0, fields=fields)
    if "rolling_friction" not in reads and mu_r != 0.0:
        fields.fail(f + ".rolling_friction",
                    "must be 0 when rolling_model is %r (got %r); set rolling_model %s to use rolling "
                    "friction" % (rm, mu_r, or_list(models.ROLLING.with_parameter("rolling_friction"))))
    o = {"restitution": None, "friction_static": mu_s, "friction_dynamic": mu_d, "rolling_model": rm,
         "rolling_friction": mu_r}
    # rolling_stiffness: required by the models that read it; rolling_damping: optional (0) there
    for key, required, rng in (("rolling_stiffness", True, "(0, inf) N m/rad"), ("rolling_damping", False, None)):
        if key in reads:
            v = _require(it, key, f, fields) if required else it.get(key, 0.0)
            o[key] = _num(v, f + "." + key, lo=0.0, lo_open=required, rng=rng, fields=fields)
        elif key in it:
            fields.fail(f + "." + key, "belongs to rolling_model %s (got rolling_model %r)"
                        % (or_list(models.ROLLING.with_parameter(key)), rm))
    o["restitution"] = _num(_require(it, "restitution", f, fields), f + ".restitution", lo=0.0, lo_open=True,
                            hi=1.0, fields=fields)
    tm = it.get("tangential_model", "mindlin")
    if tm not in models.TANGENTIAL:
        fields.fail(f + ".tangential_model", "must be one of %s, got %r" % (list(models.TANGENTIAL.names), tm))
    if tm != "mindlin":
        o["tangential_model"] = tm
    for k in ADHESION_KEYS:
        if k not in it:
            continue
        if k == "adhesion_model":
            if it[k] not in ADHESION_MODELS:
                fields.fail(f + "." + k, "must be one of %s, got %r" % (list(ADHESION_MODELS), it[k]))
            o[k] = it[k]
        else:
            o[k] = _num(it[k], f + "." + k, lo=0.0, fields=fields)
    o["adhesion"] = _adhesion_block(it.get("adhesion", {"model": "none"}), f + ".adhesion", fields)
    if o["adhesion"]["model"] != "none":
        flat = flat_adhesion_keys(o)
        if flat:
            fields.fail(f + ".adhesion", "cannot be combined with the flat adhesion key(s) %s; "
                        "give the adhesion in one place" % flat)
    return o


def flat_adhesion_keys(it):
    """The flat adhesion keys an interaction entry sets (adhesion_model "none" does not count): no
    runner maps them."""
    return [k for k in ADHESION_KEYS if k in it and not (k == "adhesion_model" and it[k] == "none")]


def _adhesion_block(a, field, fields=_FIELDS):
    """Validate an interaction's "adhesion" block; return the normalised dict."""
    a = _tolist(a)
    if not isinstance(a, dict):
        fields.fail(field, "must be a dict such as {'model': 'dmt', 'surface_energy': 0.5}, got %r" % (a,))
    model = a.get("model")
    if model not in ADHESION_BLOCK_MODELS:
        fields.fail(field + ".model", "must be one of %s, got %r" % (list(ADHESION_BLOCK_MODELS), model))
    keys = _block_keys(model)
    _check_keys(a, keys, field, fields)
    out = {"model": model}
    for k in keys[1:]:
        out[k] = _num(_require(a, k, field, fields), field + "." + k, fields=fields, **_rule(k))
    return out


def _rule(key):
    rule = dict(_BLOCK_KEY_RULES[key])
    return dict(lo=rule.get("lo"), hi=rule.get("hi"), lo_open=rule.get("lo_open", False), rng=rule["allowed"])


def adhesion_of(it):
    """The normalised adhesion block of a (validated or raw) interaction entry."""
    a = it.get("adhesion") if isinstance(it, dict) else None
    return {"model": "none"} if a is None else _adhesion_block(a, "adhesion")


def material_pairs_needed(desc):
    """Sorted list of (a, b) material-name pairs (a <= b) that can come into contact."""
    smats = sorted(set(desc["spheres"]["materials"]))
    wmats = sorted(set(w["material"] for w in desc.get("walls", [])))
    pairs = set()
    for i, a in enumerate(smats):
        for b in smats[i:]:
            pairs.add((a, b))
        for b in wmats:
            pairs.add(tuple(sorted((a, b))))
    return sorted(pairs)


def interaction_for(desc, a, b):
    """The interactions entry for materials a and b (either order), or None."""
    for it in desc.get("interactions", []):
        if sorted(it["materials"]) == sorted([a, b]):
            return it
    return None


def loads(text):
    return validate(json.loads(text))


def load(path):
    with open(path) as f:
        return validate(json.load(f))


def dumps(desc, **kw):
    return json.dumps(validate(desc), **kw)


def dump(desc, path, **kw):
    with open(path, "w") as f:
        f.write(dumps(desc, **kw))
