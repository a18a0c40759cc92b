"""yadeext.loop on an analytic simulator: the statistics, the catalog and the whole loop.

The simulator stands behind the executor interface, as in test_calibration.py, so the hidden effect
and the noise are known exactly; the DEM version is tests/python/test_loop_synthetic.py (opt-in).
"""
import os
import textwrap

import numpy as np
import pytest

from yadeext import calibration as cal
from yadeext import loop
from yadeext import measurements as meas

from test_calibration import AnalyticExecutor, ROOT

MUD_TEST = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable_mud.toml")


def _angle(t):
    """20 + 20 mu + 10 mu_r + 8 x (capillary force fraction): cohesion raises the angle."""
    pp = t["interaction"]["particle_particle"]
    adh = pp.get("adhesion", {})
    f = adh.get("force_fraction", 0.0) if adh.get("model") == "constant" else 0.0
    return 20.0 + 20.0 * pp["friction_static"] + 10.0 * pp.get("rolling_friction", 0.3) + 8.0 * f


def _data(tmp_path, rows, extra_cols=()):
    head = "id,material,test,quantity,value,uncertainty,min,max,source,moisture_pct" + "".join("," + c for c in extra_cols)
    p = tmp_path / "data.csv"
    p.write_text(head + "\n" + "\n".join(rows) + "\n")
    return str(p)


def _study(tmp_path):
    body = textwrap.dedent("""
    [study]
    name = "loop_analytic"
    data = "%s"

    [tests.cylinder_lift]
    file = "%s"

    [parameters.friction]
    range = [0.2, 1.2]
    sets = ["interaction.particle_particle.friction_static", "interaction.particle_particle.friction_dynamic"]

    [calibration]
    initial_runs = 5
    max_runs = 40
    batch_size = 2
    noise_floor = 0.3
    candidates = 512
    posterior_samples = 2048
    """ % (str(tmp_path / "data.csv"), MUD_TEST))
    p = tmp_path / "study.toml"
    p.write_text(body)
    return str(p)


def _rows(hidden_per_pct, rng, extra=None):
    out = []
    for k, m in enumerate([0, 0, 4, 4, 8, 8, 12, 12]):
        v = 20 + 20 * 0.6 + 3 + 8 * hidden_per_pct * m + rng.normal(0, 0.5)
        line = "r%d,hematite_friable,cylinder_lift,angle_of_repose_deg,%.4f,0.5,,,synthetic,%g" % (k, v, m)
        if extra:
            line += "," + extra(k)
        out.append(line)
    return out


def test_loop_finds_moisture_cohesion_on_an_analytic_simulator(tmp_path):
    rng = np.random.default_rng(3)
    data = _data(tmp_path, _rows(0.12, rng))
    study = cal.load_study(_study(tmp_path))
    r = loop.run_loop(study, data, str(tmp_path / "out"), progress=False, executor=AnalyticExecutor(_angle))
    assert [f["condition"] for f in r["flagged_conditions"]] == ["moisture_pct"]
    # on this simulator friction, rolling resistance and cohesion raise the angle alike: the true
    # effect must rank within the re-calibrated few, and what is added must explain the moisture trend
    ranks = [c["screen_rank"] for c in r["candidates"] if c["name"] == "cohesion_constant" and c.get("screen_rank")]
    assert min(ranks) <= 3
    assert r["added_effect"]["condition"] == "moisture_pct"
    if r["added_effect"]["entry"] == "cohesion_constant" and r["added_effect"]["form"] == "linear":
        # truth: fraction 0.12 per % moisture; the fitted slope within 20 %
        assert r["added_effect"]["fitted"]["slope_per_unit_condition"] == pytest.approx(0.12, rel=0.2)
    else:
        assert any("cannot tell them apart" in m for m in r["messages"]), r["messages"]
    assert r["rmse_after"] <= 0.5 * r["rmse_before"]
    assert r["heldout_rmse_after"] < r["heldout_rmse_before"]
    for f in ("loop.json", "report.md", "parity_before_after.png", "residual_vs_moisture_pct.png",
              "before/calibration.json", r["added_effect"]["folder"] + "/calibration.json"):
        assert os.path.exists(tmp_path / "out" / f), f


def test_loop_flags_nothing_without_a_hidden_effect(tmp_path):
    rng = np.random.default_rng(4)
    labels = ["A", "B", "C"]
    data = _data(tmp_path, _rows(0.0, rng, extra=lambda k: "%.3f,%s" % (rng.uniform(0, 10), labels[k % 3])),
                 extra_cols=("sample_batch", "operator"))
    study = cal.load_study(_study(tmp_path))
    r = loop.run_loop(study, data, str(tmp_path / "out"), progress=False, executor=AnalyticExecutor(_angle))
    assert {t["condition"] for t in r["dependence_tests"]} >= {"moisture_pct", "sample_batch", "operator"}
    assert r["flagged_conditions"] == []
    assert r["added_effect"] is None


def _m(i, test, cond):
    return meas.Measurement(id="m%d" % i, row=i + 2, material="x", test=test, quantity="angle_of_repose_deg",
                            value=40.0, uncertainty=1.0, lo=None, hi=None, source="s", conditions=cond)


def test_dependence_linear_pattern_is_flagged_and_noise_is_not():
    rng = np.random.default_rng(0)
    rows = [_m(i, "t", {"moisture_pct": float(i % 6), "junk": float(rng.uniform())}) for i in range(12)]
    resid = [1.5 * r.conditions["moisture_pct"] + rng.normal(0, 0.5) for r in rows]
    tests = {t["condition"]: t for t in loop.dependence_tests(rows, resid, [2.0] * 12, dict(loop.LOOP_DEFAULTS))}
    assert tests["moisture_pct"]["flagged"] and tests["moisture_pct"]["p_value"] < 0.01
    assert not tests["junk"]["flagged"]


def test_two_rows_use_the_weaker_magnitude_basis():
    rows = [_m(0, "cylinder_lift", {}), _m(1, "drained", {})]
    t = loop.dependence_tests(rows, [0.0, -10.0], [2.0, 2.0], dict(loop.LOOP_DEFAULTS))[0]
    assert t["condition"] == "test" and not t["powered"] and t["flagged"]
    assert "magnitude only" in t["basis"]
