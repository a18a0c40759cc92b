"""The loop itself: calibrate, test the residuals, screen the candidates, re-calibrate the best few,
keep what passes the held-out and BIC rule, and look again (forward selection).

run_loop(study, data_path, out_dir) writes loop.json and report.md (yadeext.loop.report) next to the
calibrations it ran (before/, after_<round>_<effect>_<form>/); heldout_errors gives the leave-one-out
errors on a calibration's surrogates.
"""
import math
import os
import sys

import numpy as np

from yadeext import calibration as cal_mod
from yadeext.calibration import report as cal_report
from yadeext.calibration.executor import Executor
from yadeext.loop import catalog
from yadeext.loop import dependence as dep
from yadeext.loop import screening
from yadeext.loop.dependence import dependence_tests
from yadeext.loop.effects import LoopError, candidate_effects
from yadeext.loop.report import plots, report_md
from yadeext.util import write_json_atomic, write_text_atomic

__all__ = ["LOOP_DEFAULTS", "RESERVED_COLUMNS", "loop_settings", "heldout_errors", "run_loop"]

# columns that describe the reading, not the sample: never tested as a condition
RESERVED_COLUMNS = ("convention",)

LOOP_DEFAULTS = {"alpha": 0.05, "min_cv_gain": 0.25, "permutations": 20000, "max_candidates": 3,
                  "max_effects": 2, "magnitude_tolerances": 2.0, "try_effects": [], "exclude_effects": [],
                  "effects": {},
                  # the re-calibration has more parameters and a case per condition level: it gets
                  # this many times the study's initial_runs and max_runs
                  "after_budget_factor": 2.0,
                  # "the declared model does not fit": RMS error over the rows' expected scatter
                  "misfit_factor": 3.0,
                  # acceptance: held-out RMSE at most (1 - margin) x the current model's, and BIC lower
                  # by at least bic_margin (2: "positive" evidence, Kass & Raftery 1995)
                  "heldout_margin": 0.1, "bic_margin": 2.0}


def loop_settings(study):
    raw = study["raw"].get("loop", {}) if isinstance(study.get("raw"), dict) else {}
    s = dict(LOOP_DEFAULTS, **raw)
    path = study.get("_path", "<study>")
    for k in s:
        if k not in LOOP_DEFAULTS:
            raise cal_mod.StudyFileError("%s: field 'loop.%s': unknown key (allowed: %s)"
                                         % (path, k, sorted(LOOP_DEFAULTS)))
    ranges = {"alpha": (1e-6, 0.5), "min_cv_gain": (-1.0, 1.0), "permutations": (99, 10 ** 7),
              "max_candidates": (1, 100), "max_effects": (1, 10), "magnitude_tolerances": (0.0, 1e6),
              "after_budget_factor": (0.1, 100.0), "misfit_factor": (1.0, 1e6), "heldout_margin": (0.0, 0.99),
              "bic_margin": (0.0, 1e6)}
    for k, (lo, hi) in ranges.items():
        v = s[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not lo <= v <= hi:
            raise cal_mod.StudyFileError("%s: field 'loop.%s': must be a number in [%g, %g], got %r"
                                         % (path, k, lo, hi, v))
    for k in ("try_effects", "exclude_effects"):
        if not isinstance(s[k], list) or any(n not in catalog.CATALOG_BY_NAME for n in s[k]):
            raise cal_mod.StudyFileError("%s: field 'loop.%s': must be a list of catalog effects (%s), got %r"
                                         % (path, k, sorted(catalog.CATALOG_BY_NAME), s[k]))
    if not isinstance(s["effects"], dict) or any(n not in catalog.CATALOG_BY_NAME for n in s["effects"]):
        raise cal_mod.StudyFileError("%s: field 'loop.effects': keys must be catalog effects (%s)"
                                     % (path, sorted(catalog.CATALOG_BY_NAME)))
    return s


# ----------------------------------------------------------------------------- held-out errors

def heldout_errors(calib, n_candidates=1024):
    """Leave-one-out on the final surrogates: refit without row i, predict row i."""
    from scipy.stats import qmc
    d = len(calib.model.parameters)
    U = qmc.Sobol(d, scramble=True, seed=calib.cal["seed"] + 777).random(n_candidates)
    thetas = [calib.model.theta(u) for u in U]
    mu, sd = calib.predict_rows(thetas)
    J = screening.row_nll_matrix(calib, mu)
    errs = []
    for i, m in enumerate(calib.data):
        tot = J.sum(axis=1) - J[:, i]
        k = int(np.argmin(tot))
        errs.append(float(m.error(mu[k, i])))
    return errs


def _rms(x):
    return float(math.sqrt(np.mean(np.square(x))))


# ----------------------------------------------------------------------------- the loop

def _smooth_residuals(calib, res, data):
    """Residuals for the dependence tests: measured against the calibrated model's prediction with
    the packing scatter taken out -- the surrogates' latent mean at the best simulated set.  One run
    per case carries its packing's offset (+-3 deg on a reduced heap), which would hide a trend as
    well as the data's own scatter does; the RMSE and max errors stay those of the runs."""
    mu, _ = calib.predict_rows([res["best"]["theta"]])
    return [float(m.error(v)) for m, v in zip(data, mu[0])]


def _summary(rows):
    errs = [r["error"] for r in rows]
    if any(e is None for e in errs):
        return None, None
    return float(math.sqrt(np.mean(np.square(errs)))), float(np.max(np.abs(errs)))


def _row_sigmas(study, calib, data):
    """Each row's expected scatter: its reported uncertainty and the simulation's packing scatter
    (the surrogates' noise), the latter over the packings the reported errors average."""
    n_pack = study["calibration"]["verify_packings"]
    out = []
    for m in data:
        s = calib.sigma_sim(cal_mod.group_of(study, m))
        u = 0.0 if m.is_interval else m.uncertainty
        out.append(math.sqrt(u ** 2 + s ** 2 / n_pack))
    return out


def _bic(errors, sigmas, k):
    """BIC of a model from its rows' errors with common per-row scatters (Gaussian likelihood)."""
    nll = 0.5 * float(np.sum((np.asarray(errors) / np.asarray(sigmas)) ** 2))
    return 2.0 * nll + k * math.log(len(errors))


def _calibrate(study, data, model, out_dir, executor, data_path, label, budget_factor=1.0, prior_runs=(),
               write_plots=True):
    if budget_factor != 1.0:
        study = dict(study, calibration=dict(study["calibration"]))
        for k in ("initial_runs", "max_runs"):
            study["calibration"][k] = max(2, int(round(study["calibration"][k] * budget_factor)))
    return cal_mod.calibrate(study, out_dir, data=data, model=model, executor=executor, label=label,
                             data_path=data_path, prior_runs=prior_runs, write_plots=write_plots)


class _State:
    """The model the loop stands on: its calibration, residuals, errors and scores."""

    def __init__(self, study, data, res, settings, sigmas, label):
        self.res, self.calib, self.model = res, res.calibrator, res.calibrator.model
        self.rows = res["rows"]
        if any(r["error"] is None for r in self.rows):
            raise LoopError("the %s model's best set has failed runs on rows %s (no measurable heap); see %s"
                            % (label, [r["id"] for r in self.rows if r["error"] is None], self.calib.out_dir))
        self.errors = [r["error"] for r in self.rows]
        self.rmse, self.max_error = _summary(self.rows)
        self.resid = _smooth_residuals(self.calib, res, data)
        self.heldout = heldout_errors(self.calib)
        self.heldout_rmse = _rms(self.heldout)
        self.k = len(self.model.parameters)
        self.bic = _bic(self.errors, sigmas, self.k)


def _fitted_slope_ok(cand, fitted):
    sign = cand["entry"].get("sign_if_hinted")
    if not (sign and cand["hinted"] and "slope_per_unit_condition" in fitted):
        return None
    if fitted["slope_per_unit_condition"] * sign < 0:
        return ("fitted mean slope %.3g has the wrong sign for %s named by the column %r"
                % (fitted["slope_per_unit_condition"], cand["entry"]["physics"], cand["effect"].condition))
    return None


def _examine(study, data, data_path, out_dir, ex, state, target, settings, sigmas, all_runs, log, round_no):
    """Screen and re-calibrate the candidates for one target column (None: test-independent).
    Returns (accepted candidate or None, candidate records, screen summary, messages)."""
    condition = target["condition"] if target else None
    kind = target["kind"] if target else "none"
    values = [m.test if condition == catalog.TEST_COLUMN else m.conditions.get(condition) for m in data] \
        if condition else []
    kept = [v for v in values if v is not None]
    cands, skipped = candidate_effects(study, state.model, condition, kind, kept, settings)
    msgs = []
    if not cands:
        msgs.append("%s flagged, but no catalog effect fits a %s column%s" % (
            condition, kind, (" (%s)" % "; ".join("%s: %s" % (s["name"], s["why"]) for s in skipped)) if skipped else ""))
        return None, [], None, msgs
    # 1. screening: one response per entry
    best_theta = state.res["best"]["theta"]
    responses, screen_runs = {}, []
    for c in cands:
        nm = c["entry"]["name"]
        if nm in responses:
            continue
        out = screening.measure_response(study, state.calib, best_theta, c["entry"], c["range"],
                                         c["effect"].fixed, ex, c["replaces"])
        responses[nm], runs = out
        screen_runs += runs
    all_runs += screen_runs
    n = len(data)
    seed = study["calibration"]["seed"] + 31 * round_no
    theta0, nll0 = screening.declared_fit(state.calib, seed)
    bic0 = screening.bic(nll0, state.k, n)
    records = []
    for c in cands:
        eff = c["effect"]
        rec = {"name": c["entry"]["name"], "effect": eff.name, "condition": condition, "form": eff.form,
               "prior_rank": c["prior_rank"], "hinted_by_name": c["hinted"], "replaces": c["replaces"],
               "screen_score": None, "heldout_rmse": None, "accepted": False, "why": ""}
        records.append(rec)
        resp = responses[c["entry"]["name"]]
        if not c["replaces"] and not resp.usable():
            rec["why"] = "not screened: too few measurable heaps along the effect's range"
            continue
        if condition not in (None, catalog.TEST_COLUMN):
            eff.bind(list(data))
        nll, th, k = screening.fit_form(state.calib, eff, c["replaces"], resp, best_theta, seed)
        k_total = state.k - len(c["replaces"]) + eff.n_parameters()
        rec["screen_score"] = float(screening.bic(nll, k_total, n) - bic0)
        rec["screen_parameters"] = k_total
        rec["_cand"] = c
    scored = [r for r in records if r["screen_score"] is not None]
    scored.sort(key=lambda r: (r["screen_score"], r["prior_rank"]))
    for rank, r in enumerate(scored):
        r["screen_rank"] = rank + 1
    top = scored[:int(settings["max_candidates"])]
    log("screening %s: %d candidates, best %s" % (
        condition or "(test-independent effects)", len(scored),
        ", ".join("%s/%s %.1f" % (r["name"], r["form"], r["screen_score"]) for r in top)))
    for r in scored[int(settings["max_candidates"]):]:
        r["why"] = "not re-calibrated: screen rank %d > max_candidates %d" % (r["screen_rank"], settings["max_candidates"])
    # 2. full re-calibration of the best few
    trials = []
    for r in top:
        c = r["_cand"]
        eff = c["effect"]
        if condition not in (None, catalog.TEST_COLUMN):
            eff.bind(list(data))
        m2 = state.model.extended(eff, remove=c["replaces"])
        folder = "after_%d_%s_%s" % (round_no, eff.name, eff.form)
        sub = os.path.join(out_dir, folder)
        log("re-calibrate with %s (%s form) for %s%s: %s" % (
            c["entry"]["name"], eff.form, condition or "every row",
            " replacing %s" % c["replaces"] if c["replaces"] else "", ", ".join(m2.names)))
        try:
            # plots only for the candidate that is kept (a candidate's corner plot costs seconds)
            res = _calibrate(study, data, m2, sub, ex, data_path, "after:%s/%s" % (eff.name, eff.form),
                             settings["after_budget_factor"], prior_runs=list(all_runs), write_plots=False)
        except RuntimeError as e:
            r["why"] = "re-calibration could not finish: %s" % e
            continue
        all_runs += res.calibrator.run_log
        r["folder"] = folder
        try:
            st = _State(study, data, res, settings, sigmas, "extended")
        except LoopError as e:
            r["why"] = str(e)
            continue
        fitted = [e for e in res["best"]["effects"] if e["effect"] == eff.name][0]
        r.update({"rmse": st.rmse, "max_abs_error": st.max_error, "heldout_rmse": st.heldout_rmse,
                  "bic": st.bic, "delta_bic": st.bic - state.bic, "parameters": st.k, "fitted": fitted})
        bad_sign = _fitted_slope_ok(c, fitted)
        if bad_sign:
            r["why"] = "rejected: " + bad_sign
            continue
        limit = (1.0 - settings["heldout_margin"]) * state.heldout_rmse
        if st.heldout_rmse > limit:
            r["why"] = ("rejected: held-out RMSE %.3g > %.3g = (1 - %g) x the current model's %.3g"
                        % (st.heldout_rmse, limit, settings["heldout_margin"], state.heldout_rmse))
            continue
        if st.bic > state.bic - settings["bic_margin"]:
            r["why"] = ("rejected: BIC %.1f not below the current model's %.1f by %g (the error it removes "
                        "does not pay for its %d parameters)" % (st.bic, state.bic, settings["bic_margin"],
                                                                 st.k - state.k))
            continue
        r["why"] = "passes: held-out RMSE %.3g <= %.3g and BIC %.1f < %.1f - %g" % (
            st.heldout_rmse, limit, st.bic, state.bic, settings["bic_margin"])
        trials.append((r, c, st))
    chosen = None
    if trials:
        best_bic = min(t[2].bic for t in trials)
        # within bic_margin of the best BIC: the simpler model wins, then the screen's order
        near = [t for t in trials if t[2].bic <= best_bic + settings["bic_margin"]]
        chosen = min(near, key=lambda t: (t[2].k, t[0]["screen_rank"]))
        chosen[0]["accepted"] = True
        alike = [t for t in near if t is not chosen]
        if alike:
            msgs.append("%s (%s form) was chosen, but %s explain%s these data as well (BIC within %g): the "
                        "data cannot tell them apart; a test that loads them differently could" % (
                            chosen[0]["name"], chosen[0]["form"],
                            ", ".join("%s (%s form, BIC %+.1f)" % (t[0]["name"], t[0]["form"], t[2].bic - chosen[2].bic)
                                      for t in alike), "" if len(alike) > 1 else "s", settings["bic_margin"]))
        chosen[0]["why"] += "; chosen (lowest BIC%s)" % (
            ", simplest within %g of it" % settings["bic_margin"] if len(near) > 1 else "")
        for t in trials:
            if t is not chosen:
                t[0]["why"] += "; not chosen: %s" % ("more parameters or a later screen rank than %s/%s"
                                                      % (chosen[0]["name"], chosen[0]["form"])
                                                      if t in near else "higher BIC than %s/%s" % (
                                                          chosen[0]["name"], chosen[0]["form"]))
    if chosen:
        cal_report.write_plots_and_report(chosen[2].calib.out_dir, chosen[2].calib, chosen[2].res)
    screen = {"condition": condition, "declared_bic_on_surrogates": bic0,
              "responses": {k: v.to_dict() for k, v in responses.items()},
              "skipped_entries": skipped}
    for r in records:
        r.pop("_cand", None)
    return (chosen[1], chosen[2]) if chosen else None, records, screen, msgs


def run_loop(study, data_path, out_dir, scheduler=None, n_workers=None, progress=True, cache_dir=None,
             executor=None):
    """The loop (module docstring); returns the loop.json dict."""
    settings = loop_settings(study)
    data = cal_mod.load_data(study, data_path)
    os.makedirs(out_dir, exist_ok=True)
    log = (lambda s: sys.stderr.write("[loop] %s\n" % s)) if progress else (lambda s: None)
    # one run cache for every calibration of the loop: the same simulation is never repeated
    own = executor is None
    ex = executor or Executor(cache_dir or os.path.join(out_dir, "runs"), scheduler=scheduler,
                              n_workers=n_workers, progress=progress, label="loop")
    seed = study["calibration"]["seed"]
    tol = [max(study["calibration"]["criterion_relative"] * abs(m.centre), 1e-12) for m in data]
    try:
        model = study["model"]
        log("step 1: calibrate the declared model (%s) against %d measurements" % (", ".join(model.names), len(data)))
        before = _calibrate(study, data, model, os.path.join(out_dir, "before"), ex, data_path, "before")
        sigmas = _row_sigmas(study, before.calibrator, data)
        state0 = _State(study, data, before, settings, sigmas, "declared")
        all_runs = list(state0.calib.run_log)
        tests0 = dependence_tests(list(data), state0.resid, tol, settings, seed=seed, reserved=RESERVED_COLUMNS)
        misfit0 = dep.misfit_ratio(state0.errors, sigmas)
        log("step 2: residual dependence: " + "; ".join(
            "%s p=%.3g gain=%.2f%s" % (t["condition"], t["p_value"], t["cv_gain"], " FLAGGED" if t["flagged"] else "")
            for t in tests0) + "; misfit %.2f x the rows' scatter" % misfit0)
        state, tests = state0, tests0
        messages, candidates, screens, added, rounds = [], [], [], [], []
        examined = set()
        round_no = 0
        while round_no < settings["max_effects"]:
            flagged = [t for t in tests if t["flagged"] and t["condition"] not in examined]
            targets = list(flagged)
            if not targets and round_no == 0 and dep.misfit_ratio(state.errors, sigmas) >= settings["misfit_factor"]:
                messages.append("the declared model does not fit (RMS error %.2f x the rows' expected scatter, "
                                "misfit_factor %g); no recorded condition explains it: trying the catalog's "
                                "test-independent effects" % (dep.misfit_ratio(state.errors, sigmas),
                                                             settings["misfit_factor"]))
                targets = [None]
            if not targets:
                break
            accepted = None
            for t in targets:
                cond = t["condition"] if t else None
                examined.add(cond)
                if t and t["associated_with"]:
                    messages.append("%s is associated with %s in these data (strength %s): the one with the "
                                    "lower p is examined first, and the data cannot fully tell them apart" % (
                                        cond, ", ".join(t["associated_with"]),
                                        ", ".join("%.2f" % v for v in t["associated_with"].values())))
                if t and t["confounded_with"]:
                    messages.append("%s splits the rows exactly as %s: these data cannot tell them apart"
                                    % (cond, ", ".join(t["confounded_with"])))
                    examined.update(t["confounded_with"])
                acc, recs, screen, msgs = _examine(study, data, data_path, out_dir, ex, state, t, settings, sigmas,
                                                   all_runs, log, round_no)
                messages += msgs
                for r in recs:
                    r["round"] = round_no + 1
                candidates += recs
                if screen:
                    screen["round"] = round_no + 1
                    screens.append(screen)
                if acc:
                    accepted = acc
                    break
            if accepted is None:
                rounds.append({"round": round_no + 1, "accepted": None})
                break
            c, st = accepted
            rec = [r for r in candidates if r["accepted"] and r["round"] == round_no + 1][0]
            added.append({"name": c["effect"].name, "entry": c["entry"]["name"], "condition": c["effect"].condition,
                          "form": c["effect"].form, "physics": c["entry"]["physics"], "sets": c["effect"].sets,
                          "fixed": c["effect"].fixed, "replaces": c["replaces"], "range": [c["effect"].lo, c["effect"].hi],
                          "unit": c["effect"].unit, "fitted": rec["fitted"], "folder": rec["folder"],
                          "round": round_no + 1, "rmse": st.rmse, "heldout_rmse": st.heldout_rmse, "bic": st.bic})
            log("round %d: added %s (%s form) for %s: RMSE %.3g -> %.3g, held-out %.3g -> %.3g"
                % (round_no + 1, c["entry"]["name"], c["effect"].form, c["effect"].condition, state.rmse, st.rmse,
                   state.heldout_rmse, st.heldout_rmse))
            state = st
            tests = dependence_tests(list(data), state.resid, tol, settings, seed=seed, reserved=RESERVED_COLUMNS)
            rounds.append({"round": round_no + 1, "accepted": added[-1]["name"], "dependence_tests_after": tests})
            round_no += 1
        flagged0 = [t for t in tests0 if t["flagged"]]
        result = {"study": study["name"], "data": os.path.abspath(data_path), "rows": len(data),
                  "declared_model": model.to_dict(), "dependence_tests": tests0,
                  "flagged_conditions": [{"condition": t["condition"], "kind": t["kind"], "p_value": t["p_value"],
                                          "strongest_statistic": t["strongest_statistic"], "cv_gain": t["cv_gain"],
                                          "cv_form": t["cv_form"], "basis": t["basis"],
                                          "confounded_with": t["confounded_with"],
                                          "associated_with": t["associated_with"]} for t in flagged0],
                  "misfit_ratio_before": misfit0, "row_sigmas": sigmas,
                  "candidates": candidates, "screens": screens, "effects_added": added, "messages": messages,
                  "rmse_before": state0.rmse, "max_error_before": state0.max_error,
                  "heldout_errors_before": state0.heldout, "heldout_rmse_before": state0.heldout_rmse,
                  "bic_before": state0.bic,
                  "residuals_tested_before": state0.resid,
                  "residuals_tested": "measured against the surrogates' latent mean at the best simulated set "
                                      "(packing scatter removed); rmse/max errors are of the simulated runs",
                  "calibration_before": "before",
                  "error_unit": "the quantity's unit (degrees for angle_of_repose_deg); 0 inside an interval",
                  "settings": {k: v for k, v in settings.items() if k != "effects"}}
        if added:
            first = added[0]
            result.update({
                "added_effect": first,
                "rmse_after": state.rmse, "max_error_after": state.max_error,
                "heldout_errors_after": state.heldout, "heldout_rmse_after": state.heldout_rmse,
                "bic_after": state.bic, "misfit_ratio_after": dep.misfit_ratio(state.errors, sigmas),
                "error_reduction": 1.0 - state.rmse / state0.rmse if state0.rmse else None,
                "calibration_after": added[-1]["folder"], "best_after": state.res["best"]["theta"],
                "dependence_tests_after": tests})
            rows_after = state.rows
        else:
            rows_after = None
            why = ("no condition flagged" if not flagged0 and not any("does not fit" in m for m in messages) else
                   "no candidate passed the acceptance rule (held-out RMSE and BIC)" if candidates else
                   messages[-1] if messages else "no candidate could be formed")
            if not flagged0 and not candidates and misfit0 < settings["misfit_factor"]:
                why = "no condition flagged (and the declared model fits within %.2f x the rows' scatter)" % misfit0
            result.update({"added_effect": None, "rmse_after": state0.rmse, "max_error_after": state0.max_error,
                           "heldout_errors_after": state0.heldout, "heldout_rmse_after": state0.heldout_rmse,
                           "bic_after": state0.bic, "misfit_ratio_after": misfit0, "error_reduction": 0.0,
                           "why_no_effect": why})
        result["rounds"] = rounds
        result["rows_before"] = state0.rows
        result["rows_after"] = rows_after
        result["best_before"] = before["best"]["theta"]
        result["plots"] = plots(out_dir, data, state0.rows, rows_after, study, result, screens)
    finally:
        if own:
            ex.close()
    write_json_atomic(os.path.join(out_dir, "loop.json"), result, indent=2)
    write_text_atomic(os.path.join(out_dir, "report.md"), report_md(result))
    return result
