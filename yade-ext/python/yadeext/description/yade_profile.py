"""The YADE dialect of the scene description: what YADE's Hertz-Mindlin set-up can express.

Pure functions of a validated description (no YADE import), used by the YADE backend
(yadeext.yade.yade_runner) and by the native runner's parity mode (a parity scene must be one YADE
runs): check_supported raises UnsupportedPhysicsError for physics YADE lacks, yade_dmt_gamma and
yade_rolling give the single Ip2/Law2 settings YADE takes for every pair, plane_facet_vertices
the two facets a plane wall becomes.
"""
import json
import math

from yadeext import models
from yadeext.description import scene_description as sd
from yadeext.description.scene_description import UnsupportedPhysicsError

__all__ = ["UnsupportedPhysicsError", "check_supported", "yade_dmt_gamma", "yade_rolling",
           "plane_facet_vertices"]


def check_supported(desc):
    """Raise UnsupportedPhysicsError if YADE cannot run this (validated) scene as asked."""
    for i, it in enumerate(desc.get("interactions", [])):
        f = "interactions[%d] %s" % (i, it["materials"])
        mu_s, mu_d = it["friction_static"], it.get("friction_dynamic", it["friction_static"])
        if abs(mu_s - mu_d) > 1e-12 * max(abs(mu_s), abs(mu_d), 1.0):
            raise UnsupportedPhysicsError(
                "%s: friction_dynamic (%r) != friction_static (%r); YADE's "
                "Law2_ScGeom_MindlinPhys_Mindlin has a single Coulomb coefficient"
                % (f, mu_d, mu_s))
        rm = it.get("rolling_model", "none")
        if rm not in ("none", "yade"):
            raise UnsupportedPhysicsError(
                "%s: rolling_model %r is not available in YADE (Mindlin's includeMoment "
                "is a constant-stiffness bending/twisting spring, neither EDEM type A "
                "nor EPSD type C; rolling_model 'yade' is that spring)" % (f, rm))
        for k in sd.flat_adhesion_keys(it):
            raise UnsupportedPhysicsError(
                "%s: adhesion key %r=%r is not supported by the YADE runner (YADE's "
                "Mindlin has only DMT via includeAdhesion/gamma and no JKR; give DMT as "
                "the block \"adhesion\": {\"model\": \"dmt\", \"surface_energy\": "
                "gamma})" % (f, k, it[k]))
        if it.get("tangential_model", "mindlin") != "mindlin":
            raise UnsupportedPhysicsError(
                "%s: tangential_model %r is not available in YADE (its Mindlin law keeps the shear force "
                "as the contact unloads: the engine's default 'mindlin')" % (f, it["tangential_model"]))
        blk = it.get("adhesion") or {"model": "none"}
        if blk.get("model") in models.ADHESION.with_parameter("adhesive_distance"):
            raise UnsupportedPhysicsError(
                "%s: adhesion model %r (adhesive distance %r m) is not available in YADE: YADE has "
                "no adhesive-distance law (Rocky-style constant/linear attraction across a gap; "
                "its Mindlin law has only DMT via includeAdhesion/gamma); run it with the native "
                "runner (native_runner.run_native(desc, parity=None))"
                % (f, blk["model"], blk.get("adhesive_distance")))
    yade_dmt_gamma(desc)
    yade_rolling(desc)


def yade_rolling(desc):
    """YADE's moment-law settings for a (validated) description: None without rolling, else
    {"krot": k_r, "eta": eta}, the one rolling "yade" setting every pair that can meet carries.
    Raises UnsupportedPhysicsError for rolling "yade" on some pairs only or for differing
    (k_r, eta) (YADE's krot and eta are single values of Ip2_FrictMat_FrictMat_MindlinPhys
    and includeMoment one flag of Law2_ScGeom_MindlinPhys_Mindlin)."""
    roll = {}
    for a, b in sd.material_pairs_needed(desc):
        it = sd.interaction_for(desc, a, b)
        if it is None or it.get("rolling_model", "none") == "none":
            roll[(a, b)] = None
        else:
            roll[(a, b)] = (it["rolling_model"], float(it.get("rolling_stiffness", 0.0)),
                            float(it.get("rolling_friction", 0.0)))
    if all(v is None for v in roll.values()):
        return None
    if len(set(roll.values())) != 1:
        raise UnsupportedPhysicsError(
            "rolling differs between the material pairs that can meet (%s); YADE's "
            "Ip2_FrictMat_FrictMat_MindlinPhys has one krot and one eta and Law2_ScGeom_"
            "MindlinPhys_Mindlin one includeMoment flag for all pairs" % ", ".join(
                "%s-%s: %s" % (a, b, "none" if v is None else
                               "%s k_r=%r eta=%r" % v) for (a, b), v in sorted(roll.items())))
    rm, k_r, eta = next(iter(roll.values()))
    if rm != "yade":
        raise UnsupportedPhysicsError("rolling_model %r is not available in YADE" % rm)
    return {"krot": k_r, "eta": eta}


def yade_dmt_gamma(desc):
    """YADE's Ip2 gamma for a (validated) description: 0.0 without adhesion, else the one
    per-surface energy that every pair that can meet carries.  Raises
    UnsupportedPhysicsError for DMT on some pairs only or for differing energies (YADE's
    gamma is a single scalar of Ip2_FrictMat_FrictMat_MindlinPhys)."""
    blocks = {}
    for a, b in sd.material_pairs_needed(desc):
        it = sd.interaction_for(desc, a, b)
        blocks[(a, b)] = it["adhesion"] if it is not None else {"model": "none"}
    kinds = set(json.dumps(v, sort_keys=True) for v in blocks.values())
    if not any(v["model"] != "none" for v in blocks.values()):
        return 0.0
    if len(kinds) != 1:
        raise UnsupportedPhysicsError(
            "adhesion differs between the material pairs that can meet (%s); YADE's "
            "Ip2_FrictMat_FrictMat_MindlinPhys has one gamma and Law2_ScGeom_MindlinPhys_"
            "Mindlin one includeAdhesion flag for all pairs"
            % ", ".join("%s-%s: %s" % (a, b, v) for (a, b), v in sorted(blocks.items())))
    blk = next(iter(blocks.values()))
    if blk["model"] != "dmt":
        raise UnsupportedPhysicsError(
            "adhesion model %r is not available in YADE's Mindlin law (only DMT via "
            "includeAdhesion/gamma; YADE has no JKR and no adhesive-distance law)" % blk["model"])
    return float(blk["surface_energy"])


def plane_facet_vertices(w):
    """The two facets YADE builds for a (validated) plane wall: a right triangle with corners
    p+h(-u-v), p+h(3u-v), p+h(-u+3v), which holds the whole square |s|, |t| <= h around the plane
    point p (u, v in-plane unit axes, h = half_size), and the one completing [-h, 3h]^2. Their shared
    edge touches the square only at its corner p+h(u+v), so a sphere inside the square sees one facet."""
    p, n, h = w["point"], w["normal"], w["half_size"]
    # in-plane orthonormal axes u, v with u x v = n
    a = [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]
    d = sum(a[i] * n[i] for i in range(3))
    u = [a[i] - d * n[i] for i in range(3)]
    lu = math.sqrt(sum(c * c for c in u))
    u = [c / lu for c in u]
    v = [n[1] * u[2] - n[2] * u[1], n[2] * u[0] - n[0] * u[2], n[0] * u[1] - n[1] * u[0]]

    def P(s, t):
        return tuple(p[i] + h * (s * u[i] + t * v[i]) for i in range(3))
    return [[P(-1, -1), P(3, -1), P(-1, 3)], [P(3, -1), P(3, 3), P(-1, 3)]]
