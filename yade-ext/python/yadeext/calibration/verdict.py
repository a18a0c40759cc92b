"""The report's judgements on a calibration result: each row's verdict, each parameter's sentence and
which parameter set to use.

Pure functions of calibration.json's dicts (rows, posterior, Sobol indices), so the rules can be
tested on a result built by hand. The rules and thresholds are docs/calibration.md's ("Reading the
report"):

* a row PASSES only when the mean over its packings is inside the criterion band (the 5 % band of
  a value, or the interval widened by 5 % of each bound) *and* the 90 % band of that mean and the
  surrogate's 90 % band at the set both lie inside it; a mean inside with a band reaching out is
  "not decided at this scatter"; a mean outside FAILS;
* a parameter is "not determined" when its posterior 90 % band spans more than
  BAND_FRACTION_UNDETERMINED (0.75) of its range, or when its largest total Sobol index over the rows is
  below SOBOL_TOTAL_UNDETERMINED (0.05: it moves no test); a determined one whose band spans more than
  BAND_FRACTION_LOOSE (0.5) is said to be loosely determined.
"""
import math

from yadeext.calibration.analysis import POORLY_CONSTRAINED_BAND_FRACTION

__all__ = ["Z90", "BAND_FRACTION_UNDETERMINED", "BAND_FRACTION_LOOSE", "SOBOL_TOTAL_UNDETERMINED", "EDGE_FRACTION", "PASS",
           "NOT_DECIDED", "FAIL", "VERDICT_TEXT", "criterion_band", "row_verdict", "predicted_verdict",
           "parameter_statement", "set_choice", "verdict_summary", "side_disagreements", "judge"]

Z90 = 1.6448536269514722          # half-width of a two-sided 90 % normal band, in standard deviations
# posterior 90 % band wider than this fraction of the range: the data have hardly narrowed the prior
# (a uniform prior's own 90 % band spans 0.9 of it); above BAND_FRACTION_LOOSE the sentence says "loosely"
BAND_FRACTION_UNDETERMINED = 0.75
BAND_FRACTION_LOOSE = POORLY_CONSTRAINED_BAND_FRACTION  # analysis.identifiability's "poorly constrained"
SOBOL_TOTAL_UNDETERMINED = 0.05   # largest total Sobol index over the rows below this
EDGE_FRACTION = 0.05              # a best value this close to a range end (fraction of the range) is flagged

PASS, NOT_DECIDED, FAIL = "pass", "not_decided", "fail"
VERDICT_TEXT = {PASS: "PASS", NOT_DECIDED: "not decided at this scatter", FAIL: "FAIL"}


def _finite(x):
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def _g(x):
    return "%.3g" % x if _finite(x) else "n/a"


def _span(b):
    return "%s–%s" % (_g(b[0]), _g(b[1]))


def criterion_band(row, criterion_relative):
    """[lo, hi]: the simulated values Measurement.meets_criterion accepts: value ± c·|value|, or
    [min, max] widened by c times each bound."""
    c = criterion_relative
    if row.get("measured") is None:
        lo, hi = row["min"], row["max"]
        return [lo - c * abs(lo), hi + c * abs(hi)]
    v = row["measured"]
    return [v - c * abs(v), v + c * abs(v)]


def _inside(b, band):
    return b is None or (band[0] <= b[0] and b[1] <= band[1])


def row_verdict(row, criterion_relative):
    """The verdict on one row of the set's result (calibration.json rows[]: simulated = the mean over
    packing_values, packing_std_error, simulation_scatter_per_run, gp_at_set {mean, sd}).

    The mean's standard error is the larger of the packings' own (None with one packing) and the
    group's learned per-run scatter / sqrt(packings): three packings estimate their own scatter
    poorly, and one packing not at all."""
    band = criterion_band(row, criterion_relative)
    vals = [v for v in (row.get("packing_values") or [row.get("simulated")]) if _finite(v)]
    n = len(vals)
    mean = row.get("simulated")
    out = {"criterion_band": band, "packings_used": n, "mean_band_90": None, "gp_band_90": None,
           "packings_outside_criterion": sum(1 for v in vals if not band[0] <= v <= band[1]),
           "packings_needed": None}
    if not _finite(mean):
        out.update(verdict=FAIL, reason="no measurable value: the run failed or left no slope (in more than "
                                        "half of its packings)")
        return out
    sd_sample = (math.sqrt(sum((v - sum(vals) / n) ** 2 for v in vals) / (n - 1)) if n > 1 else None)
    se_sample = row.get("packing_std_error")
    if not _finite(se_sample) and sd_sample is not None:
        se_sample = sd_sample / math.sqrt(n)
    sigma = row.get("simulation_scatter_per_run")
    se_pool = sigma / math.sqrt(max(n, 1)) if _finite(sigma) else None
    ses = [s for s in (se_sample, se_pool) if _finite(s)]
    se = max(ses) if ses else None
    out["standard_error_used"] = se
    if se is not None:
        out["mean_band_90"] = [mean - Z90 * se, mean + Z90 * se]
    gp = row.get("gp_at_set")
    if gp and _finite(gp.get("mean")) and _finite(gp.get("sd")):
        out["gp_band_90"] = [gp["mean"] - Z90 * gp["sd"], gp["mean"] + Z90 * gp["sd"]]
    per_run = max([s for s in (sd_sample, sigma) if _finite(s)] or [0.0])
    margin = min(mean - band[0], band[1] - mean)
    if margin > 0 and per_run > 0:
        # packings whose mean's 90 % band would fit inside the criterion band, if the mean stayed
        out["packings_needed"] = int(math.ceil((Z90 * per_run / margin) ** 2))
    scatter = ("; %d of %d packings alone fall outside it" % (out["packings_outside_criterion"], n)
               if out["packings_outside_criterion"] else "")
    what = "the mean of %d packing%s, %s" % (n, "s" if n != 1 else "", _g(mean))
    if se is not None:
        what += " ± %s (SE)" % _g(se)
    if margin < 0:
        reaches = [nm for nm, b in (("the mean", out["mean_band_90"]), ("the surrogate", out["gp_band_90"]))
                   if b is not None and b[0] <= band[1] and b[1] >= band[0]]
        out.update(verdict=FAIL, reason="%s, is outside the criterion band %s%s%s" % (
            what, _span(band), scatter, "; the 90 %% band%s of %s reach%s inside it, so more packings could change "
            "this" % ("s" if len(reaches) > 1 else "", " and of ".join(reaches), "" if len(reaches) > 1 else "es")
            if reaches else ""))
        return out
    sticking = []
    for nm, b in (("the mean's 90 % band", out["mean_band_90"]), ("the surrogate's 90 % band at this set",
                                                                   out["gp_band_90"])):
        if not _inside(b, band):
            sticking.append("%s (%s)" % (nm, _span(b)))
    if sticking:
        need = ("; about %d packings would decide it if the mean stays" % out["packings_needed"]
                if out["packings_needed"] else "")
        out.update(verdict=NOT_DECIDED, reason="%s, is inside the criterion band %s, but %s reach%s beyond it%s%s"
                   % (what, _span(band), " and ".join(sticking), "es" if len(sticking) == 1 else "", scatter, need))
        return out
    if out["mean_band_90"] is None and out["gp_band_90"] is None:
        # nothing says how far the mean may be from the set's own: no pass on a bare number
        out.update(verdict=NOT_DECIDED, reason="%s, is inside the criterion band %s, but there is no scatter "
                   "estimate (one packing, no surrogate) to say it stays there" % (what, _span(band)))
        return out
    checked = [nm for nm, b in (("the mean's 90 %% band (%s)", out["mean_band_90"]),
                                ("the surrogate's 90 %% band at this set (%s)", out["gp_band_90"])) if b is not None]
    bands = [b for b in (out["mean_band_90"], out["gp_band_90"]) if b is not None]
    out.update(verdict=PASS, reason="%s, is inside the criterion band %s%s%s" % (
        what, _span(band), ", and %s lie%s inside it" % (" and ".join(nm % _span(b) for nm, b in zip(checked, bands)),
                                                          "" if len(checked) > 1 else "s"), scatter))
    return out


def side_disagreements(row, criterion_relative):
    """The packings of a row whose heap's sides (a drained heap's left and right slope, the sectors'
    readings of result.json's side_angles_deg) differ by more than the criterion's tolerance at the
    row's measured centre (c |value|, or c |centre| of an interval): [{"packing", "sides",
    "difference"}]. Such a heap's angle is the mean of readings that disagree by more than a row may
    be off; the report says so beside the verdict (it does not change it)."""
    centre = row["measured"] if row.get("measured") is not None else 0.5 * (row["min"] + row["max"])
    tol = criterion_relative * abs(centre)
    out = []
    for e in row.get("packing_runs") or []:
        sides = {k: v for k, v in (e.get("side_angles_deg") or {}).items() if _finite(v)}
        if len(sides) > 1 and max(sides.values()) - min(sides.values()) > tol:
            out.append({"packing": e["packing"], "sides": sides, "difference": max(sides.values()) - min(sides.values()),
                        "tolerance": tol})
    return out


def predicted_verdict(row, gp, packings, criterion_relative):
    """What the surrogate alone says of a set that was not simulated (the posterior mean): its mean
    gp["mean"] inside the criterion band and the 90 % band of a packings-mean,
    gp["mean"] ± Z90 sqrt(gp sd² + scatter² / packings), inside it too."""
    band = criterion_band(row, criterion_relative)
    sigma = row.get("simulation_scatter_per_run") or 0.0
    s = math.sqrt(gp["sd"] ** 2 + sigma ** 2 / max(packings, 1))
    b = [gp["mean"] - Z90 * s, gp["mean"] + Z90 * s]
    if not band[0] <= gp["mean"] <= band[1]:
        v = FAIL
    elif _inside(b, band):
        v = PASS
    else:
        v = NOT_DECIDED
    return {"verdict": v, "predicted_mean": gp["mean"], "predicted_band_90": b, "criterion_band": band}


def parameter_statement(name, best_value, post, sobol_indices, rows_count, unit=""):
    """One plain sentence per parameter: value, posterior band, and whether these tests determine it.

    post: calibration.json posterior.parameters[name]; sobol_indices: calibration.json sobol_indices
    (None: not computed; a row missing from it has a constant prediction, a total index of 0)."""
    lo, hi = post["prior_range"]
    frac = post["band_fraction_of_range"]
    u = (" " + unit) if unit else ""
    out = {"name": name, "value": best_value, "band_fraction_of_range": frac, "max_total_sobol": None,
           "at_edge": None, "reasons": []}
    if frac > BAND_FRACTION_UNDETERMINED:
        out["reasons"].append("its posterior 90 %% band spans %.2f of its range, more than %g"
                              % (frac, BAND_FRACTION_UNDETERMINED))
    if sobol_indices is not None:
        st = [v["ST"].get(name, 0.0) for v in sobol_indices.values()]
        st += [0.0] * max(0, rows_count - len(st))
        out["max_total_sobol"] = max(st) if st else 0.0
        if out["max_total_sobol"] < SOBOL_TOTAL_UNDETERMINED:
            out["reasons"].append("its largest total Sobol index over the rows is %.3f, below %g: it moves "
                                  "none of these tests" % (out["max_total_sobol"], SOBOL_TOTAL_UNDETERMINED))
    out["determined"] = not out["reasons"]
    s = "%s = %s%s (best simulated set; posterior mean %s, 90 %%: %s–%s)" % (
        name, _g(best_value), u, _g(post["mean"]), _g(post["q05"]), _g(post["q95"]))
    if out["determined"]:
        s += "." if frac <= BAND_FRACTION_LOOSE else (" — loosely: its band spans %.2f of its range (more than "
                                                      "%g)." % (frac, BAND_FRACTION_LOOSE))
    else:
        s += ". %s is not determined by these tests (%s) — fix it from another test or a direct measurement." % (
            name, "; ".join(out["reasons"]))
    if _finite(best_value) and hi > lo:
        if best_value - lo <= EDGE_FRACTION * (hi - lo):
            out["at_edge"] = "lower"
        elif hi - best_value <= EDGE_FRACTION * (hi - lo):
            out["at_edge"] = "upper"
    if out["at_edge"]:
        s += " Its best value lies within %g %% of the %s end of its range (%s): the data may prefer a value " \
             "outside [%s, %s]." % (100 * EDGE_FRACTION, out["at_edge"], _g(lo if out["at_edge"] == "lower" else hi),
                                    _g(lo), _g(hi))
    out["sentence"] = s
    return out


def verdict_summary(rows):
    """One line over the rows: all pass, or which are not decided and which fail."""
    by = {PASS: [], NOT_DECIDED: [], FAIL: []}
    for r in rows:
        by[r["verdict"]].append(r["id"])
    if len(by[PASS]) == len(rows):
        return "Every row passes: the mean over its packings is inside the criterion band, and the 90 % bands " \
               "of the mean and of the surrogate lie inside it."
    parts = ["%d of %d rows pass" % (len(by[PASS]), len(rows))]
    if by[NOT_DECIDED]:
        parts.append("not decided at this scatter: %s" % ", ".join(by[NOT_DECIDED]))
    if by[FAIL]:
        parts.append("FAIL: %s" % ", ".join(by[FAIL]))
    return "; ".join(parts) + "."


def set_choice(res):
    """Which set to use and why: the best simulated set (simulated at verify_packings packings) or the
    posterior mean (the centre of what the data allow, never simulated: judged on the surrogate)."""
    rows = res["rows"]
    best_ok = all(r["verdict"] == PASS for r in rows)
    pm = res.get("posterior_mean_set") or {}
    pm_rows = pm.get("rows") or {}
    pm_ok = bool(pm_rows) and all(v["verdict"] == PASS for v in pm_rows.values())
    undetermined = [p["name"] for p in res.get("parameter_statements", []) if not p["determined"]]
    n = res.get("verify_packings", 1)
    if best_ok:
        use = "best_simulated"
        text = ("Use the best simulated set: it was simulated (%d packing%s per test) and every row passes. "
                "The posterior mean is the centre of the sets these data allow, but it was never simulated%s."
                % (n, "s" if n != 1 else "", "; the surrogate predicts it passes too" if pm_ok else
                   "; the surrogate does not predict it passes every row"))
    elif pm_ok:
        use = "posterior_mean_after_check"
        text = ("No simulated set passes every row. The surrogates predict that the posterior mean passes every "
                "row, but that is a surrogate estimate, not a simulation: simulate it at %d or more packings per "
                "test (`yadeext export <this folder> --set posterior_mean` writes it as a test file; `yadeext run` it "
                "at as many `particles.seed` values) before using it. Until then the best simulated set is the "
                "only one with simulated evidence." % max(n, 3))
    else:
        use = "none_established"
        text = ("No set is established by these data: the best simulated set does not pass every row, and the "
                "surrogates do not predict that the posterior mean does. The best simulated set is the closest "
                "one simulated; use it only as a starting point (more packings, a full-size rig or more data).")
    if undetermined:
        one = len(undetermined) == 1
        names = undetermined[0] if one else ", ".join(undetermined[:-1]) + " and " + undetermined[-1]
        text += (" Whichever set is used, %s %s not determined by these tests: %s in the set %s arbitrary "
                 "within %s; fix %s from another test or a direct measurement before using the set in an "
                 "equipment study." % (names, "is" if one else "are", "its value" if one else "their values",
                                       "is" if one else "are", "its band" if one else "their bands",
                                       "it" if one else "them"))
    return {"use": use, "text": text}


def judge(res):
    """Add the verdicts to a calibration result dict in place: rows[].verdict / reason / bands,
    posterior_mean_set.rows[].verdict (when the set's surrogate predictions are there),
    parameter_statements, verdict_summary and set_to_use."""
    c = res["criterion_relative"]
    for r in res["rows"]:
        r.update(row_verdict(r, c))
        r["side_disagreements"] = side_disagreements(r, c)
    pm = res.get("posterior_mean_set")
    if pm and pm.get("gp"):
        by_id = {r["id"]: r for r in res["rows"]}
        pm["rows"] = {i: predicted_verdict(by_id[i], g, res.get("verify_packings", 1), c)
                      for i, g in pm["gp"].items()}
    units = {p["name"]: p.get("unit", "") for p in (res.get("model") or {}).get("parameters", [])}
    res["parameter_statements"] = [
        parameter_statement(n, v, res["posterior"]["parameters"][n], res.get("sobol_indices"), len(res["rows"]),
                            units.get(n, ""))
        for n, v in res["best"]["theta"].items()]
    res["verdict_summary"] = verdict_summary(res["rows"])
    res["set_to_use"] = set_choice(res)
    return res
