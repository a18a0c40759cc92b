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

from yadeext import calibration

from study_scripts import load_script

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.join(ROOT, "studies", "loop_discovery")
DATA = os.path.join(HERE, "data")


def _make_data():
    return load_script(os.path.join(HERE, "make_data.py"), "discovery_make_data")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("discovery_cache"))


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
@pytest.mark.parametrize("bed", ["saturating_c1", "lot_rolling", "confounder", "yade_dmt", "control", "two_test"])
def test_bed_meets_its_registered_bars(bed, cache, tmp_path):
    """The full loop on one bed, judged by the bars DESIGN.md fixed (run_beds.bars: one home)."""
    rb = load_script(os.path.join(HERE, "run_beds.py"), "discovery_run_beds")
    _, verdict, _ = rb.run_bed(bed, str(tmp_path), cache)
    missed = [v for v in verdict if not v["hit"]]
    assert not missed, missed
