"""Closing the loop (``yadeext loop <study.toml> --data <measurements.csv> --out DIR``).

    1. calibrate the study's declared model against the data (yadeext.calibration);
    2. residual of every measurement: against the best simulated set (RMSE, max error) and, for the
       dependence tests, against the surrogates' latent mean there (the packing scatter removed);
    3. test the residuals' dependence on every condition column -- the test type included --
       with a permutation test (exact for n! <= 50 000) and leave-one-out cross-validation of the
       explaining model against the mean (so a pattern that only overfits is not flagged);
    4. map each flagged condition to candidate effects from EFFECT_CATALOG (docs/loop.md):
       moisture -> capillary cohesion growing with moisture, particle size / scale -> rolling
       resistance changing with size, wall material -> wall friction per wall, lift speed -> damping, test type
       -> cohesion the declared model lacks (acts on every test, differently);
    5. add the best candidate as a parametrised effect (e.g. surface energy linear in moisture),
       re-calibrate, and keep it only if it lowers the simulated error;
    6. write loop.json (flagged_conditions, added_effect, rmse/max error before and after, held-out
       errors) and report.md with the evidence and the plots.

Held-out errors are leave-one-out on the surrogates: each measurement is left out, the parameters
refitted to the others on the final surrogates, and the left-out one predicted.  They measure how
well the calibrated model predicts a measurement it was not fitted to; they are not new runs.
"""
import copy
import itertools
import json
import math
import os
import re

import numpy as np

from yadeext import calibration as cal_mod
from yadeext.lab import measurements as meas_mod

__all__ = ["EFFECT_CATALOG", "dependence_tests", "candidate_effects", "run_loop", "LoopError"]


class LoopError(ValueError):
    pass


G = 9.81

# The catalog of effects the loop can add.  ``match``: regular expressions on the condition column's
# name; ``kinds``: numeric and/or categorical conditions it applies to; ``form``: how the value
# depends on the condition (calibration.Effect); ``sets``/``fixed``: test-file paths; ``range``:
# a rule for the parameter's range (docs/loop.md says why each).
EFFECT_CATALOG = [
    {"name": "cohesion_capillary_moisture",
     "physics": "capillary cohesion growing with moisture: liquid bridges pull with a force that hardly "
                "depends on the gap until they break, modelled as Rocky's constant adhesive-distance "
                "force (fraction x particle weight while the gap is below the adhesive distance)",
     "match": [r"moist", r"humid", r"water", r"wet", r"saturation"], "kinds": ["numeric"],
     "form": "linear", "sets": ["interaction.particle_particle.adhesion.force_fraction"],
     "fixed": {"interaction.particle_particle.adhesion.model": "constant",
               "interaction.particle_particle.adhesion.adhesive_distance": "adhesive_distance_from_card"},
     # above ~1.5 x weight the reduced heaps turn irregular and the measured angle falls again
     # (2.4 x weight: 62.6 and 35.6 deg from two packings), so the angle no longer tells cohesion
     "range": [0.0, 1.5], "unit": "- (of the particle weight)", "slope_sign": 1},
    {"name": "cohesion_jkr_moisture",
     "physics": "cohesion growing with moisture as JKR adhesion (short range: at lump sizes it changes "
                "the angle far less than the capillary model, docs/loop.md)",
     "match": [r"moist", r"humid", r"water", r"wet", r"saturation"], "kinds": ["numeric"],
     "form": "linear", "sets": ["interaction.particle_particle.adhesion.surface_energy"],
     "fixed": {"interaction.particle_particle.adhesion.model": "jkr"},
     "range_rule": "bond", "bond_max": 10.0, "unit": "J/m^2 (per surface, w = 2 gamma)"},
    {"name": "rolling_resistance_size",
     "physics": "rolling resistance (a stand-in for particle shape) changing with particle size",
     "match": [r"size", r"d50", r"diameter", r"d_?max", r"scale", r"lump", r"top_?size"],
     "kinds": ["numeric"], "form": "linear",
     "sets": ["interaction.particle_particle.rolling_friction"], "range": [0.0, 1.2],
     "needs": {"interaction.particle_particle.rolling_model": ["A", "C", "yade"]}, "unit": "-"},
    {"name": "wall_friction_by_wall",
     "physics": "particle-wall friction differing by wall material or liner",
     "match": [r"wall", r"liner", r"surface", r"plate"], "kinds": ["categorical"], "form": "levels",
     "sets": ["interaction.particle_wall.friction_static", "interaction.particle_wall.friction_dynamic"],
     "range": [0.05, 1.2], "unit": "-"},
    {"name": "damping_speed",
     "physics": "rate dependence (damping) changing with the test speed",
     "match": [r"speed", r"rate", r"velocity", r"lift"], "kinds": ["numeric"], "form": "linear",
     "sets": ["interaction.particle_particle.restitution"], "range": [0.05, 0.95], "unit": "-"},
    {"name": "cohesion_adhesive_distance",
     "physics": "cohesion the declared model lacks, as Rocky's constant adhesive-distance model with "
                "the pair card's adhesive distance, acting on every test; tests that load the heap "
                "differently (static lift vs drained) feel it differently",
     "match": [r"^test$", r"kind", r"method", r"rig"], "kinds": ["categorical"], "form": "constant",
     "sets": ["interaction.particle_particle.adhesion.force_fraction"],
     "fixed": {"interaction.particle_particle.adhesion.model": "constant",
               "interaction.particle_particle.adhesion.adhesive_distance": "adhesive_distance_from_card"},
     "range": [0.0, 3.0], "unit": "- (of the particle weight)"},
    {"name": "cohesion_jkr",
     "physics": "cohesion the declared model lacks (JKR adhesion), acting on every test",
     "match": [r"^test$", r"kind", r"method", r"rig"], "kinds": ["categorical"], "form": "constant",
     "sets": ["interaction.particle_particle.adhesion.surface_energy"],
     "fixed": {"interaction.particle_particle.adhesion.model": "jkr"},
     "range_rule": "bond", "bond_max": 10.0, "unit": "J/m^2 (per surface, w = 2 gamma)"},
]

_LOOP_DEFAULTS = {"alpha": 0.05, "min_cv_gain": 0.25, "permutations": 20000, "max_candidates": 1,
                  "magnitude_tolerances": 2.0, "try_effects": [], "effects": {},
                  # the re-calibration has more parameters and a case per condition level: it gets
                  # this many times the study's initial_runs and max_runs
                  "after_budget_factor": 2.0}


def _loop_settings(study):
    raw = study["raw"].get("loop", {}) if isinstance(study.get("raw"), dict) else {}
    s = dict(_LOOP_DEFAULTS, **raw)
    for k in s:
        if k not in _LOOP_DEFAULTS:
            raise cal_mod.StudyFileError("%s: field 'loop.%s': unknown key (allowed: %s)"
                                         % (study["_path"], k, sorted(_LOOP_DEFAULTS)))
    return s


# ----------------------------------------------------------------------------- dependence tests

def _perm_iter(n, n_perm, rng):
    if math.factorial(n) <= 50000:
        return itertools.permutations(range(n)), True
    return (rng.permutation(n) for _ in range(n_perm)), False


def _loo_linear(x, y):
    n = len(y)
    e_lin, e_mean = [], []
    for i in range(n):
        mask = np.arange(n) != i
        xm, ym = x[mask], y[mask]
        e_mean.append(y[i] - ym.mean())
        if np.ptp(xm) == 0:
            e_lin.append(y[i] - ym.mean())
            continue
        b, a = np.polyfit(xm, ym, 1)
        e_lin.append(y[i] - (a + b * x[i]))
    return float(np.mean(np.square(e_lin))), float(np.mean(np.square(e_mean)))


def _loo_groups(labels, y):
    n = len(y)
    e_grp, e_mean = [], []
    for i in range(n):
        mask = np.arange(n) != i
        same = mask & (labels == labels[i])
        pred = y[same].mean() if np.any(same) else y[mask].mean()
        e_grp.append(y[i] - pred)
        e_mean.append(y[i] - y[mask].mean())
    return float(np.mean(np.square(e_grp))), float(np.mean(np.square(e_mean)))


def _stat_numeric(x, y):
    if np.ptp(x) == 0 or np.ptp(y) == 0:
        return 0.0
    r = np.corrcoef(x, y)[0, 1]
    return float(r * r)


def _stat_groups(labels, y):
    tot = np.sum((y - y.mean()) ** 2)
    if tot == 0:
        return 0.0
    between = sum(np.sum(labels == lv) * (y[labels == lv].mean() - y.mean()) ** 2 for lv in set(labels))
    return float(between / tot)


def dependence_tests(rows, residuals, tolerances, settings, seed=0):
    """Test the residuals' dependence on every condition (and on the test type).

    rows: Measurements; residuals: their errors (simulated - measured; 0 inside an interval);
    tolerances: each row's criterion width (5 % of the measured value).  Returns one dict per
    condition: kind, statistic (R^2 or eta^2), permutation p-value, LOO cross-validated gain
    (1 - MSE_model / MSE_mean), flagged and why."""
    y = np.asarray(residuals, float) / np.asarray(tolerances, float)  # in tolerances: tests share a scale
    names = ["test"] + sorted({c for m in rows for c in m.conditions})
    cols = {}
    for name in names:
        vals = [m.test if name == "test" else m.conditions.get(name) for m in rows]
        keep = [i for i, v in enumerate(vals) if v is not None]
        if len({str(vals[i]) for i in keep}) < 2:
            continue
        cols[name] = (vals, keep)
    n_tests = max(1, len(cols))
    alpha = settings["alpha"] / n_tests  # Bonferroni over the conditions tested
    rng = np.random.default_rng(seed)
    out = []
    for name, (vals, keep) in cols.items():
        yy = y[keep]
        numeric = all(isinstance(vals[i], float) for i in keep)
        if numeric:
            x = np.array([vals[i] for i in keep], float)
            stat = _stat_numeric(x, yy)
            mse_m, mse_0 = _loo_linear(x, yy)
            kind = "numeric"
        else:
            lab = np.array([str(vals[i]) for i in keep])
            stat = _stat_groups(lab, yy)
            mse_m, mse_0 = _loo_groups(lab, yy)
            kind = "categorical"
        n = len(keep)
        perms, exact = _perm_iter(n, settings["permutations"], rng)
        count = total = 0
        for p in perms:
            p = np.asarray(p)
            s = _stat_numeric(x, yy[p]) if numeric else _stat_groups(lab, yy[p])
            count += s >= stat - 1e-12
            total += 1
        pval = count / total if exact else (count + 1) / (total + 1)
        min_p = (1.0 / total if exact else 1.0 / (total + 1))
        cv_gain = 1.0 - mse_m / mse_0 if mse_0 > 0 else 0.0
        # the size of the pattern, in tolerances: the spread of the explained part
        if numeric:
            b, a = np.polyfit(x, yy, 1) if np.ptp(x) > 0 else (0.0, yy.mean())
            amplitude = float(abs(b) * np.ptp(x))
        else:
            means = [yy[lab == lv].mean() for lv in sorted(set(lab))]
            amplitude = float(max(means) - min(means))
        min_p = max(min_p, _min_achievable_p(n, kind, vals, keep))  # ties and relabellings included
        powered = min_p <= alpha
        if powered:
            flagged = pval <= alpha and cv_gain >= settings["min_cv_gain"]
            basis = "permutation test (p <= %.3g, Bonferroni over %d conditions) and LOO gain >= %g" % (
                alpha, n_tests, settings["min_cv_gain"])
        else:
            # too few rows for any permutation to reach alpha: fall back to the size of the split,
            # a weaker basis that the report names as such
            flagged = amplitude >= settings["magnitude_tolerances"]
            basis = ("magnitude only: %d rows cannot reach p <= %.3g in a permutation test; flagged when "
                     "the split is >= %g tolerances" % (n, alpha, settings["magnitude_tolerances"]))
        out.append({"condition": name, "kind": kind, "rows": n, "statistic": stat,
                    "statistic_name": "R^2" if numeric else "eta^2", "p_value": float(pval),
                    "exact_permutation": exact, "min_achievable_p": float(min_p), "alpha": alpha,
                    "cv_gain": float(cv_gain), "cv_mse_model": mse_m, "cv_mse_mean": mse_0,
                    "amplitude_tolerances": amplitude, "powered": powered, "flagged": bool(flagged),
                    "basis": basis})
    # conditions that split the rows identically cannot be told apart by these data: say so
    parts = {}
    for name, (vals, keep) in cols.items():
        lab = tuple(str(vals[i]) if i in keep else None for i in range(len(rows)))
        canon = {}
        parts[name] = tuple(canon.setdefault(v, len(canon)) for v in lab)
    for r in out:
        r["confounded_with"] = sorted(n for n in parts if n != r["condition"] and parts[n] == parts[r["condition"]])
    return sorted(out, key=lambda r: (not r["flagged"], r["p_value"], -r["cv_gain"]))


def _min_achievable_p(n, kind, vals, keep):
    """Smallest p-value a permutation test on these rows can give (ties included)."""
    if kind == "numeric":
        xs = [vals[i] for i in keep]
        # permutations leaving the statistic unchanged: within ties, and the reversal for R^2
        ties = np.prod([math.factorial(xs.count(v)) for v in set(xs)])
        return min(1.0, 2.0 * ties / math.factorial(n))
    labels = [str(vals[i]) for i in keep]
    counts = [labels.count(v) for v in set(labels)]
    same = np.prod([math.factorial(c) for c in counts])
    # relabelling groups of equal size gives the same statistic too
    from collections import Counter
    sizes = Counter(counts)
    same *= np.prod([math.factorial(k) for k in sizes.values()])
    return min(1.0, same / math.factorial(n))


# ----------------------------------------------------------------------------- candidate effects

def _bond_range(study, test_name, bond_max):
    """Surface energy (per surface) giving a JKR pull-off of bond_max x the d50 sphere's weight.

    JKR pull-off 1.5 pi w R* with w = 2 gamma and R* = d50/4 for two d50 spheres."""
    from yadeext.lab import materials as mat_mod
    from yadeext.lab import psd as psd_mod
    t = study["tests"][test_name]["test"]
    part = mat_mod.load_material(t["materials"]["particle"])
    dist = psd_mod.SizeDistribution(part.psd["sizes_m"], part.psd["passing_fraction"])
    d50 = dist.d50_m * t["particles"].get("size_scale", 1.0)
    weight = part.density_kg_m3 * math.pi / 6.0 * d50 ** 3 * G
    gamma = bond_max * weight / (1.5 * math.pi * (d50 / 4.0) * 2.0)
    # JKR needs gamma > 0; 1e-3 of the top is no cohesion for practical purposes
    return [1e-3 * float(gamma), float(gamma)]


def _card_adhesive_distance(study, test_name):
    from yadeext.lab import materials as mat_mod
    t = study["tests"][test_name]["test"]
    a = t["materials"]["particle"]
    card = mat_mod.load_pair(a, a)
    prm = card.parameters(t["materials"]["parameter_set"], t["materials"]["dynamic_column_as"])
    d = prm.get("adhesive_distance_m")
    if not d:
        raise LoopError("effect cohesion_adhesive_distance needs the pair card's adhesive distance; "
                        "%s has none in set %r" % (getattr(card, "path", a), t["materials"]["parameter_set"]))
    return float(d)


def candidate_effects(study, model, flag, settings):
    """Catalog entries applicable to a flagged condition, best match first, as Effects."""
    name, kind = flag["condition"], flag["kind"]
    overrides = settings.get("effects", {})
    forced = list(settings.get("try_effects", []))
    out = []
    first_test = sorted(study["tests"])[0]
    for entry in EFFECT_CATALOG:
        matched = any(re.search(p, name, re.I) for p in entry["match"])
        if not ((matched and kind in entry["kinds"]) or entry["name"] in forced):
            continue
        if kind not in entry["kinds"]:
            continue
        ok = True
        for pth, allowed in entry.get("needs", {}).items():
            for tn, t in study["tests"].items():
                if cal_mod.get_path(t["test"], pth) not in allowed:
                    ok = False
        if not ok:
            continue
        e = dict(entry, **overrides.get(entry["name"], {}))
        rng = e.get("range") or (_bond_range(study, first_test, e["bond_max"]) if e.get("range_rule") == "bond" else None)
        fixed = dict(e.get("fixed", {}))
        for k, v in list(fixed.items()):
            if v == "adhesive_distance_from_card":
                fixed[k] = _card_adhesive_distance(study, first_test)
        eff = cal_mod.Effect(e["name"], name, e["form"], rng[0], rng[1], e["sets"], fixed=fixed,
                             doc=e["physics"], unit=e.get("unit", ""), catalog_entry=e["name"])
        # a declared constant that the effect replaces (same paths) is removed from the model
        replaces = [p.name for p in model.constants if set(p.sets) & set(e["sets"])]
        score = (0 if entry["name"] in forced else 1, 0 if matched else 1)
        out.append((score, eff, replaces, e))
    out.sort(key=lambda t: t[0])
    return [(eff, rep, e) for _, eff, rep, e in out]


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
    from yadeext.calibration.executor import Executor
    settings = _loop_settings(study)
    data = cal_mod.load_data(study, data_path)
    os.makedirs(out_dir, exist_ok=True)
    log = (lambda s: (__import__("sys").stderr.write("[loop] %s\n" % s))) if progress else (lambda s: None)
    # one run cache for every calibration of the loop: the same simulation is never repeated
    own = executor is None
    ex = executor or Executor(cache_dir or os.path.join(out_dir, "runs"), scheduler=scheduler,
                              n_workers=n_workers, progress=progress, label="loop")
    history = []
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
        added, after, tried = None, None, []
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
        result["plots"] = _plots(out_dir, data, rows_before, rows_after, study, result)
    finally:
        if own:
            ex.close()
    cal_mod._atomic_json(os.path.join(out_dir, "loop.json"), result)
    cal_mod._atomic_write(os.path.join(out_dir, "report.md"), report_md(result))
    return result


def _plots(out_dir, data, rows_before, rows_after, study, result):
    from yadeext.calibration import report as plots
    out = {"parity": os.path.basename(plots.plot_parity(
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
        out["residual_vs_" + c] = os.path.basename(plots.plot_residuals(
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
