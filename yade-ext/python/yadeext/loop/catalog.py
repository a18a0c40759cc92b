"""The effects the loop may add, and which of them a flagged column can support.

An entry is physics: the test-file paths it sets, its range and what it stands for.  It is *not*
tied to a column's name.  For a flagged column every entry becomes a candidate in every form the
column's kind supports (``forms_for``); a name that matches an entry's ``hints`` only orders the
candidates (a prior, ``prior_rank``) and, for entries with ``sign_if_hinted``, says which way the
physics named goes (more water, more cohesion).

Ranges and what they stand for physically (docs/loop.md):

* cohesion as Rocky's constant adhesive-distance force, 0-1.5 x the particle weight: a liquid bridge
  between two 25 mm lumps is ~2 pi R gamma_w = 2 pi x 12.5 mm x 0.072 N/m ~ 6 mN ~ 0.03 x a
  lump's weight (0.21 N at 2600 kg/m3); fractions of order 1 stand for cohesion carried by the
  fines between the lumps, which the reduced heaps cannot resolve; above ~1.5 the reduced heaps
  turn irregular (docs/loop.md);
* the linear adhesive-distance model (MercuryDPM's reversible adhesion; k_c = f x the Hertz secant
  stiffness (4/3) E* sqrt(R* d_a) at an overlap d_a): up to the fraction whose in-contact pull
  k_c d_a on two d50 spheres is 1.5 x a d50 sphere's weight (7e-4 for friable hematite at 1 mm:
  the Hertz force at 1 mm overlap is ~2000 x a lump's weight);
* JKR surface energy, the "bond" rule: up to the energy whose pull-off of two d50 spheres is 10 x a
  d50 sphere's weight;
* rolling resistance 0-1.2 (a stand-in for shape; the angle saturates above ~0.5);
* particle-wall and particle-particle friction 0.05-1.2; restitution 0.05-0.95.
"""
import re

from yadeext import models

TEST_COLUMN = "test"
ALL_ROWS = None  # the condition of a test-independent (constant) candidate

PP = "interaction.particle_particle."
PW = "interaction.particle_wall."
_WATER = [r"moist", r"humid", r"water", r"wet", r"saturat", r"h2o", r"clay", r"fines"]

CATALOG = [
    {"name": "cohesion_constant",
     "physics": "cohesion as Rocky's constant adhesive-distance force (a liquid bridge: the pull hardly "
                "depends on the gap until the bridge breaks), a fraction of the particle weight while the "
                "gap is below the pair card's adhesive distance",
     "sets": [PP + "adhesion.force_fraction"],
     "fixed": {PP + "adhesion.model": "constant", PP + "adhesion.adhesive_distance": "adhesive_distance_from_card"},
     "range": [0.0, 1.5], "unit": "- (of the particle weight)", "reference": 0.0,
     "hints": _WATER, "sign_if_hinted": 1},
    {"name": "cohesion_linear",
     "physics": "cohesion as a linear adhesive-distance spring (MercuryDPM reversible adhesion; Rocky's "
                "linear model): stress-dependent cohesion across the gap",
     "sets": [PP + "adhesion.stiffness_fraction"],
     "fixed": {PP + "adhesion.model": "linear", PP + "adhesion.adhesive_distance": "adhesive_distance_from_card"},
     "range_rule": "linear_weight", "weight_max": 1.5, "unit": "- (of the Hertz secant stiffness at d_a)",
     "reference": 0.0,
     "hints": _WATER, "sign_if_hinted": 1},
    {"name": "cohesion_jkr",
     "physics": "JKR adhesion (short range: acts in and near contact)",
     "sets": [PP + "adhesion.surface_energy"], "fixed": {PP + "adhesion.model": "jkr"},
     "range_rule": "bond", "bond_max": 10.0, "unit": "J/m^2 (per surface, w = 2 gamma)",
     "hints": _WATER + [r"surface_?energy", r"sticky"], "sign_if_hinted": 1},
    {"name": "rolling_resistance",
     "physics": "rolling resistance (a stand-in for particle shape)",
     "sets": [PP + "rolling_friction"], "range": [0.0, 1.2], "unit": "-",
     # every rolling model that reads the coefficient (the registry, not a second list)
     "needs": {PP + "rolling_model": list(models.ROLLING.with_parameter("rolling_friction"))},
     "hints": [r"size", r"d50", r"diam", r"d_?max", r"scale", r"lump", r"top_?size", r"shape", r"round",
               r"angular", r"spheric"]},
    {"name": "particle_wall_friction",
     "physics": "particle-wall sliding friction (a wall material or liner)",
     "sets": [PW + "friction_static", PW + "friction_dynamic"], "range": [0.05, 1.2], "unit": "-",
     "hints": [r"wall", r"liner", r"surface", r"plate", r"steel", r"rubber", r"coat"]},
    {"name": "particle_friction",
     "physics": "particle-particle sliding friction (mineralogy, surface texture)",
     "sets": [PP + "friction_static", PP + "friction_dynamic"], "range": [0.05, 1.2], "unit": "-",
     "hints": [r"miner", r"ore", r"lot", r"stock", r"pile", r"source", r"origin", r"pit", r"mine",
               r"texture", r"blend"]},
    {"name": "restitution",
     "physics": "restitution (the dashpot: rate dependence of the contacts)",
     "sets": [PP + "restitution"], "range": [0.05, 0.95], "unit": "-",
     "hints": [r"speed", r"rate", r"velocit", r"impact", r"drop", r"lift"]},
]

CATALOG_BY_NAME = {e["name"]: e for e in CATALOG}


def hinted(entry, condition):
    """Whether the column's name matches one of the entry's hints (case-insensitive search)."""
    if condition in (None, TEST_COLUMN):
        return False
    return any(re.search(p, condition, re.I) for p in entry.get("hints", []))


def forms_for(kind, values, condition):
    """The forms a column of this kind and these values can support.

    numeric: linear; saturating and hinge with >= 3 distinct values (with two they are the line);
    one value per level when values repeat, at most 6 levels, each with >= 2 rows (a level held
    out whole could not be predicted).  categorical: one value per level (each >= 2 rows).  The
    test type and "no column" (a test-independent effect): one constant value on every row -- a
    material parameter does not change with the rig that measures it."""
    if condition in (None, TEST_COLUMN):
        return ["constant"]
    distinct = {}
    for v in values:
        distinct[v] = distinct.get(v, 0) + 1
    if kind == "numeric":
        forms = ["linear"]
        if len(distinct) >= 3:
            forms += ["saturating", "hinge"]
        if len(distinct) < len(values) and len(distinct) <= 6 and min(distinct.values()) >= 2:
            forms.append("levels")
        return forms
    if min(distinct.values()) >= 2:
        return ["levels"]
    return []


def applicable(entry, study, test_get_path):
    """Whether the entry's ``needs`` hold in every test of the study (e.g. a rolling model that the
    coefficient acts through); returns (ok, why-not)."""
    for pth, allowed in entry.get("needs", {}).items():
        for tn, t in study["tests"].items():
            v = test_get_path(t["test"], pth)
            if v not in allowed:
                return False, "needs %s in %s (test %s has %r)" % (pth, allowed, tn, v)
    return True, ""
