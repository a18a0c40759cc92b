"""The study folder of a calibration: calibration.json, runs.csv, evaluations.csv, surrogate.pkl,
the plots (parity, convergence, posterior, sensitivity, residuals) and report.md with the closing
parameter table."""
import csv
import math
import os

import numpy as np

from yadeext.calibration.study import group_name
from yadeext.util import atomic_path, write_bytes_atomic, write_json_atomic, write_text_atomic

__all__ = ["write_outputs", "write_plots_and_report", "plot_all", "report_md", "parameter_table", "plot_parity", "plot_residuals"]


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


def plot_parity(rows, path, title, criterion, rows_after=None, label_before="before", label_after="after"):
    """Simulated vs measured (intervals as bars), with the +-criterion band."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 5.2))
    sets = [(rows, label_before, "C0", "o")] + ([(rows_after, label_after, "C3", "s")] if rows_after else [])
    lo_all, hi_all = [], []
    for rs, lab, col, mk in sets:
        for k, r in enumerate(rs):
            if r["simulated"] is None:
                continue
            if r["measured"] is None:
                x, xe = 0.5 * (r["min"] + r["max"]), 0.5 * (r["max"] - r["min"])
            else:
                x, xe = r["measured"], r["uncertainty"] or 0.0
            ax.errorbar(x, r["simulated"], xerr=xe, fmt=mk, color=col, ms=5, capsize=3,
                        label=lab if k == 0 else None, alpha=0.85)
            lo_all += [x - xe, r["simulated"]]
            hi_all += [x + xe, r["simulated"]]
    if lo_all:
        a, b = min(lo_all), max(hi_all)
        pad = 0.08 * (b - a + 1e-9)
        a, b = a - pad, b + pad
        xs = np.linspace(a, b, 10)
        ax.plot(xs, xs, "k-", lw=1)
        ax.fill_between(xs, xs * (1 - criterion), xs * (1 + criterion), color="0.85",
                        label="±%g %% (seed criterion)" % (100 * criterion))
        ax.set_xlim(a, b)
        ax.set_ylim(a, b)
    ax.set_xlabel("measured (interval: bar)")
    ax.set_ylabel("simulated")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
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


def plot_convergence(cal, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    best, xs = math.inf, []
    vals = []
    for e in cal.evaluations:
        runs_so_far = e["runs_after"]  # the sets of one batch share the count at its end
        mre = e["max_relative_error"]
        vals.append(100 * mre if mre is not None else np.nan)
        best = min(best, vals[-1]) if not np.isnan(vals[-1]) else best
        xs.append((runs_so_far, best))
    ax.plot([x for x, _ in xs], vals, "o", color="C0", label="simulated set")
    ax.plot([x for x, _ in xs], [b for _, b in xs], "-", color="C3", label="best so far")
    ax.axhline(100 * cal.cal["criterion_relative"], color="k", ls="--", lw=1, label="criterion")
    ax.set_xlabel("runs (design + proposals)")
    ax.set_ylabel("largest relative error [%]")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.legend(fontsize=8)
    ax.set_title("Convergence", fontsize=10)
    return _save(fig, path)


def plot_posterior(cal, res, path):
    plt = _plt()
    names = cal.model.names
    d = len(names)
    post = getattr(cal, "posterior_samples", None)
    if post is None:
        return None
    vals, w = post["vals"], post["w"]
    rng = np.random.default_rng(0)
    idx = rng.choice(len(w), size=min(2000, len(w)), p=w)
    fig, axes = plt.subplots(d, d, figsize=(2.4 * d + 1, 2.4 * d + 1), squeeze=False)
    best = res["best"]["theta"]
    for i in range(d):
        for j in range(d):
            ax = axes[i, j]
            if i == j:
                ax.hist(vals[:, i], bins=30, weights=w, color="C0")
                ax.axvline(best[names[i]], color="C3")
                p = res["posterior"]["parameters"][names[i]]
                ax.axvspan(p["q05"], p["q95"], color="C1", alpha=0.2)
            elif i > j:
                ax.plot(vals[idx, j], vals[idx, i], ".", ms=1.5, alpha=0.4, color="C0")
                ev = np.array([[e["theta"][names[j]], e["theta"][names[i]]] for e in cal.evaluations])
                ax.plot(ev[:, 0], ev[:, 1], "k+", ms=5)
                ax.plot(best[names[j]], best[names[i]], "*", color="C3", ms=10)
            else:
                ax.axis("off")
            if i == d - 1:
                ax.set_xlabel(names[j], fontsize=8)
            if j == 0 and i > 0:
                ax.set_ylabel(names[i], fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle("Posterior (surrogate), 90 % band shaded; + simulated sets, * best", fontsize=10)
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
                                "%s: best set" % res["study"], res["criterion_relative"])
    out["convergence"] = plot_convergence(cal, os.path.join(out_dir, "convergence.png"))
    p = plot_posterior(cal, res, os.path.join(out_dir, "posterior.png"))
    if p:
        out["posterior"] = p
    s = plot_sensitivity(res, os.path.join(out_dir, "sensitivity.png"))
    if s:
        out["sensitivity"] = s
    return {k: os.path.basename(v) for k, v in out.items()}


def report_md(res):
    L = ["# Calibration: %s" % res["study"], ""]
    L.append("Study file `%s`, data `%s`. Stop: **%s** after %d runs (%d from the cache, %d failed), "
             "%d parameter sets simulated, %.0f s." % (os.path.basename(res["study_file"]),
                                                      os.path.basename(res["data"]), res["stop_reason"],
                                                      res["runs"], res["runs_cached"], res["runs_failed"],
                                                      res["parameter_sets_simulated"], res["wall_time_s"]))
    L.append("")
    L.append("Every measurement %s the seed's %g %% criterion with the best simulated set."
             % ("meets" if res["meets_criterion"] else "does **not** meet", 100 * res["criterion_relative"]))
    L += ["", "## Best set and posterior", "", "| parameter | best | posterior mean | 90 % band | band / range |",
          "|---|---|---|---|---|"]
    for n, v in res["best"]["theta"].items():
        p = res["posterior"]["parameters"][n]
        L.append("| %s | %.4g | %.4g | %.4g – %.4g | %.2f |" % (n, v, p["mean"], p["q05"], p["q95"],
                                                                p["band_fraction_of_range"]))
    for e in res["best"]["effects"]:
        if e.get("equation"):
            L.append("")
            L.append("Effect `%s`: %s" % (e["effect"], e["equation"]))
    L += ["", "## Errors of the best set", "", "| row | test | measured | simulated | error | rel. error | meets |",
          "|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        meas = ("%.4g – %.4g" % (r["min"], r["max"])) if r["measured"] is None else (
            "%.4g ± %.2g" % (r["measured"], r["uncertainty"]))
        L.append("| %s | %s | %s | %s | %s | %s | %s |" % (
            r["id"], r["test"], meas, "%.3g" % r["simulated"] if r["simulated"] is not None else "failed",
            "%+.3g" % r["error"] if r["error"] is not None else "–",
            "%+.1f %%" % (100 * r["relative_error"]) if r["relative_error"] is not None else "–",
            "yes" if r["meets_criterion"] else "no"))
    L.append("")
    L.append("RMSE %s, largest |error| %s (%s)." % (
        "%.3g" % res["best"]["rmse"] if res["best"]["rmse"] is not None else "n/a",
        "%.3g" % res["best"]["max_abs_error"] if res["best"]["max_abs_error"] is not None else "n/a",
        res["best"].get("errors_are", "one packing per case")))
    sp = res["best"].get("single_packing")
    if res.get("verify_packings", 1) > 1 and sp:
        L.append("The search's single packing at the same set: RMSE %s, largest |error| %s. Packing values "
                 "per row are in calibration.json (`packing_values`)." % (
                     "%.3g" % sp["rmse"] if sp["rmse"] is not None else "n/a",
                     "%.3g" % sp["max_abs_error"] if sp["max_abs_error"] is not None else "n/a"))
    worth = [r for r in res["rows"] if r.get("packings_worth") is not None]
    if worth:
        L += ["", "How many packings each row is worth (n = (simulation scatter / the row's 1-sigma)^2: the "
              "mean of n packings is as precise as the row; an interval's 1-sigma is its width / sqrt(12)): "
              + ", ".join("%s %.2g (scatter %.2g, row %.2g)" % (r["id"], r["packings_worth"],
                                                                 r["simulation_scatter_per_run"], r["row_sd"])
                          for r in worth) + ". The errors above are of %s." % res["best"].get(
                              "errors_are", "one packing per case")]
    L += ["", "## What the data can and cannot separate", "", res["identifiability"]["summary"] + ".", ""]
    L.append("Simulation scatter (GP white noise, floored): " + ", ".join(
        "%s %.3g" % (g, s) for g, s in res["simulation_scatter"].items()) + ".")
    L += ["", "Plots: " + ", ".join("`%s`" % v for v in res.get("plots", {}).values()), "",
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
    lines.append("%-18s %-14s %-22s %10s %10s %8s" % ("row", "test", "measured", "simulated", "error",
                                                     "<= %g %%" % (100 * res["criterion_relative"])))
    for r in res["rows"]:
        meas = ("%.4g-%.4g" % (r["min"], r["max"])) if r["measured"] is None else (
            "%.4g +- %.2g" % (r["measured"], r["uncertainty"]))
        lines.append("%-18s %-14s %-22s %10s %10s %8s" % (
            r["id"], r["test"], meas, "%.3g" % r["simulated"] if r["simulated"] is not None else "failed",
            "%+.3g" % r["error"] if r["error"] is not None else "-", "yes" if r["meets_criterion"] else "NO"))
    lines.append("")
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
