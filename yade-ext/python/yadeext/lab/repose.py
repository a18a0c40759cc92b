"""The three repose tests (cylinder lift, box, drained) from a test file, on either engine.

    from yadeext import repose
    result = repose.run_test("studies/repose/cylinder_lift_hematite_friable.toml",
                             engine="native", out_dir="out/cyl")

A test file (TOML, see docs/repose_tests.md) names the particle material (a material or a blend
card: a blend's fill is sampled by mass per component, yadeext.lab.blend) and the wall material (cards by name,
found in ``materials.card_folders`` / ``--materials DIR``, YADEEXT_MATERIALS_DIR and materials/, or
by path relative to the test file), the pair cards' parameter set (and, for a seed set only, the
reading of its ambiguous "Dynamic Friction" column), per-pair overrides, the fill, the rig (overrides of rigs.RIG_DEFAULTS) and the run
settings.  The protocol, identical on both engines:

    1. fill    -- a loose random cloud sampled by mass from the material's size distribution is
                  poured into the rig and settled until the kinetic energy per particle is below
                  ``settle_energy_ratio`` x m g d50 (or ``max_fill_s``);
    2. act     -- the rig moves (cylinder lifted, gate lifted, floor door opened);
    3. settle  -- until the same kinetic-energy criterion (or ``max_settle_s``);
    4. measure -- the angle of the slope left (yadeext.angle), the fill's bulk density (after 1).

Outputs in out_dir: result.json, the VTK series (spheres.pvd + walls.pvd), the heap-profile PNG,
and a progress line with ETA while it runs.  Physics YADE lacks raises
UnsupportedPhysicsError on engine="yade" before anything runs.

A test file is checked once, by check_test (load_test reads and checks it): its sections and keys,
the cards it names, the interaction of every pair the cards, its overrides and its explicit
[interaction.pairs] entries make (yadeext.lab.repose_pairs, by the scene description's own rules,
yadeext.description.scene_description.check_interaction), the rig's parameters (by the
rig table, yadeext.lab.rigs) and the run and measuring settings; every error names the file, the
field and the allowed range.  The CheckedTest it returns carries what it loaded (cards, the
interactions, the rig's parameters); build_test and run_test take it as it is.  A copy of a
CheckedTest (copy.deepcopy) is a plain dict again, checked again where it is run.
"""
import copy
import math
import os
import platform
import subprocess
import time

import numpy as np

from yadeext import models
from yadeext._version import __version__
from yadeext.core import analytic, timestep
from yadeext.lab import angle as angle_mod
from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod
from yadeext.lab import blend as blend_mod
from yadeext.lab import repose_pairs as rp
from yadeext.lab import rigs, staged
from yadeext.lab.packing import random_cloud
from yadeext.lab.rigs import measure_angle
from yadeext.util import Checked, Fields, atomic_path, or_list, read_toml, write_json_atomic

__all__ = ["TestFileError", "CheckedTest", "load_test", "check_test", "checked", "build_test", "run_test",
           "measure_angle", "particle_d_max_m", "ENGINES", "rayleigh_time_s", "card_library", "card_parameters", "set_of"]

ENGINES = ("native", "yade")
G = 9.81


#: how the rig is filled (run.fill): the whole cloud at once, or in layers (gentle)
FILLS = ("pour", "layers")


class TestFileError(ValueError):
    """A repose-test file is malformed; the message names the file, the field and the range."""


_SECTIONS = {
    "test": {"name", "kind", "description"},
    "materials": {"particle", "wall", "parameter_set", "dynamic_column_as", "card_folders"},
    "interaction": {"particle_particle", "particle_wall", "pairs"},
    "particles": {"fines", "fines_diameter_m", "min_diameter_m", "seed", "fill_solid_fraction",
                  "size_scale"},
    "rig": None,  # checked by the rig table (rigs.check_parameters)
    "run": {"engine", "threads", "time_step_safety", "native_damping_model", "settle_energy_ratio",
            "max_fill_s", "max_settle_s", "snapshot_every_s", "native_parity", "max_overlap_fraction",
            "damping_stability_margin", "damping_reference_overlap", "packings", "fill", "fill_layer_dmax",
            "fill_layer_clearance_dmax", "fill_layer_interval_s", "fill_max_overlap_fraction"},
    "measure": {"sectors", "strips", "band", "bin_width_dmean", "convention", "height_band", "base_level_dmean"},
}
_INTERACTION_KEYS = rp.INTERACTION_KEYS
_RUN_DEFAULTS = {"engine": "native", "threads": 1, "time_step_safety": 0.2,
                 "native_damping_model": "edem", "settle_energy_ratio": 1e-4, "max_fill_s": 4.0,
                 "max_settle_s": 6.0, "snapshot_every_s": 0.5, "native_parity": None,
                 # the later stages' guard: 1.5 x the largest transient overlap measured on the rigs
                 # (0.03-0.05 of r at the drained door; the fill 0.02-0.03), studies/gentle_fill
                 # (docs/repose_tests.md, "Overlap guard")
                 "max_overlap_fraction": 0.075,
                 # dt <= margin x the dashpots' stable step at an overlap of 5 % of r_min
                 # (yadeext/core/timestep.py); the margin covers several contacts on one sphere
                 "damping_stability_margin": 0.7, "damping_reference_overlap": 0.05,
                 # replicate packings (particles.seed, seed + 1, ...): result.json gives mean, SD and SE
                 "packings": 1,
                 # "pour": the whole cloud falls at once; "layers": the cloud is let go in horizontal
                 # layers, each moved down to just above the spheres already free (a gentle fill:
                 # docs/repose_tests.md, "Fill"); the fill stage's own overlap guard (None: the run's;
                 # 0.05 measured in studies/gentle_fill)
                 "fill": "pour", "fill_layer_dmax": 2.0, "fill_layer_clearance_dmax": 0.1,
                 "fill_layer_interval_s": None, "fill_max_overlap_fraction": 0.05}
_PARTICLE_DEFAULTS = {"fines": "cutoff", "fines_diameter_m": None, "min_diameter_m": None,
                      "seed": 1, "fill_solid_fraction": 0.58, "size_scale": 1.0}
_MEASURE_DEFAULTS = {"sectors": 8, "strips": 4, "band": [0.25, 0.75], "bin_width_dmean": 1.0,
                     "convention": angle_mod.DEFAULT_CONVENTION, "height_band": list(angle_mod.HEIGHT_BAND),
                     "base_level_dmean": angle_mod.BASE_LEVEL_DMEAN}


class CheckedTest(Checked):
    """A checked test (check_test's result: every default filled in) and what checking it loaded:
    ``cards`` (particle, wall, particle-particle and particle-wall pair cards), ``interactions``
    ({pair: (the normalised interaction entry, its sources)}) and ``rig_parameters`` (the rig's
    checked parameters, dimensionless). build_test and run_test take it as it is, as long as it is not
    edited (util.Checked): an edited test is checked again."""


_READINGS = mat_mod.DYNAMIC_COLUMN_READINGS


def load_test(path, card_folders=()):
    """Read and check a test file; return a CheckedTest with every default filled in. card_folders
    (``--materials DIR``) are searched for cards before the test's own materials.card_folders."""
    path = os.fspath(path)
    return check_test(read_toml(path, "test file", TestFileError), path, card_folders=card_folders)


def checked(test):
    """``test`` itself if it is a CheckedTest as checked (not edited since), else check_test(test)."""
    return test if isinstance(test, CheckedTest) and test.intact() else check_test(test)


def check_test(raw, path="<test>", card_folders=()):
    """The one check of a test (a dict as read from its file, or a test dict): see the module
    docstring. Returns a CheckedTest. card_folders: searched for cards first (``--materials DIR``;
    written into the test's materials.card_folders, so a worker that checks it again finds them)."""
    raw = copy.deepcopy(raw)
    path = os.fspath(raw.pop("_path", path))
    f = Fields(path, TestFileError)
    for sec in raw:
        if sec not in _SECTIONS:
            f.fail(sec, "unknown section (allowed: %s)" % sorted(_SECTIONS))
        if not isinstance(raw[sec], dict):
            f.fail(sec, "must be a table")
        allowed = _SECTIONS[sec]
        if allowed is not None:
            for k in raw[sec]:
                if k not in allowed:
                    f.fail("%s.%s" % (sec, k), "unknown key (allowed: %s)" % sorted(allowed))
    t = raw.get("test", {})
    for k in ("name", "kind"):
        if not isinstance(t.get(k), str) or not t.get(k):
            f.fail("test." + k, "is required (a string)")
    if t["kind"] not in rigs.RIGS:
        f.fail("test.kind", "must be one of %s, got %r" % (list(rigs.RIGS), t["kind"]))
    m = _materials_section(f, raw.get("materials", {}), path, card_folders)
    raw["materials"] = m
    inter = raw.get("interaction", {})
    for pair in ("particle_particle", "particle_wall"):
        sub = inter.get(pair, {})
        if not isinstance(sub, dict):
            f.fail("interaction." + pair, "must be a table")
        for k in sub:
            if k not in _INTERACTION_KEYS:
                f.fail("interaction.%s.%s" % (pair, k), "unknown key (allowed: %s)" % sorted(_INTERACTION_KEYS))
        inter[pair] = dict(sub)
    raw["interaction"] = inter
    p = dict(_PARTICLE_DEFAULTS, **raw.get("particles", {}))
    p["seed"] = f.integer("particles.seed", p["seed"], 0, 2 ** 32 - 1)
    p["fill_solid_fraction"] = f.number("particles.fill_solid_fraction", p["fill_solid_fraction"], 0.3, 0.74)
    # every size of the card's distribution times this factor (a size condition of a calibration:
    # the rig, given in d_max, scales with it)
    p["size_scale"] = f.number("particles.size_scale", p["size_scale"], 0.01, 100.0)
    for k in ("fines_diameter_m", "min_diameter_m"):
        if p[k] is not None:
            p[k] = f.number("particles." + k, p[k], 1e-6, 10.0)
    raw["particles"] = p
    r = dict(_RUN_DEFAULTS, **raw.get("run", {}))
    if r["engine"] not in ENGINES:
        f.fail("run.engine", "must be one of %s, got %r" % (list(ENGINES), r["engine"]))
    r["threads"] = f.integer("run.threads", r["threads"], 1, 1024)
    r["packings"] = f.integer("run.packings", r["packings"], 1, 64)
    r["time_step_safety"] = f.number("run.time_step_safety", r["time_step_safety"], 0.01, 0.5)
    r["settle_energy_ratio"] = f.number("run.settle_energy_ratio", r["settle_energy_ratio"], 1e-9, 1.0)
    for k in ("max_fill_s", "max_settle_s", "snapshot_every_s"):
        r[k] = f.number("run." + k, r[k], 1e-3, 1e4)
    r["max_overlap_fraction"] = f.number("run.max_overlap_fraction", r["max_overlap_fraction"], 0.001, 0.5)
    if r["fill"] not in FILLS:
        f.fail("run.fill", "must be %s, got %r" % (or_list(FILLS), r["fill"]))
    r["fill_layer_dmax"] = f.number("run.fill_layer_dmax", r["fill_layer_dmax"], 0.5, 20.0)
    r["fill_layer_clearance_dmax"] = f.number("run.fill_layer_clearance_dmax", r["fill_layer_clearance_dmax"],
                                              0.0, 5.0)
    if r["fill_layer_interval_s"] is not None:
        r["fill_layer_interval_s"] = f.number("run.fill_layer_interval_s", r["fill_layer_interval_s"], 1e-3, 10.0)
    if r["fill_max_overlap_fraction"] is not None:
        r["fill_max_overlap_fraction"] = f.number("run.fill_max_overlap_fraction", r["fill_max_overlap_fraction"],
                                                  0.001, 0.5)
    r["damping_stability_margin"] = f.number("run.damping_stability_margin", r["damping_stability_margin"],
                                             0.05, 1.0)
    r["damping_reference_overlap"] = f.number("run.damping_reference_overlap", r["damping_reference_overlap"],
                                              0.001, 0.5)
    if r["native_damping_model"] not in models.DAMPING:
        f.fail("run.native_damping_model", "must be %s, got %r" % (or_list(models.DAMPING.names),
                                                                   r["native_damping_model"]))
    if r["native_parity"] not in (None, "yade"):
        f.fail("run.native_parity", "must be absent or 'yade', got %r" % r["native_parity"])
    raw["run"] = r
    ms = dict(_MEASURE_DEFAULTS, **raw.get("measure", {}))
    ms["sectors"] = f.integer("measure.sectors", ms["sectors"], 2, 64)
    for key in ("band", "height_band"):
        b = ms[key]
        if (not isinstance(b, list) or len(b) != 2 or not all(isinstance(x, (int, float)) for x in b)
                or not 0.0 <= b[0] < b[1] <= 1.0):
            f.fail("measure." + key, "must be [lo, hi] with 0 <= lo < hi <= 1, got %r" % (b,))
    if ms["convention"] not in angle_mod.CONVENTIONS:
        f.fail("measure.convention", "must be %s (docs/angle_measurement.md), got %r"
               % (or_list(angle_mod.CONVENTIONS), ms["convention"]))
    ms["base_level_dmean"] = f.number("measure.base_level_dmean", ms["base_level_dmean"], 0.0, 20.0, lo_open=True)
    ms["strips"] = f.integer("measure.strips", ms["strips"], 2, 64)
    ms["bin_width_dmean"] = f.number("measure.bin_width_dmean", ms["bin_width_dmean"], 0.2, 5.0)
    raw["measure"] = ms
    raw["rig"] = dict(raw.get("rig", {}))
    raw["_path"] = path
    out = CheckedTest(raw)
    out.cards = rp.load_cards(f, m, card_library(raw), p["size_scale"])
    # the rig's sizes in d_max of these particles (a size in metres is converted here)
    d_max = particle_d_max_m(out)
    out.rig_parameters = rigs.check_parameters(t["kind"], raw["rig"], f, prefix="rig.", d_max_m=d_max)
    out.pairs = rp.test_pairs(f, out.cards, m, inter, lambda role: set_of(m, role))
    # a single material's two pairs by role (what the calibration and the loop read); a blend's by name
    out.interactions = {(e.name if out.cards.is_blend else e.role): (e.entry, e.source) for e in out.pairs}
    return out.seal()


def particle_d_max_m(test):
    """The largest particle diameter of a checked test [m]: its card's largest size (a blend: of every
    component's distribution) times particles.size_scale."""
    cards = test.cards
    if cards.is_blend:
        return max(c.distribution.d_max_m for c in cards.components)
    return test["particles"]["size_scale"] * cards.particle.psd["sizes_m"][-1]


def set_of(materials, pair):
    """The parameter set a test reads for ``pair`` ("particle_particle" or "particle_wall"):
    materials.parameter_set, one name for both or a table per pair."""
    ps = materials["parameter_set"]
    return ps if isinstance(ps, str) else ps[pair]


def _materials_section(f, m, path, card_folders):
    """[materials] checked: names or paths (a path made absolute, relative to the test file), the set,
    the reading (optional: a seed set needs it, a generic one refuses it), the card folders (absolute,
    ``card_folders`` first)."""
    m = dict(m)
    for k in ("particle", "wall"):
        if not isinstance(m.get(k), str) or not m.get(k):
            f.fail("materials." + k, "is required (a string: a card name or a path ending in .toml)")
    ps = m.get("parameter_set")
    if not (isinstance(ps, str) and ps or isinstance(ps, dict) and set(ps) == {"particle_particle", "particle_wall"}
            and all(isinstance(v, str) and v for v in ps.values())):
        f.fail("materials.parameter_set", "is required: a set name, or a table { particle_particle = \"<set>\", "
               "particle_wall = \"<set>\" }; got %r" % (ps,))
    if m.get("dynamic_column_as") is not None and m["dynamic_column_as"] not in _READINGS:
        f.fail("materials.dynamic_column_as",
               "must be %s (the seed's 'Dynamic Friction' column, conflict 1 in docs/seed_data.md), got %r"
               % (or_list(_READINGS), m["dynamic_column_as"]))
    base = os.path.dirname(os.path.abspath(path)) if not path.startswith("<") else os.getcwd()
    folders = m.get("card_folders", [])
    if not isinstance(folders, list) or not all(isinstance(d, str) and d for d in folders):
        f.fail("materials.card_folders", "must be a list of folders (strings), got %r" % (folders,))
    folders = [os.path.abspath(os.fspath(d)) for d in card_folders] + [os.path.join(base, d) for d in folders]
    for i, d in enumerate(folders):
        if not os.path.isdir(d):
            f.fail("materials.card_folders[%d]" % (i - len(card_folders)) if i >= len(card_folders) else "--materials",
                   "%s is not a folder" % d)
    m["card_folders"] = list(dict.fromkeys(os.path.normpath(d) for d in folders))
    for k in ("particle", "wall"):
        if mat_mod.is_card_path(m[k]):
            m[k] = os.path.normpath(os.path.join(base, m[k]))
    return m


def card_library(test):
    """The CardLibrary a (checked) test's cards come from: its materials.card_folders first."""
    return mat_mod.CardLibrary(test.get("materials", {}).get("card_folders", []))


def card_parameters(test, pair):
    """The pair card's parameters of a checked test (``pair``: "particle_particle" or "particle_wall"),
    in its set and (a seed set only) reading."""
    test = checked(test)
    m = test["materials"]
    card = test.cards.particle_particle if pair == "particle_particle" else test.cards.particle_wall
    kind = card.set_kind(set_of(m, pair))
    return card.parameters(set_of(m, pair), m.get("dynamic_column_as") if kind == "seed" else None)


def rayleigh_time_s(radius_m, density_kg_m3, young_modulus_Pa, poisson_ratio):
    """Rayleigh time of the smallest sphere, pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    return float(analytic.rayleigh_time(radius_m, density_kg_m3,
                                        analytic.shear_modulus(young_modulus_Pa, poisson_ratio), poisson_ratio))



def build_test(test, engine=None):
    """Build the staged run of a test (a CheckedTest is taken as it is); returns (staged_spec, context).
    A blend's fill is sampled by mass per component (lab.blend.sample_fill), each sphere with its
    component's material; the scene gets every pair's interaction (CheckedTest.pairs)."""
    test = checked(test)
    path = test["_path"]
    f = Fields(path, TestFileError)
    engine = engine or test["run"]["engine"]
    if engine not in ENGINES:
        raise TestFileError("%s: engine must be one of %s, got %r" % (path, list(ENGINES), engine))
    part, wall = test.cards.particle, test.cards.wall
    pa = test["particles"]
    if test.cards.is_blend:
        comps = list(test.cards.components)
    else:
        comps = [blend_mod.Component(part, 1.0, psd_mod.SizeDistribution(
            [pa["size_scale"] * d for d in part.psd["sizes_m"]], part.psd["passing_fraction"], name=part.name))]
    d_max = particle_d_max_m(test)
    kind = test["test"]["kind"]
    rig = rigs.build(kind, d_max, wall.name, test.rig_parameters)
    # fill mass: the fill region up to the fill height at the poured solid fraction
    fr = rig.fill_region
    if fr["shape"] == "cylinder":
        foot = math.pi * (fr["radius"] * fr["radius"])
    else:
        foot = (fr["hi"][0] - fr["lo"][0]) * (fr["hi"][1] - fr["lo"][1])
    rng = np.random.default_rng(pa["seed"])
    fines = dict(fines=pa["fines"], fines_diameter_m=pa["fines_diameter_m"], min_diameter_m=pa["min_diameter_m"])
    if test.cards.is_blend:
        mass = blend_mod.fill_mass_kg(comps, foot * rig.fill_height_m, pa["fill_solid_fraction"])
        fill = blend_mod.sample_fill(comps, mass, rng, **fines)
        sample, diameters, sphere_materials = fill, fill.diameters_m, fill.materials
        rho = fill.densities_kg_m3
    else:
        mass = psd_mod.fill_mass_kg(foot * rig.fill_height_m, pa["fill_solid_fraction"], part.density_kg_m3)
        fill = None
        sample = psd_mod.sample_diameters(comps[0].distribution, total_mass_kg=mass,
                                          density_kg_m3=part.density_kg_m3, rng=rng, **fines)
        diameters = sample.diameters_m
        sphere_materials = [part.name] * len(diameters)
        rho = part.density_kg_m3
    radii = 0.5 * np.asarray(diameters)
    centres, z_top = random_cloud(radii, dict(fr, z0=0.0) if fr["shape"] == "cylinder" else fr, rng)
    # the walls must hold the poured cloud (about twice the fill height: random addition jams near a
    # solid fraction of 0.3), or spheres land on the rim and ride up with the lifted tube (seen)
    rule = rigs.RIGS[kind].wall_height
    height_now = rig.parameters[rule.height]
    raised_walls = None
    if z_top + d_max > height_now:
        ratio = (z_top + d_max) / rig.fill_height_m
        hi = rigs.RIG_DEFAULTS[kind][rule.ratio][1][1]
        if ratio > hi:
            f.fail("rig." + rule.ratio, "the poured cloud needs walls %.2f x the fill height, above "
                   "the allowed %g: lower the fill height" % (ratio, hi))
        rig = rigs.build(kind, d_max, wall.name, dict(test.rig_parameters, **{rule.ratio: ratio}))
        raised_walls = {"parameter": rule.ratio, "from_m": height_now, "to_m": z_top + d_max,
                        "why": "hold the poured cloud (top %.3f m)" % z_top}
    run = test["run"]
    # each material's smallest sphere: the Rayleigh time of the stiffest-for-its-size one sets dt
    r_min_of = {c.name: float(radii[np.asarray(sphere_materials) == c.name].min()) for c in comps}
    t_r = min(rayleigh_time_s(r_min_of[c.name], c.card.density_kg_m3, c.card.young_modulus_Pa, c.card.poisson_ratio)
              for c in comps)
    # the dashpots' explicit stability (yadeext/timestep.py) can be stricter than the Rayleigh time
    # with a low restitution: dt is the smaller of the two
    damping_model = "yade" if (engine == "yade" or run["native_parity"] == "yade") else run["native_damping_model"]
    r_min = float(radii.min())
    cards_by_name = {c.name: c.card for c in comps}

    def pair_damping(it):
        # the native engine gives an adhesive pair the "exact" dashpot (it refuses "edem" there)
        adhesive = it.get("adhesion", {"model": "none"}).get("model", "none") != "none"
        return "exact" if adhesive and damping_model == "edem" else damping_model

    def pair_limit(e):
        # equal spheres of the smallest radius of either material, each side's material taken as the
        # sphere (the other's E, nu as the partner): the smaller limit, conservative for a mixed pair
        a, b = e.materials
        sides = [(a, b)] if e.role == "particle_wall" else [(a, b), (b, a)]
        return min(timestep.damping_time_step_limit(
            r_min, cards_by_name[x].density_kg_m3, cards_by_name[x].young_modulus_Pa, cards_by_name[x].poisson_ratio,
            e.entry["restitution"], pair_damping(e.entry),
            E2=(wall if e.role == "particle_wall" else cards_by_name[y]).young_modulus_Pa,
            nu2=(wall if e.role == "particle_wall" else cards_by_name[y]).poisson_ratio,
            wall=e.role == "particle_wall", overlap_fraction=run["damping_reference_overlap"]) for x, y in sides)
    dt_damp = {(e.name if test.cards.is_blend else e.role): pair_limit(e) for e in test.pairs}
    dt_rayleigh = run["time_step_safety"] * t_r
    dt_damping = run["damping_stability_margin"] * min(dt_damp.values())
    dt = min(dt_rayleigh, dt_damping)
    time_step = {"dt_s": dt, "rayleigh_time_s": t_r, "dt_rayleigh_s": dt_rayleigh,
                 "dt_damping_s": dt_damping, "damping_limits_s": dt_damp, "damping_model": damping_model,
                 "governed_by": "rayleigh" if dt_rayleigh <= dt_damping else "damping"}
    desc = {"name": test["test"]["name"], "gravity": [0.0, 0.0, -G], "dt": dt,
            "materials": [{"name": c.name, "density": c.density_kg_m3, "young_modulus": c.young_modulus_Pa,
                           "poisson_ratio": c.poisson_ratio} for c in [c.card for c in comps] + [wall]],
            "interactions": [e.entry for e in test.pairs],
            "spheres": {"centers": centres.tolist(), "radii": radii.tolist(), "materials": list(sphere_materials)},
            "walls": rig.walls, "run": {"steps": 1, "record_every": 1}}
    masses = rho * 4.0 / 3.0 * math.pi * (radii * radii * radii)
    d50 = comps[0].distribution.d50_m if fill is None else blend_mod.mass_median_diameter_m(2 * radii, masses)
    ke_threshold = run["settle_energy_ratio"] * float(masses.sum()) * G * d50
    # the pour: a cloud of height h falls for about sqrt(2h/g) before the kinetic criterion can hold
    fill_stage = {"name": "fill", "kinetic_energy_below_J": ke_threshold,
                  "min_duration_s": math.sqrt(2 * z_top / G),
                  "max_duration_s": run["max_fill_s"] + math.sqrt(2 * z_top / G)}
    layers = None
    if run["fill"] == "layers":
        z0 = 0.0 if fr["shape"] == "cylinder" else float(fr["lo"][2])  # the cloud's floor, as random_cloud had it
        h, c = run["fill_layer_dmax"] * d_max, run["fill_layer_clearance_dmax"] * d_max
        layers = fill_layers(centres, z0, h)
        # a released layer falls about its clearance plus half its thickness (0.3 -> ~0.6 solid
        # fraction); the next waits twice that fall time, so the one below has landed
        fall_s = math.sqrt(2 * (h + c) / G)
        interval = run["fill_layer_interval_s"] or 2.0 * fall_s
        release = len(layers) * interval
        fill_stage.update(min_duration_s=release + fall_s, max_duration_s=run["max_fill_s"] + release + fall_s)
        if layers:
            fill_stage["release_layers"] = {"layers": layers, "interval_s": interval, "clearance_m": c}
    if run["fill_max_overlap_fraction"] is not None:
        fill_stage["max_overlap_fraction"] = run["fill_max_overlap_fraction"]
    spec = {"scene": desc, "wall_labels": rig.wall_labels, "snapshot_every_s": run["snapshot_every_s"],
            "max_overlap_fraction": run["max_overlap_fraction"],
            # spillage on the catch floor (below the base, z < 0) does not hold a stage
            "kinetic_energy_z_min": 0.0,
            "stages": [
                # not before the top of the cloud has had time to land
                fill_stage,
                dict(copy.deepcopy(rig.act_stage)),
                {"name": "settle", "kinetic_energy_below_J": ke_threshold,
                 "max_duration_s": run["max_settle_s"]}]}
    context = {"test": test, "engine": engine, "rig": rig, "particle": part, "wall": wall,
               "sample": sample, "radii": radii, "masses": masses, "densities_kg_m3": rho, "dt": dt,
               "rayleigh_time_s": t_r, "time_step": time_step, "blend": fill.report() if fill is not None else None,
               "sphere_materials": list(sphere_materials),
               "kinetic_energy_threshold_J": ke_threshold, "d50_m": d50, "d_max_m": d_max,
               "interaction_sources": {k: v[1] for k, v in test.interactions.items()},
               "cloud_top_m": z_top, "raised_walls": raised_walls,
               "fill_layers": None if layers is None else len(layers) + 1}
    return staged.validate_staged(spec), context


def fill_layers(centres, z0_m, thickness_m):
    """The spheres of a cloud in horizontal layers of ``thickness_m`` above ``z0_m`` by centre height,
    lowest first; the lowest layer is left out (it is free from the start). Empty layers are skipped;
    within a layer the spheres keep their index order."""
    k = np.floor((np.asarray(centres)[:, 2] - z0_m) / thickness_m).astype(np.int64)
    k = np.maximum(k, 0)
    levels = np.unique(k)
    return [np.flatnonzero(k == lv).tolist() for lv in levels[1:]]


def _git_version():
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        rev = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + ("-dirty" if dirty else "") if rev else None
    except (OSError, subprocess.SubprocessError):
        return None


def _atomic_json(path, obj):
    """Strict JSON (NaN -> null, NumPy -> Python) written atomically."""
    write_json_atomic(path, obj, indent=2)


def _write_vtk(out_dir, spec, res, rig):
    from yadeext.core import vtk
    desc = spec["scene"]
    sph = vtk.PvdSeries(os.path.join(out_dir, "spheres.pvd"))
    wal = vtk.PvdSeries(os.path.join(out_dir, "walls.pvd"))
    os.makedirs(os.path.join(out_dir, "vtk"), exist_ok=True)
    radii = np.asarray(res["radii"])
    for k, s in enumerate(res["snapshots"]):
        name = "vtk/spheres_%04d.vtu" % k
        vtk.write_spheres_vtu(os.path.join(out_dir, name), s["positions"], radii)
        sph.add(s["time_s"], name)
        disp = staged.wall_displacements(spec, res["stages"], s["time_s"])
        verts, tris, ids = [], [], []
        off = 0
        for wi, w in enumerate(desc["walls"]):
            if w["type"] == "plane":
                v, t = vtk.plane_quad(w["point"], w["normal"], w["half_size"])
            else:
                v, t = np.asarray(w["vertices"], float), np.asarray(w["triangles"], int)
            verts.append(v + disp[wi])
            tris.append(t + off)
            ids.append(np.full(len(t), wi))
            off += len(v)
        wname = "vtk/walls_%04d.vtp" % k
        vtk.write_walls_vtp(os.path.join(out_dir, wname), np.vstack(verts), np.vstack(tris),
                            cell_data={"wall_id": np.concatenate(ids)})
        wal.add(s["time_s"], wname)
    sph.write()
    wal.write()
    return os.path.join(out_dir, "spheres.pvd"), os.path.join(out_dir, "walls.pvd")


def run_test(test_or_path, engine=None, out_dir=None, threads=None, progress=True, write_vtk=True):
    """Run one repose test; write its outputs into out_dir (if given); return the result dict.

    With ``run.packings`` = N > 1 the test runs N times on packings of particles.seed, seed + 1, ...
    (each into out_dir/packing_<k>/ with its own result.json, VTK and profile) and result.json gives,
    per convention, the mean, SD and SE over the packings (``angles``); the angle is the mean of the
    test's ``measure.convention``."""
    test = checked(test_or_path) if isinstance(test_or_path, dict) else load_test(test_or_path)
    n_pack = test["run"]["packings"]
    if n_pack == 1:
        return _run_packing(test, engine, out_dir, threads, progress, write_vtk)
    t0 = time.perf_counter()
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
        _clear_outputs(out_dir)
    runs = []
    for k in range(n_pack):
        one = copy.deepcopy(dict(test))
        one["run"] = dict(one["run"], packings=1)
        one["particles"] = dict(one["particles"], seed=test["particles"]["seed"] + k)
        if progress:
            import sys
            done = time.perf_counter() - t0
            eta = "" if not k else ", ETA %s" % _duration(done / k * (n_pack - k))
            sys.stderr.write("[%s] packing %d of %d (seed %d)%s\n" % (test["test"]["name"], k + 1, n_pack,
                                                                     one["particles"]["seed"], eta))
        sub_dir = os.path.join(out_dir, "packing_%02d" % k) if out_dir else None
        runs.append(_run_packing(check_test(one, test["_path"]), engine, sub_dir, threads, progress, write_vtk))
    result = _replicate_summary(test, runs, time.perf_counter() - t0)
    if out_dir:
        result["packings_png"] = _plot_packings(result, os.path.join(out_dir, "packings.png"))
        _atomic_json(os.path.join(out_dir, "result.json"), result)
    return result


def _duration(s):
    return "%d min %02d s" % divmod(int(round(s)), 60) if s >= 60 else "%.0f s" % s


def _angles_one(measured, convention):
    """result.json's ``angles`` of one packing: every convention's reading (n = 1: no SD, no SE; the
    sectors of one heap share its packing, so their spread is no standard error of the angle)."""
    out = {}
    for name in angle_mod.CONVENTIONS:
        c = (measured.get("conventions") or {}).get(name) or {}
        a = c.get("angle_deg")
        out[name] = {"mean_deg": a, "sd_deg": None, "se_deg": None, "n": 1 if a is not None else 0,
                     "sector_spread_deg": c.get("spread_deg")}
    return out


def _replicate_summary(test, runs, wall_s):
    """The replicate set's result: the first packing's record for what they share, the statistics over
    the packings for the angles and the bulk density, and one line per packing."""
    conv = test["measure"]["convention"]
    out = {k: v for k, v in runs[0].items() if k not in ("vtk_spheres", "vtk_walls", "profile_png",
                                                          "angle_measurement", "sector_angles_deg")}
    angles = {}
    for name in angle_mod.CONVENTIONS:
        vals = np.array([r["angles"][name]["mean_deg"] for r in runs if r["angles"][name]["mean_deg"] is not None])
        n = len(vals)
        sd = float(vals.std(ddof=1)) if n >= 2 else None
        angles[name] = {"mean_deg": float(vals.mean()) if n else None, "sd_deg": sd,
                        "se_deg": sd / math.sqrt(n) if sd is not None else None, "n": n}
    bulk = [r["bulk_density_kg_m3"] for r in runs]
    spreads = [r["angle_spread_deg"] for r in runs if r["angle_spread_deg"] is not None]
    out.update({
        "status": "ok" if angles[conv]["mean_deg"] is not None else "no_slope",
        "angle_of_repose_deg": angles[conv]["mean_deg"], "angle_sd_deg": angles[conv]["sd_deg"],
        "angle_se_deg": angles[conv]["se_deg"], "convention": conv, "angles": angles, "packings": len(runs),
        # mean over the packings of each heap's own sector-to-sector spread
        "angle_spread_deg": float(np.mean(spreads)) if spreads else None,
        "bulk_density_kg_m3": float(np.mean(bulk)),
        "bulk_density_sd_kg_m3": float(np.std(bulk, ddof=1)),
        "wall_time_s": wall_s, "engine_wall_time_s": float(sum(r["engine_wall_time_s"] for r in runs)),
        "particle_steps_per_s": float(np.mean([r["particle_steps_per_s"] for r in runs])),
        "settled": all(r["settled"] for r in runs),
        "packing_results": [{"seed": r["parameters"]["particles"]["seed"], "status": r["status"],
                             "angle_of_repose_deg": r["angle_of_repose_deg"],
                             "angles_deg": {k: v["mean_deg"] for k, v in r["angles"].items()},
                             "side_angles_deg": (r.get("angle_measurement") or {}).get("side_angles_deg"),
                             "bulk_density_kg_m3": r["bulk_density_kg_m3"], "particle_count": r["particle_count"],
                             "folder": "packing_%02d" % k} for k, r in enumerate(runs)]})
    return out


def _plot_packings(result, path):
    """Each convention's angle per packing, with the mean and +- 1 SE: packings.png."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4))
    for j, name in enumerate(angle_mod.CONVENTIONS):
        ys = [p["angles_deg"][name] for p in result["packing_results"] if p["angles_deg"][name] is not None]
        ax.plot([j] * len(ys), ys, "o", alpha=0.6)
        a = result["angles"][name]
        if a["mean_deg"] is not None:
            se = a["se_deg"] or 0.0
            ax.errorbar([j + 0.15], [a["mean_deg"]], yerr=[se], fmt="s", color="k", capsize=4)
    ax.set_xticks(range(len(angle_mod.CONVENTIONS)), angle_mod.CONVENTIONS)
    ax.set_ylabel("angle of repose [deg]")
    ax.set_title("%s: %d packings (black: mean +- 1 SE); reported: %s" % (
        result["test"], result["packings"], result["convention"]))
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _run_packing(test, engine, out_dir, threads, progress, write_vtk):
    """One packing of a test (run_test with run.packings = 1)."""
    spec, ctx = build_test(test, engine)
    engine = ctx["engine"]
    run = dict(test["run"])  # the test is not changed: a thread count given here goes into this run only
    if threads is not None:
        run["threads"] = Fields("run_test", arguments=True).integer("threads", threads, 1, 1024)
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
        _clear_outputs(out_dir)
    git = _git_version()  # before the run: edits during a long run are not attributed to it
    n = len(ctx["radii"])
    if progress:
        import sys
        ts = ctx["time_step"]
        sys.stderr.write("[%s] %s on %s: %d spheres (fines: %s), dt = %.3e s (%.2f x Rayleigh time; set by "
                         "the %s limit), rig %s\n"
                         % (test["test"]["name"], test["test"]["kind"], engine, n,
                            getattr(ctx["sample"], "policy", ""), ctx["dt"], ctx["dt"] / ts["rayleigh_time_s"],
                            "dashpot" if ts["governed_by"] == "damping" else "Rayleigh", ctx["rig"].kind))
    t0 = time.perf_counter()
    try:
        if engine == "native":
            # "edem" is the runner's default (None): then adhesive pairs get "exact", which the
            # engine requires with adhesion; an explicit other model applies to every pair
            dm = run["native_damping_model"]
            res = staged.run_staged_native(spec, parity=run["native_parity"],
                                           damping_model=None if (run["native_parity"] or dm == "edem") else dm,
                                           threads=run["threads"], progress=progress)
        else:
            res = staged.run_staged_yade(spec, threads=run["threads"], progress=progress)
    except Exception as e:
        # a failed run leaves a result.json that says so (never a stale one from an earlier run)
        if out_dir:
            _atomic_json(os.path.join(out_dir, "result.json"), {
                "test": test["test"]["name"], "kind": test["test"]["kind"], "engine": engine,
                "status": "failed", "error": "%s: %s" % (type(e).__name__, e),
                "angle_of_repose_deg": None, "particle_count": n, "wall_time_s": time.perf_counter() - t0,
                "code_version": {"yadeext": __version__, "git": git}, "test_file": test["_path"]})
        raise
    wall_s = time.perf_counter() - t0
    radii = np.asarray(res["radii"])
    final = np.asarray(res["final"]["positions"])
    rig = ctx["rig"]
    d_mean = float(np.mean(2 * radii))
    try:
        measured, results = measure_angle(rig, final, radii, test["measure"], d_mean)
    except ValueError as e:
        # no slope to measure (e.g. the heap flowed flat): reported, never replaced by a number
        measured, results = {"angle_deg": None, "spread_deg": None, "error": str(e)}, []
    conv = test["measure"]["convention"]
    angles = _angles_one(measured, conv)
    if angles[conv]["mean_deg"] is None and not measured.get("error"):
        measured["error"] = "the %s reading had fewer than 2 usable sectors" % conv
    # bulk density of the fill at the end of stage 1
    fill_snap = [s for s in res["snapshots"] if s["stage"] == "fill"][-1]
    fill_pos = np.asarray(fill_snap["positions"])
    top = _fill_top(fill_pos, radii, rig)
    br = rig.bulk_region
    if br["shape"] == "cylinder":
        region = angle_mod.cylinder_region(br["axis_xy"], br["radius"], (br["z0"], top))
    else:
        region = angle_mod.box_region(br["lo"], [br["hi"][0], br["hi"][1], top])
    bulk = angle_mod.bulk_density_kg_m3(fill_pos, radii, ctx["densities_kg_m3"], region)
    on_rig = int(np.sum(final[:, 2] > rig.measure.get("base_z", 0.0) - 0.5 * radii.min()))
    result = {
        "test": test["test"]["name"], "kind": test["test"]["kind"], "engine": engine,
        "status": "ok" if angles[conv]["mean_deg"] is not None else "no_slope",
        "angle_of_repose_deg": angles[conv]["mean_deg"], "angle_spread_deg": angles[conv]["sector_spread_deg"],
        "angle_sd_deg": None, "angle_se_deg": None, "convention": conv, "angles": angles, "packings": 1,
        "sector_angles_deg": measured.get("sector_angles_deg"),
        "angle_fit_residual_m": measured.get("fit_residual_m"),
        "angle_measurement": measured, "measurement_error": measured.get("error"),
        "bulk_density_kg_m3": float(bulk), "fill_height_measured_m": float(top),
        "particle_count": n, "particles_left_on_rig": on_rig,
        # a blend: target and realised mass fraction and sphere count per component (lab.blend)
        "blend": ctx["blend"],
        "total_particle_mass_kg": float(ctx["masses"].sum()),
        "simulated_time_s": float(res["stages"][-1]["t_end_s"]), "steps": int(res["steps"]),
        "dt_s": float(res["dt"]), "rayleigh_time_s": ctx["rayleigh_time_s"], "time_step": ctx["time_step"],
        "wall_time_s": wall_s, "engine_wall_time_s": float(res["wall_time_s"]),
        "particle_steps_per_s": float(res["particle_steps_per_s"]), "threads": run["threads"],
        "stages": res["stages"],
        "settled": all(s["converged"] is not False for s in res["stages"]),
        "parameters": {
            "particle_material": _card_dict(ctx["particle"]), "wall_material": _card_dict(ctx["wall"]),
            "interactions": spec["scene"]["interactions"],
            "interaction_sources": ctx["interaction_sources"],
            "rig": rig.parameters, "rig_walls_raised": ctx["raised_walls"], "cloud_top_m": ctx["cloud_top_m"],
            "particles": test["particles"], "psd_sample": _report(ctx["sample"]),
            "run": run, "measure": test["measure"],
            "kinetic_energy_threshold_J": ctx["kinetic_energy_threshold_J"],
            "native_damping_model": res.get("damping_model")},
        "code_version": {"yadeext": __version__, "git": git,
                         "engine": res.get("version") or res.get("yade_version"),
                         "python": platform.python_version()},
        "test_file": test["_path"],
    }
    if out_dir:
        if write_vtk:
            result["vtk_spheres"], result["vtk_walls"] = _write_vtk(out_dir, spec, res, rig)
        if results:
            png = os.path.join(out_dir, "heap_profile.png")
            title = "%s (%s): %.1f° ± %.1f° (central flank)" % (test["test"]["name"], engine,
                                                                measured["angle_deg"], measured["spread_deg"])
            if len(results) == 1:
                angle_mod.plot_profile(results[0][2], png, title=title)
            else:
                # the rig's profiles: heap_profile.png is the first, the others carry their suffix
                base, ext = os.path.splitext(png)
                for suffix, note, res_k in results:
                    # each side's own reading in its title (the two-side mean is in result.json)
                    side = "%s (%s): %.1f° ± %.1f° (central flank)%s" % (
                        test["test"]["name"], engine, res_k.angle_deg, res_k.spread_deg, note)
                    angle_mod.plot_profile(res_k, base + suffix + ext, title=side)
            result["profile_png"] = png
        _atomic_json(os.path.join(out_dir, "result.json"), result)
    return result


def _clear_outputs(out_dir):
    """Remove a previous run's outputs from out_dir, so nothing stale is left beside the new ones."""
    import shutil
    profiles = [n for n in os.listdir(out_dir) if n.startswith("heap_profile") and n.endswith(".png")]
    for name in ["result.json", "spheres.pvd", "walls.pvd"] + profiles:
        try:
            os.remove(os.path.join(out_dir, name))
        except FileNotFoundError:
            pass
    vtk_dir = os.path.join(out_dir, "vtk")
    if os.path.isdir(vtk_dir):
        shutil.rmtree(vtk_dir)


def _fill_top(pos, radii, rig):
    """Height of the fill's free surface: the median of the highest sphere tops in columns."""
    z = pos[:, 2] + radii
    inside = pos[:, 2] > 0
    if not np.any(inside):
        return 0.0
    zs = np.sort(z[inside])
    k = max(1, int(0.02 * zs.size))
    # the top 2 % of sphere tops: the surface of a settled, nearly flat fill
    return float(np.median(zs[-k:]))


def _card_dict(card):
    out = {k: getattr(card, k, None) for k in ("name", "label", "density_kg_m3", "young_modulus_Pa",
                                                "poisson_ratio")} | {
        "path": os.path.relpath(card.path) if getattr(card, "path", None) else None}
    if getattr(card, "kind", None) == "blend":
        out["components"] = [{"material": m, "mass_fraction": w} for m, w in card.components]
    return out


def _report(sample):
    rep = getattr(sample, "report", None)
    return rep() if callable(rep) else None
