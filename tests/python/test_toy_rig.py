"""docs/adding_a_rig.md, done once: the toy rig "square_lift" (tests/python/toy_rig: one module and its
parameter file) becomes a rig by one entry in the rig table, with no other edit: a test file names
it, is checked against its parameter file, builds, runs on the native engine and is measured by the
rig's own function; its parameter file is in the run key."""
import importlib.util
import json
import os

import pytest

from yadeext.calibration import executor
from yadeext.lab import repose, rigs

from test_repose import MINIMAL

HERE = os.path.dirname(os.path.abspath(__file__))
TOY = os.path.join(HERE, "toy_rig")

# test_repose's reduced cylinder lift with the rig changed to the toy's
TEST = MINIMAL.replace('kind = "cylinder_lift"', 'kind = "square_lift"').replace("inner_diameter_dmax", "inner_width_dmax")


@pytest.fixture
def square_lift(monkeypatch):
    """The one table entry: the toy module's builder and measuring function, its parameter file and
    the parameter that holds the poured cloud."""
    spec = importlib.util.spec_from_file_location("square_lift", os.path.join(TOY, "square_lift.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setitem(rigs.RIGS, "square_lift", rigs.RigKind(
        "square_lift", mod.build, mod.measure, os.path.join(TOY, "square_lift.toml"),
        rigs.WallHeight("tube_height_ratio", "tube_height_m")))
    return mod


def _write(tmp_path, text):
    p = tmp_path / "t.toml"
    p.write_text(text)
    return str(p)


def test_the_toy_rig_is_a_rig_by_one_table_entry(square_lift):
    assert "square_lift" in rigs.RIG_KINDS and "inner_width_dmax" in rigs.RIG_DEFAULTS["square_lift"]
    rig = rigs.build_rig("square_lift", 0.03, "steel", {"inner_width_dmax": 6.0})
    assert rig.wall_labels == ["base_plate", "tube", "catch_floor"]
    assert rig.parameters["inner_width_m"] == pytest.approx(0.18)
    with pytest.raises(ValueError, match="inner_width_dmax"):   # the range comes from its file
        rigs.build_rig("square_lift", 0.03, "steel", {"inner_width_dmax": 1.0})


def test_a_test_file_of_the_toy_rig_is_checked_built_run_and_measured(square_lift, tmp_path):
    bad = _write(tmp_path, TEST.replace("inner_width_dmax = 5.0", "inner_width_dmax = 500.0"))
    with pytest.raises(repose.TestFileError, match=r"t.toml: field 'rig.inner_width_dmax'"):
        repose.load_test(bad)
    test = repose.load_test(_write(tmp_path, TEST))
    spec, ctx = repose.build_test(test)
    assert ctx["rig"].kind == "square_lift" and len(spec["scene"]["walls"]) == 3
    # the wall-height rule of its entry: the tube holds the poured cloud
    tube = spec["scene"]["walls"][1]
    assert max(v[2] for v in tube["vertices"]) >= ctx["cloud_top_m"]
    out = tmp_path / "out"
    res = repose.run_test(test, out_dir=str(out), progress=False, write_vtk=False)
    assert res["kind"] == "square_lift" and res["status"] in ("ok", "no_slope")
    if res["status"] == "ok":   # measured by the rig's own function (a cone around the tube's axis)
        assert 5.0 < res["angle_of_repose_deg"] < 85.0
        assert (out / "heap_profile.png").exists()
    saved = json.loads((out / "result.json").read_text())
    assert saved["parameters"]["rig"]["inner_width_m"] == pytest.approx(5.0 * ctx["d_max_m"])


def test_the_toy_rigs_parameter_file_is_in_its_run_key(square_lift, tmp_path, monkeypatch):
    """The run cache keys a run on the bytes of its rig's parameter file: editing the file makes a new key."""
    toml = tmp_path / "square_lift.toml"
    toml.write_text(open(os.path.join(TOY, "square_lift.toml")).read())
    monkeypatch.setitem(rigs.RIGS, "square_lift", rigs.RigKind(
        "square_lift", square_lift.build, square_lift.measure, str(toml),
        rigs.WallHeight("tube_height_ratio", "tube_height_m")))
    test = repose.load_test(_write(tmp_path, TEST))
    key = executor.run_key(test)
    toml.write_text(toml.read_text().replace('doc = "lift speed"', 'doc = "lift speed, m/s"'))
    assert executor.run_key(test) != key
