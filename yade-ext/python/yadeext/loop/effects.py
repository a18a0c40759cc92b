"""The effects the loop can add (EFFECT_CATALOG) and which of them apply to a flagged condition.

An entry maps a condition column's name (regular expressions) and kind (numeric, categorical) to a
physical effect: the test-file paths it sets, how the value depends on the condition (an Effect of
yadeext.calibration.model), its range or the rule that gives one; docs/loop.md says why each.
"""
import math
import re

from yadeext import calibration as cal_mod
from yadeext import models
from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod

__all__ = ["LoopError", "EFFECT_CATALOG", "candidate_effects"]


class LoopError(ValueError):
    pass


G = 9.81

# The catalog of effects the loop can add.  ``match``: regular expressions on the condition column's
# name; ``kinds``: numeric and/or categorical conditions it applies to; ``form``: how the value
# depends on the condition (calibration.Effect); ``sets``/``fixed``: test-file paths; ``range``:
# a rule for the parameter's range (docs/loop.md says why each).
EFFECT_CATALOG = [
    {"name": "cohesion_capillary_moisture",
     "physics": "capillary cohesion growing with moisture: liquid bridges pull with a force that hardly "
                "depends on the gap until they break, modelled as Rocky's constant adhesive-distance "
                "force (fraction x particle weight while the gap is below the adhesive distance)",
     "match": [r"moist", r"humid", r"water", r"wet", r"saturation"], "kinds": ["numeric"],
     "form": "linear", "sets": ["interaction.particle_particle.adhesion.force_fraction"],
     "fixed": {"interaction.particle_particle.adhesion.model": "constant",
               "interaction.particle_particle.adhesion.adhesive_distance": "adhesive_distance_from_card"},
     # above ~1.5 x weight the reduced heaps turn irregular and the measured angle falls again
     # (2.4 x weight: 62.6 and 35.6 deg from two packings), so the angle no longer tells cohesion
     "range": [0.0, 1.5], "unit": "- (of the particle weight)", "slope_sign": 1},
    {"name": "cohesion_jkr_moisture",
     "physics": "cohesion growing with moisture as JKR adhesion (short range: at lump sizes it changes "
                "the angle far less than the capillary model, docs/loop.md)",
     "match": [r"moist", r"humid", r"water", r"wet", r"saturation"], "kinds": ["numeric"],
     "form": "linear", "sets": ["interaction.particle_particle.adhesion.surface_energy"],
     "fixed": {"interaction.particle_particle.adhesion.model": "jkr"},
     "range_rule": "bond", "bond_max": 10.0, "unit": "J/m^2 (per surface, w = 2 gamma)"},
    {"name": "rolling_resistance_size",
     "physics": "rolling resistance (a stand-in for particle shape) changing with particle size",
     "match": [r"size", r"d50", r"diameter", r"d_?max", r"scale", r"lump", r"top_?size"],
     "kinds": ["numeric"], "form": "linear",
     "sets": ["interaction.particle_particle.rolling_friction"], "range": [0.0, 1.2],
     # a rolling model that reads rolling_friction (the registry's list)
     "needs": {"interaction.particle_particle.rolling_model": list(models.ROLLING.with_parameter("rolling_friction"))},
     "unit": "-"},
    {"name": "wall_friction_by_wall",
     "physics": "particle-wall friction differing by wall material or liner",
     "match": [r"wall", r"liner", r"surface", r"plate"], "kinds": ["categorical"], "form": "levels",
     "sets": ["interaction.particle_wall.friction_static", "interaction.particle_wall.friction_dynamic"],
     "range": [0.05, 1.2], "unit": "-"},
    {"name": "damping_speed",
     "physics": "rate dependence (damping) changing with the test speed",
     "match": [r"speed", r"rate", r"velocity", r"lift"], "kinds": ["numeric"], "form": "linear",
     "sets": ["interaction.particle_particle.restitution"], "range": [0.05, 0.95], "unit": "-"},
    {"name": "cohesion_adhesive_distance",
     "physics": "cohesion the declared model lacks, as Rocky's constant adhesive-distance model with "
                "the pair card's adhesive distance, acting on every test; tests that load the heap "
                "differently (static lift vs drained) feel it differently",
     "match": [r"^test$", r"kind", r"method", r"rig"], "kinds": ["categorical"], "form": "constant",
     "sets": ["interaction.particle_particle.adhesion.force_fraction"],
     "fixed": {"interaction.particle_particle.adhesion.model": "constant",
               "interaction.particle_particle.adhesion.adhesive_distance": "adhesive_distance_from_card"},
     "range": [0.0, 3.0], "unit": "- (of the particle weight)"},
    {"name": "cohesion_jkr",
     "physics": "cohesion the declared model lacks (JKR adhesion), acting on every test",
     "match": [r"^test$", r"kind", r"method", r"rig"], "kinds": ["categorical"], "form": "constant",
     "sets": ["interaction.particle_particle.adhesion.surface_energy"],
     "fixed": {"interaction.particle_particle.adhesion.model": "jkr"},
     "range_rule": "bond", "bond_max": 10.0, "unit": "J/m^2 (per surface, w = 2 gamma)"},
]


# ----------------------------------------------------------------------------- candidate effects

def _bond_range(study, test_name, bond_max):
    """Surface energy (per surface) giving a JKR pull-off of bond_max x the d50 sphere's weight.

    JKR pull-off 1.5 pi w R* with w = 2 gamma and R* = d50/4 for two d50 spheres."""
    t = study["tests"][test_name]["test"]
    part = mat_mod.load_material(t["materials"]["particle"])
    dist = psd_mod.SizeDistribution(part.psd["sizes_m"], part.psd["passing_fraction"])
    d50 = dist.d50_m * t["particles"].get("size_scale", 1.0)
    weight = part.density_kg_m3 * math.pi / 6.0 * d50 ** 3 * G
    gamma = bond_max * weight / (1.5 * math.pi * (d50 / 4.0) * 2.0)
    # JKR needs gamma > 0; 1e-3 of the top is no cohesion for practical purposes
    return [1e-3 * float(gamma), float(gamma)]


def _card_adhesive_distance(study, test_name):
    t = study["tests"][test_name]["test"]
    a = t["materials"]["particle"]
    card = mat_mod.load_pair(a, a)
    prm = card.parameters(t["materials"]["parameter_set"], t["materials"]["dynamic_column_as"])
    d = prm.get("adhesive_distance_m")
    if not d:
        raise LoopError("effect cohesion_adhesive_distance needs the pair card's adhesive distance; "
                        "%s has none in set %r" % (getattr(card, "path", a), t["materials"]["parameter_set"]))
    return float(d)


def candidate_effects(study, model, flag, settings):
    """Catalog entries applicable to a flagged condition, best match first, as Effects."""
    name, kind = flag["condition"], flag["kind"]
    overrides = settings.get("effects", {})
    forced = list(settings.get("try_effects", []))
    out = []
    first_test = sorted(study["tests"])[0]
    for entry in EFFECT_CATALOG:
        matched = any(re.search(p, name, re.I) for p in entry["match"])
        if not ((matched and kind in entry["kinds"]) or entry["name"] in forced):
            continue
        if kind not in entry["kinds"]:
            continue
        ok = True
        for pth, allowed in entry.get("needs", {}).items():
            for tn, t in study["tests"].items():
                if cal_mod.get_path(t["test"], pth) not in allowed:
                    ok = False
        if not ok:
            continue
        e = dict(entry, **overrides.get(entry["name"], {}))
        rng = e.get("range") or (_bond_range(study, first_test, e["bond_max"]) if e.get("range_rule") == "bond" else None)
        fixed = dict(e.get("fixed", {}))
        for k, v in list(fixed.items()):
            if v == "adhesive_distance_from_card":
                fixed[k] = _card_adhesive_distance(study, first_test)
        eff = cal_mod.Effect(e["name"], name, e["form"], rng[0], rng[1], e["sets"], fixed=fixed,
                             doc=e["physics"], unit=e.get("unit", ""), catalog_entry=e["name"])
        # a declared constant that the effect replaces (same paths) is removed from the model
        replaces = [p.name for p in model.constants if set(p.sets) & set(e["sets"])]
        score = (0 if entry["name"] in forced else 1, 0 if matched else 1)
        out.append((score, eff, replaces, e))
    out.sort(key=lambda t: t[0])
    return [(eff, rep, e) for _, eff, rep, e in out]
