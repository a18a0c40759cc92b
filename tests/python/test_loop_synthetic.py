"""The loop on DEM data holding an effect nobody declared (issue 5, item 6).

studies/loop_synthetic/data/*.csv are yade-ext runs of the study's reduced cylinder lift (6 d_max,
432 spheres) with a hidden effect (studies/loop_synthetic/make_data.py; the effect is in
<csv>.truth.json, which the loop never reads):

* moisture.csv -- capillary cohesion growing with moisture (force fraction 0.12 x weight per %);
* size.csv     -- rolling resistance growing with particle size (0.02 at the card's size, 1.0 at 2x;
                  its own material, friction 1.0);
* control.csv  -- no hidden effect, two irrelevant columns (a random number and a random label).

The declared model fits only the friction. The loop must name the right condition and effect and
cut the RMSE by >= 50 % (the issue's bar), and must flag nothing on the control.

The study scores the best set on the mean of 3 packings per case (verify_packings): one packing
carries +-2-3 deg of its own on this heap.

Default tests: control on the committed file (8 rows), and one row of moisture.csv re-run to check
the file still matches the code. Opt-in (YADEEXT_LONG=1): moisture and size on the committed files
(the discovery loop screens every catalog entry and re-calibrates three: tens of minutes each on 2
cores), and all three on freshly generated 7-level files.
The loop's moisture path (the capillary effect, its slope sign) is also in the default suite on an
analytic simulator (test_loop.py).
"""
import json
import os
import subprocess
import sys

import pytest

from yadeext import calibration, loop

from study_scripts import load_script, read_rows, screen_rank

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


@pytest.fixture(scope="module")
def full_data(tmp_path_factory):
    out = tmp_path_factory.mktemp("full_data")
    subprocess.run([sys.executable, os.path.join(HERE, "make_data.py"), "--size", "full", "--out", str(out)],
                   check=True)
    return str(out)


def _loop(study, data_dir, name, cache, tmp_path):
    return loop.run_loop(study, os.path.join(data_dir, name + ".csv"), str(tmp_path / name), progress=True,
                         cache_dir=cache, n_workers=2)


_rank = screen_rank


def _check_moisture(r, out):
    assert [f["condition"] for f in r["flagged_conditions"]] == ["moisture_pct"], r["dependence_tests"]
    assert _rank(r, "cohesion_constant", "moisture_pct") <= 3, r["candidates"]
    assert r["added_effect"]["condition"] == "moisture_pct"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])
    assert r["max_error_after"] < r["max_error_before"]
    for f in ("loop.json", "report.md", "parity_before_after.png", "residual_vs_moisture_pct.png"):
        assert os.path.exists(os.path.join(out, f)), f


def _check_size(r):
    assert [f["condition"] for f in r["flagged_conditions"]] == ["size_scale"], r["dependence_tests"]
    assert _rank(r, "rolling_resistance", "size_scale") <= 3, r["candidates"]
    assert r["added_effect"]["condition"] == "size_scale"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"], (r["rmse_before"], r["rmse_after"])


def _check_control(r):
    assert {"sample_batch", "operator"} <= {t["condition"] for t in r["dependence_tests"]}
    assert r["flagged_conditions"] == [], r["dependence_tests"]
    assert r["added_effect"] is None


@pytest.mark.long
def test_moisture_cohesion_is_found(study, cache, tmp_path):
    """Opt-in for time only: it passes (2026-12-13, clean clone: RMSE 8.85 -> 3.41 deg, -61 %) but
    takes ~12 min, a DEM loop on four moisture levels (4 cases per set, 57 runs)."""
    _check_moisture(_loop(study, DATA, "moisture", cache, tmp_path), str(tmp_path / "moisture"))


def test_control_with_irrelevant_columns_is_not_flagged(study, cache, tmp_path):
    _check_control(_loop(study, DATA, "control", cache, tmp_path))


@pytest.mark.long
def test_size_rolling_resistance_is_found(study, cache, tmp_path):
    """Opt-in for time: with the discovery loop's screen (~24 runs per case) and three
    re-calibrations it takes far longer than the ~9 min it took with one name-matched candidate."""
    _check_size(_loop(study, DATA, "size", cache, tmp_path))


@pytest.mark.long
def test_full_moisture(study, cache, full_data, tmp_path):
    _check_moisture(_loop(study, full_data, "moisture", cache, tmp_path), str(tmp_path / "moisture"))


@pytest.mark.long
def test_full_size(study, cache, full_data, tmp_path):
    _check_size(_loop(study, full_data, "size", cache, tmp_path))


@pytest.mark.long
def test_full_control(study, cache, full_data, tmp_path):
    _check_control(_loop(study, full_data, "control", cache, tmp_path))


def _make_data():
    return load_script(os.path.join(HERE, "make_data.py"), "make_data")


_rows = read_rows


def test_committed_data_still_match_the_code(study, cache, tmp_path):
    """Re-run the first row of moisture.csv: the same value (the engine is deterministic)."""
    from yadeext import synthetic
    from yadeext.calibration.executor import Executor
    md = _make_data()
    kw = dict(md.datasets(str(tmp_path))["moisture"])
    kw["levels"] = kw["levels"][:1]
    with Executor(cache, scheduler="serial", progress=False) as ex:
        ms = synthetic.make_dataset(study, truth={"friction": md.TRUE_FRICTION}, uncertainty=md.UNCERTAINTY_DEG,
                                    executor=ex, replicates=1, packings_per_row=md.PACKINGS_PER_ROW, **kw)
    committed = _rows(os.path.join(DATA, "moisture.csv"))[0]
    assert ms[0].id == committed["id"]
    assert ms[0].value == pytest.approx(float(committed["value"]), rel=1e-9, abs=1e-9), (
        "studies/loop_synthetic/data/moisture.csv no longer matches the code: regenerate the files with "
        "studies/loop_synthetic/make_data.py")
    truth = json.load(open(os.path.join(DATA, "moisture.csv.truth.json")))
    assert truth["condition"] == "moisture_pct"
