"""The calibration's report (yadeext.calibration.verdict, report): row verdicts, parameter sentences,
which set to use, the overrides table, the heap-picture links and the plots.

The verdict rules are tested on rows built by hand (the issue's drained packings 54.0 / 44.5 /
60.9 deg among them); the report end to end on the analytic stand-in of test_calibration.py, with
a packing offset that the verification exposes. No DEM run: seconds.
"""
import json
import math
import os

import pytest

from yadeext import calibration as cal
from yadeext.calibration import report, verdict
from yadeext.calibration.study import override_rows

from test_calibration import MAIN_STUDY, PARAMS_MU, PARAMS_MU_MR, AnalyticExecutor, _angle, _study

DRAINED = {"id": "daor", "test": "drained", "quantity": "angle_of_repose_deg", "measured": None,
           "uncertainty": None, "min": 47.07, "max": 55.5}


def _row(base, packings, scatter, gp=None, se=None):
    vals = [v for v in packings if v is not None]
    mean = sum(vals) / len(vals) if 2 * len(vals) >= len(packings) else None
    if se is None and len(vals) > 1:
        sd = math.sqrt(sum((v - sum(vals) / len(vals)) ** 2 for v in vals) / (len(vals) - 1))
        se = sd / math.sqrt(len(vals))
    return dict(base, simulated=mean, packing_values=list(packings), packing_std_error=se,
                simulation_scatter_per_run=scatter, gp_at_set=gp)


def test_criterion_band_is_the_5_percent_band_or_the_widened_interval():
    assert verdict.criterion_band(DRAINED, 0.05) == pytest.approx([47.07 * 0.95, 55.5 * 1.05])
    value = dict(DRAINED, measured=40.0, uncertainty=1.0, min=None, max=None)
    assert verdict.criterion_band(value, 0.05) == pytest.approx([38.0, 42.0])


def test_mean_inside_and_both_bands_inside_passes():
    r = verdict.row_verdict(_row(DRAINED, [51.0, 51.6, 50.7], 0.6, gp={"mean": 51.2, "sd": 0.4}), 0.05)
    assert r["verdict"] == verdict.PASS
    assert r["packings_outside_criterion"] == 0
    # SE used: the larger of the packings' own and scatter / sqrt(3)
    assert r["standard_error_used"] == pytest.approx(max(0.6 / math.sqrt(3), r["standard_error_used"]))
    assert "inside the criterion band" in r["reason"]


def test_the_issues_drained_packings_are_not_decided():
    # the issue's three drained packings: mean 53.1 inside 47.07-55.5, but one packing below and
    # one above the criterion band, SE 4.7 deg
    r = verdict.row_verdict(_row(DRAINED, [54.0, 44.5, 60.9], 3.0, gp={"mean": 50.3, "sd": 1.5}), 0.05)
    assert r["verdict"] == verdict.NOT_DECIDED
    assert verdict.VERDICT_TEXT[r["verdict"]] == "not decided at this scatter"
    assert r["packings_outside_criterion"] == 2
    assert "2 of 3 packings alone fall outside it" in r["reason"]
    lo, hi = r["mean_band_90"]
    assert 47.07 * 0.95 < lo and hi > 55.5 * 1.05  # the mean's band reaches above the widened interval
    # how many packings would decide it at this scatter (sd 8.2 deg, 3.4 deg from the nearest bound)
    sd = math.sqrt(3) * r["standard_error_used"]
    margin = min(53.133 - 44.7165, 58.275 - 53.133)
    assert r["packings_needed"] == math.ceil((verdict.Z90 * sd / margin) ** 2)


def test_a_heap_whose_sides_disagree_is_named():
    # the issue's drained heap: sides 10-12 deg apart, the criterion's 5 % of the interval's centre 2.6 deg
    runs = [{"packing": 1, "side_angles_deg": {"left": 48.9, "right": 59.1}},
            {"packing": 2, "side_angles_deg": {"left": 44.0, "right": 45.0}},
            {"packing": 3, "side_angles_deg": None}]
    (d,) = verdict.side_disagreements(dict(DRAINED, packing_runs=runs), 0.05)
    assert d["packing"] == 1 and d["difference"] == pytest.approx(10.2)
    assert d["tolerance"] == pytest.approx(0.05 * 0.5 * (47.07 + 55.5))
    assert verdict.side_disagreements(dict(DRAINED, packing_runs=runs[1:]), 0.05) == []


def test_a_bare_number_without_any_scatter_estimate_is_not_a_pass():
    r = verdict.row_verdict(_row(DRAINED, [51.0], None), 0.05)
    assert r["verdict"] == verdict.NOT_DECIDED and "no scatter estimate" in r["reason"]


def test_a_surrogate_band_reaching_out_alone_leaves_it_undecided():
    r = verdict.row_verdict(_row(DRAINED, [51.0, 51.6, 50.7], 0.6, gp={"mean": 46.0, "sd": 2.0}), 0.05)
    assert r["verdict"] == verdict.NOT_DECIDED and "surrogate" in r["reason"]


def test_mean_outside_fails_and_no_value_fails():
    value = dict(DRAINED, id="v", measured=37.0, uncertainty=0.3, min=None, max=None)
    r = verdict.row_verdict(_row(value, [33.0, 33.5, 32.8], 0.5, gp={"mean": 33.2, "sd": 0.3}), 0.05)
    assert r["verdict"] == verdict.FAIL and "outside the criterion band" in r["reason"]
    r = verdict.row_verdict(_row(DRAINED, [None, None, 50.0], 1.0), 0.05)
    assert r["verdict"] == verdict.FAIL and "no measurable value" in r["reason"]


def _post(mean, q05, q95, lo, hi):
    return {"mean": mean, "q05": q05, "q95": q95, "prior_range": [lo, hi],
            "band_fraction_of_range": (q95 - q05) / (hi - lo)}


def test_parameter_sentences_say_when_a_parameter_is_not_determined():
    sobol = {"cylinder_lift (a)": {"S1": {}, "ST": {"friction": 0.0004, "rolling_friction": 0.93}},
             "drained (b)": {"S1": {}, "ST": {"friction": 0.03, "rolling_friction": 0.71}}}
    mr = verdict.parameter_statement("rolling_friction", 0.39, _post(0.33, 0.07, 0.46, 0.02, 0.7), sobol, 2)
    assert mr["determined"]
    assert mr["sentence"].startswith("rolling_friction = 0.39 (best simulated set; posterior mean 0.33, "
                                     "90 %: 0.07–0.46)")
    # its band spans 0.57 of its range: determined, loosely
    assert "not determined" not in mr["sentence"] and "loosely" in mr["sentence"]
    tight = verdict.parameter_statement("rolling_friction", 0.39, _post(0.38, 0.33, 0.45, 0.02, 0.7), sobol, 2)
    assert tight["sentence"].endswith("90 %: 0.33–0.45).")
    # the issue's friction: band 0.89 of its range, total Sobol index at most 0.03, best value at 1.12 of [0.3, 1.2]
    mu = verdict.parameter_statement("friction", 1.17, _post(0.8, 0.34, 1.141, 0.3, 1.2), sobol, 2)
    assert not mu["determined"] and len(mu["reasons"]) == 2
    assert ("friction is not determined by these tests" in mu["sentence"]
            and "fix it from another test or a direct measurement" in mu["sentence"])
    assert mu["at_edge"] == "upper" and "upper end of its range (1.2)" in mu["sentence"]
    # Sobol alone: a narrow band but no row moves it (a row missing from the indices counts as 0)
    only = {"cylinder_lift (a)": {"S1": {}, "ST": {"friction": 0.01}}}
    s = verdict.parameter_statement("friction", 0.7, _post(0.7, 0.6, 0.8, 0.3, 1.2), only, 2)
    assert not s["determined"] and "Sobol" in s["sentence"] and s["max_total_sobol"] == 0.01
    assert verdict.parameter_statement("friction", 0.7, _post(0.7, 0.6, 0.8, 0.3, 1.2), None, 2)["determined"]


def test_which_set_to_use():
    def res(best_verdicts, pm_verdicts, determined=True):
        return {"rows": [{"id": str(k), "verdict": v} for k, v in enumerate(best_verdicts)], "verify_packings": 3,
                "posterior_mean_set": {"rows": {str(k): {"verdict": v} for k, v in enumerate(pm_verdicts)}},
                "parameter_statements": [{"name": "friction", "determined": determined}]}
    P, N, F = verdict.PASS, verdict.NOT_DECIDED, verdict.FAIL
    assert verdict.set_choice(res([P, P], [N, P]))["use"] == "best_simulated"
    c = verdict.set_choice(res([P, N], [P, P]))
    assert c["use"] == "posterior_mean_after_check" and "not a simulation" in c["text"]
    assert "`yadeext export <this folder> --set posterior_mean`" in c["text"]   # how to check it
    c = verdict.set_choice(res([F, N], [N, P], determined=False))
    assert c["use"] == "none_established"
    assert "friction is not determined by these tests" in c["text"]


def test_the_overrides_table_shows_the_reduced_rigs():
    st = cal.load_study(MAIN_STUDY)
    ov = override_rows(st)
    cyl = {o["path"]: o for o in ov["cylinder_lift"]}
    assert cyl["rig.inner_diameter_dmax"]["value"] == 6.0
    assert cyl["run.threads"]["value"] == 1
    dr = {o["path"]: o for o in ov["drained"]}
    assert dr["rig.length_dmax"]["value"] == 16.0 and dr["rig.width_dmax"]["value"] == 3.0
    assert dr["materials.dynamic_column_as"]["value"] == "rolling_resistance"
    # the test file's own value (or the default it gets) beside the study's
    assert all(o["file_value"] is not None for o in ov["cylinder_lift"] + ov["drained"])
    table = "\n".join(report.overrides_table({"tests": {n: {"overrides": rows} for n, rows in ov.items()}}))
    assert "| cylinder_lift | `rig.inner_diameter_dmax` | 6 |" in table
    assert "| drained | `rig.length_dmax` | 16 |" in table
    q = override_rows(cal.load_study(MAIN_STUDY, quick=True))
    assert {o["path"]: o for o in q["cylinder_lift"]}["rig.inner_diameter_dmax"]["value"] == 5.0


class PicturesExecutor(AnalyticExecutor):
    """The analytic stand-in with a run cache on disk: each run leaves a heap picture and a result.json
    with two sides, as a drained run does."""

    def __init__(self, fn, root):
        super().__init__(fn)
        self.root = root
        self.cache = self

    def run_dir(self, key):
        return os.path.join(self.root, "runs", "runs", key[:2], key)

    def run(self, tests, tags=None):
        out = super().run(tests, tags)
        for r in out:
            d = self.run_dir(r["run_key"])
            os.makedirs(d, exist_ok=True)
            os.makedirs(os.path.join(d, "packing_00"), exist_ok=True)
            for pic in ("heap_profile.png", os.path.join("packing_00", "heap_profile.png")):
                with open(os.path.join(d, pic), "wb") as f:
                    f.write(b"\x89PNG\r\n\x1a\n")
            a = r["angle_of_repose_deg"]
            with open(os.path.join(d, "result.json"), "w") as f:
                # the fields a real drained run's result.json has (read from one, 2026-12-22)
                json.dump({"convention": "central_flank", "angle_measurement": {"conventions": {"central_flank": {
                    "angle_deg": a, "side_angles_deg": {"left": a - 5.0, "right": a + 5.0},
                    "definition": "per-sector line over the central 0.25-0.75 of the slope"}}},
                    "parameters": {"rig": {"inner_diameter_m": 0.09, "inner_diameter_dmax": 6.0}},
                    # a run of the test's own run.packings = 2 (repose._replicate_summary's packing_results)
                    "packing_results": [{"seed": 11, "angle_of_repose_deg": a - 1.0,
                                         "angles_deg": {"central_flank": a - 1.0}, "side_angles_deg": None},
                                        {"seed": 12, "angle_of_repose_deg": a + 1.0,
                                         "angles_deg": {"central_flank": a + 1.0}, "side_angles_deg": None}]}, f)
        return out


def _png(path):
    with open(path, "rb") as f:
        return f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_report_end_to_end_scattered_packings_are_not_decided(tmp_path):
    # the search's packing (seed 1) sits 3 deg above the model, the verification's two 4 deg below and
    # 4 deg above: the mean is on target, the packings disagree; a 37 +- 0.3 row cannot pass at that scatter
    offsets = {1: 0.0, 2: -4.0, 3: 4.0}

    def angle(t):
        return _angle(t) + offsets[int(t["particles"]["seed"])]

    st = _study(tmp_path, ["r1,hematite_friable,cylinder_lift,angle_of_repose_deg,37.0,0.3,,,lab,10"], PARAMS_MU_MR,
                extra="verify_packings = 3")
    out = tmp_path / "out"
    res = cal.calibrate(st, str(out), executor=PicturesExecutor(angle, str(out)), progress=False)
    r = res["rows"][0]
    assert r["verdict"] == verdict.NOT_DECIDED, r["reason"]
    assert len(r["packing_values"]) == 3 and r["packing_seeds"] == [1, 2, 3]
    md = (out / "report.md").read_text()
    assert "not decided at this scatter" in md and "Every row passes" not in md
    assert "every measurement meets" not in md.lower()
    # every packing's value in the row's table, the mean +- SE, the sides and the heap picture links
    for v in r["packing_values"]:
        assert "%.3g" % v in md
    assert "left %.1f / right %.1f" % (r["packing_values"][0] - 5.0, r["packing_values"][0] + 5.0) in md
    # sides 10 deg apart, more than the 5 % of 37 deg a row may be off: said beside the verdict
    assert [d["packing"] for d in r["side_disagreements"]] == [1, 2, 3]
    assert "The sides of packing 1's heap differ by 10.0° (left %.1f / right %.1f), more than the 5 %% " \
           "criterion's 1.9° at this row" % (r["packing_values"][0] - 5.0, r["packing_values"][0] + 5.0) in md
    pics = [p for e in r["packing_runs"] for p in e["pictures"]]
    assert len(pics) == 6 and all((out / p).exists() for p in pics)  # each run's and its inner packing's
    a0 = r["packing_values"][0]
    assert ("Packing 1's run is itself the mean of the test's 2 packings (`run.packings`): seed 11: %.3g; "
            "seed 12: %.3g." % (a0 - 1.0, a0 + 1.0)) in md
    for p in pics:
        assert "](%s)" % p in md
    # the parameter sentences, the choice of set, the caveats
    assert "is not determined by these tests" in md  # one angle, two parameters
    assert "## Which set to use" in md and res["set_to_use"]["use"] != "best_simulated"
    assert "inner_diameter_m 0.09" in md and "`central_flank` — per-sector line over the central 0.25-0.75" in md
    for name in ("parity", "convergence", "posterior", "sensitivity"):
        assert _png(out / ("%s.png" % name)), name
    saved = json.loads((out / "calibration.json").read_text())
    assert saved["rows"][0]["verdict"] == verdict.NOT_DECIDED and saved["parameter_statements"]


def test_report_end_to_end_a_well_fitted_row_passes(tmp_path):
    st = _study(tmp_path, ["r1,hematite_friable,cylinder_lift,angle_of_repose_deg,37.0,0.3,,,lab,10"], PARAMS_MU,
                extra="verify_packings = 2")
    res = cal.calibrate(st, str(tmp_path / "out"), executor=AnalyticExecutor(_angle), progress=False)
    r = res["rows"][0]
    assert r["verdict"] == verdict.PASS, r["reason"]
    assert res["set_to_use"]["use"] == "best_simulated"
    md = (tmp_path / "out" / "report.md").read_text()
    assert "Every row passes" in md and "friction = " in md
    assert "None in this folder" in md  # the stand-in keeps no run folders: no picture to link
    assert "| cylinder_lift | (none: the test file as it is) | | |" in md
    # the seed's conflict 1, as the test file reads it
    assert "conflict 1); these runs read it as: cylinder_lift `dynamic_friction`" in md


def _figures(monkeypatch):
    """{png name: the matplotlib figure report.py saved under it}."""
    figs = {}
    save = report._save

    def keep(fig, path):
        figs[os.path.basename(path)] = fig
        return save(fig, path)
    monkeypatch.setattr(report, "_save", keep)
    return figs


def _labelled(ax, label):
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def test_the_plots_show_error_bars_labels_runs_and_the_simulated_sets(tmp_path, monkeypatch):
    """Issue 18, item 1's plots, read off the figures report.py saves: the parity plot has each row's
    measured uncertainty and the mean's SE as error bars, each packing as a dot and each row's id as its
    label, and labelled axes; the convergence plot is over the run index with every simulated set and
    the best so far; the posterior plot draws every simulated set (design runs, proposals), the best
    set and the posterior mean on the parameters' plane."""
    import csv as csv_mod
    offsets = {1: 0.0, 2: -4.0, 3: 4.0}

    def angle(t):
        return _angle(t) + offsets[int(t["particles"]["seed"])]

    figs = _figures(monkeypatch)
    rows = ["r1,hematite_friable,cylinder_lift,angle_of_repose_deg,37.0,0.3,,,lab,10",
            "r2,hematite_friable,cylinder_lift,angle_of_repose_deg,,,36.0,39.0,lab,10"]
    st = _study(tmp_path, rows, PARAMS_MU_MR, extra="verify_packings = 3")
    out = tmp_path / "out"
    res = cal.calibrate(st, str(out), executor=AnalyticExecutor(angle), progress=False)
    assert {"parity.png", "convergence.png", "posterior.png"} <= set(figs)

    # parity: per row an error bar x = the row's uncertainty (interval: half its range), y = the SE used
    (ax,) = figs["parity.png"].axes
    bars = [c for c in ax.containers if c.has_xerr and c.has_yerr]
    assert len(bars) == len(res["rows"])
    texts = {t.get_text(): t.xy for t in ax.texts}
    for r, c in zip(res["rows"], bars):
        (xseg,), (yseg,) = [lc.get_segments() for lc in c.lines[2]]
        half_x = 0.3 if r["id"] == "r1" else 1.5
        assert xseg[1][0] - xseg[0][0] == pytest.approx(2 * half_x)
        assert yseg[1][1] - yseg[0][1] == pytest.approx(2 * r["standard_error_used"])
        assert yseg[0][1] + r["standard_error_used"] == pytest.approx(r["simulated"])
        assert texts[r["id"]][1] == pytest.approx(r["simulated"])   # each point labelled with its row
    dots = _labelled(ax, "one packing") + [ln for ln in ax.get_lines() if ln.get_label().startswith("_")
                                           and ln.get_marker() == "."]
    plotted = sorted(v for ln in dots for v in ln.get_ydata())
    assert plotted == pytest.approx(sorted(v for r in res["rows"] for v in r["packing_values"]))
    assert "measured angle_of_repose_deg" in ax.get_xlabel() and "simulated" in ax.get_ylabel()

    # convergence: the run index on x, every simulated set's largest error, the best so far
    (ax,) = figs["convergence.png"].axes
    assert ax.get_xlabel().startswith("run index")
    with open(out / "evaluations.csv", newline="") as f:
        ev = [e for e in csv_mod.DictReader(f) if e["stage"] != "verify" and e["max_relative_error"]]
    (sets,) = _labelled(ax, "simulated set (one packing)")
    assert sorted(sets.get_ydata()) == pytest.approx(sorted(100 * float(e["max_relative_error"]) for e in ev))
    xs = list(sets.get_xdata())
    assert xs == sorted(xs) and xs[-1] <= res["runs"]
    (best,) = _labelled(ax, "best so far")
    ys = list(best.get_ydata())
    assert all(b <= a for a, b in zip(ys, ys[1:])) and min(ys) == pytest.approx(min(sets.get_ydata()))
    (verified,) = _labelled(ax, "best set, mean of 3 packings")
    assert verified.get_ydata()[0] == pytest.approx(100 * res["best"]["max_relative_error"])

    # posterior: the friction-rolling friction plane with every simulated set, the best and the mean
    ax = figs["posterior.png"].axes[2]          # row 1, column 0 of the 2 x 2 grid
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("friction", "rolling_friction")
    (prop,) = _labelled(ax, "simulated: proposal")
    got = sorted(zip(prop.get_xdata(), prop.get_ydata()))
    want = sorted((float(e["friction"]), float(e["rolling_friction"])) for e in ev)
    assert got == pytest.approx(want)
    with open(out / "runs.csv", newline="") as f:
        design = [r for r in csv_mod.DictReader(f) if r["stage"] == "design"]
    (des,) = _labelled(ax, "simulated: design run")
    assert len(des.get_xdata()) == len(design) > 0
    (b,) = _labelled(ax, "best simulated")
    assert (b.get_xdata()[0], b.get_ydata()[0]) == pytest.approx(
        (res["best"]["theta"]["friction"], res["best"]["theta"]["rolling_friction"]))
    (pm,) = _labelled(ax, "posterior mean")
    post = res["posterior"]["parameters"]
    assert (pm.get_xdata()[0], pm.get_ydata()[0]) == pytest.approx(
        (post["friction"]["mean"], post["rolling_friction"]["mean"]))
    assert ax.get_xlim() == pytest.approx(tuple(post["friction"]["prior_range"]))


def test_the_caveats_say_the_seed_targets_are_rocky_results(tmp_path):
    """Issue 18, item 1: a row taken from materials/measurements/seed_carajas.csv (the seed's numbers,
    Rocky DEM results) is said to be one in report.md's caveats, and a lab row is not, even when its
    note mentions Rocky."""
    import csv as csv_mod
    seed_csv = os.path.join(os.path.dirname(MAIN_STUDY), "..", "..", "..", "materials", "measurements",
                            "seed_carajas.csv")
    with open(seed_csv, newline="") as f:
        seed = [r for r in csv_mod.DictReader(ln for ln in f if not ln.startswith("#"))
                if r["test"] == "cylinder_lift" and r["material"] == "hematite_friable"]
    assert len(seed) == 1, seed
    r = seed[0]
    header = "id,material,test,quantity,value,uncertainty,min,max,source,moisture_pct,note"

    def q(s):
        return '"%s"' % s.replace('"', '""')
    rows = [",".join([r["id"], r["material"], r["test"], r["quantity"], r["value"], r["uncertainty"], r["min"],
                      r["max"], q(r["source"]), r["moisture_pct"], q(r["note"])]),
            "lab1,hematite_friable,cylinder_lift,angle_of_repose_deg,37.0,0.3,,,our lab book 3,10,"
            "mean of 5 heaps (our Rocky model of the same test read 35 deg)"]
    st = _study(tmp_path, rows, PARAMS_MU, header=header)
    cal.calibrate(st, str(tmp_path / "out"), executor=AnalyticExecutor(_angle), progress=False, write_plots=False)
    md = (tmp_path / "out" / "report.md").read_text()
    caveats = md[md.index("## Caveats"):md.index("## What the data can and cannot separate")]
    lines = {ln.split("`")[1]: ln for ln in caveats.splitlines() if ln.startswith("* `")}
    assert "a Rocky DEM result of the seed paper, not a laboratory measurement" in lines[r["id"]]
    assert "Rocky DEM result" not in lines["lab1"] and "our lab book 3" in lines["lab1"]
