"""The loop itself: calibrate, test the residuals, add an effect, re-calibrate, keep what helps.

run_loop(study, data_path, out_dir) writes loop.json and report.md (yadeext.loop.report) next to the
calibrations it ran (before/, after_<effect>/); heldout_errors gives the leave-one-out errors on a
calibration's surrogates.
"""
import math
import os
import sys

import numpy as np

from yadeext import calibration as cal_mod
from yadeext.calibration.executor import Executor
from yadeext.loop.dependence import dependence_tests
from yadeext.loop.effects import LoopError, candidate_effects
from yadeext.loop.report import plots, report_md
from yadeext.util import write_json_atomic, write_text_atomic

__all__ = ["LOOP_DEFAULTS", "loop_settings", "heldout_errors", "run_loop"]


LOOP_DEFAULTS = {"alpha": 0.05, "min_cv_gain": 0.25, "permutations": 20000, "max_candidates": 1,
                 "magnitude_tolerances": 2.0, "try_effects": [], "effects": {},
                 # the re-calibration has more parameters and a case per condition level: it gets
                 # this many times the study's initial_runs and max_runs
                 "after_budget_factor": 2.0}


def loop_settings(study):
    raw = study["raw"].get("loop", {}) if isinstance(study.get("raw"), dict) else {}
    s = dict(LOOP_DEFAULTS, **raw)
    for k in s:
        if k not in LOOP_DEFAULTS:
            raise cal_mod.StudyFileError("%s: field 'loop.%s': unknown key (allowed: %s)"
                                         % (study["_path"], k, sorted(LOOP_DEFAULTS)))
    return s


# ----------------------------------------------------------------------------- held-out errors

def heldout_errors(calib, n_candidates=1024):
    """Leave-one-out on the final surrogates: refit without row i, predict row i."""
    from scipy.stats import qmc
    d = len(calib.model.parameters)
    U = qmc.Sobol(d, scramble=True, seed=calib.cal["seed"] + 777).random(n_candidates)
    thetas = [calib.model.theta(u) for u in U]
    mu, sd = calib.predict_rows(thetas)
    J = np.zeros((len(thetas), len(calib.data)))
    for i, m in enumerate(calib.data):
        g = cal_mod.group_of(calib.study, m)
        J[:, i] = cal_mod.row_nll(m, mu[:, i], calib.sigma_sim(g))
    errs = []
    for i, m in enumerate(calib.data):
        tot = J.sum(axis=1) - J[:, i]
        k = int(np.argmin(tot))
        errs.append(float(m.error(mu[k, i])))
    return errs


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


def _calibrate(study, data, model, out_dir, executor, data_path, label, budget_factor=1.0, prior_runs=()):
    if budget_factor != 1.0:
        study = dict(study, calibration=dict(study["calibration"]))
        for k in ("initial_runs", "max_runs"):
            study["calibration"][k] = int(round(study["calibration"][k] * budget_factor))
    res = cal_mod.calibrate(study, out_dir, data=data, model=model, executor=executor, label=label,
                            data_path=data_path, prior_runs=prior_runs)
    return res


def run_loop(study, data_path, out_dir, scheduler=None, n_workers=None, progress=True, max_effects=1,
             cache_dir=None, executor=None):
    """The loop (module docstring); returns the loop.json dict."""
    settings = loop_settings(study)
    data = cal_mod.load_data(study, data_path)
    os.makedirs(out_dir, exist_ok=True)
    log = (lambda s: sys.stderr.write("[loop] %s\n" % s)) if progress else (lambda s: None)
    # one run cache for every calibration of the loop: the same simulation is never repeated
    own = executor is None
    ex = executor or Executor(cache_dir or os.path.join(out_dir, "runs"), scheduler=scheduler,
                              n_workers=n_workers, progress=progress, label="loop")
    try:
        model = study["model"]
        log("step 1: calibrate the declared model (%s) against %d measurements"
            % (", ".join(model.names), len(data)))
        before = _calibrate(study, data, model, os.path.join(out_dir, "before"), ex, data_path, "before")
        calib_before = before.calibrator
        rows_before = before["rows"]
        tol = [max(study["calibration"]["criterion_relative"] * abs(m.centre), 1e-12) for m in data]
        if any(r["error"] is None for r in rows_before):
            raise LoopError("the declared model's best set has failed runs on rows %s; see %s"
                            % ([r["id"] for r in rows_before if r["error"] is None], os.path.join(out_dir, "before")))
        resid = _smooth_residuals(calib_before, before, data)
        tests = dependence_tests(list(data), resid, tol, settings, seed=study["calibration"]["seed"])
        flagged = [t for t in tests if t["flagged"]]
        log("step 2: residual dependence: " + "; ".join(
            "%s p=%.3g gain=%.2f%s" % (t["condition"], t["p_value"], t["cv_gain"], " FLAGGED" if t["flagged"] else "")
            for t in tests))
        heldout_before = heldout_errors(calib_before)
        rmse_b, max_b = _summary(rows_before)
        after, tried = None, []
        current_model = model
        for flag in flagged[:max_effects]:
            cands = candidate_effects(study, current_model, flag, settings)
            if not cands:
                tried.append({"condition": flag["condition"], "result": "no catalog effect applies"})
                continue
            for eff, replaces, entry in cands[:settings["max_candidates"]]:
                eff.bind(list(data))  # the condition's range (linear) or levels, before the model is built
                m2 = current_model.extended(eff, remove=replaces)
                sub = os.path.join(out_dir, "after_%s" % eff.name)
                log("step 3: add %s (%s) for condition %r%s; re-calibrate %s" % (
                    eff.name, entry["physics"], flag["condition"],
                    " replacing %s" % replaces if replaces else "", ", ".join(m2.names)))
                # the declared model's runs that are samples of the extended one (e.g. rolling
                # resistance at the test file's value) train its surrogates without being re-run
                res = _calibrate(study, data, m2, sub, ex, data_path, "after:" + eff.name,
                                 settings["after_budget_factor"], prior_runs=calib_before.run_log)
                calib = res.calibrator
                r_after, mx_after = _summary(res["rows"])
                tried.append({"condition": flag["condition"], "effect": eff.name, "physics": entry["physics"],
                              "replaces": replaces, "rmse": r_after, "max_abs_error": mx_after,
                              "folder": os.path.relpath(sub, out_dir), "fitted": res["best"]["effects"]})
                fitted = [e for e in res["best"]["effects"] if e["effect"] == eff.name][0]
                sign = entry.get("slope_sign")
                if sign and eff.form == "linear" and fitted["slope_per_unit_condition"] * sign < 0:
                    # the physics named says which way the effect goes (more water, more cohesion): a
                    # fit the other way is a different explanation, not this effect
                    tried[-1]["rejected"] = ("fitted slope %.3g has the wrong sign for %s"
                                             % (fitted["slope_per_unit_condition"], entry["physics"]))
                    continue
                if r_after is not None and (after is None or r_after < after[0]["best"]["rmse"]):
                    after = (res, calib, eff, entry, replaces, flag)
        result = {"study": study["name"], "data": os.path.abspath(data_path), "rows": len(data),
                  "declared_model": model.to_dict(), "dependence_tests": tests,
                  "flagged_conditions": [{"condition": t["condition"], "kind": t["kind"], "p_value": t["p_value"],
                                          "cv_gain": t["cv_gain"], "basis": t["basis"],
                                          "confounded_with": t["confounded_with"]} for t in flagged],
                  "candidates_tried": tried, "rmse_before": rmse_b, "max_error_before": max_b,
                  "heldout_errors_before": heldout_before,
                  "residuals_tested_before": resid,
                  "residuals_tested": "measured against the surrogates' latent mean at the best simulated set "
                                      "(packing scatter removed); rmse/max errors are of the simulated runs",
                  "heldout_rmse_before": float(math.sqrt(np.mean(np.square(heldout_before)))),
                  "calibration_before": os.path.relpath(os.path.join(out_dir, "before"), out_dir),
                  "error_unit": "the quantity's unit (degrees for angle_of_repose_deg); 0 inside an interval"}
        if after is not None and after[0]["best"]["rmse"] is not None and rmse_b is not None \
                and after[0]["best"]["rmse"] < rmse_b:
            res, calib, eff, entry, replaces, flag = after
            heldout_after = heldout_errors(calib)
            r_a, m_a = _summary(res["rows"])
            result.update({
                "added_effect": {"name": eff.name, "condition": eff.condition, "physics": entry["physics"],
                                 "form": eff.form, "sets": eff.sets, "fixed": eff.fixed, "replaces": replaces,
                                 "range": [eff.lo, eff.hi], "unit": eff.unit,
                                 "fitted": [e for e in res["best"]["effects"] if e["effect"] == eff.name][0]},
                "rmse_after": r_a, "max_error_after": m_a, "heldout_errors_after": heldout_after,
                "heldout_rmse_after": float(math.sqrt(np.mean(np.square(heldout_after)))),
                "error_reduction": 1.0 - r_a / rmse_b if rmse_b else None,
                "calibration_after": os.path.relpath(os.path.join(out_dir, "after_%s" % eff.name), out_dir),
                "best_after": res["best"]["theta"]})
            rows_after = res["rows"]
            resid_a = _smooth_residuals(calib, res, data)
            result["dependence_tests_after"] = dependence_tests(list(data), resid_a, tol, settings,
                                                                seed=study["calibration"]["seed"])
        else:
            rows_after = None
            result.update({"added_effect": None, "rmse_after": rmse_b, "max_error_after": max_b,
                           "heldout_errors_after": heldout_before,
                           "heldout_rmse_after": result["heldout_rmse_before"], "error_reduction": 0.0,
                           "why_no_effect": "no condition flagged" if not flagged else
                           "no candidate lowered the simulated error"})
        result["rows_before"] = rows_before
        result["rows_after"] = rows_after
        result["best_before"] = before["best"]["theta"]
        result["plots"] = plots(out_dir, data, rows_before, rows_after, study, result)
    finally:
        if own:
            ex.close()
    write_json_atomic(os.path.join(out_dir, "loop.json"), result, indent=2)
    write_text_atomic(os.path.join(out_dir, "report.md"), report_md(result))
    return result
