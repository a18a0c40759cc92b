"""The loop on data holding an effect nobody declared (issue 5, item 6).

studies/loop_synthetic/data/*.csv are yade-ext runs of the study's reduced cylinder lift with a
hidden effect (studies/loop_synthetic/make_data.py; the effect is in <csv>.truth.json, which the
loop never reads):

* moisture.csv -- capillary cohesion growing with moisture (force fraction 0.12 per %);
* size.csv     -- rolling resistance growing with particle size (0.02 at the card's size, 1.0 at 2x);
* control.csv  -- no hidden effect, two irrelevant columns (a random number and a random label).

The declared model fits only the friction. The loop must name the right condition and effect and
cut the RMSE by >= 50 % (the issue's bar), and must flag nothing on the control.

STATUS (work in progress, issue 5 open): every test here is opt-in (``long``). On the reduced 5 d_max
cylinder lift the packing scatter between replicates (26.5 vs 38.2 deg at the same moisture; 5 of
16 moisture/size runs left no measurable slope) is as large as the hidden effects, so these tests do
not yet pass reliably; they are the acceptance tests for a larger, less noisy reduced scene.
"""
import csv
import json
import os

import pytest

from yadeext import calibration, loop

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.join(ROOT, "studies", "loop_synthetic")
STUDY = os.path.join(HERE, "study.toml")
DATA = os.path.join(HERE, "data")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    # one run cache for every loop of this module: the declared model's runs are shared
    return str(tmp_path_factory.mktemp("loop_cache"))


@pytest.fixture(scope="module")
def study():
    return calibration.load_study(STUDY)


def _loop(study, name, cache, tmp_path):
    return loop.run_loop(study, os.path.join(DATA, name + ".csv"), str(tmp_path / name), progress=False,
                         cache_dir=cache, n_workers=2)


@pytest.mark.long
def test_moisture_cohesion_is_found(study, cache, tmp_path):
    r = _loop(study, "moisture", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["moisture_pct"], r["dependence_tests"]
    assert r["added_effect"]["name"] == "cohesion_capillary_moisture"
    fitted = r["added_effect"]["fitted"]
    assert fitted["slope_per_unit_condition"] > 0  # more water, more cohesion
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])
    assert r["max_error_after"] < r["max_error_before"]
    for k in ("heldout_errors_before", "heldout_errors_after", "heldout_rmse_before", "heldout_rmse_after"):
        assert k in r
    for f in ("loop.json", "report.md", "parity_before_after.png", "residual_vs_moisture_pct.png"):
        assert os.path.exists(tmp_path / "moisture" / f), f


@pytest.mark.long
def test_size_rolling_resistance_is_found(study, cache, tmp_path):
    r = _loop(study, "size", cache, tmp_path)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["size_scale"], r["dependence_tests"]
    assert r["added_effect"]["name"] == "rolling_resistance_size"
    assert r["added_effect"]["fitted"]["slope_per_unit_condition"] > 0
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


@pytest.mark.long
def test_control_with_an_irrelevant_column_is_not_flagged(study, cache, tmp_path):
    r = _loop(study, "control", cache, tmp_path)
    tested = {t["condition"] for t in r["dependence_tests"]}
    assert {"sample_batch", "operator"} <= tested
    assert r["flagged_conditions"] == [], r["dependence_tests"]
    assert r["added_effect"] is None


def _make_data():
    import importlib.util
    spec = importlib.util.spec_from_file_location("make_data", os.path.join(HERE, "make_data.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _rows(path):
    with open(path) as f:
        return [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]


@pytest.mark.long
@pytest.mark.parametrize("name", ["moisture", "size", "control"])
def test_committed_data_still_match_the_code(name, study, cache, tmp_path):
    """Re-run the first row of each committed file: the same value (the engine is deterministic)."""
    from yadeext import synthetic
    from yadeext.executor import Executor
    md = _make_data()
    kw = dict(md.datasets(str(tmp_path))[name])
    kw["levels"] = kw["levels"][:1]
    kw["replicates"] = 1
    with Executor(cache, scheduler="serial", progress=False) as ex:
        ms = synthetic.make_dataset(study, truth={"friction": md.TRUE_FRICTION}, uncertainty=md.UNCERTAINTY_DEG,
                                    executor=ex, **kw)
    committed = _rows(os.path.join(DATA, name + ".csv"))[0]
    assert ms[0].id == committed["id"]
    assert ms[0].value == pytest.approx(float(committed["value"]), rel=1e-9, abs=1e-9), (
        "studies/loop_synthetic/data/%s.csv no longer matches the code: regenerate it with "
        "studies/loop_synthetic/make_data.py" % name)
    truth = json.load(open(os.path.join(DATA, name + ".csv.truth.json")))
    assert truth["condition"] == kw["condition"]


@pytest.mark.long
def test_regenerated_data_reproduce_the_committed(tmp_path):
    """Full version: regenerate every file and compare every row."""
    import subprocess
    import sys
    subprocess.run([sys.executable, os.path.join(HERE, "make_data.py"), "--out", str(tmp_path)], check=True)
    for name in ("moisture", "size", "control"):
        new, old = _rows(tmp_path / (name + ".csv")), _rows(os.path.join(DATA, name + ".csv"))
        assert [r["id"] for r in new] == [r["id"] for r in old]
        for a, b in zip(new, old):
            assert float(a["value"]) == pytest.approx(float(b["value"]), rel=1e-9, abs=1e-9)
