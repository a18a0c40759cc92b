"""The study folder of a calibration: calibration.json, runs.csv, evaluations.csv, surrogate.pkl,
the plots (parity, convergence, posterior, sensitivity, residuals) and report.md with the closing
parameter table. The judgements report.md states (row verdicts, parameter sentences, which set to
use) are yadeext.calibration.verdict's; this module only writes them."""
import csv
import math
import os

import numpy as np

from yadeext.calibration import verdict
from yadeext.calibration.study import group_name
from yadeext.util import atomic_path, write_bytes_atomic, write_json_atomic, write_text_atomic

__all__ = ["write_outputs", "write_plots_and_report", "plot_all", "report_md", "parameter_table", "plot_parity",
           "plot_residuals", "plot_convergence", "plot_posterior", "overrides_table"]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return path


def _row_x(r):
    """A row's measured centre and half-width (interval) or 1-sigma (value row), for the x axis."""
    if r["measured"] is None:
        return 0.5 * (r["min"] + r["max"]), 0.5 * (r["max"] - r["min"])
    return r["measured"], r["uncertainty"] or 0.0


def plot_parity(rows, path, title, criterion, rows_after=None, label_before="before", label_after="after"):
    """Simulated vs measured: the measured interval (or 1-sigma) as the x bar, the mean over the
    packings with its standard error as the y bar, each packing as a small dot, each row labelled;
    the +-criterion band about the diagonal."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 5.6))
    sets = [(rows, label_before, "C0", "o")] + ([(rows_after, label_after, "C3", "s")] if rows_after else [])
    lo_all, hi_all = [], []
    dots_labelled = band_labelled = False
    for rs, lab, col, mk in sets:
        labelled = False
        for r in rs:
            if r["simulated"] is None:
                continue
            x, xe = _row_x(r)
            se = r.get("standard_error_used", r.get("packing_std_error"))
            ax.errorbar(x, r["simulated"], xerr=xe, yerr=se if se else None, fmt=mk, color=col, ms=5, capsize=3,
                        label=(lab + (" (mean ± SE over packings)" if se else "")) if not labelled else None,
                        alpha=0.9)
            labelled = True
            vals = [v for v in (r.get("packing_values") or []) if v is not None]
            if len(vals) > 1:
                ax.plot([x] * len(vals), vals, ".", color=col, ms=4, alpha=0.6, mfc="none",
                        label="one packing" if not dots_labelled else None)
                dots_labelled = True
            ax.annotate(r["id"], (x, r["simulated"]), textcoords="offset points", xytext=(6, -10), fontsize=7,
                        color=col)
            cb = r.get("criterion_band")
            if cb:  # what the row's verdict needs of the mean (an interval's band is not the diagonal's)
                ax.plot([x, x], cb, "-", color="C2", lw=6, alpha=0.25, solid_capstyle="butt",
                        label="criterion band of the row" if not band_labelled else None)
                band_labelled = True
                lo_all.append(cb[0])
                hi_all.append(cb[1])
            lo_all += [x - xe, r["simulated"] - (se or 0.0)] + vals
            hi_all += [x + xe, r["simulated"] + (se or 0.0)] + vals
    if lo_all:
        a, b = min(lo_all), max(hi_all)
        pad = 0.08 * (b - a + 1e-9)
        a, b = a - pad, b + pad
        xs = np.linspace(a, b, 10)
        ax.plot(xs, xs, "k-", lw=1)
        ax.fill_between(xs, xs * (1 - criterion), xs * (1 + criterion), color="0.88",
                        label="±%g %% about the diagonal" % (100 * criterion))
        ax.set_xlim(a, b)
        ax.set_ylim(a, b)
    q = sorted({r.get("quantity", "") for r in rows if r.get("quantity")})
    ax.set_xlabel("measured %s (interval: bar = its range)" % ", ".join(q))
    ax.set_ylabel("simulated %s" % ", ".join(q))
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    return _save(fig, path)


def plot_residuals(rows, condition, path, title, rows_after=None):
    """Residual (simulated - measured centre) against one condition column."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 3.8))
    for rs, lab, col, mk in [(rows, "before", "C0", "o")] + ([(rows_after, "after", "C3", "s")] if rows_after else []):
        xs, ys = [], []
        for r in rs:
            c = r["conditions"].get(condition)
            if r["simulated"] is None or c is None:
                continue
            centre = r["measured"] if r["measured"] is not None else 0.5 * (r["min"] + r["max"])
            xs.append(c)
            ys.append(r["simulated"] - centre)
        if not xs:
            continue
        if all(isinstance(x, (int, float)) for x in xs):
            ax.plot(xs, ys, mk, color=col, label=lab)
        else:
            levels = sorted(set(map(str, xs)))
            pos = [levels.index(str(x)) for x in xs]
            ax.plot(pos, ys, mk, color=col, label=lab)
            ax.set_xticks(range(len(levels)))
            ax.set_xticklabels(levels)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel(condition)
    ax.set_ylabel("residual (simulated - measured centre)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_convergence(cal, path, res=None):
    """Largest relative error of every simulated set against the runs used when it was done, the best
    so far as a step line, sets with a failed run (no slope) marked at the top, and the best set's
    figure over its verification packings (res) at the end."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    xs, vals, best_so_far, failed = [], [], [], []
    best = math.inf
    for e in cal.evaluations:
        if e["stage"] == "verify":
            continue
        x = e.get("runs_after", len(xs) + 1)  # the sets of one batch share the count at its end
        mre = e["max_relative_error"]
        if mre is None:
            failed.append(x)
        else:
            xs.append(x)
            vals.append(100 * mre)
            best = min(best, 100 * mre)
        best_so_far.append((x, best))
    top = max(vals + [100 * cal.cal["criterion_relative"]]) * 1.5 + 1.0
    if vals:
        ax.plot(xs, vals, "o", color="C0", ms=4, label="simulated set (one packing)")
    if failed:
        ax.plot(failed, [top] * len(failed), "x", color="C3", label="set with a run without a value")
    fin = [(x, b) for x, b in best_so_far if math.isfinite(b)]
    if fin:
        ax.step([x for x, _ in fin], [b for _, b in fin], where="post", color="C1", label="best so far")
    if res is not None and res.get("verify_packings", 1) > 1 and res["best"].get("max_relative_error") is not None:
        ax.plot([cal.runs_used()], [100 * res["best"]["max_relative_error"]], "D", color="C2", ms=6,
                label="best set, mean of %d packings" % res["verify_packings"])
    n_design = sum(1 for r in cal.runs if r.get("stage") == "design")
    if n_design:
        ax.axvspan(0.5, n_design + 0.5, color="0.92", label="design runs (one test each: no set error)")
    ax.axhline(100 * cal.cal["criterion_relative"], color="k", ls="--", lw=1, label="criterion")
    ax.set_xlim(0.5, max(cal.runs_used(), 1) + 0.5)
    ax.set_xlabel("run index (runs used: design + proposals + verification)")
    ax.set_ylabel("largest relative error over the rows [%]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.legend(fontsize=7)
    ax.set_title("Convergence (0 %: every row inside its interval)", fontsize=10)
    return _save(fig, path)


def plot_posterior(cal, res, path):
    """The posterior (importance weights on the surrogate) as histograms and scatter over each pair,
    with every simulated set drawn on it: design, optimisation proposals, sets with a failed run,
    the best simulated set and the posterior mean; axes span the parameters' ranges."""
    plt = _plt()
    names = cal.model.names
    d = len(names)
    post = getattr(cal, "posterior_samples", None)
    if post is None:
        return None
    vals, w = post["vals"], post["w"]
    rng = np.random.default_rng(0)
    idx = rng.choice(len(w), size=min(2000, len(w)), p=w)
    fig, axes = plt.subplots(d, d, figsize=(2.6 * d + 1.2, 2.6 * d + 1.2), squeeze=False)
    best = res["best"]["theta"]
    pm = {n: res["posterior"]["parameters"][n]["mean"] for n in names}
    # the simulated sets: every proposal (all tests) and every design run (one test each; its
    # effective inputs are the parameters when the model has no effects)
    evs = [{"theta": e["theta"], "kind": "proposal" if math.isfinite(e["nll"]) else "failed"}
           for e in cal.evaluations if e["stage"] != "verify"]
    for r in cal.runs:
        if r.get("stage") == "design" and all(("input:" + n) in r for n in names):
            evs.append({"theta": {n: r["input:" + n] for n in names},
                        "kind": "design" if r.get("status") == "ok" else "failed"})
    kinds = [("design run", "k", "+", lambda e: e["kind"] == "design"),
             ("proposal", "C2", "x", lambda e: e["kind"] == "proposal"),
             ("a run without a value", "C3", "v", lambda e: e["kind"] == "failed")]
    rngs = {n: res["posterior"]["parameters"][n]["prior_range"] for n in names}
    for i in range(d):
        for j in range(d):
            ax = axes[i, j]
            if i == j:
                ax.hist(vals[:, i], bins=30, weights=w, color="C0")
                p = res["posterior"]["parameters"][names[i]]
                ax.axvspan(p["q05"], p["q95"], color="C1", alpha=0.2, label="90 % band")
                ax.axvline(best[names[i]], color="C3", label="best simulated")
                ax.axvline(pm[names[i]], color="C1", ls="--", label="posterior mean")
                for lab, col, mk, sel in kinds:  # the simulated sets as a rug along the axis
                    xs_ = [e["theta"][names[i]] for e in evs if sel(e)]
                    if xs_:
                        ax.plot(xs_, [0.0] * len(xs_), "|", color=col, ms=16, mew=2, clip_on=False,
                                label="simulated: " + lab)
                ax.set_xlim(*rngs[names[i]])
                if i == 0:
                    ax.legend(fontsize=6)
            elif i > j:
                ax.plot(vals[idx, j], vals[idx, i], ".", ms=1.5, alpha=0.4, color="C0")
                for lab, col, mk, sel in kinds:
                    ev = np.array([[e["theta"][names[j]], e["theta"][names[i]]] for e in evs if sel(e)])
                    if len(ev):
                        ax.plot(ev[:, 0], ev[:, 1], mk, color=col, ms=5, label="simulated: " + lab)
                ax.plot(best[names[j]], best[names[i]], "*", color="C3", ms=11, label="best simulated")
                ax.plot(pm[names[j]], pm[names[i]], "P", color="C1", ms=8, label="posterior mean")
                ax.set_xlim(*rngs[names[j]])
                ax.set_ylim(*rngs[names[i]])
                if i == 1 and j == 0:
                    ax.legend(fontsize=6, loc="best")
            else:
                ax.axis("off")
            if i == d - 1:
                ax.set_xlabel(names[j], fontsize=8)
            if j == 0 and i > 0:
                ax.set_ylabel(names[i], fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle("Posterior (on the surrogates) with every simulated set; 90 % band shaded", fontsize=10)
    return _save(fig, path)


def plot_sensitivity(res, path):
    sob = res.get("sobol_indices") or {}
    if not sob:
        return None
    plt = _plt()
    keys = list(sob)
    names = list(next(iter(sob.values()))["ST"])
    fig, ax = plt.subplots(figsize=(1.2 + 1.4 * len(keys) * len(names) / 2, 3.6))
    width = 0.8 / max(1, len(names))
    for j, n in enumerate(names):
        ax.bar(np.arange(len(keys)) + j * width, [sob[k]["ST"][n] for k in keys], width, label=n)
    ax.set_xticks(np.arange(len(keys)) + 0.4 - width / 2)
    ax.set_xticklabels(keys, fontsize=7, rotation=20)
    ax.set_ylabel("total Sobol index (surrogate)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def plot_all(out_dir, cal, res):
    out = {}
    out["parity"] = plot_parity(res["rows"], os.path.join(out_dir, "parity.png"),
                                "%s: best simulated set" % res["study"], res["criterion_relative"],
                                label_before="best simulated set")
    out["convergence"] = plot_convergence(cal, os.path.join(out_dir, "convergence.png"), res)
    p = plot_posterior(cal, res, os.path.join(out_dir, "posterior.png"))
    if p:
        out["posterior"] = p
    s = plot_sensitivity(res, os.path.join(out_dir, "sensitivity.png"))
    if s:
        out["sensitivity"] = s
    return {k: os.path.basename(v) for k, v in out.items()}


def _g(x, fmt="%.3g"):
    return fmt % x if isinstance(x, (int, float)) and math.isfinite(x) else "–"


def _measured(r):
    return ("%.4g – %.4g" % (r["min"], r["max"])) if r["measured"] is None else (
        "%.4g ± %.2g" % (r["measured"], r["uncertainty"] or 0.0))


def _band(b):
    return "%.3g – %.3g" % tuple(b) if b else "–"


def _value(v):
    return "%g" % v if isinstance(v, float) else str(v)


def _row_section(r, criterion):
    """One row: every packing's value (with its run's heap pictures), the mean ± SE, the bands and the
    verdict with its reason."""
    L = ["### %s (%s, %s reading)" % (r["id"], r["test"], r.get("convention") or "the test's"), "",
         "Measured %s (%s); criterion band %s." % (_measured(r), r["quantity"], _band(r.get("criterion_band"))), ""]
    runs = r.get("packing_runs") or [{"packing": k + 1, "packing_seed": s, "value": v, "pictures": [],
                                      "side_angles_deg": None}
                                     for k, (v, s) in enumerate(zip(r.get("packing_values") or [r["simulated"]],
                                                                    r.get("packing_seeds") or [None] * 64))]
    L += ["| packing | seed | simulated | sides | heap picture |", "|---|---|---|---|---|"]
    for e in runs:
        sides = e.get("side_angles_deg")
        L.append("| %d%s | %s | %s | %s | %s |" % (
            e["packing"], " (search)" if e["packing"] == 1 else " (verify)", e.get("packing_seed") if
            e.get("packing_seed") is not None else "–", _g(e["value"]) if e["value"] is not None else "no value",
            " / ".join("%s %.1f" % (k, v) for k, v in sides.items()) if sides else "–",
            ", ".join("[%s](%s)" % (os.path.relpath(p, e["folder"]) if e.get("folder") else os.path.basename(p), p)
                      for p in e.get("pictures") or []) or "–"))
    for e in runs:
        inner = e.get("run_packings")
        if inner:
            L += ["", "Packing %d's run is itself the mean of the test's %d packings (`run.packings`): %s." % (
                e["packing"], len(inner), "; ".join("seed %s: %s%s" % (
                    q["packing_seed"], _g(q["value"]) if q["value"] is not None else "no value",
                    " (%s)" % " / ".join("%s %.1f" % kv for kv in q["side_angles_deg"].items())
                    if q.get("side_angles_deg") else "") for q in inner))]
    gp = r.get("gp_at_set") or {}
    L += ["", "Mean %s ± %s (SE used: the larger of the packings' own and the learned scatter %s / sqrt(%d)); "
          "the mean's 90 %% band %s; the surrogate at this set %s, 90 %% band %s; the posterior's 90 %% band of "
          "this row's prediction %s." % (
              _g(r["simulated"]), _g(r.get("standard_error_used")), _g(r.get("simulation_scatter_per_run")),
              max(r.get("packings_used") or 1, 1), _band(r.get("mean_band_90")), _g(gp.get("mean")),
              _band(r.get("gp_band_90")), _band((r.get("predicted_band_90") or [None, None, None])[0::2]
                                                if r.get("predicted_band_90") else None)), "",
          "**Verdict: %s** — %s." % (verdict.VERDICT_TEXT[r["verdict"]], r["reason"]), ""]
    for d in r.get("side_disagreements") or []:
        L += ["The sides of packing %d's heap differ by %.1f° (%s), more than the %g %% criterion's %.2g° at this "
              "row: its angle is the mean of readings that disagree by more than the row may be off (an asymmetric "
              "heap; docs/calibration.md, \"Reading the report\")." % (
                  d["packing"], d["difference"], " / ".join("%s %.1f" % kv for kv in d["sides"].items()),
                  100 * criterion, d["tolerance"]), ""]
    return L


def overrides_table(res):
    """The study's changes to its test files (reduced rigs, threads, fixed paths) as a markdown table."""
    L = ["| test | setting | study's value | test file's value |", "|---|---|---|---|"]
    for name, t in (res.get("tests") or {}).items():
        for o in t["overrides"]:
            own = o.get("file_path", o["path"])
            L.append("| %s | `%s` | %s | %s |" % (name, o["path"], _value(o["value"]),
                                                 (_value(o["file_value"]) + ("" if own == o["path"] else
                                                                             " (as `%s`)" % own))
                                                 if o["in_file"] else "not set (default %s)" % _value(o["file_value"])))
        if not t["overrides"]:
            L.append("| %s | (none: the test file as it is) | | |" % name)
    return L


def _caveats(res):
    L = ["## Caveats", "", "**Rig size and the study's overrides.** The simulations ran on the test files with "
         "these changes (a reduced rig differs from the full one by a few degrees: docs/repose_tests.md; a "
         "calibrated value carries the rig it was fitted on):", ""]
    L += overrides_table(res)
    rigs = res.get("rigs_as_run") or {}
    for name, info in rigs.items():
        dims = ", ".join("%s %s" % (k, _value(v)) for k, v in sorted(info["rig"].items())
                         if k.endswith("_m") and isinstance(v, (int, float)))
        if dims:
            L += ["", "Rig of `%s` as it ran (SI, from the best set's result.json): %s." % (name, dims)]
    L += ["", "**What the targets are.**"]
    for r in res["rows"]:
        note = r.get("note") or ""
        txt = "* `%s`: %s." % (r["id"], r.get("source") or "no source given")
        # a seed row (materials/measurements/seed_carajas.csv: its source cites the seed, its note says the
        # range is the seed's Rocky result); a row of one's own that merely mentions Rocky is not one
        if (r.get("source") or "").lower().startswith("seed") and "Rocky" in note + (r.get("source") or ""):
            txt += (" This target is itself a Rocky DEM result of the seed paper, not a laboratory measurement "
                    "(docs/measurements.md): matching it checks this engine against Rocky with the seed's "
                    "parameters, not against the ore.")
        if str(r.get("conditions", {}).get("label_ambiguous", "")).lower() == "yes":
            txt += (" Its material label is ambiguous (docs/seed_data.md, conflict 4: friable hematite or a "
                    "hematite blend).")
        L.append(txt)
    readings = {n: t.get("materials", {}).get("dynamic_column_as") for n, t in (res.get("tests") or {}).items()}
    readings = {n: v for n, v in readings.items() if v}
    if readings:
        L.append("* The seed's pair cards head a coefficient \"Dynamic Friction\" that its conclusions call rolling "
                 "resistance (docs/seed_data.md, conflict 1); these runs read it as: %s."
                 % ", ".join("%s `%s`" % kv for kv in readings.items()))
    L += ["", "**Angle convention.** Each row is read under its own convention or its test's "
          "(docs/angle_measurement.md, \"Conventions\"); a lab reading (H/R, a hand-fitted flank) may "
          "differ by several degrees:"]
    seen = set()
    for r in res["rows"]:
        c = r.get("convention")
        key = (r["test"], c)
        if key in seen:
            continue
        seen.add(key)
        d = (rigs.get(r["test"]) or {}).get("definition") if (rigs.get(r["test"]) or {}).get("convention") == c else None
        L.append("* %s: `%s`%s." % (r["test"], c, " — " + d if d else ""))
    if res.get("convention_systematic"):
        L.append("* rows of unknown convention: see `convention_systematic` (the parameters under every "
                 "convention).")
    L += ["", "**The surrogate.** The posterior, the 90 % bands of the surrogate and the Sobol indices are on "
          "the Gaussian processes, not on runs: they are as good as the surrogates (docs/calibration.md, "
          "\"Approximations\").", ""]
    return L


def report_md(res):
    L = ["# Calibration: %s" % res["study"], ""]
    L.append("Study file `%s`, data `%s`. Stop: **%s** after %d runs (%d from the cache, %d failed), "
             "%d parameter sets simulated, %.0f s. Rows are judged on %s." % (
                 os.path.basename(res["study_file"]), os.path.basename(res["data"]), res["stop_reason"],
                 res["runs"], res["runs_cached"], res["runs_failed"], res["parameter_sets_simulated"],
                 res["wall_time_s"], res["best"].get("errors_are", "one packing per case")))
    if res["stop_reason"] == "criterion":
        L.append("(The search stops when one packing per case meets the %g %% criterion; the verdict below is "
                 "on the mean of the packings and its scatter, and is the one that counts.)"
                 % (100 * res["criterion_relative"]))
    L += ["", "**Verdict.** " + res["verdict_summary"] + " (Criterion: the seed's %g %%; a row passes only when "
          "its mean is inside the criterion band and the 90 %% bands of the mean and of the surrogate lie inside "
          "it: docs/calibration.md, \"Reading the report\".)" % (100 * res["criterion_relative"]), ""]
    L += ["## Which set to use", "", res["set_to_use"]["text"], "",
          "| parameter | best simulated | posterior mean (not simulated) | posterior 90 % band | band / range | "
          "determined |", "|---|---|---|---|---|---|"]
    stm = {p["name"]: p for p in res["parameter_statements"]}
    for n, v in res["best"]["theta"].items():
        p = res["posterior"]["parameters"][n]
        L.append("| %s | %.4g | %.4g | %.4g – %.4g | %.2f | %s |" % (
            n, v, p["mean"], p["q05"], p["q95"], p["band_fraction_of_range"],
            "yes" if stm[n]["determined"] else "**no**"))
    pm = res.get("posterior_mean_set") or {}
    if pm.get("rows"):
        L += ["", "The surrogates at the posterior mean: " + "; ".join(
            "%s %s (90 %% band %s: %s)" % (i, _g(v["predicted_mean"]), _band(v["predicted_band_90"]),
                                          verdict.VERDICT_TEXT[v["verdict"]]) for i, v in pm["rows"].items()) + "."]
    L += ["", "## Parameters", ""] + ["* " + p["sentence"] for p in res["parameter_statements"]]
    for e in res["best"]["effects"]:
        if e.get("equation"):
            L += ["", "Effect `%s`: %s" % (e["effect"], e["equation"])]
    L += ["", "(Not determined: posterior 90 %% band wider than %g of the range, or largest total Sobol index "
          "below %g.)" % (verdict.BAND_FRACTION_UNDETERMINED, verdict.SOBOL_TOTAL_UNDETERMINED), ""]
    L += ["## Rows", "", "| row | test | measured | packings | mean ± SE | criterion band | verdict |",
          "|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        vals = r.get("packing_values") or [r["simulated"]]
        L.append("| %s | %s | %s | %s | %s ± %s | %s | %s |" % (
            r["id"], r["test"], _measured(r), " / ".join(_g(v) if v is not None else "none" for v in vals),
            _g(r["simulated"]), _g(r.get("standard_error_used")), _band(r.get("criterion_band")),
            verdict.VERDICT_TEXT[r["verdict"]]))
    L.append("")
    for r in res["rows"]:
        L += _row_section(r, res["criterion_relative"])
    L.append("Errors of the mean (zero inside an interval): RMSE %s, largest |error| %s (%s)." % (
        _g(res["best"]["rmse"]), _g(res["best"]["max_abs_error"]), res["best"].get("errors_are", "one packing per case")))
    sp = res["best"].get("single_packing")
    if res.get("verify_packings", 1) > 1 and sp:
        L.append("The search's single packing at the same set: RMSE %s, largest |error| %s." % (
            _g(sp["rmse"]), _g(sp["max_abs_error"])))
    worth = [r for r in res["rows"] if r.get("packings_worth") is not None]
    if worth:
        L += ["", "How many packings each row is worth (n = (simulation scatter / the row's 1-sigma)^2: the "
              "mean of n packings is as precise as the row; an interval's 1-sigma is its width / sqrt(12)): "
              + ", ".join("%s %.2g (scatter %.2g, row %.2g)" % (r["id"], r["packings_worth"],
                                                                 r["simulation_scatter_per_run"], r["row_sd"])
                          for r in worth) + "."]
    L += [""] + _caveats(res)
    L += ["## What the data can and cannot separate", "", res["identifiability"]["summary"] + ".", ""]
    L.append("Simulation scatter (GP white noise, floored): " + ", ".join(
        "%s %.3g" % (g, s) for g, s in res["simulation_scatter"].items()) + ".")
    pics = [(r["id"], e["packing"], p) for r in res["rows"] for e in (r.get("packing_runs") or [])
            for p in e.get("pictures") or []]
    L += ["", "## Heap pictures of the best set", ""]
    if pics:
        L += ["* %s, packing %d: [%s](%s)" % (i, k, p, p) for i, k, p in pics]
    else:
        L.append("None in this folder (the runs kept no heap picture).")
    L += ["", "Plots: " + ", ".join("[%s](%s)" % (v, v) for v in res.get("plots", {}).values()), "",
          "```", parameter_table(res), "```", ""]
    return "\n".join(L)


def write_outputs(out_dir, cal, res, write_report, write_plots=True):
    import pickle
    write_csv(os.path.join(out_dir, "runs.csv"), cal.runs)
    ev_rows = []
    for k, e in enumerate(cal.evaluations):
        r = {"set": k, "stage": e["stage"], "nll": e["nll"], "rmse": e["rmse"], "max_abs_error": e["max_abs_error"],
             "max_relative_error": e["max_relative_error"], "meets_criterion": e["meets_criterion"]}
        r.update(e["theta"])
        r.update({"sim:" + m.id: v for m, v in zip(cal.data, e["simulated"])})
        ev_rows.append(r)
    write_csv(os.path.join(out_dir, "evaluations.csv"), ev_rows)
    write_json_atomic(os.path.join(out_dir, "calibration.json"), dict(res), indent=2)
    write_bytes_atomic(os.path.join(out_dir, "surrogate.pkl"), pickle.dumps(
        {group_name(g): {"gp": s.gp, "inputs": s.input_names + s.numeric_conditions, "ranges": s.ranges,
                         "cond_ranges": s.cond_ranges} for g, s in cal.surrogates.items()}))
    if write_plots:
        write_plots_and_report(out_dir, cal, res, write_report)
    else:
        res["plots"] = {}
        if write_report:
            write_text_atomic(os.path.join(out_dir, "report.md"), report_md(res))


def write_plots_and_report(out_dir, cal, res, write_report=True):
    """The calibration's PNG plots (and report.md, which lists them): called by write_outputs, or later
    for a calibration written with write_plots=False (the loop's candidates) once it is chosen."""
    res["plots"] = plot_all(out_dir, cal, res)
    write_json_atomic(os.path.join(out_dir, "calibration.json"), dict(res), indent=2)
    if write_report:
        write_text_atomic(os.path.join(out_dir, "report.md"), report_md(res))


def parameter_table(res):
    """The closing table: parameter, best value, 90 % band; then each row's error."""
    lines = ["%-34s %12s %26s" % ("parameter", "best", "posterior 90 % band")]
    for name, v in res["best"]["theta"].items():
        p = res["posterior"]["parameters"][name]
        lines.append("%-34s %12.4g %12.4g .. %-12.4g" % (name, v, p["q05"], p["q95"]))
    lines.append("")
    if res.get("verify_packings", 1) > 1:
        lines.append("simulated: %s" % res["best"]["errors_are"])
    lines.append("%-18s %-14s %-22s %10s %10s  %s" % ("row", "test", "measured", "simulated", "error",
                                                     "verdict (%g %% criterion)" % (100 * res["criterion_relative"])))
    for r in res["rows"]:
        meas = ("%.4g-%.4g" % (r["min"], r["max"])) if r["measured"] is None else (
            "%.4g +- %.2g" % (r["measured"], r["uncertainty"]))
        lines.append("%-18s %-14s %-22s %10s %10s  %s" % (
            r["id"], r["test"], meas, "%.3g" % r["simulated"] if r["simulated"] is not None else "failed",
            "%+.3g" % r["error"] if r["error"] is not None else "-",
            verdict.VERDICT_TEXT[r["verdict"]] if r.get("verdict") else ("yes" if r["meets_criterion"] else "NO")))
    lines.append("")
    if res.get("verdict_summary"):
        lines.append("verdict: " + res["verdict_summary"])
        lines.append("set to use: %s (report.md, \"Which set to use\")" % res["set_to_use"]["use"].replace("_", " "))
        lines += ["  " + p["sentence"] for p in res.get("parameter_statements", []) if not p["determined"]]
    lines.append("stop: %s after %d runs (%d cached, %d failed); identifiability: %s"
                 % (res["stop_reason"], res["runs"], res["runs_cached"], res["runs_failed"],
                    res["identifiability"]["summary"]))
    return "\n".join(lines)


def write_csv(path, rows, columns=None):
    """rows (dicts) as CSV, every key a column (first-seen order), written atomically."""
    import io
    if columns is None:
        columns = []
        for r in rows:
            for k in r:
                if k not in columns:
                    columns.append(k)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    write_text_atomic(path, buf.getvalue())
