"""One's own cards: generic pair-card sets, --materials DIR, cards by path, rig sizes in metres.

Every card here is written by the test (a toy ore "my_ore" with its own numbers and sources); the one
DEM run is a reduced cylinder lift of a few seconds. docs/materials.md and docs/repose_tests.md
describe the formats tested here."""
import copy
import json
import os
import re
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from yadeext import calibration, materials as M, repose, rigs
from yadeext.calibration import driver
from yadeext.calibration.executor import run_key
from yadeext.cli import main

ROOT = Path(__file__).resolve().parents[2]
MAIN_TEST = ROOT / "studies" / "repose" / "cylinder_lift_hematite_friable.toml"
MAIN_STUDY = ROOT / "studies" / "calibration" / "hematite_friable" / "study.toml"
D_MAX = 0.0325

MY_ORE = '''
name = "my_ore"
kind = "material"
label = "A toy ore (test card)"

[density_kg_m3]
value = 3000.0
source = "test: pycnometer, lab sheet 12"

[young_modulus_Pa]
value = 0.3e9
source = "test: DEM input, softened"

[poisson_ratio]
value = 0.25
source = "test"

[psd]
sizes_mm = [25.0, 30.0, 32.5]
passing_percent = [0.0, 60.0, 100.0]
source = "test: sieve analysis"
size_meaning = "sieve aperture"

[missing]
chemistry = "not assayed"
'''

ORE_ORE = '''
name = "my_ore__my_ore"
materials = ["my_ore", "my_ore"]
label = "my ore on itself"

[sets.lab]
label = "shear-box and drop tests, 2026"
friction_static = { value = 0.6, source = "shear box, peak" }
friction_dynamic = { value = 0.5, source = "shear box, residual" }
rolling_model = { value = "C", source = "EDEM type C, as the reference model used" }
rolling_friction = { value = 0.3, source = "inclined plane, lump rolling" }
rolling_damping = { value = 0.3, source = "EPSD default of the reference model" }
restitution = { value = 0.4, source = "drop test, rebound height" }
'''

ORE_STEEL = '''
name = "my_ore__steel"
materials = ["my_ore", "steel"]
label = "my ore on steel"

[sets.lab]
label = "wall tests, 2026"
friction_static = { value = 0.45, source = "tilting steel plate" }
friction_dynamic = { value = 0.4, source = "tilting steel plate, sliding" }
rolling_model = { value = "C", source = "as particle-particle" }
rolling_friction = { value = 0.2, source = "inclined steel plate" }
rolling_damping = { value = 0.3, source = "as particle-particle" }
restitution = { value = 0.3, source = "drop test on steel" }

[sets.lab.adhesion]
model = { value = "dmt", source = "moist fines film: DMT as the reference model" }
surface_energy = { value = 0.02, source = "pull-off test, gamma per surface" }
'''


def _cards(folder, **extra):
    """my_ore's material card and its two pair cards in folder (and folder/pairs)."""
    folder = Path(folder)
    (folder / "pairs").mkdir(parents=True, exist_ok=True)
    (folder / "my_ore.toml").write_text(MY_ORE)
    (folder / "pairs" / "my_ore__my_ore.toml").write_text(extra.get("ore_ore", ORE_ORE))
    (folder / "pairs" / "my_ore__steel.toml").write_text(extra.get("ore_steel", ORE_STEEL))
    return folder


def _test_text(particle="my_ore", set_name="lab", extra_materials="", rig="inner_diameter_dmax = 4.0"):
    return textwrap.dedent('''
    [test]
    name = "own_ore"
    kind = "cylinder_lift"
    [materials]
    particle = "%s"
    wall = "steel"
    parameter_set = "%s"
    %s
    [rig]
    %s
    lift_speed_m_s = 0.3
    [run]
    max_fill_s = 0.5
    max_settle_s = 0.5
    snapshot_every_s = 0.5
    ''') % (particle, set_name, extra_materials, rig)


# ------------------------------------------------------------------ generic pair cards

def test_a_generic_pair_card_gives_its_values_with_sources(tmp_path):
    d = _cards(tmp_path / "cards")
    lib = M.CardLibrary([d])
    pw = lib.pair("steel", "my_ore")
    assert pw.set_kind("lab") == "generic"
    p = pw.parameters("lab")
    assert (p["friction_static"], p["friction_dynamic"], p["rolling_model"], p["rolling_friction"],
            p["restitution"]) == (0.45, 0.4, "C", 0.2, 0.3)
    assert p["adhesion"] == {"model": "dmt", "surface_energy": 0.02} and p["reading"] is None
    assert p["sources"]["adhesion.surface_energy"] == "pull-off test, gamma per surface"
    assert p["sources"]["rolling_model"] == "as particle-particle"
    assert p["interaction"]["rolling_damping"] == 0.3
    pp = lib.pair("my_ore", "my_ore").parameters("lab")
    assert pp["sources"]["rolling_model"].startswith("EDEM type C")
    assert pp["adhesion"] == {"model": "none"} and pp["adhesive_distance_m"] is None
    # a reading of the seed's column does not apply to a generic set
    with pytest.raises(M.MaterialCardError, match=r"my_ore__steel.toml: field 'sets.lab': dynamic_column_as = "
                                                  r"'rolling_resistance' does not apply"):
        pw.parameters("lab", "rolling_resistance")


BAD_GENERIC = [
    ("mu_d above mu_s", "friction_dynamic = { value = 0.4", "friction_dynamic = { value = 0.5",
     "sets.lab.friction_dynamic.value", r"exceeds friction_static 0.45; allowed \[0, friction_static\]"),
    ("mu_s above 10", "friction_static = { value = 0.45", "friction_static = { value = 12.0",
     "sets.lab.friction_static.value", r"must be in \[0, 10\]"),
    ("restitution 0", "restitution = { value = 0.3", "restitution = { value = 0.0",
     "sets.lab.restitution.value", r"must be in \(0, 1\]"),
    ("unknown rolling model", 'rolling_model = { value = "C"', 'rolling_model = { value = "B"',
     "sets.lab.rolling_model.value", r"allowed: \['none', 'A', 'C', 'yade'\]"),
    ("a rolling parameter the model does not read", 'rolling_model = { value = "C"', 'rolling_model = { value = "A"',
     "sets.lab.rolling_damping", "belongs to rolling_model 'C'"),
    ("the model's parameter missing", 'rolling_friction = { value = 0.2, source = "inclined steel plate" }\n', "",
     "sets.lab.rolling_friction", "required key missing: rolling_model 'C' reads it"),
    ("negative rolling damping", "rolling_damping = { value = 0.3", "rolling_damping = { value = -0.3",
     "sets.lab.rolling_damping", r"\[0, inf\)"),
    ("no source", 'restitution = { value = 0.3, source = "drop test on steel" }', "restitution = { value = 0.3 }",
     "sets.lab.restitution.source", "required key missing"),
    ("a value as a string", "friction_static = { value = 0.45", 'friction_static = { value = "0.45"',
     "sets.lab.friction_static.value", r"finite real number in \[0, 10\]"),
    ("negative surface energy", "surface_energy = { value = 0.02", "surface_energy = { value = -0.02",
     "sets.lab.adhesion.surface_energy", r"\(0, inf\) J/m\^2"),
    ("a key the adhesion model lacks", 'surface_energy = { value = 0.02, source = "pull-off test, gamma per surface" }',
     'surface_energy = { value = 0.02, source = "x" }\nforce_fraction = { value = 0.1, source = "x" }',
     "sets.lab.adhesion", r"unknown key\(s\) \['force_fraction'\]"),
    ("unknown adhesion model", 'model = { value = "dmt"', 'model = { value = "glue"',
     "sets.lab.adhesion.model", "must be one of"),
    ("a typo in a set", "restitution = {", "restitutoin = {", "sets.lab.restitutoin", "unknown key"),
    ("a bare value without its source", 'rolling_model = { value = "C", source = "as particle-particle" }',
     'rolling_model = "C"', "sets.lab.rolling_model", r"must be a table \{ value = \.\.\., source"),
]


@pytest.mark.parametrize("case", BAD_GENERIC, ids=[c[0] for c in BAD_GENERIC])
def test_bad_generic_sets_name_file_field_and_range(tmp_path, case):
    _, old, new, field, msg = case
    assert old in ORE_STEEL, old
    d = _cards(tmp_path / "cards", ore_steel=ORE_STEEL.replace(old, new, 1))
    with pytest.raises(M.MaterialCardError) as ei:
        M.CardLibrary([d]).pair("my_ore", "steel")
    text = str(ei.value)
    assert str(d / "pairs" / "my_ore__steel.toml") in text, text
    assert f"field '{field}'" in text, text
    assert re.search(msg, text), text


def test_a_test_with_a_generic_set_needs_no_reading_and_refuses_one(tmp_path):
    d = _cards(tmp_path / "cards")
    path = tmp_path / "t.toml"
    path.write_text(_test_text())
    t = repose.load_test(path, card_folders=[d])
    pp, pp_src = t.interactions["particle_particle"]
    pw, _ = t.interactions["particle_wall"]
    assert (pp["friction_static"], pp["friction_dynamic"], pp["rolling_model"], pp["rolling_friction"],
            pp["rolling_damping"], pp["restitution"]) == (0.6, 0.5, "C", 0.3, 0.3, 0.4)
    assert pw["adhesion"] == {"model": "dmt", "surface_energy": 0.02}
    assert pp_src["set_kind"] == "generic" and pp_src["reading"] is None
    assert pp_src["card_sources"]["restitution"] == "drop test, rebound height"
    # the scene description holds the card's values (the interaction is built)
    spec, ctx = repose.build_test(t)
    assert spec["scene"]["interactions"][0]["friction_static"] == 0.6
    assert spec["scene"]["interactions"][1]["adhesion"]["model"] == "dmt"
    # a reading given for generic sets is an error naming the field
    path.write_text(_test_text(extra_materials='dynamic_column_as = "rolling_resistance"'))
    with pytest.raises(repose.TestFileError, match=r"t.toml: field 'materials.dynamic_column_as': = "
                                                   r"'rolling_resistance' does not apply: the sets 'lab' of .*my_ore__my_ore.toml and 'lab' of "
                                                   r".*my_ore__steel.toml are generic"):
        repose.load_test(path, card_folders=[d])
    # a test override of the rolling model drops the card's parameters of its model
    path.write_text(_test_text() + '[interaction.particle_particle]\nrolling_model = "A"\n')
    pp, src = repose.load_test(path, card_folders=[d]).interactions["particle_particle"]
    assert pp["rolling_model"] == "A" and pp["rolling_friction"] == 0.3 and "rolling_damping" not in pp
    assert src["overridden"] == ["rolling_model"]


def test_a_seed_set_still_needs_its_reading(tmp_path):
    text = MAIN_TEST.read_text().replace('dynamic_column_as = "rolling_resistance"', "")
    path = tmp_path / "t.toml"
    path.write_text(text)
    with pytest.raises(repose.TestFileError, match=r"field 'materials.dynamic_column_as': is required: set 'table5' "
                                                   r"of .*hematite_friable__hematite_friable.toml has the seed's"):
        repose.load_test(path)


# ------------------------------------------------------------------ where cards are found

def test_materials_dir_comes_before_the_built_in_card_of_the_same_name(tmp_path):
    mine = tmp_path / "mine"
    (mine / "pairs").mkdir(parents=True)
    src = (ROOT / "materials" / "pairs" / "hematite_friable__steel.toml").read_text()
    (mine / "pairs" / "hematite_friable__steel.toml").write_text(
        src.replace("friction_static = { value = 0.56", "friction_static = { value = 0.40", 1))
    built_in = repose.load_test(MAIN_TEST)
    t = repose.load_test(MAIN_TEST, card_folders=[mine])
    assert built_in.interactions["particle_wall"][0]["friction_static"] == 0.56
    assert t.interactions["particle_wall"][0]["friction_static"] == 0.40
    assert t.cards.particle_wall.path == mine / "pairs" / "hematite_friable__steel.toml"
    # every other card still comes from the built-in folder
    assert t.cards.particle.path == ROOT / "materials" / "hematite_friable.toml"
    # the folder travels in the test dict: a copy checked again (as a worker does) finds the same card
    again = repose.check_test(copy.deepcopy(dict(t)), t["_path"])
    assert again.interactions["particle_wall"][0]["friction_static"] == 0.40
    assert t["materials"]["card_folders"] == [str(mine)]
    # the run key follows the card's bytes: another card, another key; the same bytes elsewhere, the same key
    assert run_key(t) != run_key(built_in)
    same = tmp_path / "same"
    shutil.copytree(mine, same)
    assert run_key(repose.load_test(MAIN_TEST, card_folders=[same])) == run_key(t)
    # a folder that does not exist is an error
    with pytest.raises(repose.TestFileError, match=r"field '--materials': .*nowhere is not a folder"):
        repose.load_test(MAIN_TEST, card_folders=[tmp_path / "nowhere"])


def test_the_study_passes_materials_dirs_to_every_test(tmp_path):
    mine = tmp_path / "mine"
    (mine / "pairs").mkdir(parents=True)
    src = (ROOT / "materials" / "pairs" / "hematite_friable__steel.toml").read_text()
    (mine / "pairs" / "hematite_friable__steel.toml").write_text(
        src.replace("friction_static = { value = 0.56", "friction_static = { value = 0.41", 1))
    study = calibration.load_study(MAIN_STUDY, card_folders=[mine])
    for name, t in study["tests"].items():
        assert t["test"]["materials"]["card_folders"] == [str(mine)], name
        # a run's test dict (what goes to a Dask worker) carries the folder and finds the card
        run = calibration.build_run(study, study["model"], name, {}, {})
        assert repose.check_test(run, run["_path"]).cards.particle_wall.path.parent == mine / "pairs"


def test_a_card_by_path_is_relative_to_the_test_file(tmp_path, monkeypatch):
    tdir = tmp_path / "project"
    _cards(tdir / "cards")
    (tdir / "own.toml").write_text(_test_text(particle="./cards/my_ore.toml"))
    monkeypatch.chdir(tmp_path)               # elsewhere: the path is the test file's, not the caller's
    t = repose.load_test(tdir / "own.toml")
    assert t.cards.particle.path == tdir / "cards" / "my_ore.toml"
    # the pair cards are found in the card's own pairs/ folder; the wall card is the built-in steel
    assert t.cards.particle_wall.path == tdir / "cards" / "pairs" / "my_ore__steel.toml"
    assert t.cards.wall.path == ROOT / "materials" / "steel.toml"
    assert t["materials"]["particle"] == str(tdir / "cards" / "my_ore.toml")
    # the key names the card by its file name and hashes its bytes: a moved project keys alike
    moved = tmp_path / "moved"
    shutil.copytree(tdir, moved)
    assert run_key(repose.load_test(moved / "own.toml")) == run_key(t)
    (tdir / "own.toml").write_text(_test_text(particle="./cards/other.toml"))
    with pytest.raises(repose.TestFileError, match=r"other.toml: no such material card file"):
        repose.load_test(tdir / "own.toml")


def test_cli_run_with_materials_dir_runs_a_generic_card(tmp_path, capsys):
    d = _cards(tmp_path / "cards")
    path = tmp_path / "t.toml"
    path.write_text(_test_text())
    out = tmp_path / "out"
    rc = main(["run", str(path), "--materials", str(d), "--out", str(out), "--quiet", "--no-vtk"])
    res = json.loads((out / "result.json").read_text())
    assert rc in (0, 5), capsys.readouterr().err      # 5: ran, but no slope to measure
    assert res["status"] in ("ok", "no_slope") and res["particle_count"] > 10
    inter = res["parameters"]["interactions"]
    assert inter[0]["materials"] == ["my_ore", "my_ore"] and inter[0]["friction_dynamic"] == 0.5
    assert res["parameters"]["particle_material"]["path"].endswith("my_ore.toml")
    # without the folder the card is not found: exit 2, one line naming the folders searched
    rc = main(["run", str(path), "--out", str(tmp_path / "out2"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "t.toml: field 'materials.particle': no material card 'my_ore' in" in err


# ------------------------------------------------------------------ rig sizes in metres

CASES_M = [(kind, m_name, d_name) for kind in rigs.RIGS for m_name, d_name in rigs.metre_alternatives(kind).items()]


@pytest.mark.parametrize("kind,m_name,d_name", CASES_M, ids=["%s.%s" % c[:2] for c in CASES_M])
def test_a_size_in_metres_gives_the_rig_of_the_same_size_in_d_max(kind, m_name, d_name):
    default, (lo, hi), _ = rigs.RIG_DEFAULTS[kind][d_name]
    dmax = min(hi, default + 1.0)
    a = rigs.build_rig(kind, D_MAX, "steel", {d_name: dmax})
    b = rigs.build_rig(kind, D_MAX, "steel", {m_name: dmax * D_MAX})
    assert b.parameters[d_name] == pytest.approx(dmax, rel=1e-12)
    assert b.parameters[m_name] == pytest.approx(dmax * D_MAX, rel=1e-12)
    assert a.parameters[m_name] == pytest.approx(b.parameters[m_name], rel=1e-12)
    assert b.parameters["sizes_given_in"][d_name] == "m" and a.parameters["sizes_given_in"][d_name] == "dmax"
    assert len(a.walls) == len(b.walls)
    for wa, wb in zip(a.walls, b.walls):
        for key in ("vertices", "point", "half_size"):
            if key in wa:
                assert np.allclose(wb[key], wa[key], rtol=1e-9, atol=1e-15), (key, wa[key], wb[key])
    assert a.act_stage["duration_s"] == pytest.approx(b.act_stage["duration_s"], rel=1e-12)
    # both: an error naming both fields
    with pytest.raises(ValueError, match=r"t.toml: rig: field '%s': and %s are both given" % (m_name, d_name)):
        rigs.build_rig(kind, D_MAX, "steel", {m_name: 0.1, d_name: dmax}, where="t.toml: rig")
    # out of range in metres: the range in d_max and in metres
    with pytest.raises(ValueError, match=r"field '%s': = %g m is .* d_max \(d_max = 0.0325 m\); allowed \[%g, %g\] d_max"
                                         % (m_name, 0.5 * lo * D_MAX, lo, hi)):
        rigs.build_rig(kind, D_MAX, "steel", {m_name: 0.5 * lo * D_MAX})


def test_a_test_file_in_metres_records_both(tmp_path):
    d = _cards(tmp_path / "cards")
    path = tmp_path / "t.toml"
    # my_ore's d_max is 32.5 mm: 0.13 m is 4 d_max
    path.write_text(_test_text(rig="inner_diameter_m = 0.13"))
    t = repose.load_test(path, card_folders=[d])
    assert t.rig_parameters["inner_diameter_dmax"] == pytest.approx(4.0)
    spec, ctx = repose.build_test(t)
    p = ctx["rig"].parameters
    assert p["inner_diameter_m"] == pytest.approx(0.13) and p["d_max_m"] == pytest.approx(D_MAX)
    assert p["lift_clearance_m"] == pytest.approx(2.0 * D_MAX)
    assert p["sizes_given_in"] == {"inner_diameter_dmax": "m", "lift_clearance_dmax": "default"}
    path.write_text(_test_text(rig="inner_diameter_m = 0.13\ninner_diameter_dmax = 4.0"))
    with pytest.raises(repose.TestFileError, match=r"field 'rig.inner_diameter_m': and rig.inner_diameter_dmax "
                                                   r"are both given"):
        repose.load_test(path, card_folders=[d])
    # a size scale shrinks d_max, not a rig given in metres
    path.write_text(_test_text(rig="inner_diameter_m = 0.26") + "[particles]\nsize_scale = 0.5\n")
    assert repose.load_test(path, card_folders=[d]).rig_parameters["inner_diameter_dmax"] == pytest.approx(16.0)


def test_calibration_json_keys_for_the_rig_overrides():
    study = calibration.load_study(MAIN_STUDY)
    ov = driver.rig_overrides(study)
    assert ov["cylinder_lift"] == {"rig": {"inner_diameter_dmax": 6.0}}
    assert ov["drained"] == {"rig": {"length_dmax": 16.0, "width_dmax": 3.0}}
    used = driver.rigs_used(study)
    assert used["cylinder_lift"]["sizes"]["inner_diameter"] == {"m": pytest.approx(6 * D_MAX), "dmax": 6.0,
                                                                "given_in": "dmax"}
    quick = driver.rig_overrides(calibration.load_study(MAIN_STUDY, quick=True))
    assert quick["cylinder_lift"]["rig"] != ov["cylinder_lift"]["rig"]      # [quick] shrinks it further


def test_card_folders_in_the_test_file_are_relative_to_it(tmp_path, monkeypatch):
    tdir = tmp_path / "project"
    _cards(tdir / "my_cards")
    (tdir / "own.toml").write_text(_test_text(extra_materials='card_folders = ["my_cards"]'))
    monkeypatch.chdir(tmp_path)
    t = repose.load_test(tdir / "own.toml")
    assert t.cards.particle.path == tdir / "my_cards" / "my_ore.toml"
    assert t["materials"]["card_folders"] == [str(tdir / "my_cards")]
    # --materials comes first
    other = _cards(tmp_path / "other", ore_ore=ORE_ORE.replace("value = 0.6,", "value = 0.7,", 1))
    t = repose.load_test(tdir / "own.toml", card_folders=[other])
    assert t.interactions["particle_particle"][0]["friction_static"] == 0.7
    assert t["materials"]["card_folders"] == [str(other), str(tdir / "my_cards")]
    (tdir / "own.toml").write_text(_test_text(extra_materials='card_folders = ["missing"]'))
    with pytest.raises(repose.TestFileError, match=r"field 'materials.card_folders\[0\]': .*missing is not a folder"):
        repose.load_test(tdir / "own.toml")


def test_one_set_per_pair_mixes_a_seed_set_and_ones_own(tmp_path):
    # the seed's hematite-hematite set with a wall card of one's own (e.g. another liner)
    mine = tmp_path / "mine"
    (mine / "pairs").mkdir(parents=True)
    (mine / "pairs" / "hematite_friable__steel.toml").write_text(
        ORE_STEEL.replace("my_ore__steel", "hematite_friable__steel").replace('"my_ore", "steel"', '"hematite_friable", "steel"'))
    text = MAIN_TEST.read_text().replace('parameter_set = "table5"',
                                         'parameter_set = { particle_particle = "table5", particle_wall = "lab" }')
    text = text.replace('[interaction.particle_wall]\nrolling_model = "C"\nrolling_damping = 0.3\n', "")
    path = tmp_path / "t.toml"
    path.write_text(text)
    t = repose.load_test(path, card_folders=[mine])
    pp, pp_src = t.interactions["particle_particle"]
    pw, pw_src = t.interactions["particle_wall"]
    assert (pp_src["set"], pp_src["set_kind"], pp_src["reading"]) == ("table5", "seed", "rolling_resistance")
    assert (pw_src["set"], pw_src["set_kind"], pw_src["reading"]) == ("lab", "generic", None)
    assert pp["rolling_friction"] == 0.98 and pw["friction_static"] == 0.45
    assert repose.card_parameters(t, "particle_wall")["adhesion"]["model"] == "dmt"
    path.write_text(text.replace('particle_wall = "lab" }', 'wall = "lab" }'))
    with pytest.raises(repose.TestFileError, match=r"field 'materials.parameter_set': is required: a set name, or a table"):
        repose.load_test(path, card_folders=[mine])


def test_card_folders_in_a_study_override_are_relative_to_the_study(tmp_path):
    sdir = tmp_path / "study"
    _cards(sdir / "cards")
    (sdir / "data.csv").write_text("id,material,test,quantity,value,uncertainty,min,max,source\n"
                                   "r1,my_ore,cylinder_lift,angle_of_repose_deg,35.0,1.0,,,lab sheet 3\n")
    test_file = tmp_path / "tests" / "t.toml"        # elsewhere: the overrides are the study's
    test_file.parent.mkdir()
    test_file.write_text(MAIN_TEST.read_text().replace('dynamic_column_as = "rolling_resistance"\n', ""))
    (sdir / "study.toml").write_text(textwrap.dedent('''
    [study]
    name = "own"
    data = "data.csv"
    [tests.cylinder_lift]
    file = "../tests/t.toml"
    overrides = { materials = { particle = "./cards/my_ore.toml", parameter_set = "lab", card_folders = ["cards"] } }
    [parameters.friction]
    range = [0.3, 0.9]
    sets = ["interaction.particle_particle.friction_static", "interaction.particle_particle.friction_dynamic"]
    '''))
    t = calibration.load_study(sdir / "study.toml")["tests"]["cylinder_lift"]["test"]
    assert t.cards.particle.path == sdir / "cards" / "my_ore.toml"
    assert t["materials"]["card_folders"] == [str(sdir / "cards")]
    assert t.interactions["particle_particle"][0]["friction_static"] == 0.6


@pytest.mark.parametrize("file_rig,study_rig,quick_rig", [
    ("inner_diameter_m = 0.13", "inner_diameter_dmax = 6.0", "inner_diameter_m = 0.1625"),
    ("inner_diameter_dmax = 4.0", "inner_diameter_m = 0.195", "inner_diameter_dmax = 5.0")])
def test_a_study_override_replaces_a_size_given_in_the_other_unit(tmp_path, file_rig, study_rig, quick_rig):
    """A test file in metres reduced by a study in d_max (the shipped studies' way), or the other way
    round, and a [quick] override in the other unit again: the override replaces the size (merged as
    they are, the file's and the study's would be 'both given'), and the report's overrides table shows
    the file's own value under its own field. Giving one size twice in one table is still refused."""
    from yadeext.calibration import report
    from yadeext.calibration.study import override_rows
    d = _cards(tmp_path / "cards")
    (tmp_path / "t.toml").write_text(_test_text(rig=file_rig))
    (tmp_path / "data.csv").write_text("id,material,test,quantity,value,uncertainty,min,max,source\n"
                                       "r1,my_ore,cylinder_lift,angle_of_repose_deg,35.0,1.0,,,lab sheet 3\n")
    body = textwrap.dedent('''
    [study]
    name = "own"
    data = "data.csv"
    [tests.cylinder_lift]
    file = "t.toml"
    overrides = { rig = { %s } }
    [parameters.friction]
    range = [0.3, 0.6]
    sets = ["interaction.particle_particle.friction_static", "interaction.particle_particle.friction_dynamic"]
    [quick.tests.cylinder_lift]
    overrides = { rig = { %s } }
    ''') % (study_rig, quick_rig)
    (tmp_path / "study.toml").write_text(body)
    (file_name, file_value), (study_name, study_value), (quick_name, quick_value) = [
        (s.split(" = ")[0], float(s.split(" = ")[1])) for s in (file_rig, study_rig, quick_rig)]

    def dmax(name, value):
        return value / D_MAX if name.endswith("_m") else value

    for quick, name, value in ((False, study_name, study_value), (True, quick_name, quick_value)):
        st = calibration.load_study(tmp_path / "study.toml", quick=quick, card_folders=[d])
        t = st["tests"]["cylinder_lift"]["test"]
        assert t.rig_parameters["inner_diameter_dmax"] == pytest.approx(dmax(name, value), rel=1e-12)
        assert t.rig_parameters["sizes_given_in"]["inner_diameter_dmax"] == ("m" if name.endswith("_m") else "dmax")
        (row,) = [o for o in override_rows(st)["cylinder_lift"] if o["path"] == "rig." + name]
        assert row["value"] == value and row["in_file"] and row["file_value"] == file_value
        assert row["file_path"] == "rig." + file_name
        table = "\n".join(report.overrides_table({"tests": {"cylinder_lift": {"overrides": [row]}}}))
        own = "" if file_name == name else " (as `rig.%s`)" % file_name
        assert "| cylinder_lift | `rig.%s` | %g | %g%s |" % (name, value, file_value, own) in table
    # one size twice in the study's own override: refused, naming both fields
    (tmp_path / "study.toml").write_text(body.replace(study_rig, "inner_diameter_m = 0.195, inner_diameter_dmax = 6.0"))
    with pytest.raises(calibration.StudyFileError, match=r"field 'rig.inner_diameter_m': and rig.inner_diameter_dmax "
                                                         r"are both given"):
        calibration.load_study(tmp_path / "study.toml", card_folders=[d])
