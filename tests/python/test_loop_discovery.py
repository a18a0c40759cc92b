"""The loop on DEM beds whose effects lie outside the catalog's own forms and names
(studies/loop_discovery/DESIGN.md fixes each bed, its truth and its bar before it was run).

* saturating_c1 -- cohesion through a logistic law of a neutral column c1, a random column c2;
* lot_rolling   -- a categorical neutral column whose levels differ in rolling resistance;
* confounder    -- the real column w and a decoy t_amb correlated with it at 0.6;
* yade_dmt      -- data made by YADE with DMT adhesion (not in the catalog), neutral column q;
* control       -- random labels on every column;
* two_test      -- cohesion visible only as a split between the cylinder lift and the drained box.

Each full loop is opt-in (``long``: 20-60 min each on 2 cores, a screen of ~24 runs per case and
three re-calibrations); the results measured are in docs/loop.md.  The default test re-runs one
packing of the first row of every native bed and requires the committed value bit for bit, so a
code change that changes the results fails until the data are regenerated
(``studies/loop_discovery/make_data.py data``).
"""
import json
import os

import pytest

from yadeext import calibration, loop

from study_scripts import load_script, read_rows, screen_rank

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.join(ROOT, "studies", "loop_discovery")
DATA = os.path.join(HERE, "data")


def _make_data():
    return load_script(os.path.join(HERE, "make_data.py"), "discovery_make_data")


_rows = read_rows


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("discovery_cache"))


def _loop(bed, cache, tmp_path):
    md = _make_data()
    study = calibration.load_study(os.path.join(HERE, md.STUDIES[md.BEDS[bed]]))
    return loop.run_loop(study, os.path.join(DATA, bed + ".csv"), str(tmp_path / bed), progress=True,
                         cache_dir=cache, n_workers=2)


_rank = screen_rank


def _best_rank(r, names, condition):
    ranks = [x for x in (_rank(r, n, condition) for n in names) if x is not None]
    return min(ranks) if ranks else None


COHESION = ("cohesion_constant", "cohesion_linear", "cohesion_jkr")


def test_committed_discovery_data_still_match_the_code(tmp_path):
    """One packing of the first row of every native bed, re-run: the committed value, bit for bit."""
    from yadeext.calibration.executor import Executor
    md = _make_data()
    pilot = json.load(open(os.path.join(DATA, "pilot.json")))
    jobs, expected = [], []
    for bed, kind in sorted(md.BEDS.items()):
        if bed == "yade_dmt":
            continue  # YADE runs take minutes each: covered by the opt-in loop
        truth = json.load(open(os.path.join(DATA, bed + ".csv.truth.json")))
        r0 = md.bed_rows(bed, pilot)[0]
        assert r0["conditions"] == truth["rows"][0]["conditions"], bed
        study = calibration.load_study(os.path.join(HERE, md.STUDIES[kind]))
        jobs.append(md._test_dict(study, r0["test"], r0["hidden"], r0["hidden_fixed"], r0["seeds"][0]))
        expected.append((bed, truth["rows"][0]["packings"][0]))
    with Executor(str(tmp_path / "runs"), n_workers=2, progress=False) as ex:
        results = ex.run(jobs)
    for (bed, want), res in zip(expected, results):
        assert res.get("status") == "ok", (bed, res.get("error"))
        assert res["angle_of_repose_deg"] == want, (
            "studies/loop_discovery/data/%s.csv no longer matches the code: regenerate the beds with "
            "studies/loop_discovery/make_data.py data" % bed)


@pytest.mark.long
def test_saturating_c1(cache, tmp_path):
    r = _loop("saturating_c1", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["c1"], r["dependence_tests"]
    assert _rank(r, "cohesion_constant", "c1") <= 3, r["candidates"]
    assert r["added_effect"]["condition"] == "c1"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


@pytest.mark.long
def test_lot_rolling(cache, tmp_path):
    r = _loop("lot_rolling", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["lot"], r["dependence_tests"]
    assert _rank(r, "rolling_resistance", "lot") <= 3, r["candidates"]
    assert r["added_effect"]["condition"] == "lot" and r["added_effect"]["form"] == "levels"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


@pytest.mark.long
def test_confounder(cache, tmp_path):
    r = _loop("confounder", cache, tmp_path)
    tests = {t["condition"]: t for t in r["dependence_tests"]}
    assert tests["w"]["flagged"] and tests["w"]["p_value"] < tests["t_amb"]["p_value"], r["dependence_tests"]
    if tests["t_amb"]["flagged"]:
        assert any("associated" in m for m in r["messages"])
    assert r["effects_added"][0]["condition"] == "w"
    assert "t_amb" not in [e["condition"] for e in r["effects_added"]]
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


@pytest.mark.long
def test_yade_dmt(cache, tmp_path):
    r = _loop("yade_dmt", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["q"], r["dependence_tests"]
    assert _best_rank(r, COHESION, "q") <= 3, r["candidates"]
    assert r["added_effect"]["entry"] in COHESION and r["added_effect"]["condition"] == "q"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


@pytest.mark.long
def test_control(cache, tmp_path):
    r = _loop("control", cache, tmp_path)
    assert r["flagged_conditions"] == [], r["dependence_tests"]
    assert r["effects_added"] == [] and r["added_effect"] is None
    assert r["misfit_ratio_before"] < 3.0 and not any("does not fit" in m for m in r["messages"])


@pytest.mark.long
def test_two_test(cache, tmp_path):
    r = _loop("two_test", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["test"], r["dependence_tests"]
    assert _rank(r, "cohesion_constant", "test") <= 3, r["candidates"]
    assert r["added_effect"]["entry"] == "cohesion_constant"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])
