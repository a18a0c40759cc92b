"""loop.json's companions: the parity, residual and screening plots, and report.md."""
import os

from yadeext.calibration import report as cal_report
from yadeext.loop import screening

__all__ = ["plots", "report_md"]


def plots(out_dir, data, rows_before, rows_after, study, result, screens):
    label_after = ("with " + " + ".join("%s (%s)" % (e["entry"], e["form"]) for e in result["effects_added"])
                   if result.get("effects_added") else "after")
    out = {"parity": os.path.basename(cal_report.plot_parity(
        rows_before, os.path.join(out_dir, "parity_before_after.png"),
        "%s: parity before/after the loop" % study["name"], study["calibration"]["criterion_relative"],
        rows_after=rows_after, label_before="declared model", label_after=label_after))}
    conds = ["test"] + sorted({c for m in data for c in m.conditions})
    for c in conds:
        rb = [dict(r, conditions=dict(r["conditions"], test=r["test"])) for r in rows_before]
        ra = [dict(r, conditions=dict(r["conditions"], test=r["test"])) for r in rows_after] if rows_after else None
        if len({str(r["conditions"].get(c)) for r in rb if r["conditions"].get(c) is not None}) < 2:
            continue
        out["residual_vs_" + c] = os.path.basename(cal_report.plot_residuals(
            rb, c, os.path.join(out_dir, "residual_vs_%s.png" % c), "residual against %s" % c, rows_after=ra))
    for s in screens:
        resp = [screening.Response.from_dict(d) for d in s["responses"].values()]
        name = "screen_round%d_%s.png" % (s["round"], s["condition"] or "all_rows")
        p = screening.plot_responses(resp, os.path.join(out_dir, name))
        if p:
            out["screen_round%d" % s["round"]] = os.path.basename(p)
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
    L.append("| BIC (rows' errors, common scatter) | %s | %s |" % (_f(r["bic_before"], "%.1f"), _f(r["bic_after"], "%.1f")))
    L.append("| misfit (RMS error / expected scatter) | %s | %s |" % (_f(r["misfit_ratio_before"]), _f(r["misfit_ratio_after"])))
    if r["messages"]:
        L += [""] + ["**Note.** %s." % m.rstrip(".") for m in r["messages"]]
    L += ["", "## Residual dependence on the conditions (declared model)", "",
          "| condition | kind | rows | strongest statistic | p | held-out gain (form) | split [tol] | flagged | basis | same split as | associated with |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in r["dependence_tests"]:
        L.append("| %s | %s | %d | %s = %.3f | %.3g | %.2f (%s) | %.2f | %s | %s | %s | %s |" % (
            t["condition"], t["kind"], t["rows"], t["statistic_name"], t["statistic"], t["p_value"],
            t["cv_gain"], t["cv_form"], t["amplitude_tolerances"], "**yes**" if t["flagged"] else "no", t["basis"],
            ", ".join(t.get("confounded_with", [])) or "–",
            ", ".join("%s (%.2f)" % kv for kv in t.get("associated_with", {}).items()) or "–"))
    L += [""]
    if r["effects_added"]:
        L += ["## Effects added", ""]
        for e in r["effects_added"]:
            L += ["* round %d: **%s** (%s form) for condition `%s`: %s. Fitted: %s" % (
                e["round"], e["entry"], e["form"], e["condition"], e["physics"],
                e["fitted"].get("equation", e["fitted"]))]
        L += ["", "Error reduction (RMSE): %.0f %%." % (100 * r["error_reduction"]), ""]
        if r.get("dependence_tests_after"):
            L += ["After the effects, residual dependence: " + "; ".join(
                "%s p=%.3g%s" % (t["condition"], t["p_value"], " (still flagged)" if t["flagged"] else "")
                for t in r["dependence_tests_after"]) + ".", ""]
    else:
        L += ["## No effect added", "", r.get("why_no_effect", ""), ""]
    if r["candidates"]:
        L += ["## Candidates", "", "Screen score: BIC difference to the current model on the surrogates "
              "(lower is better; below 0 the candidate explains more than its parameters cost).", "",
              "| round | effect | condition | form | prior rank | screen score | screen rank | held-out RMSE | ΔBIC | accepted | why |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
        for c in sorted(r["candidates"], key=lambda c: (c["round"], c.get("screen_rank", 1e9))):
            L.append("| %d | %s | %s | %s | %d | %s | %s | %s | %s | %s | %s |" % (
                c["round"], c["name"], c["condition"] or "every row", c["form"], c["prior_rank"],
                _f(c["screen_score"], "%.1f"), c.get("screen_rank", "–"), _f(c["heldout_rmse"]),
                _f(c.get("delta_bic"), "%.1f"), "**yes**" if c["accepted"] else "no", c["why"]))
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


def _f(x, fmt="%.3g"):
    return "–" if x is None else fmt % x
