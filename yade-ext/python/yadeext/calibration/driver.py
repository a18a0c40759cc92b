"""One calibration from study to study folder: ``calibrate(study, out_dir)``.

Runs the Calibrator (yadeext.calibration.optimise) through an Executor (the run cache, Dask or
serial), verifies the best set at more packings, analyses the result on the final surrogates
(yadeext.calibration.analysis) and writes the study folder (yadeext.calibration.report):
calibration.json, runs.csv, evaluations.csv, proposals.jsonl, surrogate.pkl, plots and report.md.
"""
import math
import os

from yadeext._version import __version__
from yadeext.calibration import analysis, report, verdict
from yadeext.calibration.executor import Executor, code_version
from yadeext.calibration.optimise import Calibrator
from yadeext.calibration.study import (build_run, get_path, group_name, group_of, load_data, override_rows,
                                       set_path, simulated_value, test_convention)
from yadeext.lab import repose
from yadeext.util import copy_file_atomic, write_json_atomic, write_text_atomic

__all__ = ["calibrate", "CalibrationResult"]


class CalibrationResult(dict):
    """calibration.json as a dict (best, errors, posterior, identifiability, ...)."""


def _copy_inputs(study, data_path, out_dir):
    """inputs/: the study file, the data, the test files and the material cards, as they were."""
    d = os.path.join(out_dir, "inputs")
    os.makedirs(d, exist_ok=True)
    copy_file_atomic(study["_path"], os.path.join(d, "study.toml"))
    copy_file_atomic(data_path, os.path.join(d, os.path.basename(data_path)))
    for name, t in study["tests"].items():
        copy_file_atomic(t["file"], os.path.join(d, "test_%s.toml" % name))
        # the cards the test was checked with (found in --materials DIR, by path, or built in)
        c = repose.checked(t["test"]).cards
        for card in (c.particle, c.wall, c.particle_particle, c.particle_wall):
            p = getattr(card, "path", None)
            if p:
                copy_file_atomic(p, os.path.join(d, os.path.basename(str(p))))
    return d


def calibrate(study, out_dir, data=None, model=None, executor=None, scheduler=None, n_workers=None,
              progress=True, label="calibrate", copy_inputs=True, data_path=None, write_report=True,
              prior_runs=(), write_plots=True, keep_vtk=None):
    """Calibrate ``model`` (default: the study's declared parameters) against ``data`` (default:
    the study's data); write the study folder; return a CalibrationResult. keep_vtk="best": the
    best set's runs (every verification packing) are run again with their VTK series into
    best_vtk/ (the run cache keeps none)."""
    if keep_vtk not in (None, "best"):
        raise ValueError("keep_vtk must be None or 'best', got %r" % (keep_vtk,))
    data_path = data_path or study["data"]
    data = data if data is not None else load_data(study, data_path)
    model = model or study["model"]
    os.makedirs(out_dir, exist_ok=True)
    own = executor is None
    cache_dir = os.path.join(out_dir, "runs")
    ex = executor or Executor(cache_dir, scheduler=scheduler, n_workers=n_workers, progress=progress, label=label)
    if any(m.convention == "unknown" for m in data):
        try:
            return _per_convention(study, out_dir, data, model, ex, progress, label, copy_inputs, data_path,
                                   write_report, prior_runs, write_plots, keep_vtk)
        finally:
            if own:
                ex.close()
    try:
        if copy_inputs:
            _copy_inputs(study, data_path, out_dir)
        cal = Calibrator(study, data, model, out_dir, ex, label=label,
                         log=None if progress else (lambda s: None), prior_runs=prior_runs)
        best = cal.run()
        ver = cal.verify(best)
        if ver is not None:
            cal.fit()  # the extra packings join the training set (better scatter estimate)
            # every set rescored on the refitted scatter, the verified one kept (a rescoring may rank
            # another set first, but the rows and errors reported are the verified set's)
            cal.best()
            best = next(e for e in cal.evaluations if e["theta"] == best["theta"])
            ver.update({k: v for k, v in cal._score(best["theta"], ver["simulated"], "verify").items()
                        if k in ("nll", "meets_criterion")})
        post = analysis.posterior(cal)
        ident = analysis.identifiability(cal, post, best)
        try:
            sobol = analysis.sobol_indices(cal)
        except ImportError as e:
            raise RuntimeError("SALib is needed for the sensitivity indices (requirements.txt; run "
                               "tools/setup.sh): %s" % e) from None
        best_vtk = _keep_best_vtk(study, model, cal, best, out_dir, ex) if keep_vtk == "best" else None
    finally:
        if own:
            ex.close()
    res = CalibrationResult(_result_dict(study, data, model, cal, best, post, ident, sobol, data_path, ver))
    _attach_run_files(res, ex, out_dir)
    if best_vtk is not None:
        res["best_vtk"] = best_vtk
    verdict.judge(res)
    cal.log("verdict: %s Set to use: %s." % (res["verdict_summary"], res["set_to_use"]["use"].replace("_", " ")))
    report.write_outputs(out_dir, cal, res, write_report, write_plots)
    res.calibrator = cal  # the surrogates, for the loop's held-out errors
    return res


def _keep_best_vtk(study, model, cal, best, out_dir, ex):
    """--keep-vtk best: every run of the best set (each case at each verification packing) run again
    with its VTK series into best_vtk/<case>/packing_<seed>/, outside the run cache. The same test dict
    on one thread gives the same heap: each re-run's angle is recorded beside the scored run's (they
    should agree to the last digit; a difference is reported, not hidden). best_vtk/index.md lists them."""
    th = best["theta"]
    n = study["calibration"]["verify_packings"]
    tests, dirs, meta = [], [], []
    for key, case in cal.cases.items():
        g = next(group_of(study, cal.data[i]) for i, k in enumerate(cal.row_case) if k == key)
        t0 = build_run(study, model, case["test"], model.inputs(th, case["conditions"]), case["modelled"])
        seed0 = int(get_path(t0, "particles.seed", 1))
        label = case["test"] + "".join("_%s-%s" % (c, v) for c, v in sorted(case["modelled"].items()))
        label = "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in label)
        for j in range(n):
            t = build_run(study, model, case["test"], model.inputs(th, case["conditions"]), case["modelled"])
            set_path(t, "particles.seed", seed0 + j)
            tests.append(t)
            dirs.append(os.path.join(out_dir, "best_vtk", label, "packing_%d" % (seed0 + j)))
            meta.append((key, g, label, seed0 + j))
    if not hasattr(ex, "run_with_vtk"):
        raise RuntimeError("--keep-vtk best: this executor (%s) cannot run tests with VTK" % type(ex).__name__)
    results = ex.run_with_vtk(tests, dirs)
    scored = {}  # the cache's result of the same test dict: the angle the calibration used
    for t, (key, g, label, seed) in zip(tests, meta):
        hit = ex.run([t])[0] if hasattr(ex, "cache") else None
        scored[(key, seed)] = None if hit is None else simulated_value(hit, g[1])
    out = []
    for d, res, (key, g, label, seed) in zip(dirs, results, meta):
        v = simulated_value(res, g[1]) if res.get("status") == "ok" else None
        s = scored.get((key, seed))
        out.append({"case": label, "test": key[0], "packing_seed": seed, "folder": os.path.relpath(d, out_dir),
                    "spheres_pvd": os.path.join(os.path.relpath(d, out_dir), "spheres.pvd"),
                    "status": res.get("status"), "error": res.get("error"), "value": v, "value_of_scored_run": s,
                    "reproduces_scored_run": (v == s) if (v is not None and s is not None) else None})
    lines = ["# The best set's heaps (VTK)", "", "Parameter set: " + ", ".join("%s = %.6g" % kv for kv in th.items()),
             "", "Open spheres.pvd and walls.pvd of a folder in ParaView. Each run is the best set's run of the "
             "calibration again, with its VTK series (the run cache keeps none).", "",
             "| case | packing seed | folder | status | %s | in the calibration | same |" % "value", "|---|---|---|---|---|---|---|"]
    for r in out:
        lines.append("| %s | %d | [%s](%s) | %s | %s | %s | %s |" % (
            r["case"], r["packing_seed"], r["folder"], os.path.relpath(r["spheres_pvd"], "best_vtk"), r["status"],
            "%.4g" % r["value"] if r["value"] is not None else "-",
            "%.4g" % r["value_of_scored_run"] if r["value_of_scored_run"] is not None else "-",
            {True: "yes", False: "NO", None: "-"}[r["reproduces_scored_run"]]))
    os.makedirs(os.path.join(out_dir, "best_vtk"), exist_ok=True)
    write_text_atomic(os.path.join(out_dir, "best_vtk", "index.md"), "\n".join(lines) + "\n")
    return out


def _per_convention(study, out_dir, data, model, ex, progress, label, copy_inputs, data_path, write_report,
                    prior_runs, write_plots, keep_vtk=None):
    """Rows whose angle convention is "unknown": one calibration per convention (those rows read under
    it, in out_dir/convention_<name>/, on one executor and run cache: a run is read under every
    convention, so the passes share their runs), and the spread of each parameter's best value over
    the conventions reported as a systematic uncertainty. The returned result is the pass of the
    first study test's own convention, with ``convention_systematic`` added."""
    import dataclasses
    from yadeext.lab.angle import CONVENTIONS
    from yadeext.lab.measurements import MeasurementSet
    passes = {}
    for conv in CONVENTIONS:
        rows = [dataclasses.replace(m, convention=conv) if m.convention == "unknown" else m for m in data]
        d = MeasurementSet(rows, path=data.path, condition_names=data.condition_names)
        if progress:
            import sys
            sys.stderr.write("[%s] rows of unknown convention read as %s\n" % (label, conv))
        passes[conv] = calibrate(study, os.path.join(out_dir, "convention_" + conv), data=d, model=model, executor=ex,
                                 progress=progress, label="%s:%s" % (label, conv), copy_inputs=copy_inputs,
                                 data_path=data_path, write_report=write_report, prior_runs=prior_runs,
                                 write_plots=write_plots, keep_vtk=keep_vtk)
    own = test_convention(study, next(m.test for m in data if m.convention == "unknown"))
    res = passes[own]
    names = list(res["best"]["theta"])
    sysd = {}
    for n in names:
        vals = {c: r["best"]["theta"][n] for c, r in passes.items()}
        sysd[n] = {"by_convention": vals, "spread": max(vals.values()) - min(vals.values()),
                   "half_spread": 0.5 * (max(vals.values()) - min(vals.values()))}
    res["convention_systematic"] = {
        "why": "rows %s give no convention (unknown): the calibration was run once per convention; the "
               "spread of the best values is a systematic uncertainty of the parameters"
               % ", ".join(m.id for m in data if m.convention == "unknown"),
        "reported_pass": own, "parameters": sysd,
        "rmse_by_convention": {c: r["best"]["rmse"] for c, r in passes.items()},
        "folders": {c: "convention_" + c for c in passes}}
    write_json_atomic(os.path.join(out_dir, "calibration.json"), dict(res), indent=2)
    if write_report:
        L = ["# %s: parameters under every angle convention" % study["name"], "",
             res["convention_systematic"]["why"] + ".", "",
             "| parameter | " + " | ".join(CONVENTIONS) + " | spread |", "|---|" + "---|" * (len(CONVENTIONS) + 1)]
        for n in names:
            L.append("| %s | " % n + " | ".join("%.4g" % sysd[n]["by_convention"][c] for c in CONVENTIONS)
                     + " | %.3g |" % sysd[n]["spread"])
        L += ["", "RMSE: " + ", ".join("%s %.3g" % (c, r["best"]["rmse"]) for c, r in passes.items()
                                        if r["best"]["rmse"] is not None) + ".",
              "", "Each pass's study folder: convention_<name>/ (report.md, calibration.json, plots); the "
              "top-level calibration.json is the %s pass with `convention_systematic`." % own, ""]
        write_text_atomic(os.path.join(out_dir, "report.md"), "\n".join(L))
    return res


def _packings_worth(m, sigma_sim):
    """How many packings a row is worth: n = (sigma_sim / u)^2, the number of packings whose mean
    scatters as little as the row's own 1-sigma u (value +- u; an interval's u = width / sqrt(12), a
    uniform distribution's SD). n < 1: one packing is already more precise than the row."""
    u = m.uncertainty if not m.is_interval else (m.hi - m.lo) / math.sqrt(12.0)
    n = (sigma_sim / u) ** 2 if u and u > 0 else math.inf
    return {"row_sd": u, "simulation_scatter_per_run": sigma_sim,
            "packings_worth": n if math.isfinite(n) else None}


def _attach_run_files(res, ex, out_dir):
    """Each row's packings as runs: run folder (relative to out_dir), the heap pictures in it and,
    from its result.json, the per-side angles of a two-sided rig and the rig as it ran (SI) -- for
    the report's links and caveats. A run folder the executor does not keep (an analytic stand-in)
    is left out."""
    import glob
    import json
    run_dir = getattr(getattr(ex, "cache", None), "run_dir", None)
    rigs = {}
    for r in res["rows"]:
        runs = []
        for k, (key, seed, v) in enumerate(zip(r.get("packing_run_keys") or [], r.get("packing_seeds") or [],
                                               r.get("packing_values") or [])):
            entry = {"packing": k + 1, "packing_seed": seed, "value": v, "run_key": key, "folder": None,
                     "pictures": [], "side_angles_deg": None}
            d = run_dir(key) if (run_dir and key) else None
            if d and os.path.isdir(d):
                entry["folder"] = os.path.relpath(d, out_dir)
                entry["pictures"] = sorted(os.path.relpath(p, out_dir) for pat in (
                    "heap_profile*.png", "packings.png", os.path.join("packing_*", "heap_profile*.png"))
                    for p in glob.glob(os.path.join(d, pat)))
                try:
                    with open(os.path.join(d, "result.json")) as f:
                        rj = json.load(f)
                except (OSError, ValueError):
                    rj = {}
                # result.json's angle_measurement.conventions.<name>: each convention's reading, with
                # the sides of a two-sided rig and the convention's definition
                convs = (rj.get("angle_measurement") or {}).get("conventions") or {}
                conv = r.get("convention") or rj.get("convention")
                entry["side_angles_deg"] = (convs.get(conv) or {}).get("side_angles_deg") or None
                if rj.get("packing_results"):
                    # a run of the test's own run.packings = N: its value is their mean; each one listed
                    entry["run_packings"] = [
                        {"packing_seed": q.get("seed"), "value": (q.get("angles_deg") or {}).get(conv,
                                                                                                q.get("angle_of_repose_deg")),
                         "side_angles_deg": q.get("side_angles_deg") if conv == rj.get("convention") else None}
                        for q in rj["packing_results"]]
                p = rj.get("parameters") or {}
                if p.get("rig") and r["test"] not in rigs:
                    rigs[r["test"]] = {"rig": p["rig"], "convention": rj.get("convention"),
                                       "definition": (convs.get(rj.get("convention")) or {}).get("definition")}
            runs.append(entry)
        r["packing_runs"] = runs
    res["rigs_as_run"] = rigs
    return res


def rig_overrides(study):
    """{test name: {section: {field: value}}}: what the study's [tests.<name>.overrides] (with
    [quick]'s, when quick) change of each test file's rig ("rig") and of the particle sizes the rig is
    measured in ("particles.size_scale"); {} for a test the study runs as its file gives it."""
    out = {}
    for name, t in study["tests"].items():
        ov = t.get("overrides") or {}
        sec = {}
        if isinstance(ov.get("rig"), dict) and ov["rig"]:
            sec["rig"] = dict(ov["rig"])
        if isinstance(ov.get("particles"), dict) and "size_scale" in ov["particles"]:
            sec["particles"] = {"size_scale": ov["particles"]["size_scale"]}
        out[name] = sec
    return out


def rigs_used(study):
    """{test name: {"d_max_m", "sizes": {size: {"m", "dmax", "given_in"}}}}: each test's rig sizes as
    the calibration runs them (after the study's overrides), in metres and in d_max."""
    from yadeext.lab import rigs
    out = {}
    for name, t in study["tests"].items():
        test = repose.checked(t["test"])
        d_max = repose.particle_d_max_m(test)
        p = test.rig_parameters
        out[name] = {"kind": test["test"]["kind"], "d_max_m": d_max, "sizes": {
            d_name[:-len("_dmax")]: {"m": p[d_name] * d_max, "dmax": p[d_name],
                                     "given_in": p["sizes_given_in"].get(d_name)}
            for d_name in rigs.metre_alternatives(test["test"]["kind"]).values()}}
    return out


def _result_dict(study, data, model, cal, best, post, ident, sobol, data_path, ver=None):
    """ver: Calibrator.verify's result; with it the rows and the best set's errors are those of the
    mean over the verification packings (the search's single packing is kept beside them)."""
    rows = []
    scored = ver if ver is not None else best
    # the surrogates (refitted with the verification packings) at the best set and at the posterior mean:
    # the report's 90 % bands and its choice of set
    pm_theta = {n: post["parameters"][n]["mean"] for n in model.names}
    mu, sd = cal.predict_rows([best["theta"], pm_theta])
    for i, (m, v, e, r) in enumerate(zip(data, scored["simulated"], scored["errors"], scored["relative_errors"])):
        rows.append({"id": m.id, "material": m.material, "test": m.test, "quantity": m.quantity,
                     "measured": m.value if not m.is_interval else None,
                     "uncertainty": m.uncertainty, "min": m.lo, "max": m.hi, "simulated": v, "error": e,
                     "relative_error": r,
                     "meets_criterion": v is not None and m.meets_criterion(v, study["calibration"]["criterion_relative"]),
                     "predicted_band_90": post["predicted_band_90"][m.id], "conditions": m.conditions,
                     "source": m.source, "note": m.note})
        rows[-1].update(_packings_worth(m, cal.sigma_sim(group_of(study, m))))
        rows[-1]["convention"] = m.convention or test_convention(study, m.test)
        rows[-1]["gp_at_set"] = {"mean": float(mu[0, i]), "sd": float(sd[0, i])}
        if ver is not None:
            rows[-1].update({"simulated_first_packing": best["simulated"][i],
                             "packing_values": ver["rows"][i]["packings"],
                             "packing_std_error": ver["rows"][i]["std_error"],
                             "packing_seeds": ver["rows"][i]["packing_seeds"],
                             "packing_run_keys": ver["rows"][i]["run_keys"]})
        else:
            seed = get_path(build_run(study, model, m.test, model.inputs(best["theta"], m.conditions),
                                      cal.cases[cal.row_case[i]]["modelled"]), "particles.seed", 1)
            rows[-1].update({"packing_values": [best["simulated"][i]], "packing_std_error": None,
                             "packing_seeds": [seed], "packing_run_keys": [(best.get("run_keys") or [None] * len(data))[i]]})
    return {"study": study["name"], "study_file": study["_path"], "data": os.path.abspath(data_path),
            "criterion_relative": study["calibration"]["criterion_relative"],
            "stop_reason": cal.stop_reason, "meets_criterion": scored["meets_criterion"],
            "runs": cal.runs_used(), "runs_cached": sum(1 for r in cal.runs if r.get("cached")),
            "runs_failed": sum(1 for r in cal.runs if r.get("status") != "ok"),
            "runs_reused": len(cal.reused),
            "parameter_sets_simulated": len(cal.evaluations), "wall_time_s": cal.wall_time_s,
            "meets_criterion_single_packing": best["meets_criterion"],
            "verify_packings": study["calibration"]["verify_packings"],
            "model": model.to_dict(), "best": {"theta": best["theta"], "nll": scored["nll"], "rmse": scored["rmse"],
                                               "max_abs_error": scored["max_abs_error"],
                                               "max_relative_error": scored["max_relative_error"],
                                               "effects": [e.describe(best["theta"]) for e in model.effects],
                                               "errors_are": ("mean of %d packings per case" % ver["packings"])
                                               if ver is not None else "one packing per case",
                                               "single_packing": {k: best[k] for k in (
                                                   "rmse", "max_abs_error", "max_relative_error", "nll")}},
            "rows": rows, "posterior": post, "identifiability": ident, "sobol_indices": sobol,
            "posterior_mean_set": {"theta": pm_theta, "simulated": False,
                                   "gp": {m.id: {"mean": float(mu[1, i]), "sd": float(sd[1, i])}
                                          for i, m in enumerate(data)}},
            "tests": {name: {"file": t["file"], "convention": test_convention(study, name),
                             "overrides": ov, "materials": dict(t["test"].get("materials", {}))}
                      for (name, t), ov in zip(study["tests"].items(), override_rows(study, model).values())},
            "rig_overrides": rig_overrides(study), "rigs": rigs_used(study),
            "surrogates": {group_name(g): s.describe() for g, s in cal.surrogates.items()},
            "simulation_scatter": {group_name(g): cal.sigma_sim(g) for g in cal.surrogates},
            "code_version": dict(code_version(), yadeext=__version__)}
