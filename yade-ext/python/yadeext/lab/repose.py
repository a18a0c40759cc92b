"""The three repose tests (cylinder lift, box, drained) from a test file, on either engine.

    from yadeext import repose
    result = repose.run_test("studies/repose/cylinder_lift_hematite_friable.toml",
                             engine="native", out_dir="out/cyl")

A test file (TOML, see docs/repose_tests.md) names the particle and wall materials (cards in
materials/), the seed's parameter set and the reading of its ambiguous "Dynamic Friction"
column, per-pair overrides, the fill, the rig (overrides of rigs.RIG_DEFAULTS) and the run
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
"""
import copy
import json
import math
import os
import platform
import subprocess
import time
import tomllib

import numpy as np

from yadeext.core import analytic
from yadeext.lab import angle as angle_mod
from yadeext.lab import materials as mat_mod
from yadeext.lab import psd as psd_mod
from yadeext.lab import rigs
from yadeext.description import scene_description as sd
from yadeext.lab import staged
from yadeext.core import timestep
from yadeext._version import __version__
from yadeext.lab.packing import random_cloud

__all__ = ["TestFileError", "load_test", "build_test", "run_test", "measure_angle", "ENGINES",
           "rayleigh_time_s"]

ENGINES = ("native", "yade")
G = 9.81


class TestFileError(ValueError):
    """A repose-test file is malformed; the message names the file, the field and the range."""


_SECTIONS = {
    "test": {"name", "kind", "description"},
    "materials": {"particle", "wall", "parameter_set", "dynamic_column_as"},
    "interaction": {"particle_particle", "particle_wall"},
    "particles": {"fines", "fines_diameter_m", "min_diameter_m", "seed", "fill_solid_fraction",
                  "size_scale"},
    "rig": None,  # checked by rigs.rig_parameters
    "run": {"engine", "threads", "time_step_safety", "native_damping_model", "settle_energy_ratio",
            "max_fill_s", "max_settle_s", "snapshot_every_s", "native_parity", "max_overlap_fraction",
            "damping_stability_margin", "damping_reference_overlap"},
    "measure": {"sectors", "strips", "band", "bin_width_dmean"},
}
_INTERACTION_KEYS = {"restitution", "friction_static", "friction_dynamic", "rolling_model",
                     "rolling_friction", "rolling_damping", "rolling_stiffness", "adhesion"}
_RUN_DEFAULTS = {"engine": "native", "threads": 1, "time_step_safety": 0.2,
                 "native_damping_model": "edem", "settle_energy_ratio": 1e-4, "max_fill_s": 4.0,
                 "max_settle_s": 6.0, "snapshot_every_s": 0.5, "native_parity": None,
                 # the fill cloud falls up to ~0.6 m and spillage onto the catch floor, i.e. impacts
                 # at 3-4 m/s: with the seed's 0.24 GPa a sphere squeezed between the plate and a
                 # falling one overlaps ~17 % of r; the settled heap stays far below 1 %
                 # (docs/repose_tests.md, "Overlap guard")
                 "max_overlap_fraction": 0.3,
                 # dt <= margin x the dashpots' stable step at an overlap of 5 % of r_min
                 # (yadeext/timestep.py); the margin covers several contacts on one sphere
                 "damping_stability_margin": 0.7, "damping_reference_overlap": 0.05}
_PARTICLE_DEFAULTS = {"fines": "cutoff", "fines_diameter_m": None, "min_diameter_m": None,
                      "seed": 1, "fill_solid_fraction": 0.58, "size_scale": 1.0}
_MEASURE_DEFAULTS = {"sectors": 8, "strips": 4, "band": [0.25, 0.75], "bin_width_dmean": 1.0}


def _fail(path, field, msg, error=None):
    raise (error or TestFileError)("%s: field %r: %s" % (path, field, msg))


def _num(path, field, v, lo, hi, integer=False, error=None):
    """A number (or integer) in [lo, hi], else ``error`` (default TestFileError) naming file and field."""
    ok = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
    if integer:
        ok = ok and float(v).is_integer()
    if not ok or not lo <= v <= hi:
        _fail(path, field, "must be %s in [%g, %g], got %r" % ("an integer" if integer else "a number",
                                                              lo, hi, v), error)
    return int(v) if integer else float(v)


def _read_toml(path, what="test file", error=None):
    """A TOML file as a dict; a missing or malformed file raises ``error`` (default TestFileError)
    naming the file."""
    error = error or TestFileError
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise error("%s: no such %s" % (path, what)) from None
    except tomllib.TOMLDecodeError as e:
        raise error("%s: not valid TOML: %s" % (path, e)) from None


def load_test(path):
    """Read and check a test file; return a dict with every default filled in."""
    path = os.fspath(path)
    return check_test(_read_toml(path), path)


def check_test(raw, path="<test>"):
    raw = copy.deepcopy(raw)
    path = raw.pop("_path", path)
    for sec in raw:
        if sec not in _SECTIONS:
            _fail(path, sec, "unknown section (allowed: %s)" % sorted(_SECTIONS))
        if not isinstance(raw[sec], dict):
            _fail(path, sec, "must be a table")
        allowed = _SECTIONS[sec]
        if allowed is not None:
            for k in raw[sec]:
                if k not in allowed:
                    _fail(path, "%s.%s" % (sec, k), "unknown key (allowed: %s)" % sorted(allowed))
    t = raw.get("test", {})
    for k in ("name", "kind"):
        if not isinstance(t.get(k), str) or not t.get(k):
            _fail(path, "test." + k, "is required (a string)")
    if t["kind"] not in rigs.RIG_KINDS:
        _fail(path, "test.kind", "must be one of %s, got %r" % (list(rigs.RIG_KINDS), t["kind"]))
    m = raw.get("materials", {})
    for k in ("particle", "wall", "parameter_set", "dynamic_column_as"):
        if not isinstance(m.get(k), str) or not m.get(k):
            _fail(path, "materials." + k, "is required (a string)")
    if m["dynamic_column_as"] not in ("dynamic_friction", "rolling_resistance"):
        _fail(path, "materials.dynamic_column_as",
              "must be 'dynamic_friction' or 'rolling_resistance' (the seed's 'Dynamic Friction' "
              "column, conflict 1 in docs/seed_data.md), got %r" % m["dynamic_column_as"])
    inter = raw.get("interaction", {})
    for pair in ("particle_particle", "particle_wall"):
        sub = inter.get(pair, {})
        if not isinstance(sub, dict):
            _fail(path, "interaction." + pair, "must be a table")
        for k in sub:
            if k not in _INTERACTION_KEYS:
                _fail(path, "interaction.%s.%s" % (pair, k),
                      "unknown key (allowed: %s)" % sorted(_INTERACTION_KEYS))
        inter[pair] = dict(sub)
    raw["interaction"] = inter
    p = dict(_PARTICLE_DEFAULTS, **raw.get("particles", {}))
    p["seed"] = _num(path, "particles.seed", p["seed"], 0, 2 ** 32 - 1, integer=True)
    p["fill_solid_fraction"] = _num(path, "particles.fill_solid_fraction", p["fill_solid_fraction"],
                                    0.3, 0.74)
    # every size of the card's distribution times this factor (a size condition of a calibration:
    # the rig, given in d_max, scales with it)
    p["size_scale"] = _num(path, "particles.size_scale", p["size_scale"], 0.01, 100.0)
    for k in ("fines_diameter_m", "min_diameter_m"):
        if p[k] is not None:
            p[k] = _num(path, "particles." + k, p[k], 1e-6, 10.0)
    raw["particles"] = p
    r = dict(_RUN_DEFAULTS, **raw.get("run", {}))
    if r["engine"] not in ENGINES:
        _fail(path, "run.engine", "must be one of %s, got %r" % (list(ENGINES), r["engine"]))
    r["threads"] = _num(path, "run.threads", r["threads"], 1, 1024, integer=True)
    r["time_step_safety"] = _num(path, "run.time_step_safety", r["time_step_safety"], 0.01, 0.5)
    r["settle_energy_ratio"] = _num(path, "run.settle_energy_ratio", r["settle_energy_ratio"], 1e-9, 1.0)
    for k in ("max_fill_s", "max_settle_s", "snapshot_every_s"):
        r[k] = _num(path, "run." + k, r[k], 1e-3, 1e4)
    r["max_overlap_fraction"] = _num(path, "run.max_overlap_fraction", r["max_overlap_fraction"],
                                     0.001, 0.5)
    r["damping_stability_margin"] = _num(path, "run.damping_stability_margin",
                                         r["damping_stability_margin"], 0.05, 1.0)
    r["damping_reference_overlap"] = _num(path, "run.damping_reference_overlap",
                                          r["damping_reference_overlap"], 0.001, 0.5)
    if r["native_damping_model"] not in ("edem", "yade", "exact"):
        _fail(path, "run.native_damping_model", "must be 'edem', 'yade' or 'exact', got %r"
              % r["native_damping_model"])
    if r["native_parity"] not in (None, "yade"):
        _fail(path, "run.native_parity", "must be absent or 'yade', got %r" % r["native_parity"])
    raw["run"] = r
    ms = dict(_MEASURE_DEFAULTS, **raw.get("measure", {}))
    ms["sectors"] = _num(path, "measure.sectors", ms["sectors"], 2, 64, integer=True)
    b = ms["band"]
    if (not isinstance(b, list) or len(b) != 2 or not all(isinstance(x, (int, float)) for x in b)
            or not 0.0 <= b[0] < b[1] <= 1.0):
        _fail(path, "measure.band", "must be [lo, hi] with 0 <= lo < hi <= 1, got %r" % (b,))
    ms["strips"] = _num(path, "measure.strips", ms["strips"], 2, 64, integer=True)
    ms["bin_width_dmean"] = _num(path, "measure.bin_width_dmean", ms["bin_width_dmean"], 0.2, 5.0)
    raw["measure"] = ms
    raw["rig"] = dict(raw.get("rig", {}))
    raw["_path"] = path
    return raw


def rayleigh_time_s(radius_m, density_kg_m3, young_modulus_Pa, poisson_ratio):
    """Rayleigh time of the smallest sphere, pi r sqrt(rho/G) / (0.1631 nu + 0.8766)."""
    return float(analytic.rayleigh_time(radius_m, density_kg_m3,
                                        analytic.shear_modulus(young_modulus_Pa, poisson_ratio), poisson_ratio))


def _interaction(path, pair_card, set_name, reading, overrides, a, b, where):
    try:
        prm = pair_card.parameters(set_name, reading)
    except ValueError as e:
        raise TestFileError("%s: %s: %s" % (path, where, e)) from None
    it = {"materials": [a, b], "restitution": prm["restitution"],
          "friction_static": prm["friction_static"], "friction_dynamic": prm["friction_dynamic"],
          "rolling_model": "none", "rolling_friction": 0.0}
    source = {"card": os.path.relpath(pair_card.path) if getattr(pair_card, "path", None) else None,
              "set": set_name, "reading": reading, "seed_values": {
                  k: prm.get(k) for k in ("friction_static", "friction_dynamic", "rolling_friction",
                                          "restitution", "adhesive_distance_m")},
              "conflicts": list(prm.get("conflicts", [])), "overridden": sorted(overrides)}
    if prm.get("rolling_friction") is not None:
        it["rolling_friction"] = prm["rolling_friction"]
    for k, v in overrides.items():
        it[k] = v
    if it["rolling_friction"] and it["rolling_model"] == "none":
        raise TestFileError(
            "%s: interaction.%s: the reading %r gives rolling_friction %r but no rolling_model; set "
            "interaction.%s.rolling_model ('A', 'C' or 'yade')" % (path, where, reading,
                                                                  it["rolling_friction"], where))
    if it.get("adhesion", {"model": "none"}).get("model", "none") != "none":
        source["adhesion_note"] = (
            "adhesion ON as set in the test file: %r (the seed gives no adhesion model, force fraction or "
            "surface energy, docs/seed_data.md conflict 7)" % (it["adhesion"],))
    elif prm.get("adhesive_distance_m"):
        source["adhesion_note"] = (
            "the seed gives an adhesive distance (%g m) but no adhesion model, force fraction or "
            "surface energy (docs/seed_data.md conflict 7): adhesion is OFF in this test"
            % prm["adhesive_distance_m"])
    return it, source


def build_test(test, engine=None):
    """Build the staged run of a checked test dict; returns (staged_spec, context)."""
    path = test["_path"]
    engine = engine or test["run"]["engine"]
    if engine not in ENGINES:
        raise TestFileError("%s: engine must be one of %s, got %r" % (path, list(ENGINES), engine))
    m = test["materials"]
    try:
        part = mat_mod.load_material(m["particle"])
        wall = mat_mod.load_material(m["wall"])
        pp_card = mat_mod.load_pair(m["particle"], m["particle"])
        pw_card = mat_mod.load_pair(m["particle"], m["wall"])
    except ValueError as e:
        raise TestFileError("%s: materials: %s" % (path, e)) from None
    for card, field in ((part, "materials.particle"), (wall, "materials.wall")):
        if not getattr(card, "simulatable", True) or card.density_kg_m3 is None:
            _fail(path, field, "material %r cannot be simulated (its card lacks density/E/nu)" % card.name)
    if part.psd is None:
        _fail(path, "materials.particle", "material %r has no size distribution" % part.name)
    pp, pp_src = _interaction(path, pp_card, m["parameter_set"], m["dynamic_column_as"],
                              test["interaction"]["particle_particle"], part.name, part.name,
                              "particle_particle")
    pw, pw_src = _interaction(path, pw_card, m["parameter_set"], m["dynamic_column_as"],
                              test["interaction"]["particle_wall"], part.name, wall.name,
                              "particle_wall")
    # the two interactions as the engines will see them: checked now, so a bad override names the
    # file and the pair (scene_description's ranges and model names)
    for it, where in ((pp, "particle_particle"), (pw, "particle_wall")):
        probe = {"gravity": [0.0, 0.0, -G], "dt": 1.0,
                 "materials": [{"name": c.name, "density": c.density_kg_m3, "young_modulus": c.young_modulus_Pa,
                                "poisson_ratio": c.poisson_ratio} for c in (part, wall)],
                 "interactions": [it],
                 "spheres": {"centers": [[0.0, 0.0, 1.0]], "radii": [1e-3], "materials": [part.name]},
                 "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                            "material": wall.name, "half_size": 1.0}],
                 "run": {"steps": 1, "record_every": 1}}
        # the probe holds one sphere and one wall, so only the pair under test is needed: give the
        # other pair a neutral stand-in
        other = [part.name, part.name] if where == "particle_wall" else [part.name, wall.name]
        probe["interactions"].append({"materials": other, "restitution": 0.5, "friction_static": 0.5})
        try:
            sd.validate(probe)
        except ValueError as e:
            msg = str(e).replace("field 'interactions[0]", "field 'interaction.%s" % where)
            raise TestFileError("%s: %s" % (path, msg)) from None
    pa = test["particles"]
    dist = psd_mod.SizeDistribution([pa["size_scale"] * d for d in part.psd["sizes_m"]],
                                    part.psd["passing_fraction"], name=part.name)
    d_max = dist.d_max_m
    try:
        rig = rigs.build_rig(test["test"]["kind"], d_max, wall.name, test["rig"],
                             where="%s: rig" % path)
    except ValueError as e:
        raise TestFileError(str(e)) from None
    # fill mass: the fill region up to the fill height at the poured solid fraction
    fr = rig.fill_region
    if fr["shape"] == "cylinder":
        foot = math.pi * fr["radius"] ** 2
    else:
        foot = (fr["hi"][0] - fr["lo"][0]) * (fr["hi"][1] - fr["lo"][1])
    mass = psd_mod.fill_mass_kg(foot * rig.fill_height_m, pa["fill_solid_fraction"], part.density_kg_m3)
    rng = np.random.default_rng(pa["seed"])
    sample = psd_mod.sample_diameters(dist, total_mass_kg=mass, density_kg_m3=part.density_kg_m3,
                                      rng=rng, fines=pa["fines"], fines_diameter_m=pa["fines_diameter_m"],
                                      min_diameter_m=pa["min_diameter_m"])
    radii = 0.5 * np.asarray(sample.diameters_m)
    centres, z_top = random_cloud(radii, dict(fr, z0=0.0) if fr["shape"] == "cylinder" else fr, rng)
    # the walls must hold the poured cloud (about twice the fill height: random addition jams near a
    # solid fraction of 0.3), or spheres land on the rim and ride up with the lifted tube (seen)
    height_key = "tube_height_ratio" if rig.kind == "cylinder_lift" else "box_height_ratio"
    height_now = rig.parameters["tube_height_m" if rig.kind == "cylinder_lift" else "box_height_m"]
    raised_walls = None
    if z_top + d_max > height_now:
        ratio = (z_top + d_max) / rig.fill_height_m
        hi = rigs.RIG_DEFAULTS[rig.kind][height_key][1][1]
        if ratio > hi:
            _fail(path, "rig." + height_key, "the poured cloud needs walls %.2f x the fill height, above "
                  "the allowed %g: lower the fill height" % (ratio, hi))
        try:
            rig = rigs.build_rig(test["test"]["kind"], d_max, wall.name, dict(test["rig"], **{height_key: ratio}),
                                 where="%s: rig" % path)
        except ValueError as e:
            raise TestFileError(str(e)) from None
        raised_walls = {"parameter": height_key, "from_m": height_now, "to_m": z_top + d_max,
                        "why": "hold the poured cloud (top %.3f m)" % z_top}
    run = test["run"]
    t_r = rayleigh_time_s(float(radii.min()), part.density_kg_m3, part.young_modulus_Pa, part.poisson_ratio)
    # the dashpots' explicit stability (yadeext/timestep.py) can be stricter than the Rayleigh time
    # with a low restitution: dt is the smaller of the two
    damping_model = "yade" if (engine == "yade" or run["native_parity"] == "yade") else run["native_damping_model"]
    r_min = float(radii.min())

    def pair_damping(it):
        # the native engine gives an adhesive pair the "exact" dashpot (it refuses "edem" there)
        adhesive = it.get("adhesion", {"model": "none"}).get("model", "none") != "none"
        return "exact" if adhesive and damping_model == "edem" else damping_model
    dt_damp = {
        "particle_particle": timestep.damping_time_step_limit(
            r_min, part.density_kg_m3, part.young_modulus_Pa, part.poisson_ratio, pp["restitution"],
            pair_damping(pp), overlap_fraction=run["damping_reference_overlap"]),
        "particle_wall": timestep.damping_time_step_limit(
            r_min, part.density_kg_m3, part.young_modulus_Pa, part.poisson_ratio, pw["restitution"],
            pair_damping(pw), E2=wall.young_modulus_Pa, nu2=wall.poisson_ratio, wall=True,
            overlap_fraction=run["damping_reference_overlap"])}
    dt_rayleigh = run["time_step_safety"] * t_r
    dt_damping = run["damping_stability_margin"] * min(dt_damp.values())
    dt = min(dt_rayleigh, dt_damping)
    time_step = {"dt_s": dt, "rayleigh_time_s": t_r, "dt_rayleigh_s": dt_rayleigh,
                 "dt_damping_s": dt_damping, "damping_limits_s": dt_damp, "damping_model": damping_model,
                 "governed_by": "rayleigh" if dt_rayleigh <= dt_damping else "damping"}
    desc = {"name": test["test"]["name"], "gravity": [0.0, 0.0, -G], "dt": dt,
            "materials": [{"name": c.name, "density": c.density_kg_m3, "young_modulus": c.young_modulus_Pa,
                           "poisson_ratio": c.poisson_ratio} for c in (part, wall)],
            "interactions": [pp, pw],
            "spheres": {"centers": centres.tolist(), "radii": radii.tolist(),
                        "materials": [part.name] * len(radii)},
            "walls": rig.walls, "run": {"steps": 1, "record_every": 1}}
    masses = part.density_kg_m3 * 4.0 / 3.0 * math.pi * radii ** 3
    d50 = dist.d50_m
    ke_threshold = run["settle_energy_ratio"] * float(masses.sum()) * G * d50
    # the pour: a cloud of height h falls for about sqrt(2h/g) before the kinetic criterion can hold
    spec = {"scene": desc, "wall_labels": rig.wall_labels, "snapshot_every_s": run["snapshot_every_s"],
            "max_overlap_fraction": run["max_overlap_fraction"],
            # spillage on the catch floor (below the base, z < 0) does not hold a stage
            "kinetic_energy_z_min": 0.0,
            "stages": [
                # not before the top of the cloud has had time to land
                {"name": "fill", "kinetic_energy_below_J": ke_threshold,
                 "min_duration_s": math.sqrt(2 * z_top / G),
                 "max_duration_s": run["max_fill_s"] + math.sqrt(2 * z_top / G)},
                dict(copy.deepcopy(rig.act_stage)),
                {"name": "settle", "kinetic_energy_below_J": ke_threshold,
                 "max_duration_s": run["max_settle_s"]}]}
    context = {"test": test, "engine": engine, "rig": rig, "particle": part, "wall": wall,
               "sample": sample, "radii": radii, "masses": masses, "dt": dt, "rayleigh_time_s": t_r,
               "time_step": time_step,
               "kinetic_energy_threshold_J": ke_threshold, "d50_m": d50, "d_max_m": d_max,
               "interaction_sources": {"particle_particle": pp_src, "particle_wall": pw_src},
               "cloud_top_m": z_top, "raised_walls": raised_walls}
    return staged.validate_staged(spec), context


def measure_angle(rig, centres, radii, measure, d_mean_m):
    """Angle of the slope the rig left, with the settings of the test's [measure] section."""
    ms = rig.measure
    bin_w = measure["bin_width_dmean"] * d_mean_m
    band = tuple(measure["band"])
    if ms["kind"] == "cone":
        res = angle_mod.measure_cone(centres, radii, axis_xy=tuple(ms["axis_xy"]), base_z=ms["base_z"],
                                     sectors=measure["sectors"], band=band, bin_width_m=bin_w,
                                     r_max_m=ms["r_max_m"])
        return res.to_dict(), [res]
    if ms["kind"] == "wedge":
        res = angle_mod.measure_wedge(centres, radii, origin=ms["origin"], direction=ms["direction"],
                                      width_axis=ms["width_axis"], base_z=ms["base_z"], band=band,
                                      bin_width_m=bin_w, strips=measure["strips"],
                                      x_range_m=tuple(ms["x_range_m"]), rising=True,
                                      width_range_m=(0.0, ms["width_m"]))
        return res.to_dict(), [res]
    # trough: two wedges rising away from the slot edges
    xa, xb = ms["slot_x_m"]
    L = ms["length_m"]
    strips = measure["strips"]
    sides, errors = {}, {}
    try:
        sides["left"] = angle_mod.measure_wedge(centres, radii, origin=[xa, 0.0, 0.0], direction=[-1.0, 0.0, 0.0],
                                   width_axis=[0.0, 1.0, 0.0], base_z=ms["base_z"], band=band,
                                   bin_width_m=bin_w, strips=strips, x_range_m=(0.0, xa), rising=True,
                                   width_range_m=(0.0, ms["width_m"]))
    except ValueError as e:
        errors["left"] = str(e)
    try:
        sides["right"] = angle_mod.measure_wedge(centres, radii, origin=[xb, 0.0, 0.0], direction=[1.0, 0.0, 0.0],
                                    width_axis=[0.0, 1.0, 0.0], base_z=ms["base_z"], band=band,
                                    bin_width_m=bin_w, strips=strips, x_range_m=(0.0, L - xb),
                                    rising=True, width_range_m=(0.0, ms["width_m"]))
    except ValueError as e:
        errors["right"] = str(e)
    if not sides:
        raise ValueError("neither side of the slot could be measured: left: %s; right: %s"
                         % (errors["left"], errors["right"]))
    # each side's mean is one reading; the angle is their mean, the spread the std over all strips
    # of both sides (a left/right difference shows in side_angles_deg)
    sec = [a for res in sides.values() for a in res.sector_angles_deg]
    out = {"angle_deg": float(np.mean([r.angle_deg for r in sides.values()])),
           "spread_deg": float(np.std(sec, ddof=1)),
           "sector_angles_deg": [float(a) for a in sec],
           "side_angles_deg": {k: float(r.angle_deg) for k, r in sides.items()},
           "sides_used": sorted(sides), "side_errors": errors,
           "sides": {k: r.to_dict() for k, r in sides.items()},
           "fit_residual_m": float(math.sqrt(np.mean([r.fit_residual_m ** 2 for r in sides.values()])))}
    return out, [sides[k] for k in ("left", "right") if k in sides]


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
    """Strict JSON (NaN -> null, NumPy -> Python) written atomically (vtk's unique temp + rename)."""
    from yadeext.core.vtk import _write_text_atomic
    _write_text_atomic(path, json.dumps(angle_mod._plain(obj), indent=2, allow_nan=False))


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
    """Run one repose test; write its outputs into out_dir (if given); return the result dict."""
    test = load_test(test_or_path) if not isinstance(test_or_path, dict) else check_test(test_or_path)
    if threads is not None:
        test["run"]["threads"] = int(threads)
    spec, ctx = build_test(test, engine)
    engine = ctx["engine"]
    run = test["run"]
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
    # bulk density of the fill at the end of stage 1
    fill_snap = [s for s in res["snapshots"] if s["stage"] == "fill"][-1]
    fill_pos = np.asarray(fill_snap["positions"])
    top = _fill_top(fill_pos, radii, rig)
    br = rig.bulk_region
    if br["shape"] == "cylinder":
        region = angle_mod.cylinder_region(br["axis_xy"], br["radius"], (br["z0"], top))
    else:
        region = angle_mod.box_region(br["lo"], [br["hi"][0], br["hi"][1], top])
    bulk = angle_mod.bulk_density_kg_m3(fill_pos, radii, ctx["particle"].density_kg_m3, region)
    on_rig = int(np.sum(final[:, 2] > rig.measure.get("base_z", 0.0) - 0.5 * radii.min()))
    result = {
        "test": test["test"]["name"], "kind": test["test"]["kind"], "engine": engine,
        "status": "ok" if measured["angle_deg"] is not None else "no_slope",
        "angle_of_repose_deg": measured["angle_deg"], "angle_spread_deg": measured["spread_deg"],
        "sector_angles_deg": measured.get("sector_angles_deg"),
        "angle_fit_residual_m": measured.get("fit_residual_m"),
        "angle_measurement": measured, "measurement_error": measured.get("error"),
        "bulk_density_kg_m3": float(bulk), "fill_height_measured_m": float(top),
        "particle_count": n, "particles_left_on_rig": on_rig,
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
            title = "%s (%s): %.1f° ± %.1f°" % (test["test"]["name"], engine, measured["angle_deg"],
                                                measured["spread_deg"])
            if len(results) == 1:
                angle_mod.plot_profile(results[0], png, title=title)
            else:
                _plot_trough(results, png, title)
            result["profile_png"] = png
        _atomic_json(os.path.join(out_dir, "result.json"), result)
    return result


def _clear_outputs(out_dir):
    """Remove a previous run's outputs from out_dir, so nothing stale is left beside the new ones."""
    import shutil
    for name in ("result.json", "spheres.pvd", "walls.pvd", "heap_profile.png", "heap_profile_right.png"):
        try:
            os.remove(os.path.join(out_dir, name))
        except FileNotFoundError:
            pass
    vtk_dir = os.path.join(out_dir, "vtk")
    if os.path.isdir(vtk_dir):
        shutil.rmtree(vtk_dir)


def _plot_trough(results, png, title):
    # one PNG per side next to the main one, then the main one is the left side's with both titles
    base, ext = os.path.splitext(png)
    angle_mod.plot_profile(results[1], base + "_right" + ext, title=title + " (right of slot)")
    angle_mod.plot_profile(results[0], png, title=title + " (left of slot)")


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
    return {k: getattr(card, k, None) for k in ("name", "label", "density_kg_m3", "young_modulus_Pa",
                                                 "poisson_ratio")} | {
        "path": os.path.relpath(card.path) if getattr(card, "path", None) else None}


def _report(sample):
    rep = getattr(sample, "report", None)
    return rep() if callable(rep) else None
