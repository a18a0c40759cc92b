"""What every equipment study's scene is made of: the feed (components by mass fraction, their size
distributions from the cards), the liner, every pair's contact parameters (pair cards, or explicit
assumptions of the study file with their source; adhesion as the study sets it) and the time step.
"""
import os

from yadeext import models
from yadeext.core import analytic, timestep
from yadeext.description import scene_description as sd
from yadeext.core.scene import Scene
from yadeext.equipment.flow import FeedComponent
from yadeext.lab import blend as blend_mod
from yadeext.lab import materials as mat_mod

__all__ = ["StudyError", "card_library", "adhesion_text", "feed_components", "pair_parameters", "build_scene", "time_step"]

G = 9.81


class StudyError(ValueError):
    """Bad input in a study file (the message names the file and the field)."""


def card_library(study):
    """Where a study's cards come from: its card_folders (``--materials DIR``) first, then
    YADEEXT_MATERIALS_DIR and the built-in materials/ (lab.materials.search_folders)."""
    return mat_mod.CardLibrary(study.get("card_folders", ()), base_dir=os.path.dirname(study["path"]))


def _card(study, lib, ref, field):
    try:
        return lib.material(ref)
    except ValueError as e:
        raise StudyError("%s: field '%s' = %r: %s" % (study["path"], field, ref, e)) from None


def feed_components(study):
    """[(FeedComponent, MaterialCard)] of the feed; the size distribution from the component's psd_card
    (its own card, or a blend card's component entry), scaled by size_scale."""
    lib = card_library(study)
    out = []
    for c in study["feed"]["components"]:
        card = _card(study, lib, c["material"], "feed.components.material")
        src = _card(study, lib, c["psd_card"], "feed.components.psd_card") if c["psd_card"] != c["material"] else card
        psd = blend_mod.component_psd(src, c["material"])
        if psd is None:
            raise StudyError("%s: feed: %s has no size distribution for %s" % (study["path"], src.path, c["material"]))
        dist = blend_mod.distribution(psd, study["feed"]["size_scale"], name="%s (%s)" % (c["material"], src.name))
        out.append((FeedComponent(material=card.name, psd=dist, density_kg_m3=card.density_kg_m3,
                                  mass_fraction=c["mass_fraction"], fines=study["feed"]["fines"]), card))
    return out


def pair_parameters(study, a, b, lib=None):
    """(interaction kwargs for Scene.set_interaction, source record) of materials a, b: the study
    file's explicit pair, else the pair card's set. A seed set (the seed's printed columns) is read
    as interactions.dynamic_column_as says and completed by interactions.defaults (the rolling model
    the seed does not give); a generic set (mu_s, mu_d, rolling model and its parameters, e, an
    optional adhesion block) is taken as it is: it takes no reading and no defaults."""
    inter = study["interactions"]
    name = blend_mod.pair_name(a, b)
    generic = False
    if name in inter["pairs"]:
        p = dict(inter["pairs"][name])
        src = {"pair": name, "from": "study file (explicit assumption)", "source": p.pop("source")}
        kw = {k: p[k] for k in ("restitution", "friction_static")}
        kw["friction_dynamic"] = p.get("friction_dynamic", p["friction_static"])
        for k in ("rolling_model", "rolling_friction", "rolling_damping", "tangential_model"):
            if k in p:
                kw[k] = p[k]
    else:
        lib = lib or card_library(study)
        try:
            card = lib.pair(a, b)
            kind = card.set_kind(inter["set"])
            reading = inter["dynamic_column_as"] if kind == "seed" else None
            if kind == "seed" and reading is None:
                raise StudyError("%s: field 'interactions.dynamic_column_as': required: set %r of %s is a seed "
                                 "set with the seed's 'Dynamic Friction' column (conflict 1, docs/seed_data.md); "
                                 "allowed: %s" % (study["path"], inter["set"], card.path,
                                                  list(mat_mod.DYNAMIC_COLUMN_READINGS)))
            prm = card.parameters(inter["set"], reading)
        except StudyError:
            raise
        except ValueError as e:
            raise StudyError("%s: interactions: %s (give the pair in [interactions.pairs.%s])"
                             % (study["path"], e, name)) from None
        if prm["kind"] == "generic":
            generic = True
            kw = _generic_kwargs(prm["interaction"])
        else:
            kw = {"restitution": prm["restitution"], "friction_static": prm["friction_static"],
                  "friction_dynamic": prm["friction_dynamic"]}
            if prm["rolling_friction"] is not None:
                kw["rolling_friction"] = prm["rolling_friction"]
        src = {"pair": name, "from": "%s, set %s (%s)" % (_shown(card.path), inter["set"],
                                                         "generic" if generic else "seed, reading %s" % reading),
               "set_kind": prm["kind"], "sources": prm["sources"], "conflicts": prm["conflicts"]}
    if not generic:
        for k, v in inter["defaults"].items():
            kw.setdefault(k, v)
    return kw, src


def _shown(path):
    # a card under the working folder by its relative path, any other (--materials DIR) in full
    rel = os.path.relpath(path)
    return str(path) if rel.startswith("..") else rel


def _generic_kwargs(it):
    """Scene.set_interaction keywords of a generic set's checked interaction entry (as the native
    runner maps a test's interaction: an adhesion block to the engine's keywords, the "exact"
    dashpot with adhesion, which the engine requires there)."""
    kw = {k: it[k] for k in ("restitution", "friction_static", "friction_dynamic", "rolling_model",
                             "rolling_friction")}
    for k in ("rolling_damping", "rolling_stiffness", "tangential_model"):
        if k in it:
            kw[k] = it[k]
    kw.update(_adhesion_kwargs(it.get("adhesion", {"model": "none"})))
    return kw


_ADHESION_KWARGS = ("adhesion_model", "surface_energy", "surface_energy_convention", "adhesive_distance",
                    "adhesive_force_fraction", "adhesive_stiffness_fraction", "work_of_adhesion")


def _adhesion_kwargs(adh):
    model = adh.get("model", "none")
    if model == "none":
        return {}
    if model in models.ADHESION.with_parameter("work_of_adhesion"):
        return {"adhesion_model": model, "surface_energy": adh["surface_energy"],
                "surface_energy_convention": "per_surface", "damping_model": "exact"}
    key, engine_key = sd.ADHESION_FRACTION_KEYS[model]
    return {"adhesion_model": model, "adhesive_distance": adh["adhesive_distance"], engine_key: adh[key],
            "damping_model": "exact"}


def adhesion_text(kw):
    """The adhesion of a pair's Scene.set_interaction keywords, for a report: "none", "jkr γ = 1 J/m²
    (per_surface)", "constant d_a = 0.002 m, F = 0.5 × weight"."""
    model = kw.get("adhesion_model", "none")
    if model == "none":
        return "none"
    if "surface_energy" in kw:
        return "%s γ = %g J/m² (%s)" % (model, kw["surface_energy"], kw["surface_energy_convention"])
    if "adhesive_force_fraction" in kw:
        return "%s d_a = %g m, F = %g × weight" % (model, kw["adhesive_distance"], kw["adhesive_force_fraction"])
    return "%s d_a = %g m, k_c = %g × Hertz secant" % (model, kw["adhesive_distance"], kw["adhesive_stiffness_fraction"])


def build_scene(study):
    """Scene with the feed's materials, the liner and every pair's interaction; returns (scene, records)."""
    lib = card_library(study)
    comps = feed_components(study)
    liner = _card(study, lib, study["feed"]["liner"], "feed.liner")
    scene = Scene(gravity=(0.0, 0.0, -G))
    for _, card in comps:
        scene.add_material(card.name, **card.scene_material())
    scene.add_material(liner.name, **liner.scene_material())
    names = [card.name for _, card in comps]
    adh = study["interactions"]["adhesion"]
    sources = []
    for a, b, role in blend_mod.material_pairs(names, liner.name):
        kw, src = pair_parameters(study, a, b, lib)
        if adh.get("model", "none") != "none" and role in adh.get("apply_to", ["particle_particle", "particle_wall"]):
            if kw.get("adhesion_model", "none") != "none":
                # the study's [interactions.adhesion] (the swept cohesion) replaces a card's own block
                src["card_adhesion_replaced"] = kw["adhesion_model"]
            for k in _ADHESION_KWARGS:
                kw.pop(k, None)
            kw.update(adhesion_model=adh["model"], surface_energy=adh["surface_energy_J_m2"],
                      surface_energy_convention=adh["surface_energy_convention"], damping_model="exact")
            src["adhesion"] = {k: adh[k] for k in ("model", "surface_energy_J_m2", "surface_energy_convention",
                                                   "source")}
        try:
            scene.set_interaction(a, b, **kw)
        except ValueError as e:
            raise StudyError("%s: interactions: %s" % (study["path"], e)) from None
        sources.append(dict(src, parameters=kw))
    if study["interactions"]["dynamic_column_as"] is not None and not any(s.get("set_kind") == "seed" for s in sources):
        raise StudyError("%s: field 'interactions.dynamic_column_as' = %r does not apply: no pair of this study is "
                         "read from a seed set (the reading is only for the seed's 'Dynamic Friction' column); "
                         "leave it out" % (study["path"], study["interactions"]["dynamic_column_as"]))
    return scene, comps, liner, sources


def time_step(study, comps, liner, sources, r_min):
    """dt: the smaller of time_step_safety x the Rayleigh time of the smallest sphere and the dashpots'
    stability limit of every pair (as the repose tests)."""
    run = study["run"]
    t_r = min(float(timestep_rayleigh(r_min, c.density_kg_m3, card)) for c, card in comps)
    lims = []
    for s in sources:
        kw = s["parameters"]
        model = kw.get("damping_model", "edem")
        a, b = s["pair"].split("__")
        for c, card in comps:
            if card.name in (a, b):
                wall = liner.name in (a, b)
                lims.append(timestep.damping_time_step_limit(
                    r_min, card.density_kg_m3, card.young_modulus_Pa, card.poisson_ratio, kw["restitution"], model,
                    E2=liner.young_modulus_Pa if wall else None, nu2=liner.poisson_ratio if wall else None, wall=wall,
                    overlap_fraction=run["damping_reference_overlap"]))
    dt_r, dt_d = run["time_step_safety"] * t_r, run["damping_stability_margin"] * min(lims)
    return min(dt_r, dt_d), {"rayleigh_time_s": t_r, "dt_rayleigh_s": dt_r, "dt_damping_s": dt_d,
                             "governed_by": "rayleigh" if dt_r <= dt_d else "damping"}


def timestep_rayleigh(r, rho, card):
    return analytic.rayleigh_time(r, rho, analytic.shear_modulus(card.young_modulus_Pa, card.poisson_ratio),
                                  card.poisson_ratio)
