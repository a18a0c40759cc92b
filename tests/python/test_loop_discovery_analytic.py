"""The loop discovers effects from the data, not from a column's name (issue: discovery), on an
analytic simulator: the hidden effects and the noise are known exactly, so each test states what
the loop must find.  The DEM beds are tests/python/test_loop_discovery.py.

The simulator gives each catalog effect its own signature on two tests (the cylinder lift and the
drained box load a heap differently), so that a split between the tests points to one effect:

    cylinder lift: 20 + 20 mu + 10 mu_r +  8 f + 2 mu_w
    drained:       25 + 12 mu +  6 mu_r + 20 f + 1 mu_w

(mu particle friction, mu_r rolling resistance, f constant adhesive-distance cohesion as a fraction
of the weight, mu_w particle-wall friction).
"""
import math
import os
import textwrap

import numpy as np
import pytest

from yadeext import calibration as cal
from yadeext import cli, loop
from yadeext.lab import measurements as meas
from yadeext.loop import catalog, dependence

from study_scripts import screen_rank
from test_calibration import AnalyticExecutor, ROOT


def TwoTestExecutor(fn):
    """AnalyticExecutor whose cache key includes the test's kind (two tests may share a rig table)."""
    return AnalyticExecutor(fn, key_fields=("interaction", "particles", "rig", "test"))


CYL = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable_mud.toml")
DRAINED = os.path.join(ROOT, "studies", "repose", "drained_hematite_friable.toml")
SETTINGS = dict(loop.LOOP_DEFAULTS)


def _angle(t):
    pp, pw = t["interaction"]["particle_particle"], t["interaction"]["particle_wall"]
    adh = pp.get("adhesion", {})
    f = adh.get("force_fraction", 0.0) if adh.get("model") == "constant" else 0.0
    mu, mr, mw = pp["friction_static"], pp.get("rolling_friction", 0.3), pw.get("friction_static", 0.56)
    if t["test"]["kind"] == "cylinder_lift":
        return 20.0 + 20.0 * mu + 10.0 * mr + 8.0 * f + 2.0 * mw
    return 25.0 + 12.0 * mu + 6.0 * mr + 20.0 * f + 1.0 * mw


def _angle_of(test, mu=0.6, mr=0.3, f=0.0, mw=0.56):
    t = {"interaction": {"particle_particle": {"friction_static": mu, "rolling_friction": mr,
                                               "adhesion": {"model": "constant", "force_fraction": f}},
                         "particle_wall": {"friction_static": mw}}, "test": {"kind": test}}
    return _angle(t)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return str(p)


def _csv(tmp_path, rows, cols):
    """rows: (test, value, {col: value}); uncertainty 0.5 deg."""
    head = "id,material,test,quantity,value,uncertainty,min,max,source" + "".join("," + c for c in cols)
    lines = []
    for k, (test, v, cond) in enumerate(rows):
        lines.append("r%02d,hematite_friable,%s,angle_of_repose_deg,%.4f,0.5,,,synthetic" % (k, test, v)
                     + "".join("," + ("%s" % cond[c]) for c in cols))
    return _write(tmp_path, "data.csv", head + "\n" + "\n".join(lines) + "\n")


def _study(tmp_path, two_tests=False, loop_extra=""):
    tests = '[tests.cylinder_lift]\nfile = "%s"\n' % CYL
    if two_tests:
        tests += '[tests.drained]\nfile = "%s"\n' % DRAINED
    body = """
    [study]
    name = "discovery_analytic"
    data = "%s"

    %s
    [parameters.friction]
    range = [0.2, 1.2]
    sets = ["interaction.particle_particle.friction_static", "interaction.particle_particle.friction_dynamic"]

    [calibration]
    initial_runs = 5
    max_runs = 20
    batch_size = 2
    noise_floor = 0.3
    candidates = 512
    posterior_samples = 2048

    [loop]
    %s
    """ % (str(tmp_path / "data.csv"), tests, loop_extra)
    return cal.load_study(_write(tmp_path, "study.toml", body))


def _run(tmp_path, study, data):
    return loop.run_loop(study, data, str(tmp_path / "out"), progress=False, executor=TwoTestExecutor(_angle))


_rank = screen_rank


def _m(i, test, cond):
    return meas.Measurement(id="m%d" % i, row=i + 2, material="x", test=test, quantity="angle_of_repose_deg",
                            value=40.0, uncertainty=1.0, lo=None, hi=None, source="s", conditions=cond)


# ----------------------------------------------------------------------------- detection

def test_a_rise_and_fall_under_a_neutral_name_is_flagged_where_a_straight_line_sees_nothing():
    # the new user's case: a neutral numeric column with four levels, the response rising then
    # falling, and one random column
    rng = np.random.default_rng(7)
    c1 = [float(v) for v in np.repeat([0.0, 1.0, 2.0, 3.0], 3)]
    bump = {0.0: 0.0, 1.0: 3.0, 2.0: 3.0, 3.0: 0.0}
    rows = [_m(i, "t", {"c1": c, "c2": float(rng.uniform(0, 10))}) for i, c in enumerate(c1)]
    resid = [bump[c] + rng.normal(0, 0.5) for c in c1]
    tests = {t["condition"]: t for t in dependence.dependence_tests(rows, resid, [1.0] * 12, SETTINGS)}
    t = tests["c1"]
    assert t["flagged"], t
    assert t["statistic_p_values"]["linear_r2"] > t["alpha"]  # the line alone sees nothing
    assert t["strongest_statistic"] in ("quadratic_r2", "levels_eta2")
    assert not tests["c2"]["flagged"]


def test_family_wise_false_flag_rate_on_fixed_residuals_is_at_most_5_percent():
    # >= 200 random relabellings of every condition column on fixed residuals (here 1000, so that
    # the rate's standard error is ~0.6 %); the Bonferroni level is alpha / 3 per column
    rng = np.random.default_rng(5)
    rows = [_m(i, "cylinder_lift", {"c1": float(l), "c2": float(rng.uniform(0, 10)),
                                    "lot": str(rng.choice(["A", "B", "C"]))})
            for i, l in enumerate(np.repeat([0, 3, 6, 9], 3))]
    resid = rng.normal(0, 1, 12)
    s = dict(SETTINGS, permutations=499)
    out = dependence.false_flag_rate(rows, resid, [1.0] * 12, s, relabellings=1000, seed=5)
    assert out["family_wise_false_flag_rate"] <= 0.05, out


def test_association_between_columns_is_measured():
    w = [0.0, 0.0, 4.0, 4.0, 8.0, 8.0, 12.0, 12.0]
    assert dependence.association(w, [2 * x + 1 for x in w]) == pytest.approx(1.0)
    assert dependence.association(["a", "a", "b", "b"], ["x", "x", "y", "y"]) == pytest.approx(1.0)
    assert dependence.association([1.0, 2.0, 3.0, 4.0], ["a", "b", "a", "b"]) < 0.5


# ----------------------------------------------------------------------------- candidates

def test_candidates_come_from_the_column_kind_not_its_name(tmp_path):
    _csv(tmp_path, [("cylinder_lift", 30.0, {})], [])
    study = _study(tmp_path)
    num, _ = loop.candidate_effects(study, study["model"], "c1", "numeric", [0.0, 0.0, 4.0, 4.0, 8.0, 8.0], SETTINGS)
    cat, _ = loop.candidate_effects(study, study["model"], "lot", "categorical", ["K", "K", "M", "M"], SETTINGS)
    tst, _ = loop.candidate_effects(study, study["model"], "test", "categorical", ["a", "b"], SETTINGS)
    names = {c["entry"]["name"] for c in num}
    # every catalog entry whose needs hold, under a name none of them matches
    assert names == {e["name"] for e in catalog.CATALOG}
    assert {c["effect"].form for c in num} == {"linear", "saturating", "hinge", "levels"}
    assert {c["effect"].form for c in cat} == {"levels"}
    assert {c["effect"].form for c in tst} == {"constant"}
    # a name only orders them: "moisture" puts the cohesion entries first
    hinted, _ = loop.candidate_effects(study, study["model"], "moisture_pct", "numeric", [0.0, 4.0, 8.0], SETTINGS)
    assert hinted[0]["entry"]["name"].startswith("cohesion")
    # particle friction replaces the declared friction
    pf = [c for c in num if c["entry"]["name"] == "particle_friction"][0]
    assert pf["replaces"] == ["friction"]


# ----------------------------------------------------------------------------- whole loops

def test_saturating_cohesion_under_a_neutral_name_is_found(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for c1 in (0.0, 2.0, 4.0, 8.0, 12.0):
        f = 1.2 * (1.0 - math.exp(-c1 / 2.0))
        for _ in range(2):
            rows.append(("cylinder_lift", _angle_of("cylinder_lift", f=f) + rng.normal(0, 0.3),
                         {"c1": c1, "c2": round(float(rng.uniform(0, 100)), 2)}))
    data = _csv(tmp_path, rows, ["c1", "c2"])
    r = _run(tmp_path, _study(tmp_path), data)
    assert [f["condition"] for f in r["flagged_conditions"]] == ["c1"]
    assert _rank(r, "cohesion_constant", "c1") <= 3
    assert r["added_effect"] and r["added_effect"]["condition"] == "c1"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"]
    assert r["heldout_rmse_after"] < r["heldout_rmse_before"]
    c = r["candidates"][0]
    assert {"name", "condition", "form", "prior_rank", "screen_score", "heldout_rmse", "accepted", "why"} <= set(c)
    for f in ("loop.json", "report.md", "parity_before_after.png", "residual_vs_c1.png", "screen_round1_c1.png",
              "before/calibration.json", r["added_effect"]["folder"] + "/calibration.json"):
        assert os.path.exists(tmp_path / "out" / f), f


def test_a_categorical_lot_gets_one_value_per_level(tmp_path):
    rng = np.random.default_rng(4)
    rows = []
    for lot, mr in (("K", 0.05), ("M", 0.3), ("T", 0.9)):
        for _ in range(3):
            rows.append(("cylinder_lift", _angle_of("cylinder_lift", mr=mr) + rng.normal(0, 0.3), {"lot": lot}))
    r = _run(tmp_path, _study(tmp_path), _csv(tmp_path, rows, ["lot"]))
    assert [f["condition"] for f in r["flagged_conditions"]] == ["lot"]
    assert _rank(r, "rolling_resistance", "lot") <= 3
    assert r["added_effect"]["form"] == "levels" and r["added_effect"]["condition"] == "lot"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"]
    # friction per lot and rolling resistance per lot share the signature on one test: said so
    if r["added_effect"]["entry"] != "rolling_resistance":
        assert any("cannot tell them apart" in m for m in r["messages"])


def test_a_split_between_two_tests_is_traced_to_cohesion(tmp_path):
    rng = np.random.default_rng(8)
    rows = [(t, _angle_of(t, f=0.8) + rng.normal(0, 0.3), {}) for t in ("cylinder_lift", "drained") for _ in range(4)]
    r = _run(tmp_path, _study(tmp_path, two_tests=True), _csv(tmp_path, rows, []))
    assert [f["condition"] for f in r["flagged_conditions"]] == ["test"]
    assert _rank(r, "cohesion_constant", "test") <= 3
    assert r["added_effect"]["entry"] == "cohesion_constant" and r["added_effect"]["form"] == "constant"
    assert r["added_effect"]["fitted"]["value"] == pytest.approx(0.8, abs=0.15)
    assert r["rmse_after"] <= 0.5 * r["rmse_before"]


def test_a_misfit_no_condition_explains_is_said_plainly(tmp_path):
    # every row 53 deg: friction alone reaches 47 at most (20 + 24 + 3); nothing to split by
    rng = np.random.default_rng(9)
    rows = [("cylinder_lift", 53.0 + rng.normal(0, 0.3), {"c2": round(float(rng.uniform(0, 10)), 2)}) for _ in range(6)]
    r = _run(tmp_path, _study(tmp_path), _csv(tmp_path, rows, ["c2"]))
    assert r["flagged_conditions"] == []
    assert r["misfit_ratio_before"] >= 3.0
    assert any("does not fit" in m and "no recorded condition explains it" in m for m in r["messages"])
    assert {c["form"] for c in r["candidates"]} == {"constant"}
    assert r["added_effect"] is not None and r["added_effect"]["form"] == "constant"
    assert r["rmse_after"] <= 0.5 * r["rmse_before"]


def test_forward_selection_adds_a_second_effect_for_a_second_condition(tmp_path):
    rng = np.random.default_rng(10)
    rows = []
    for c1 in (0.0, 4.0, 8.0, 12.0):
        for lot, mw in (("K", 0.1), ("T", 1.1)):
            for _ in range(2):
                rows.append(("cylinder_lift", _angle_of("cylinder_lift", f=0.1 * c1, mw=mw) + rng.normal(0, 0.2),
                             {"c1": c1, "lot": lot}))
    r = _run(tmp_path, _study(tmp_path, loop_extra="max_candidates = 3"), _csv(tmp_path, rows, ["c1", "lot"]))
    conds = [e["condition"] for e in r["effects_added"]]
    assert conds[0] == "c1" and "lot" in conds, (conds, r["messages"])
    assert r["rmse_after"] <= 0.3 * r["rmse_before"]


def test_a_correlated_decoy_is_examined_after_the_real_column(tmp_path):
    w = [x for x in (0.0, 4.0, 8.0, 12.0) for _ in range(3)]
    z = (np.array(w) - np.mean(w)) / np.std(w)
    rng = np.random.default_rng(21)
    e = rng.standard_normal(12)
    e -= e.mean()
    e -= (e @ z) / (z @ z) * z
    e /= np.std(e)
    t_amb = 25 + 5 * (0.6 * z + 0.8 * e)
    assert np.corrcoef(w, t_amb)[0, 1] == pytest.approx(0.6, abs=1e-9)
    rows = [("cylinder_lift", _angle_of("cylinder_lift", f=0.08 * wi) + rng.normal(0, 0.3),
             {"w": wi, "t_amb": round(float(ti), 3)}) for wi, ti in zip(w, t_amb)]
    r = _run(tmp_path, _study(tmp_path), _csv(tmp_path, rows, ["w", "t_amb"]))
    tests = {t["condition"]: t for t in r["dependence_tests"]}
    assert tests["w"]["p_value"] < tests["t_amb"]["p_value"]
    assert r["effects_added"][0]["condition"] == "w"
    if tests["t_amb"]["flagged"]:
        assert any("associated" in m for m in r["messages"])
    assert "t_amb" not in [e["condition"] for e in r["effects_added"]]
    assert not {t["condition"]: t for t in r["dependence_tests_after"]}["t_amb"]["flagged"]


def test_random_labels_on_every_column_flag_nothing(tmp_path):
    rng = np.random.default_rng(12)
    rows = [("cylinder_lift", _angle_of("cylinder_lift") + rng.normal(0, 0.5),
             {"c1": round(float(rng.uniform(0, 10)), 3), "lot": str(rng.choice(["K", "M", "T"])),
              "c3": int(rng.integers(1, 5))}) for _ in range(10)]
    r = _run(tmp_path, _study(tmp_path), _csv(tmp_path, rows, ["c1", "lot", "c3"]))
    assert r["flagged_conditions"] == [] and r["added_effect"] is None and r["effects_added"] == []
    assert r["misfit_ratio_before"] < 3.0 and not r["messages"]
    assert r["why_no_effect"].startswith("no condition flagged")


def test_flagged_but_every_entry_excluded_says_so(tmp_path):
    rng = np.random.default_rng(3)
    rows = [("cylinder_lift", _angle_of("cylinder_lift", f=0.1 * c) + rng.normal(0, 0.3), {"c1": c})
            for c in (0.0, 4.0, 8.0, 12.0) for _ in range(2)]
    names = "[%s]" % ", ".join('"%s"' % e["name"] for e in catalog.CATALOG)
    r = _run(tmp_path, _study(tmp_path, loop_extra="exclude_effects = %s" % names), _csv(tmp_path, rows, ["c1"]))
    assert r["flagged_conditions"] and r["added_effect"] is None
    assert any("flagged, but no catalog effect fits a numeric column" in m for m in r["messages"])


def test_a_loop_that_cannot_finish_exits_6(monkeypatch, capsys, tmp_path):
    def boom(*a, **k):
        raise loop.LoopError("the declared model's best set has failed runs on rows ['r0']")
    monkeypatch.setattr(loop, "run_loop", boom)
    study = os.path.join(ROOT, "studies", "loop_synthetic", "study.toml")
    data = os.path.join(ROOT, "studies", "loop_synthetic", "data", "control.csv")
    assert cli.main(["loop", study, "--data", data, "--out", str(tmp_path / "L")]) == 6
    assert "failed runs" in capsys.readouterr().err


def test_unknown_or_out_of_range_loop_settings_are_refused(tmp_path):
    _csv(tmp_path, [("cylinder_lift", 30.0, {})], [])
    with pytest.raises(cal.StudyFileError, match="loop.max_candidates"):
        loop.loop_settings(_study(tmp_path, loop_extra="max_candidates = 0"))
    with pytest.raises(cal.StudyFileError, match="loop.try_effects"):
        loop.loop_settings(_study(tmp_path, loop_extra='try_effects = ["no_such_effect"]'))
