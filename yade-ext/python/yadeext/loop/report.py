"""loop.json's companions: the parity and residual plots, and report.md."""
import json
import os

from yadeext.calibration import report as cal_report

__all__ = ["plots", "report_md"]


def plots(out_dir, data, rows_before, rows_after, study, result):
    out = {"parity": os.path.basename(cal_report.plot_parity(
        rows_before, os.path.join(out_dir, "parity_before_after.png"),
        "%s: parity before/after the loop" % study["name"], study["calibration"]["criterion_relative"],
        rows_after=rows_after, label_before="declared model",
        label_after="with %s" % result["added_effect"]["name"] if result.get("added_effect") else "after"))}
    conds = ["test"] + sorted({c for m in data for c in m.conditions})
    for c in conds:
        rb = [dict(r, conditions=dict(r["conditions"], test=r["test"])) for r in rows_before]
        ra = [dict(r, conditions=dict(r["conditions"], test=r["test"])) for r in rows_after] if rows_after else None
        if len({str(r["conditions"].get(c)) for r in rb if r["conditions"].get(c) is not None}) < 2:
            continue
        out["residual_vs_" + c] = os.path.basename(cal_report.plot_residuals(
            rb, c, os.path.join(out_dir, "residual_vs_%s.png" % c), "residual against %s" % c, rows_after=ra))
    return out


def report_md(r):
    L = ["# Loop: %s" % r["study"], "",
         "Data `%s` (%d rows). Errors are simulated − measured in the quantity's unit (zero inside an "
         "interval); RMSE and max are over the rows, with the best *simulated* parameter set of each "
         "calibration. Held-out errors: leave-one-out on the surrogates." % (os.path.basename(r["data"]), r["rows"]),
         "", "| | before | after |", "|---|---|---|"]
    L.append("| RMSE | %s | %s |" % (_f(r["rmse_before"]), _f(r["rmse_after"])))
    L.append("| max error | %s | %s |" % (_f(r["max_error_before"]), _f(r["max_error_after"])))
    L.append("| held-out RMSE | %s | %s |" % (_f(r["heldout_rmse_before"]), _f(r["heldout_rmse_after"])))
    L += ["", "## Residual dependence on the conditions (declared model)", "",
          "| condition | kind | rows | statistic | p | LOO gain | split [tol] | flagged | basis | same split as |",
          "|---|---|---|---|---|---|---|---|---|---|"]
    for t in r["dependence_tests"]:
        L.append("| %s | %s | %d | %s = %.3f | %.3g | %.2f | %.2f | %s | %s | %s |" % (
            t["condition"], t["kind"], t["rows"], t["statistic_name"], t["statistic"], t["p_value"],
            t["cv_gain"], t["amplitude_tolerances"], "**yes**" if t["flagged"] else "no", t["basis"],
            ", ".join(t.get("confounded_with", [])) or "–"))
    L += [""]
    if r.get("added_effect"):
        e = r["added_effect"]
        L += ["## Added effect", "", "**%s** for condition `%s`: %s." % (e["name"], e["condition"], e["physics"]),
              "", "Fitted: %s" % e["fitted"].get("equation", e["fitted"]), "",
              "Error reduction (RMSE): %.0f %%." % (100 * r["error_reduction"]), ""]
        if r.get("dependence_tests_after"):
            L += ["After the effect, residual dependence: " + "; ".join(
                "%s p=%.3g%s" % (t["condition"], t["p_value"], " (still flagged)" if t["flagged"] else "")
                for t in r["dependence_tests_after"]) + ".", ""]
    else:
        L += ["## No effect added", "", r.get("why_no_effect", ""), ""]
    if r["candidates_tried"]:
        L += ["Candidates tried:", ""]
        for c in r["candidates_tried"]:
            L.append("- %s" % json.dumps({k: c[k] for k in c if k != "fitted"}))
        L.append("")
    L += ["## Rows", "", "| row | test | measured | before | after |", "|---|---|---|---|---|"]
    for k, rb in enumerate(r["rows_before"]):
        ra = r["rows_after"][k] if r["rows_after"] else None
        meas = ("%.4g – %.4g" % (rb["min"], rb["max"])) if rb["measured"] is None else "%.4g ± %.2g" % (
            rb["measured"], rb["uncertainty"])
        L.append("| %s | %s | %s | %s | %s |" % (rb["id"], rb["test"], meas, _f(rb["simulated"]),
                                                 _f(ra["simulated"]) if ra else "–"))
    L += ["", "Plots: " + ", ".join("`%s`" % v for v in r["plots"].values()), ""]
    return "\n".join(L)


def _f(x):
    return "–" if x is None else "%.3g" % x
