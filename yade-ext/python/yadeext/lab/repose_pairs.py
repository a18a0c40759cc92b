"""A repose test's cards and the interaction of every material pair it needs (part of check_test,
yadeext.lab.repose).

A single-material test needs two pairs (particle-particle, particle-wall), each from its pair card in
the test's parameter set, with the test's ``[interaction.particle_particle]`` /
``[interaction.particle_wall]`` overrides on top. A blend (a particle card of kind "blend",
yadeext.lab.blend) needs every pair of its components and each component with the wall; the role
overrides apply to every pair of that role. ``[interaction.pairs.<a>__<b>]`` gives one pair
explicitly (its keys over the role's overrides; the pair card is not read) and must say where its
numbers come from (``source``): that is how a pair the seed does not give (canga-steel, conflict 8 of
docs/seed_data.md) enters a test. A pair without an explicit entry and without a card value is an
error naming the file and the field ``interaction.pairs.<a>__<b>``: nothing is filled in silently.
"""
import copy
import os
from dataclasses import dataclass, field

from yadeext import models
from yadeext.description import scene_description as sd
from yadeext.lab import blend as blend_mod
from yadeext.lab import materials as mat_mod
from yadeext.util import or_list

__all__ = ["Cards", "PairEntry", "INTERACTION_KEYS", "load_cards", "check_explicit_pairs", "interaction_entry",
           "test_pairs", "particle_names"]

INTERACTION_KEYS = {"restitution", "friction_static", "friction_dynamic", "rolling_model",
                    "rolling_friction", "rolling_damping", "rolling_stiffness", "adhesion", "tangential_model"}


@dataclass(frozen=True)
class Cards:
    """The test's cards: particle (a material or a blend card), wall; for a single material its
    particle-particle and particle-wall pair cards; for a blend its components (their own cards,
    lab.blend.Component) and ``pairs`` {pair name: PairCard, or the reason there is none}."""
    particle: object
    wall: object
    particle_particle: object = None
    particle_wall: object = None
    components: tuple = ()
    pairs: dict = field(default_factory=dict)

    @property
    def is_blend(self):
        return self.particle.kind == "blend"


@dataclass(frozen=True)
class PairEntry:
    """One pair of the scene: its name (a__b, sorted), materials, role ("particle_particle" or
    "particle_wall"), the checked interaction entry and where its values come from."""
    name: str
    materials: tuple
    role: str
    entry: dict
    source: dict


def particle_names(cards):
    """The particle materials of the scene: the components of a blend, else the one material."""
    return [c.name for c in cards.components] if cards.is_blend else [cards.particle.name]


def load_cards(f, m, lib, size_scale=1.0):
    """The test's cards, each checked by its own loader (errors name the card's file and field); a
    pair card is looked for first beside a material card given by path (its pairs/ folder). A blend's
    pair cards are looked up the same way, its components in the blend card's folder; a pair card
    that is not there is recorded (test_pairs asks for an explicit entry)."""
    fld = "materials.particle"
    try:
        part = lib.material(m["particle"])
        fld = "materials.wall"
        wall = lib.material(m["wall"])
        near = list(dict.fromkeys(str(c.path.parent) for k, c in (("particle", part), ("wall", wall))
                                  if mat_mod.is_card_path(m[k])))
        if part.kind == "blend":
            fld = "materials.particle (the blend's components)"
            comps = tuple(blend_mod.components(part, size_scale))
            near = list(dict.fromkeys(near + [str(part.path.parent)]))
            pairs = {}
            for a, b, _ in blend_mod.material_pairs([c.name for c in comps], wall.name):
                try:
                    pairs[blend_mod.pair_name(a, b)] = lib.pair(a, b, near)
                except mat_mod.MaterialCardError as e:
                    pairs[blend_mod.pair_name(a, b)] = str(e)
            cards = Cards(part, wall, components=comps, pairs=pairs)
        else:
            fld = "materials (the particle-particle pair card)"
            pp = lib.pair(part.name, part.name, near)
            fld = "materials (the particle-wall pair card)"
            cards = Cards(part, wall, pp, lib.pair(part.name, wall.name, near))
    except ValueError as e:
        raise f.error("%s: field %r: %s" % (f.where, fld, e)) from None
    simulated = [(c.card, "materials.particle (component %s)" % c.name) for c in cards.components] or \
        [(cards.particle, "materials.particle")]
    for card, fld in simulated + [(cards.wall, "materials.wall")]:
        if not card.simulatable or card.density_kg_m3 is None:
            f.fail(fld, "material %r cannot be simulated (its card lacks density/E/nu)" % card.name)
    if not cards.is_blend and cards.particle.psd is None:
        f.fail("materials.particle", "material %r has no size distribution" % cards.particle.name)
    return cards


def check_explicit_pairs(f, pairs, names, wall):
    """[interaction.pairs]: each entry named a__b for a pair of this test, with only interaction keys
    and a non-empty ``source``. Returns {name: (keys without source, source)}."""
    allowed = {blend_mod.pair_name(a, b): role for a, b, role in blend_mod.material_pairs(names, wall)}
    if not isinstance(pairs, dict):
        f.fail("interaction.pairs", "must be a table of [interaction.pairs.<a>__<b>] tables")
    out = {}
    for name, t in pairs.items():
        fld = "interaction.pairs." + name
        if name not in allowed:
            f.fail(fld, "is not a pair of this test; allowed: %s" % or_list(sorted(allowed)))
        if not isinstance(t, dict):
            f.fail(fld, "must be a table")
        for k in t:
            if k not in INTERACTION_KEYS | {"source"}:
                f.fail("%s.%s" % (fld, k), "unknown key (allowed: %s)" % sorted(INTERACTION_KEYS | {"source"}))
        src = t.get("source")
        if not isinstance(src, str) or not src.strip():
            f.fail(fld + ".source", "is required: say where this pair's numbers come from (a source, or "
                   "'assumption: ...' with its reason; docs/repose_tests.md)")
        out[name] = ({k: v for k, v in t.items() if k != "source"}, src)
    return out


def interaction_entry(f, pair_card, set_name, reading, overrides, a, b, where, explicit=None):
    """The interaction entry of one pair, checked by the description's rules with this file's field
    names, and its sources: the pair card (in the chosen set and reading) with the test's overrides
    on top, or -- ``explicit`` = (keys, source) -- the overrides with the explicit keys on top (the card
    is not read). ``where``: the field the entry's errors name (below "interaction.")."""
    if explicit is not None:
        keys, why = explicit
        it = dict(copy.deepcopy(overrides), **copy.deepcopy(keys))
        source = {"card": None, "set": None, "set_kind": "explicit", "reading": None, "explicit": dict(keys),
                  "explicit_source": why, "overridden": sorted(overrides), "conflicts": []}
        return dict({"materials": [a, b]}, **sd.check_interaction(it, f, "interaction." + where)), source
    try:
        prm = pair_card.parameters(set_name, reading)
    except ValueError as e:
        raise f.error("%s: %s: %s" % (f.where, where, e)) from None
    source = {"card": os.path.relpath(pair_card.path) if getattr(pair_card, "path", None) else None,
              "set": set_name, "set_kind": prm["kind"], "reading": reading,
              "card_values": {k: prm.get(k) for k in ("friction_static", "friction_dynamic", "rolling_model",
                                                      "rolling_friction", "restitution", "adhesion",
                                                      "adhesive_distance_m")},
              "card_sources": prm.get("sources", {}),
              "conflicts": list(prm.get("conflicts", [])), "overridden": sorted(overrides)}
    if prm["kind"] == "generic":
        # the card's entry (its own rolling model and adhesion); a new rolling_model in the test drops
        # the card's parameters that the new model does not read (and the test does not set)
        it = copy.deepcopy(prm["interaction"])
        if "rolling_model" in overrides and overrides["rolling_model"] in models.ROLLING:
            reads = models.ROLLING.parameters(overrides["rolling_model"])
            for k in ("rolling_friction", "rolling_damping", "rolling_stiffness"):
                if k not in overrides and k not in reads:
                    it.pop(k, None)
    else:
        it = {"restitution": prm["restitution"], "friction_static": prm["friction_static"],
              "friction_dynamic": prm["friction_dynamic"], "rolling_model": "none", "rolling_friction": 0.0}
        if prm.get("rolling_friction") is not None:
            it["rolling_friction"] = prm["rolling_friction"]
    for k, v in overrides.items():
        it[k] = v
    fld = "interaction." + where
    if it.get("rolling_friction") and it.get("rolling_model") == "none":
        f.fail(fld, "the reading %r gives rolling_friction %r but no rolling_model; set %s.rolling_model (%s)"
               % (reading, it["rolling_friction"], fld, or_list(models.ROLLING.with_parameter("rolling_friction"))))
    if prm["kind"] == "generic" and "adhesion" not in overrides:
        source["adhesion_note"] = "adhesion as the card's set gives it: %r" % (it.get("adhesion"),)
    elif isinstance(it.get("adhesion"), dict) and it["adhesion"].get("model", "none") != "none":
        source["adhesion_note"] = (
            "adhesion ON as set in the test file: %r (the seed gives no adhesion model, force fraction or "
            "surface energy, docs/seed_data.md conflict 7)" % (it["adhesion"],))
    elif prm["kind"] == "seed" and prm.get("adhesive_distance_m"):
        source["adhesion_note"] = (
            "the seed gives an adhesive distance (%g m) but no adhesion model, force fraction or "
            "surface energy (docs/seed_data.md conflict 7): adhesion is OFF in this test"
            % prm["adhesive_distance_m"])
    return dict({"materials": [a, b]}, **sd.check_interaction(it, f, fld)), source


def _card_of(cards, a, b, role):
    if not cards.is_blend:
        return cards.particle_particle if role == "particle_particle" else cards.particle_wall
    return cards.pairs[blend_mod.pair_name(a, b)]


def _check_reading(f, reading, used):
    """materials.dynamic_column_as against the card sets the test reads (``used``: [(card, set name)]):
    required by a seed set, refused when every set is generic."""
    kinds = [card.set_kind(s) for card, s in used]
    if reading is not None and used and "seed" not in kinds:
        f.fail("materials.dynamic_column_as", "= %r does not apply: the sets %s are generic (friction_dynamic "
               "and the rolling model given); the reading is only for sets with the seed's dynamic_column: "
               "remove it" % (reading, " and ".join("%r of %s" % (s, c.path) for c, s in used)))
    for (card, s), kind in zip(used, kinds):
        if kind == "seed" and reading is None:
            f.fail("materials.dynamic_column_as", "is required: set %r of %s has the seed's 'Dynamic Friction' "
                   "column (dynamic_column); allowed %s (conflict 1 in docs/seed_data.md)"
                   % (s, card.path, or_list(mat_mod.DYNAMIC_COLUMN_READINGS)))


def test_pairs(f, cards, m, inter, set_of):
    """[PairEntry] of every pair the test needs (lab.blend.material_pairs order). ``set_of(role)``: the
    parameter set of a role. A pair with neither a card value nor an explicit entry fails naming
    ``interaction.pairs.<a>__<b>``; materials.dynamic_column_as is checked against the card sets read."""
    names = particle_names(cards)
    explicit = check_explicit_pairs(f, inter.get("pairs", {}), names, cards.wall.name)
    reading = m.get("dynamic_column_as")
    plan = []
    for a, b, role in blend_mod.material_pairs(names, cards.wall.name):
        name = blend_mod.pair_name(a, b)
        if name in explicit:
            plan.append((a, b, role, name, None))
            continue
        card = _card_of(cards, a, b, role)
        if isinstance(card, str) or not card.sets:
            why = card if isinstance(card, str) else "%s holds no values (%s)" % (card.path, card.missing)
            f.fail("interaction.pairs." + name,
                   "is required: the %s pair %s-%s has no card value: %s. Give it explicitly, with its "
                   "source or assumption: [interaction.pairs.%s] restitution, friction_static, "
                   "friction_dynamic (and the role's rolling keys), source = \"...\" (docs/repose_tests.md, "
                   "'Blends'; conflict 8 of docs/seed_data.md for canga-steel)" % (role, a, b, why, name))
        plan.append((a, b, role, name, card))
    _check_reading(f, reading, [(card, set_of(role)) for _, _, role, _, card in plan if card is not None])
    out = []
    for a, b, role, name, card in plan:
        if card is None:
            entry, src = interaction_entry(f, None, None, None, inter[role], a, b, "pairs." + name, explicit[name])
        else:
            kind = card.set_kind(set_of(role))
            where = role if not cards.is_blend else "pairs.%s (role %s)" % (name, role)
            entry, src = interaction_entry(f, card, set_of(role), reading if kind == "seed" else None,
                                           inter[role], a, b, where)
        out.append(PairEntry(name, (a, b), role, entry, dict(src, pair=name, role=role) if cards.is_blend else src))
    return out
