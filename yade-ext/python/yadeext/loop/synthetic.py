"""Synthetic "measured" data with an effect the study's model does not declare (tests of the loop).

    from yadeext import calibration, synthetic
    study = calibration.load_study("studies/loop_synthetic/study.toml")
    synthetic.make_dataset(study, "out/moisture.csv", truth={"friction": 0.7},
                           condition="moisture_pct", levels=[0, 4, 8, 12],
                           hidden={"interaction.particle_particle.adhesion.surface_energy": (0.0, 2.0)},
                           hidden_fixed={"interaction.particle_particle.adhesion.model": "jkr"})

Every row is a real yade-ext run of the study's test: the declared parameters at ``truth``, the
hidden paths at a + b x condition, and a packing seed per replicate (sample-to-sample scatter,
as repeated lab tests).  The CSV holds only what a lab would report (value, uncertainty,
conditions, source); the hidden effect goes to a sidecar ``<csv>.truth.json`` that the loop never
reads.  A run whose heap leaves no measurable slope is dropped, as a lab drops such a test, and
listed in the sidecar.  ``extra`` adds irrelevant condition columns (random numbers or labels) for control sets.
"""
import os

import numpy as np

from yadeext import calibration as cal_mod
from yadeext.lab import measurements as meas_mod
from yadeext.util import write_json_atomic

__all__ = ["make_dataset"]


def make_dataset(study, out_csv, truth, condition=None, levels=(None,), hidden=None, hidden_fixed=None,
                 replicates=2, uncertainty=1.0, test=None, extra=None, seed_base=101, executor=None,
                 modelled=None, rng_seed=0, material=None, packings_per_row=1):
    """Run the study's test at every level x replicate; write the CSV (+ .truth.json); return the
    MeasurementSet.  hidden: {path: (a, b)} -> value a + b * level; modelled: {column: path-free
    values per level} for conditions the study models (written as columns, applied by the study).
    packings_per_row: a row's value is the mean over this many packings (seeds), as a lab reports
    the mean of repeated tests; a row with any no-slope packing is dropped."""
    from yadeext.calibration.executor import Executor
    test = test or sorted(study["tests"])[0]
    model = study["model"]
    missing = [n for n in model.names if n not in truth]
    if missing:
        raise ValueError("truth lacks the declared parameters %s" % missing)
    hidden = hidden or {}
    hidden_fixed = hidden_fixed or {}
    rng = np.random.default_rng(rng_seed)
    jobs, meta = [], []
    for level in levels:
        for k in range(replicates):
            conds = {}
            if condition is not None:
                conds[condition] = float(level) if not isinstance(level, str) else level
            for col, vals in (modelled or {}).items():
                conds[col] = vals[levels.index(level)]
            inputs = model.inputs(truth, conds)
            mod = {c: conds[c] for c in study["conditions"] if c in conds}
            t = cal_mod.build_run(study, model, test, inputs, mod)
            for pth, v in hidden_fixed.items():
                cal_mod.set_path(t, pth, v)
            for pth, (a, b) in hidden.items():
                cal_mod.set_path(t, pth, float(a + b * float(level)))
            for j in range(packings_per_row):
                tj = dict(t, particles=dict(t["particles"], seed=seed_base + k * packings_per_row + j))
                jobs.append(tj)
                meta.append((level, k, j, conds))
    own = executor is None
    ex = executor or Executor(os.path.join(os.path.dirname(os.path.abspath(out_csv)), "runs_synthetic"),
                              label="synthetic")
    try:
        results = ex.run(jobs)
    finally:
        if own:
            ex.close()
    rows, dropped = [], []
    by_row = {}
    for (level, k, j, conds), res in zip(meta, results):
        by_row.setdefault((str(level), k), (level, k, conds, []))[3].append((j, res))
    for level, k, conds, runs in by_row.values():
        bad = [r for _, r in runs if r.get("status") == "no_slope"]
        if bad:
            # as a lab drops a test whose heap gives no readable slope: recorded, not a row
            dropped.append({"level": level, "replicate": k, "run_keys": [r.get("run_key") for r in bad],
                            "why": bad[0].get("error")})
            continue
        for _, res in runs:
            if res.get("status") != "ok":
                raise RuntimeError("synthetic run at %s=%r, replicate %d failed: %s (run %s)"
                                   % (condition, level, k, res.get("error") or res.get("status"), res.get("run_key")))
        for name, spec in (extra or {}).items():
            if spec == "random_number":
                conds[name] = float(np.round(rng.uniform(0.0, 10.0), 3))
            elif spec == "random_label":
                conds[name] = str(rng.choice(["A", "B", "C"]))
            else:
                raise ValueError("extra column %r: spec must be 'random_number' or 'random_label', got %r"
                                 % (name, spec))
        value = float(np.mean([r["angle_of_repose_deg"] for _, r in runs]))
        seeds = [seed_base + k * packings_per_row + j for j, _ in runs]
        rows.append(meas_mod.Measurement(
            id="syn_%s_%d" % (str(level).replace(".", "p"), k), row=len(rows) + 2,
            material=material or study["tests"][test]["test"]["materials"]["particle"], test=test,
            quantity="angle_of_repose_deg", value=value, uncertainty=float(uncertainty), lo=None, hi=None,
            source="synthetic: mean of yade-ext runs %s (packing seeds %s)"
                   % (" ".join(r["run_key"][:12] for _, r in runs), " ".join(map(str, seeds))),
            conditions=dict(conds)))
    names = []
    for r in rows:
        for c in r.conditions:
            if c not in names:
                names.append(c)
    ms = meas_mod.MeasurementSet(rows, path=out_csv, condition_names=names)
    meas_mod.write_measurements(out_csv, ms, condition_names=names)
    write_json_atomic(out_csv + ".truth.json", {
        "truth": truth, "condition": condition, "levels": list(levels), "hidden": {k: list(v) for k, v in hidden.items()},
        "hidden_fixed": hidden_fixed, "replicates": replicates, "packings_per_row": packings_per_row,
        "extra_columns": extra or {},
        "dropped_no_slope": dropped,
        "note": "written by yadeext.synthetic; the loop never reads this file"}, indent=2)
    return ms
