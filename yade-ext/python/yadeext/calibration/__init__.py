"""Calibration of contact parameters against measured data (``yadeext calibrate <study.toml>``).

    from yadeext import calibration
    study = calibration.load_study("studies/calibration/hematite_friable/study.toml")
    result = calibration.calibrate(study, out_dir="out/calibration_hematite_friable")

A study file (TOML, docs/calibration.md) names the measured data (a CSV, yadeext.measurements),
the simulation of every test in it (a repose-test file plus overrides), the parameters to fit with
their ranges and the paths they set in the test, the condition columns the simulation applies
(e.g. lift speed), and the budget.  The method:

    1. design   -- a space-filling design (scrambled Sobol or Latin hypercube, scipy.stats.qmc)
                   in each simulation group's *effective inputs* (the values the runs receive);
    2. surrogate-- one Gaussian process per group (test x quantity x string conditions) with a
                   learned white-noise term: the run-to-run scatter of a DEM angle (scikit-learn);
    3. optimise -- sequential Bayesian optimisation: Monte-Carlo expected improvement of the joint
                   negative log-likelihood of every measurement, batches spread apart; each
                   proposal is simulated for every case the data needs, never judged by the
                   surrogate alone;
    4. stop     -- when a simulated set meets the seed's 5 % criterion on every measurement
                   (yadeext.measurements.Measurement.meets_criterion) or the run budget ends;
    5. report   -- the best simulated set, a posterior by importance sampling on the surrogate
                   (mean, 90 % band, correlations), which parameters the data cannot separate
                   (posterior width, correlation and the null directions of the sensitivity
                   matrix), Sobol indices (SALib) and plots.

Interval data (min/max) enter as intervals: the likelihood of an interval is the probability that
the simulated value, with the simulation's scatter, falls inside it.

Runs go through yadeext.executor (Dask LocalCluster by default, cached under a hash of the test,
the parameters and the code): a killed driver resumes from the cache and from its journal
(proposals.jsonl), so no finished run is repeated.
"""
import copy
import csv
import json
import math
import os
import shutil
import sys
import time

import numpy as np

from yadeext.lab import measurements as meas_mod
from yadeext.lab import repose
from yadeext._version import __version__

__all__ = ["StudyFileError", "Parameter", "Effect", "Model", "load_study", "check_study", "calibrate",
           "CalibrationResult", "QUANTITIES", "set_path", "get_path"]

# quantities a run returns (yadeext.executor.simulate): measurement rows must ask for one of these
QUANTITIES = ("angle_of_repose_deg", "bulk_density_kg_m3")


class StudyFileError(ValueError):
    """A study file is malformed; the message names the file, the field and the allowed range."""


def _fail(path, field, msg):
    repose._fail(path, field, msg, StudyFileError)


def _num(path, field, v, lo, hi, integer=False):
    return repose._num(path, field, v, lo, hi, integer, StudyFileError)


# ----------------------------------------------------------------------------- paths in a test dict

def set_path(d, path, value):
    """d["a"]["b"]["c"] = value for path "a.b.c", making the tables on the way."""
    keys = path.split(".")
    for k in keys[:-1]:
        d = d.setdefault(k, {})
        if not isinstance(d, dict):
            raise KeyError(path)
    d[keys[-1]] = value


def get_path(d, path, default=None):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


# the test-file paths a parameter or condition may set: a typo would otherwise set nothing
_SETTABLE_PREFIXES = ("interaction.particle_particle.", "interaction.particle_wall.", "rig.",
                      "particles.", "materials.wall", "materials.particle", "run.")


# ----------------------------------------------------------------------------- the model

class Parameter:
    """A calibrated number: range [lo, hi], the test-file paths it sets, linear or log scale."""

    def __init__(self, name, lo, hi, sets, scale="linear", doc="", unit=""):
        self.name, self.lo, self.hi, self.sets = name, float(lo), float(hi), list(sets)
        self.scale, self.doc, self.unit = scale, doc, unit

    def from_unit(self, u):
        u = np.asarray(u, float)
        if self.scale == "log":
            return np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)

    def to_unit(self, v):
        v = np.asarray(v, float)
        if self.scale == "log":
            return (np.log(v) - np.log(self.lo)) / (np.log(self.hi) - np.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def to_dict(self):
        return {"name": self.name, "range": [self.lo, self.hi], "sets": self.sets, "scale": self.scale,
                "doc": self.doc, "unit": self.unit}


class Effect:
    """A parameter that depends on a condition column (added by the loop, or declared).

    form "linear": the value goes linearly from parameter ``<name>_at_min`` at the data's smallest
    value of the condition to ``<name>_at_max`` at its largest; both share the range [lo, hi], so
    the effective value never leaves the range inside the data (nothing to clamp) and "no effect"
    (equal ends) is inside the space.  The slope k = (v_max - v_min)/(c_max - c_min) and the
    intercept w0 = v_min - k c_min are reported.
    form "levels": one parameter ``<name>_<level>`` per value of a categorical condition.
    form "constant": one parameter ``<name>`` for every row: physics the declared model lacks that
    acts on every test (its condition is the one whose residual pattern suggested it).
    ``fixed`` paths are written as they are (e.g. the adhesion model that the value belongs to).
    """

    def __init__(self, name, condition, form, lo, hi, sets, levels=None, fixed=None, doc="",
                 unit="", scale="linear", catalog_entry=None):
        self.name, self.condition, self.form = name, condition, form
        self.lo, self.hi, self.sets, self.scale = float(lo), float(hi), list(sets), scale
        self.levels = list(levels) if levels is not None else None
        self.fixed = dict(fixed or {})
        self.doc, self.unit, self.catalog_entry = doc, unit, catalog_entry
        self.c_min = self.c_max = None

    def bind(self, data):
        """Fix the condition's data range (linear) or its levels (levels) from the measurements."""
        if self.form == "constant":
            return self
        vals = [m.conditions.get(self.condition) for m in data]
        if any(v is None for v in vals):
            bad = [m.id for m in data if m.conditions.get(self.condition) is None]
            raise StudyFileError("effect %r: condition %r is not given on rows %s" % (self.name, self.condition, bad))
        if self.form == "linear":
            if not all(isinstance(v, float) for v in vals):
                raise StudyFileError("effect %r: form 'linear' needs a numeric condition, %r has %s"
                                     % (self.name, self.condition, sorted(set(map(str, vals)))))
            self.c_min, self.c_max = float(min(vals)), float(max(vals))
            if self.c_max <= self.c_min:
                raise StudyFileError("effect %r: condition %r takes one value only (%g)"
                                     % (self.name, self.condition, self.c_min))
        else:
            self.levels = sorted(set(map(str, vals)))
        return self

    def parameters(self):
        if self.form == "constant":
            return [Parameter(self.name, self.lo, self.hi, [], self.scale, doc=self.doc, unit=self.unit)]
        if self.form == "linear":
            ends = (("_at_min", "at %s = %g" % (self.condition, self.c_min)),
                    ("_at_max", "at %s = %g" % (self.condition, self.c_max)))
        else:
            ends = tuple(("_" + lv, "at %s = %s" % (self.condition, lv)) for lv in self.levels)
        return [Parameter(self.name + suffix, self.lo, self.hi, [], self.scale,
                          doc="%s %s" % (self.doc, where), unit=self.unit) for suffix, where in ends]

    def value(self, theta, conditions):
        if self.form == "constant":
            return theta[self.name]
        c = conditions.get(self.condition)
        if self.form == "linear":
            a, b = theta[self.name + "_at_min"], theta[self.name + "_at_max"]
            return a + (b - a) * (float(c) - self.c_min) / (self.c_max - self.c_min)
        return theta[self.name + "_" + str(c)]

    def describe(self, theta):
        if self.form == "constant":
            return {"effect": self.name, "condition": self.condition, "form": "constant",
                    "value": theta[self.name], "equation": "%s = %.4g (every row)" % (self.name, theta[self.name]),
                    "sets": self.sets, "fixed": self.fixed}
        if self.form == "linear":
            a, b = theta[self.name + "_at_min"], theta[self.name + "_at_max"]
            k = (b - a) / (self.c_max - self.c_min)
            return {"effect": self.name, "condition": self.condition, "form": "linear",
                    "value_at_min": a, "value_at_max": b, "condition_range": [self.c_min, self.c_max],
                    "slope_per_unit_condition": k, "intercept_at_zero": a - k * self.c_min,
                    "equation": "%s = %.4g + %.4g * %s  (for %s in [%g, %g])"
                                % (self.name, a - k * self.c_min, k, self.condition, self.condition,
                                   self.c_min, self.c_max), "sets": self.sets, "fixed": self.fixed}
        return {"effect": self.name, "condition": self.condition, "form": "levels",
                "values": {lv: theta[self.name + "_" + lv] for lv in self.levels}, "sets": self.sets,
                "fixed": self.fixed}

    def to_dict(self):
        return {"name": self.name, "condition": self.condition, "form": self.form, "range": [self.lo, self.hi],
                "sets": self.sets, "levels": self.levels, "fixed": self.fixed, "doc": self.doc,
                "unit": self.unit, "scale": self.scale, "catalog_entry": self.catalog_entry,
                "condition_range": None if self.c_min is None else [self.c_min, self.c_max]}


class Model:
    """What a calibration varies: constant parameters, condition-dependent effects, fixed paths."""

    def __init__(self, parameters, effects=(), fixed=None):
        self.constants = list(parameters)
        self.effects = list(effects)
        self.fixed = dict(fixed or {})
        self.parameters = self.constants + [p for e in self.effects for p in e.parameters()]
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise StudyFileError("parameter names repeat: %s" % names)
        self.names = names

    def extended(self, effect, remove=()):
        """This model plus an effect (a constant parameter that the effect replaces is removed)."""
        keep = [p for p in self.constants if p.name not in remove]
        return Model(keep, self.effects + [effect], self.fixed)

    def theta(self, unit):
        return {p.name: float(p.from_unit(u)) for p, u in zip(self.parameters, unit)}

    def unit(self, theta):
        return np.array([float(p.to_unit(theta[p.name])) for p in self.parameters])

    def inputs(self, theta, conditions):
        """The effective value of every input (a constant parameter, or an effect at a row's
        conditions) for a row with these conditions; input_paths() says where each one goes."""
        out = {p.name: theta[p.name] for p in self.constants}
        for e in self.effects:
            out[e.name] = e.value(theta, conditions)
        return out

    def input_paths(self):
        """Input name -> the test-file paths it sets (one parameter may set several)."""
        out = {p.name: list(p.sets) for p in self.constants}
        out.update({e.name: list(e.sets) for e in self.effects})
        return out

    def input_ranges(self):
        """Range of each effective input (the box the design samples and the GP is scaled to)."""
        rng = {p.name: (p.lo, p.hi, p.scale) for p in self.constants}
        rng.update({e.name: (e.lo, e.hi, e.scale) for e in self.effects})
        return rng

    def fixed_paths(self):
        out = dict(self.fixed)
        for e in self.effects:
            out.update(e.fixed)
        return out

    def to_dict(self):
        return {"parameters": [p.to_dict() for p in self.constants], "effects": [e.to_dict() for e in self.effects],
                "fixed": self.fixed}


# ----------------------------------------------------------------------------- the study file

_STUDY_SECTIONS = {"study", "tests", "parameters", "conditions", "calibration", "fixed", "quick", "loop"}
_CALIBRATION_DEFAULTS = {"design": "sobol", "initial_runs": 8, "max_runs": 32, "batch_size": 2,
                         "criterion_relative": 0.05, "seed": 1, "noise_floor": 0.5,
                         "candidates": 2048, "posterior_samples": 8192, "ei_tolerance": 0.01,
                         "verify_packings": 1}


def load_study(path, quick=False):
    """Read and check a study file; with quick=True its [quick] table overrides [calibration] and
    the tests' overrides (the study says what a quick run is)."""
    path = os.fspath(path)
    return check_study(repose._read_toml(path, "study file", StudyFileError), path, quick=quick)


def _merge(a, b):
    out = copy.deepcopy(a)
    for k, v in b.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _check_settable(path, field, target):
    if not isinstance(target, str) or not any(target == p.rstrip(".") or target.startswith(p)
                                               for p in _SETTABLE_PREFIXES):
        _fail(path, field, "must be a test-file path starting with one of %s, got %r"
              % (list(_SETTABLE_PREFIXES), target))


def check_study(raw, path="<study>", quick=False):
    raw = copy.deepcopy(raw)
    base = os.path.dirname(os.path.abspath(path))
    for sec in raw:
        if sec not in _STUDY_SECTIONS:
            _fail(path, sec, "unknown section (allowed: %s)" % sorted(_STUDY_SECTIONS))
    if quick:
        q = raw.get("quick")
        if not isinstance(q, dict):
            _fail(path, "quick", "--quick needs a [quick] table in the study file")
        for k in q:
            if k not in ("calibration", "tests"):
                _fail(path, "quick." + k, "unknown key (allowed: calibration, tests)")
        raw["calibration"] = _merge(raw.get("calibration", {}), q.get("calibration", {}))
        raw["tests"] = _merge(raw.get("tests", {}), q.get("tests", {}))
    st = raw.get("study", {})
    for k in st:
        if k not in ("name", "description", "data", "select"):
            _fail(path, "study." + k, "unknown key (allowed: data, description, name, select)")
    for k in ("name", "data"):
        if not isinstance(st.get(k), str) or not st.get(k):
            _fail(path, "study." + k, "is required (a string)")
    data_path = os.path.normpath(os.path.join(base, st["data"]))
    select = st.get("select", {})
    if not isinstance(select, dict):
        _fail(path, "study.select", "must be a table of column = value or [values]")
    # tests: test column value -> test file + overrides
    tests = raw.get("tests", {})
    if not tests:
        _fail(path, "tests", "at least one [tests.<name>] table is required")
    checked_tests = {}
    for name, t in tests.items():
        f = "tests.%s" % name
        if not isinstance(t, dict) or not isinstance(t.get("file"), str):
            _fail(path, f + ".file", "is required (the repose-test file, relative to the study file)")
        for k in t:
            if k not in ("file", "overrides"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: file, overrides)")
        tfile = os.path.normpath(os.path.join(base, t["file"]))
        try:
            test = repose.load_test(tfile)
        except repose.TestFileError as e:
            raise StudyFileError("%s: %s.file: %s" % (path, f, e)) from None
        ov = t.get("overrides", {})
        if not isinstance(ov, dict):
            _fail(path, f + ".overrides", "must be a table (sections of the test file)")
        merged = _merge({k: v for k, v in test.items() if k != "_path"}, ov)
        try:
            merged = repose.check_test(dict(merged, _path="%s [%s]" % (tfile, f)))
        except repose.TestFileError as e:
            raise StudyFileError("%s: %s.overrides: %s" % (path, f, e)) from None
        merged["_path"] = tfile
        checked_tests[name] = {"file": tfile, "test": merged, "overrides": ov}
    # parameters
    params = []
    for name, p in raw.get("parameters", {}).items():
        f = "parameters." + name
        if not name.isidentifier():
            _fail(path, f, "a parameter name must be an identifier")
        for k in p:
            if k not in ("range", "sets", "scale", "doc", "unit"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: doc, range, scale, sets, unit)")
        r = p.get("range")
        if (not isinstance(r, list) or len(r) != 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                               and math.isfinite(x) for x in r) or not r[0] < r[1]):
            _fail(path, f + ".range", "must be [lo, hi] with lo < hi, got %r" % (r,))
        scale = p.get("scale", "linear")
        if scale not in ("linear", "log"):
            _fail(path, f + ".scale", "must be 'linear' or 'log', got %r" % scale)
        if scale == "log" and r[0] <= 0:
            _fail(path, f + ".range", "a log-scale range must be > 0, got %r" % (r,))
        sets = p.get("sets")
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not sets:
            _fail(path, f + ".sets", "is required: the test-file path(s) it sets, e.g. "
                  "'interaction.particle_particle.friction_static'")
        for i, s in enumerate(sets):
            _check_settable(path, "%s.sets[%d]" % (f, i), s)
        params.append(Parameter(name, r[0], r[1], sets, scale, p.get("doc", ""), p.get("unit", "")))
    if not params:
        _fail(path, "parameters", "at least one [parameters.<name>] table is required")
    fixed = raw.get("fixed", {})
    for k in fixed:
        _check_settable(path, "fixed." + k, k)
    conditions = {}
    for col, c in raw.get("conditions", {}).items():
        f = "conditions." + col
        sets = c.get("sets") if isinstance(c, dict) else None
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not sets:
            _fail(path, f + ".sets", "is required: the test-file path(s) the column's value is written to")
        for i, s in enumerate(sets):
            _check_settable(path, "%s.sets[%d]" % (f, i), s)
        for k in c:
            if k not in ("sets", "doc"):
                _fail(path, "%s.%s" % (f, k), "unknown key (allowed: doc, sets)")
        conditions[col] = {"sets": sets, "doc": c.get("doc", "")}
    cal = dict(_CALIBRATION_DEFAULTS, **raw.get("calibration", {}))
    for k in cal:
        if k not in _CALIBRATION_DEFAULTS:
            _fail(path, "calibration." + k, "unknown key (allowed: %s)" % sorted(_CALIBRATION_DEFAULTS))
    if cal["design"] not in ("sobol", "lhs"):
        _fail(path, "calibration.design", "must be 'sobol' or 'lhs', got %r" % cal["design"])
    cal["initial_runs"] = _num(path, "calibration.initial_runs", cal["initial_runs"], 2, 10000, True)
    cal["max_runs"] = _num(path, "calibration.max_runs", cal["max_runs"], 2, 100000, True)
    cal["batch_size"] = _num(path, "calibration.batch_size", cal["batch_size"], 1, 256, True)
    cal["criterion_relative"] = _num(path, "calibration.criterion_relative", cal["criterion_relative"], 1e-4, 1.0)
    cal["seed"] = _num(path, "calibration.seed", cal["seed"], 0, 2 ** 31 - 1, True)
    cal["noise_floor"] = _num(path, "calibration.noise_floor", cal["noise_floor"], 1e-6, 1e6)
    cal["candidates"] = _num(path, "calibration.candidates", cal["candidates"], 64, 1 << 20, True)
    cal["posterior_samples"] = _num(path, "calibration.posterior_samples", cal["posterior_samples"], 256, 1 << 22, True)
    cal["ei_tolerance"] = _num(path, "calibration.ei_tolerance", cal["ei_tolerance"], 0.0, 1e6)
    cal["verify_packings"] = _num(path, "calibration.verify_packings", cal["verify_packings"], 1, 64, True)
    study = {"_path": os.path.abspath(path), "name": st["name"], "description": st.get("description", ""),
             "data": data_path, "select": select, "tests": checked_tests, "calibration": cal,
             "conditions": conditions, "model": Model(params, (), fixed), "raw": raw}
    return study


def load_data(study, data_path=None):
    """The study's measurements (or those of data_path), selected and checked against the study."""
    path = data_path or study["data"]
    data = meas_mod.load_measurements(path)
    sel = {k: v for k, v in study["select"].items()}
    if sel:
        data = data.select(**sel)
    if len(data) == 0:
        raise StudyFileError("%s: study.select %r leaves no rows of %s" % (study["_path"], sel, path))
    for m in data:
        if m.test not in study["tests"]:
            raise StudyFileError("%s: row %d (%s): test %r has no simulation in the study (tests: %s); "
                                 "add a [tests.%s] table or leave the row out with study.select"
                                 % (path, m.row, m.id, m.test, sorted(study["tests"]), m.test))
        if m.quantity not in QUANTITIES:
            raise StudyFileError("%s: row %d (%s): quantity %r is not one a run returns (%s)"
                                 % (path, m.row, m.id, m.quantity, list(QUANTITIES)))
        for col in study["conditions"]:
            # a modelled condition the data has no column for is not applied (the test's own value)
            if col in data.condition_names and m.conditions.get(col) is None:
                raise StudyFileError("%s: row %d (%s): condition %r is modelled by the study "
                                     "([conditions.%s]) but empty on this row" % (path, m.row, m.id, col, col))
    return data


# ----------------------------------------------------------------------------- cases and groups

def _modelled(study, conditions):
    # None: the data has no such column (load_data refuses empty cells in a column it has)
    return {c: conditions[c] for c in sorted(study["conditions"]) if conditions.get(c) is not None}


def case_of(study, model, m):
    """(test, modelled conditions, effect conditions): what a row's simulation depends on."""
    eff_cond = {e.condition: m.conditions.get(e.condition) for e in model.effects if e.form != "constant"}
    return (m.test, tuple(sorted(_modelled(study, m.conditions).items())), tuple(sorted(eff_cond.items())))


def group_of(study, m):
    """Rows whose runs share a surrogate: test, quantity and the string-valued modelled conditions."""
    s = tuple((c, v) for c, v in sorted(_modelled(study, m.conditions).items()) if isinstance(v, str))
    return (m.test, m.quantity, s)


def _group_name(g):
    test, q, s = g
    return "/".join([test, q] + ["%s=%s" % kv for kv in s])


def build_run(study, model, test_name, theta_inputs, modelled_conditions):
    """The test dict of one run: the study's test, the fixed paths, the modelled conditions and the
    effective parameter values."""
    t = copy.deepcopy(study["tests"][test_name]["test"])
    for pth, v in model.fixed_paths().items():
        set_path(t, pth, v)
    for col, v in modelled_conditions.items():
        for pth in study["conditions"][col]["sets"]:
            set_path(t, pth, v)
    paths = model.input_paths()
    for name, v in theta_inputs.items():
        for pth in paths[name]:
            set_path(t, pth, float(v))
    return t


# ----------------------------------------------------------------------------- likelihood

def _norm_cdf(x):
    from scipy.special import ndtr
    return ndtr(x)


def row_nll(m, f, sigma_sim):
    """Negative log-likelihood of measurement m given simulated value(s) f with scatter sigma_sim.

    value +- u: Gaussian with variance u^2 + sigma_sim^2; interval [lo, hi]: -log P(lo <= f + e <= hi)
    with e ~ N(0, sigma_sim^2), floored at 1e-300."""
    f = np.asarray(f, float)
    if not m.is_interval:
        s = math.sqrt(m.uncertainty ** 2 + sigma_sim ** 2)
        return 0.5 * ((f - m.value) / s) ** 2 + math.log(s)
    p = _norm_cdf((m.hi - f) / sigma_sim) - _norm_cdf((m.lo - f) / sigma_sim)
    return -np.log(np.maximum(p, 1e-300))


# ----------------------------------------------------------------------------- surrogate

class Surrogate:
    """One Gaussian process per group on the group's effective inputs (scaled to [0, 1])."""

    def __init__(self, input_names, ranges, numeric_conditions, cond_ranges, seed):
        self.input_names = list(input_names)
        self.ranges = ranges
        self.numeric_conditions = list(numeric_conditions)
        self.cond_ranges = cond_ranges
        self.seed = seed
        self.gp = None
        self.noise_std = None
        self.n_train = 0

    def x(self, inputs, conditions):
        row = []
        for n in self.input_names:
            lo, hi, scale = self.ranges[n]
            v = inputs[n]
            row.append((math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo)) if scale == "log"
                       else (v - lo) / (hi - lo))
        for c in self.numeric_conditions:
            lo, hi = self.cond_ranges[c]
            row.append(0.5 if hi <= lo else (float(conditions[c]) - lo) / (hi - lo))
        return row

    def fit(self, X, y):
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel
        X, y = np.asarray(X, float), np.asarray(y, float)
        d = X.shape[1]
        kernel = (ConstantKernel(1.0, (1e-3, 1e3)) * Matern(length_scale=np.full(d, 0.5),
                                                             length_scale_bounds=(0.05, 20.0), nu=2.5)
                  + WhiteKernel(1e-2, (1e-6, 1.0)))
        gp = GaussianProcessRegressor(kernel=kernel, normalize_y=True, n_restarts_optimizer=3,
                                      random_state=self.seed)
        import warnings
        with warnings.catch_warnings():
            # hyper-parameters at a bound are expected with few runs; the fit is still usable
            warnings.simplefilter("ignore")
            gp.fit(X, y)
        self.gp = gp
        self.n_train = len(y)
        white = gp.kernel_.k2.noise_level
        self.noise_std = float(math.sqrt(white) * gp._y_train_std) if hasattr(gp, "_y_train_std") else float(
            math.sqrt(white) * np.std(y))
        return self

    def predict(self, X):
        """Mean and std of the *latent* (noise-free) response."""
        X = np.atleast_2d(np.asarray(X, float))
        mu, sd = self.gp.predict(X, return_std=True)
        # return_std includes the white noise: take it out (latent uncertainty)
        var = np.maximum(sd ** 2 - self.noise_std ** 2, 0.0)
        return mu, np.sqrt(var)

    def describe(self):
        return {"inputs": self.input_names + self.numeric_conditions, "kernel": str(self.gp.kernel_),
                "noise_std": self.noise_std, "n_train": self.n_train,
                "log_marginal_likelihood": float(self.gp.log_marginal_likelihood_value_)}


# ----------------------------------------------------------------------------- the calibration

class CalibrationResult(dict):
    """calibration.json as a dict (best, errors, posterior, identifiability, ...)."""


def _design(kind, n, d, seed):
    from scipy.stats import qmc
    if kind == "sobol":
        m = int(math.ceil(math.log2(max(n, 2))))
        pts = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]
    else:
        pts = qmc.LatinHypercube(d, seed=seed).random(n)
    return pts


def _atomic_write(path, text):
    from yadeext.core.vtk import _write_text_atomic
    _write_text_atomic(path, text)


def _atomic_json(path, obj):
    from yadeext.lab.angle import _plain
    _atomic_write(path, json.dumps(_plain(obj), indent=2, allow_nan=False))


def _write_csv(path, rows, columns=None):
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
    _atomic_write(path, buf.getvalue())


class _Journal:
    """proposals.jsonl: the parameter sets proposed, in order; replayed on resume so the same
    proposals (and so the same cached runs) are made again even if a refit differs in its last bits."""

    def __init__(self, path):
        self.path = path
        self.entries = []
        if os.path.exists(path):
            with open(path) as f:
                for line in f:
                    line = line.strip()
                    if not line:
                        continue
                    try:
                        self.entries.append(json.loads(line))
                    except json.JSONDecodeError:
                        break  # a torn last line of a killed driver: drop it and what follows
        self.pos = 0

    def next(self, kind, make):
        if self.pos < len(self.entries) and self.entries[self.pos]["kind"] == kind:
            e = self.entries[self.pos]
        else:
            del self.entries[self.pos:]
            e = {"kind": kind, "value": make()}
            self.entries.append(e)
            with open(self.path + ".tmp", "w") as f:
                for x in self.entries:
                    f.write(json.dumps(x) + "\n")
            os.replace(self.path + ".tmp", self.path)
        self.pos += 1
        return e["value"]


class Calibrator:
    """One calibration of a model against data, in a study folder (see module docstring)."""

    def __init__(self, study, data, model, out_dir, executor, log=None, label="calibrate", prior_runs=()):
        self.study, self.data, self.model = study, data, model
        self.prior_runs = list(prior_runs)  # (test name, test dict, result) of another calibration
        self.out_dir = out_dir
        self.ex = executor
        self.cal = study["calibration"]
        self.label = label
        self.log = log or (lambda s: (sys.stderr.write("[%s] %s\n" % (label, s)), sys.stderr.flush()))
        for e in model.effects:
            e.bind(data)
        # cases: distinct simulations the data needs for one parameter set
        self.cases = {}
        self.row_case = []
        for m in data:
            key = case_of(study, model, m)
            self.cases.setdefault(key, {"test": m.test, "modelled": _modelled(study, m.conditions),
                                        "conditions": dict(m.conditions)})
            self.row_case.append(key)
        self.groups = {}
        for m in data:
            self.groups.setdefault(group_of(study, m), []).append(m)
        self.input_ranges = model.input_ranges()
        self.input_names = sorted(self.input_ranges)
        # numeric modelled conditions enter the GP as inputs, scaled to their data range
        self.cond_ranges = {}
        for col in study["conditions"]:
            vals = [m.conditions[col] for m in data if isinstance(m.conditions.get(col), float)]
            if vals:
                self.cond_ranges[col] = (min(vals), max(vals))
        self.training = {g: [] for g in self.groups}   # (x, y, run_key)
        self.runs = []        # rows of runs.csv
        self.run_log = []     # (test name, test dict, result) of every run, for a later calibration
        self.reused = []      # prior runs that are exact samples of this model (not re-run, not counted)
        self.evaluations = [] # simulated parameter sets
        os.makedirs(out_dir, exist_ok=True)
        self.journal = _Journal(os.path.join(out_dir, "proposals.jsonl"))

    # -- running
    def _run_inputs(self, items, tag):
        """items: list of (group, inputs, modelled, conditions[, packing seed]); runs them; adds them
        to the training set."""
        tests = []
        for it in items:
            t = build_run(self.study, self.model, it[0][0], it[1], it[2])
            if len(it) > 4:
                set_path(t, "particles.seed", int(it[4]))
            tests.append(t)
        results = self.ex.run(tests, tags=[tag] * len(tests))
        out = []
        for it, t, res in zip(items, tests, results):
            g, inp, mod, cond = it[:4]
            self.run_log.append((g[0], t, res))
            q = g[1]
            y = res.get(q)
            sur = self._surrogate_shell(g)
            row = {"stage": tag, "group": _group_name(g), "run_key": res.get("run_key"),
                   "cached": res.get("cached"), "status": res.get("status"), q: y,
                   "wall_time_s": res.get("wall_time_s"), "particle_count": res.get("particle_count"),
                   "error": res.get("error"), "packing_seed": get_path(t, "particles.seed")}
            row.update({"input:" + k: v for k, v in inp.items()})
            row.update({"condition:" + k: v for k, v in mod.items()})
            self.runs.append(row)
            if y is not None and res.get("status") == "ok" and math.isfinite(y):
                self.training[g].append((sur.x(inp, cond), float(y), res.get("run_key")))
            out.append(res)
        return out

    def _surrogate_shell(self, g):
        num = [c for c in sorted(self.study["conditions"]) if c in self.cond_ranges]
        return Surrogate(self.input_names, self.input_ranges, num, self.cond_ranges, self.cal["seed"])

    def _reuse_prior(self):
        """Prior runs (another calibration's, e.g. the loop's declared model) that are exact samples of
        this model -- the test dict this model would build for the run's input values is the run's
        own -- join the training set without being re-run.  Per group, how many."""
        paths = self.model.input_paths()
        count = {g: 0 for g in self.groups}
        for test_name, t, res in self.prior_runs:
            for g in self.groups:
                q = g[1]
                y = res.get(q)
                if g[0] != test_name or res.get("status") != "ok" or y is None or not math.isfinite(y):
                    continue
                inp = {}
                for name in self.input_names:
                    vals = {get_path(t, pth) for pth in paths[name]}
                    v = vals.pop() if len(vals) == 1 else None
                    lo, hi, _ = self.input_ranges[name]
                    if not isinstance(v, (int, float)) or not lo <= v <= hi:
                        break
                    inp[name] = float(v)
                else:
                    mod = {c: get_path(t, self.study["conditions"][c]["sets"][0]) for c in self.study["conditions"]}
                    mod = {c: v for c, v in mod.items() if c in self.cond_ranges or isinstance(v, str)}
                    if build_run(self.study, self.model, test_name, inp, mod) != t:
                        continue
                    if any(c in self.cond_ranges and not isinstance(v, float) for c, v in mod.items()):
                        continue
                    # the group's string conditions must match too
                    if tuple((c, v) for c, v in sorted(mod.items()) if isinstance(v, str)) != g[2]:
                        continue
                    sur = self._surrogate_shell(g)
                    self.training[g].append((sur.x(inp, mod), float(y), res.get("run_key")))
                    self.reused.append({"group": _group_name(g), "run_key": res.get("run_key"), q: y,
                                        **{"input:" + k: v for k, v in inp.items()}})
                    count[g] += 1
        if self.reused:
            self.log("reused %d runs of the previous calibration (exact samples of this model)" % len(self.reused))
        return count

    def initial_design(self):
        """Space-filling runs in each group's effective-input box; conditions cycle over the data's.
        Reused prior runs replace up to half of a group's design."""
        reused = self._reuse_prior()
        d = len(self.input_names)
        items = []
        for gi, (g, rows) in enumerate(sorted(self.groups.items())):
            n = self.cal["initial_runs"] - min(reused[g], self.cal["initial_runs"] // 2)
            pts = self.journal.next("design:" + _group_name(g),
                                    lambda: _design(self.cal["design"], n, d, self.cal["seed"] + gi).tolist())
            conds = []
            for m in rows:
                c = (_modelled(self.study, m.conditions), dict(m.conditions))
                if c not in conds:
                    conds.append(c)
            for k, u in enumerate(pts):
                inp = {}
                for name, uu in zip(self.input_names, u):
                    lo, hi, scale = self.input_ranges[name]
                    inp[name] = float(math.exp(math.log(lo) + uu * (math.log(hi) - math.log(lo)))
                                      if scale == "log" else lo + uu * (hi - lo))
                mod, cond = conds[k % len(conds)]
                items.append((g, inp, mod, cond))
        self.log("initial design: %d runs (%s, %d per group x %d groups, %d effective inputs: %s)"
                 % (len(items), self.cal["design"], n, len(self.groups), d, ", ".join(self.input_names)))
        self._run_inputs(items, "design")

    def fit(self):
        self.surrogates = {}
        for g in self.groups:
            tr = self.training[g]
            if len(tr) < 3:
                raise RuntimeError("group %s has only %d usable runs (the others failed or left no slope): "
                                   "the surrogate needs at least 3; see runs.csv" % (_group_name(g), len(tr)))
            s = self._surrogate_shell(g)
            s.fit([t[0] for t in tr], [t[1] for t in tr])
            self.surrogates[g] = s
        return self.surrogates

    def sigma_sim(self, g):
        return max(self.cal["noise_floor"], self.surrogates[g].noise_std if self.surrogates.get(g) else 0.0)

    def predict_rows(self, thetas):
        """Surrogate mean and latent std of every row for parameter sets thetas (list of dicts)."""
        mu = np.zeros((len(thetas), len(self.data)))
        sd = np.zeros_like(mu)
        for key, case in self.cases.items():
            idx = [i for i, k in enumerate(self.row_case) if k == key]
            for g in {group_of(self.study, self.data[i]) for i in idx}:
                X = [self.surrogates[g].x(self.model.inputs(t, case["conditions"]), case["conditions"])
                     for t in thetas]
                m_, s_ = self.surrogates[g].predict(X)
                for i in idx:
                    if group_of(self.study, self.data[i]) == g:
                        mu[:, i], sd[:, i] = m_, s_
        return mu, sd

    def objective_samples(self, thetas, n_samples, rng):
        """Monte-Carlo samples of the joint NLL over the surrogates' latent uncertainty."""
        mu, sd = self.predict_rows(thetas)
        # one draw per case (rows of one case share their simulation)
        case_keys = list(self.cases)
        J = np.zeros((len(thetas), n_samples))
        z = {k: rng.standard_normal(n_samples) for k in case_keys}
        for i, m in enumerate(self.data):
            g = group_of(self.study, m)
            f = mu[:, i:i + 1] + sd[:, i:i + 1] * z[self.row_case[i]][None, :]
            J += row_nll(m, f, self.sigma_sim(g))
        return J, mu, sd

    def mean_objective(self, thetas):
        mu, sd = self.predict_rows(thetas)
        J = np.zeros(len(thetas))
        for i, m in enumerate(self.data):
            g = group_of(self.study, m)
            J += row_nll(m, mu[:, i], self.sigma_sim(g))
        return J

    def propose(self, it, batch):
        rng = np.random.default_rng(self.cal["seed"] * 7919 + it)
        d = len(self.model.parameters)
        from scipy.stats import qmc
        U = qmc.Sobol(d, scramble=True, seed=self.cal["seed"] + 1000 + it).random(self.cal["candidates"])
        if self.evaluations:
            best = min(self.evaluations, key=lambda e: e["nll"])
            ub = self.model.unit(best["theta"])
            local = np.clip(ub + 0.05 * rng.standard_normal((256, d)), 0.0, 1.0)
            U = np.vstack([U, local])
        thetas = [self.model.theta(u) for u in U]
        J, mu, sd = self.objective_samples(thetas, 64, rng)
        best_J = min([e["nll"] for e in self.evaluations if math.isfinite(e["nll"])] or [np.min(J.mean(1))])
        ei = np.maximum(best_J - J, 0.0).mean(axis=1) * self.feasibility(U)
        chosen = []
        score = ei.copy()
        if not np.any(score > 0):
            score = -J.mean(axis=1)  # nothing expected to improve: exploit the surrogate's optimum
        for _ in range(batch):
            k = int(np.argmax(score))
            chosen.append(U[k].tolist())
            # spread the batch: no two proposals within 0.1 of the unit box of each other
            dist = np.linalg.norm(U - U[k], axis=1)
            score = np.where(dist < 0.1, -np.inf, score)
        return chosen, float(np.max(ei))

    def feasibility(self, U):
        """Chance that a parameter set leaves every case measurable: the share of usable runs among
        the 3 nearest simulated sets in the unit box (with a prior of one usable and one not).  A
        heap that arches or stands (no slope) gives no angle; without this the surrogates, trained
        on usable runs only, keep proposing there."""
        done = [(self.model.unit(e["theta"]), math.isfinite(e["nll"])) for e in self.evaluations]
        if not done or all(ok for _, ok in done):
            return np.ones(len(U))
        P = np.array([u for u, _ in done])
        ok = np.array([1.0 if o else 0.0 for _, o in done])
        d = np.linalg.norm(U[:, None, :] - P[None, :, :], axis=2)
        k = min(3, len(done))
        near = np.argsort(d, axis=1)[:, :k]
        return (ok[near].sum(axis=1) + 1.0) / (k + 2.0)

    def evaluate(self, units, tag):
        """Simulate every case of each parameter set; record the actual joint NLL and errors."""
        thetas = [self.model.theta(u) for u in units]
        items, index = [], []
        for ti, th in enumerate(thetas):
            for key, case in self.cases.items():
                g_rows = {group_of(self.study, self.data[i]) for i, k in enumerate(self.row_case) if k == key}
                for g in sorted(g_rows):
                    inp = self.model.inputs(th, case["conditions"])
                    items.append((g, inp, case["modelled"], case["conditions"]))
                    index.append((ti, key, g))
        results = self._run_inputs(items, tag)
        sim = [dict() for _ in thetas]
        for (ti, key, g), res in zip(index, results):
            sim[ti][(key, g[1])] = res
        out = []
        for ti, th in enumerate(thetas):
            values, rows = [], []
            for i, m in enumerate(self.data):
                res = sim[ti][(self.row_case[i], m.quantity)]
                v = res.get(m.quantity) if res.get("status") == "ok" else None
                values.append(v)
            ev = self._score(th, values, tag)
            ev["runs_after"] = len(self.runs)  # runs used once this batch was done (convergence plot)
            out.append(ev)
            self.evaluations.append(ev)
        return out

    def _score(self, theta, values, tag):
        nll, errs, rel, ok = 0.0, [], [], True
        for m, v in zip(self.data, values):
            if v is None or not math.isfinite(v):
                nll, ok = math.inf, False
                errs.append(None)
                rel.append(None)
                continue
            g = group_of(self.study, m)
            s = self.sigma_sim(g) if getattr(self, "surrogates", None) else self.cal["noise_floor"]
            nll += float(row_nll(m, v, s))
            errs.append(m.error(v))
            rel.append(m.relative_error(v))
            ok = ok and m.meets_criterion(v, self.cal["criterion_relative"])
        finite = [e for e in errs if e is not None]
        return {"stage": tag, "theta": theta, "simulated": values, "nll": nll, "errors": errs,
                "relative_errors": rel, "meets_criterion": ok,
                "rmse": float(math.sqrt(np.mean(np.square(finite)))) if len(finite) == len(errs) else None,
                "max_abs_error": float(np.max(np.abs(finite))) if len(finite) == len(errs) else None,
                "max_relative_error": float(np.max(np.abs([r for r in rel if r is not None])))
                if len(finite) == len(errs) else None}

    def runs_used(self):
        return len(self.runs)

    def run(self):
        t0 = time.perf_counter()
        self.initial_design()
        self.fit()
        # the surrogate's optimum first: often good already, and always worth simulating
        U0 = self._candidate_units(0)
        J0 = self.mean_objective([self.model.theta(u) for u in U0])
        first = self.journal.next("proposal", lambda: [U0[int(np.argmin(J0))].tolist()])
        self.evaluate(first, "optimise")
        it, stop = 1, None
        per_set = sum(len({group_of(self.study, self.data[i]) for i, k in enumerate(self.row_case) if k == key})
                      for key in self.cases)
        while True:
            best = self.best()
            self.log("after %d runs: best joint NLL %.3f, max relative error %s, rmse %s%s"
                     % (self.runs_used(), best["nll"],
                        "%.2f %%" % (100 * best["max_relative_error"]) if best["max_relative_error"] is not None else "n/a",
                        "%.3g" % best["rmse"] if best["rmse"] is not None else "n/a",
                        " -- every measurement meets the %g %% criterion" % (100 * self.cal["criterion_relative"])
                        if best["meets_criterion"] else ""))
            if best["meets_criterion"]:
                stop = "criterion"
                break
            room = (self.cal["max_runs"] - self.runs_used()) // per_set
            if room < 1:
                stop = "budget"
                break
            self.fit()
            batch = min(self.cal["batch_size"], room)
            prop = self.journal.next("proposal+ei", lambda: list(self.propose(it, batch)))
            units, ei = prop
            # relative to the objective's size: with a poor fit (NLL in the hundreds) the Monte-Carlo
            # expectation never falls to an absolute 0.01
            if math.isfinite(best["nll"]) and ei < self.cal["ei_tolerance"] * max(1.0, abs(best["nll"])) and it > 1:
                # the surrogates expect no set to improve the joint NLL by more than the tolerance:
                # more runs would refine noise, not the fit (the first proposal round always runs)
                stop = "converged"
                self.log("expected improvement %.3g < ei_tolerance %g x max(1, |NLL|): converged"
                         % (ei, self.cal["ei_tolerance"]))
                break
            self.evaluate(units, "optimise")
            it += 1
        self.fit()
        self.stop_reason = stop
        self.wall_time_s = time.perf_counter() - t0
        return self.best()

    def verify(self, best):
        """Re-run the best set at ``verify_packings`` - 1 more packings (particles.seed + 1, + 2, ...)
        per case and score the mean over all its packings.  One packing's offset (+-3 deg on a reduced
        heap) is neither the model's error nor the parameters': the reported errors should not carry
        it.  The search itself stays one packing per case (the surrogates average over neighbouring
        runs).  Returns None when verify_packings is 1."""
        n = self.cal["verify_packings"]
        if n <= 1:
            return None
        t0 = time.perf_counter()
        th = best["theta"]
        items, index = [], []
        for key, case in self.cases.items():
            g_rows = {group_of(self.study, self.data[i]) for i, k in enumerate(self.row_case) if k == key}
            for g in sorted(g_rows):
                inp = self.model.inputs(th, case["conditions"])
                seed0 = int(get_path(build_run(self.study, self.model, g[0], inp, case["modelled"]),
                                     "particles.seed", 1))
                for j in range(1, n):
                    items.append((g, inp, case["modelled"], case["conditions"], seed0 + j))
                    index.append((key, g[1], seed0 + j))
        self.log("verification: best set at %d packings per case (%d more runs)" % (n, len(items)))
        results = self._run_inputs(items, "verify")
        extra = {}
        for (key, q, seed), res in zip(index, results):
            v = res.get(q) if res.get("status") == "ok" else None
            extra.setdefault((key, q), []).append(v if v is not None and math.isfinite(v) else None)
        means, per_row = [], []
        for i, m in enumerate(self.data):
            vals = [best["simulated"][i]] + extra[(self.row_case[i], m.quantity)]
            ok = [v for v in vals if v is not None]
            # a packing that left no slope is reported, not averaged away: the case fails when more
            # than half of its packings do
            mean = float(np.mean(ok)) if 2 * len(ok) >= len(vals) else None
            means.append(mean)
            per_row.append({"id": m.id, "packings": vals, "packings_ok": len(ok),
                            "std": float(np.std(ok, ddof=1)) if len(ok) > 1 else None,
                            "std_error": float(np.std(ok, ddof=1) / math.sqrt(len(ok))) if len(ok) > 1 else None})
        ev = self._score(th, means, "verify")
        ev["packings"] = n
        ev["rows"] = per_row
        b = best["rmse"]
        self.wall_time_s = getattr(self, "wall_time_s", 0.0) + time.perf_counter() - t0
        self.log("verification: rmse %s (mean of %d packings) vs %s (the search's one packing)"
                 % ("%.3g" % ev["rmse"] if ev["rmse"] is not None else "n/a", n,
                    "%.3g" % b if b is not None else "n/a"))
        return ev

    def _candidate_units(self, it):
        from scipy.stats import qmc
        return qmc.Sobol(len(self.model.parameters), scramble=True,
                         seed=self.cal["seed"] + 5000 + it).random(self.cal["candidates"])

    def best(self):
        # every set rescored with the current simulation-scatter estimate, so that sets simulated
        # before and after a refit compare on one scale
        for k, e in enumerate(self.evaluations):
            self.evaluations[k] = dict(e, **self._score(e["theta"], e["simulated"], e["stage"]))
        return min(self.evaluations, key=lambda e: (e["nll"], e["max_relative_error"] or math.inf))

    # -- uncertainty and identifiability
    def posterior(self):
        """Importance sampling of the uniform prior box with the surrogate likelihood."""
        from scipy.stats import qmc
        d = len(self.model.parameters)
        U = qmc.Sobol(d, scramble=True, seed=self.cal["seed"] + 9000).random(self.cal["posterior_samples"])
        thetas = [self.model.theta(u) for u in U]
        mu, sd = self.predict_rows(thetas)
        logL = np.zeros(len(U))
        for i, m in enumerate(self.data):
            g = group_of(self.study, m)
            s = np.sqrt(self.sigma_sim(g) ** 2 + sd[:, i] ** 2)
            if m.is_interval:
                p = _norm_cdf((m.hi - mu[:, i]) / s) - _norm_cdf((m.lo - mu[:, i]) / s)
                logL += np.log(np.maximum(p, 1e-300))
            else:
                ss = np.sqrt(m.uncertainty ** 2 + s ** 2)
                logL += -0.5 * ((mu[:, i] - m.value) / ss) ** 2 - np.log(ss)
        w = np.exp(logL - logL.max())
        w /= w.sum()
        ess = float(1.0 / np.sum(w ** 2))
        vals = np.array([[t[n] for n in self.model.names] for t in thetas])
        mean = w @ vals
        cov = ((vals - mean) * w[:, None]).T @ (vals - mean)
        std = np.sqrt(np.maximum(np.diag(cov), 0))
        corr = cov / np.outer(np.maximum(std, 1e-300), np.maximum(std, 1e-300))
        summary = {}
        for j, p in enumerate(self.model.parameters):
            order = np.argsort(vals[:, j])
            cw = np.cumsum(w[order])
            q = [float(vals[order, j][min(np.searchsorted(cw, a), len(cw) - 1)]) for a in (0.05, 0.5, 0.95)]
            summary[p.name] = {"mean": float(mean[j]), "std": float(std[j]), "q05": q[0], "median": q[1],
                               "q95": q[2], "prior_range": [p.lo, p.hi],
                               "band_fraction_of_range": (q[2] - q[0]) / (p.hi - p.lo)}
        # predicted band of every row under the posterior
        pred = {}
        for i, m in enumerate(self.data):
            order = np.argsort(mu[:, i])
            cw = np.cumsum(w[order])
            pred[m.id] = [float(mu[order, i][min(np.searchsorted(cw, a), len(cw) - 1)]) for a in (0.05, 0.5, 0.95)]
        self._post = {"U": U, "w": w, "vals": vals}
        return {"method": "importance sampling of the uniform prior box (%d scrambled Sobol points) with the "
                          "surrogate likelihood (GP mean, variance = simulation scatter + GP variance + "
                          "measurement uncertainty; intervals as P(inside))" % len(U),
                "effective_sample_size": ess, "parameters": summary,
                "correlation": {a: {b: float(corr[i, j]) for j, b in enumerate(self.model.names)}
                                for i, a in enumerate(self.model.names)},
                "predicted_band_90": pred}

    def identifiability(self, post, best):
        """Which parameters the data cannot separate: wide posteriors, strong correlations and the
        null directions of the (scaled) sensitivity matrix at the best set."""
        names = self.model.names
        d = len(names)
        u0 = self.model.unit(best["theta"])
        h = 0.05
        mu0, _ = self.predict_rows([self.model.theta(u0)])
        S = np.zeros((len(self.data), d))
        for j in range(d):
            up, dn = u0.copy(), u0.copy()
            up[j] = min(1.0, u0[j] + h)
            dn[j] = max(0.0, u0[j] - h)
            mp, _ = self.predict_rows([self.model.theta(up)])
            mm, _ = self.predict_rows([self.model.theta(dn)])
            S[:, j] = (mp[0] - mm[0]) / (up[j] - dn[j])
        # scale rows by each measurement's tolerance (the criterion width): units of "tolerances per
        # full parameter range"
        tol = np.array([max(self.cal["criterion_relative"] * abs(m.centre), 1e-12) for m in self.data])
        Ss = S / tol[:, None]
        sv = np.linalg.svd(Ss, compute_uv=True)
        _, s_vals, Vt = sv
        s_full = np.zeros(d)
        s_full[:len(s_vals)] = s_vals
        null = []
        smax = s_full.max() if s_full.size else 0.0
        Vfull = Vt if Vt.shape[0] == d else np.vstack([Vt, np.zeros((d - Vt.shape[0], d))])
        if Vt.shape[0] < d:
            # fewer measurements than parameters: complete the basis
            q, _ = np.linalg.qr(np.vstack([Vt, np.eye(d)]).T)
            Vfull = q.T[:d]
        for k in range(d):
            if s_full[k] < 0.1 * smax or s_full[k] < 0.5:
                null.append({"direction": {n: float(Vfull[k, j]) for j, n in enumerate(names)},
                             "singular_value": float(s_full[k]),
                             "meaning": "moving the parameters along this direction over their whole range "
                                        "changes the predictions by %.2f tolerances" % s_full[k]})
        pairs = []
        corr = post["correlation"]
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                if abs(corr[a][b]) >= 0.5:
                    pairs.append({"parameters": [a, b], "correlation": corr[a][b],
                                  "reading": "trade-off: the data accept %s up with %s %s" %
                                             (a, b, "down" if corr[a][b] < 0 else "up")})
        wide = [n for n in names if post["parameters"][n]["band_fraction_of_range"] > 0.5]
        return {"sensitivity_matrix": {m.id: {n: float(S[i, j]) for j, n in enumerate(names)}
                                       for i, m in enumerate(self.data)},
                "singular_values": [float(x) for x in s_full], "unidentified_directions": null,
                "correlated_pairs": pairs, "poorly_constrained": wide,
                "separable": not null and not pairs,
                "summary": self._ident_text(null, pairs, wide)}

    @staticmethod
    def _ident_text(null, pairs, wide):
        parts = []
        for p in pairs:
            parts.append("%s and %s are traded off (posterior correlation %+.2f)" % (p["parameters"][0],
                                                                                  p["parameters"][1], p["correlation"]))
        for nd in null:
            dirn = ", ".join("%+.2f %s" % (v, n) for n, v in nd["direction"].items() if abs(v) > 0.2)
            parts.append("the data do not constrain the direction (%s) (sensitivity %.2f tolerances over the range)"
                         % (dirn, nd["singular_value"]))
        if wide:
            parts.append("90 %% posterior band wider than half the range: %s" % ", ".join(wide))
        return "; ".join(parts) if parts else "every parameter is constrained by these data"

    def sobol_indices(self):
        """First-order and total Sobol indices of each group's prediction on its surrogate (SALib)."""
        from SALib.analyze import sobol as sobol_analyze
        from SALib.sample import sobol as sobol_sample
        names = self.model.names
        problem = {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}
        U = sobol_sample.sample(problem, 256, calc_second_order=False)  # a deterministic Sobol sequence
        thetas = [self.model.theta(u) for u in U]
        mu, _ = self.predict_rows(thetas)
        out = {}
        for i, m in enumerate(self.data):
            key = "%s (%s)" % (m.test, m.id)
            y = mu[:, i]
            if np.std(y) <= 0:
                continue
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = sobol_analyze.analyze(problem, y, calc_second_order=False, print_to_console=False,
                                            seed=self.cal["seed"])
            out[key] = {"S1": {n: float(v) for n, v in zip(names, res["S1"])},
                        "ST": {n: float(v) for n, v in zip(names, res["ST"])}}
        return out


def _copy_inputs(study, data_path, out_dir):
    """inputs/: the study file, the data, the test files and the material cards, as they were."""
    from yadeext.lab import materials as mat_mod
    d = os.path.join(out_dir, "inputs")
    os.makedirs(d, exist_ok=True)
    shutil.copy2(study["_path"], os.path.join(d, "study.toml"))
    shutil.copy2(data_path, os.path.join(d, os.path.basename(data_path)))
    for name, t in study["tests"].items():
        shutil.copy2(t["file"], os.path.join(d, "test_%s.toml" % name))
        m = t["test"]["materials"]
        for card in (mat_mod.load_material(m["particle"]), mat_mod.load_material(m["wall"]),
                     mat_mod.load_pair(m["particle"], m["particle"]), mat_mod.load_pair(m["particle"], m["wall"])):
            p = getattr(card, "path", None)
            if p:
                shutil.copy2(p, os.path.join(d, os.path.basename(str(p))))
    return d


def calibrate(study, out_dir, data=None, model=None, executor=None, scheduler=None, n_workers=None,
              progress=True, label="calibrate", copy_inputs=True, data_path=None, write_report=True,
              prior_runs=()):
    """Calibrate ``model`` (default: the study's declared parameters) against ``data`` (default:
    the study's data); write the study folder; return a CalibrationResult."""
    from yadeext.calibration.executor import Executor
    data_path = data_path or study["data"]
    data = data if data is not None else load_data(study, data_path)
    model = model or study["model"]
    os.makedirs(out_dir, exist_ok=True)
    own = executor is None
    cache_dir = os.path.join(out_dir, "runs")
    ex = executor or Executor(cache_dir, scheduler=scheduler, n_workers=n_workers, progress=progress, label=label)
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
        post = cal.posterior()
        ident = cal.identifiability(post, best)
        try:
            sobol = cal.sobol_indices()
        except ImportError as e:
            raise RuntimeError("SALib is needed for the sensitivity indices (requirements.txt; run "
                               "tools/setup.sh): %s" % e) from None
    finally:
        if own:
            ex.close()
    res = CalibrationResult(_result_dict(study, data, model, cal, best, post, ident, sobol, data_path, ver))
    _write_outputs(out_dir, cal, res, write_report)
    res.calibrator = cal  # the surrogates, for the loop's held-out errors
    return res


def _result_dict(study, data, model, cal, best, post, ident, sobol, data_path, ver=None):
    """ver: Calibrator.verify's result; with it the rows and the best set's errors are those of the
    mean over the verification packings (the search's single packing is kept beside them)."""
    from yadeext.calibration.executor import code_version
    rows = []
    scored = ver if ver is not None else best
    for i, (m, v, e, r) in enumerate(zip(data, scored["simulated"], scored["errors"], scored["relative_errors"])):
        rows.append({"id": m.id, "material": m.material, "test": m.test, "quantity": m.quantity,
                     "measured": m.value if not m.is_interval else None,
                     "uncertainty": m.uncertainty, "min": m.lo, "max": m.hi, "simulated": v, "error": e,
                     "relative_error": r,
                     "meets_criterion": v is not None and m.meets_criterion(v, study["calibration"]["criterion_relative"]),
                     "predicted_band_90": post["predicted_band_90"][m.id], "conditions": m.conditions,
                     "source": m.source})
        if ver is not None:
            rows[-1].update({"simulated_first_packing": best["simulated"][i],
                             "packing_values": ver["rows"][i]["packings"],
                             "packing_std_error": ver["rows"][i]["std_error"]})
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
            "surrogates": {_group_name(g): s.describe() for g, s in cal.surrogates.items()},
            "simulation_scatter": {_group_name(g): cal.sigma_sim(g) for g in cal.surrogates},
            "code_version": dict(code_version(), yadeext=__version__)}


def _write_outputs(out_dir, cal, res, write_report):
    import pickle
    _write_csv(os.path.join(out_dir, "runs.csv"), cal.runs)
    ev_rows = []
    for k, e in enumerate(cal.evaluations):
        r = {"set": k, "stage": e["stage"], "nll": e["nll"], "rmse": e["rmse"], "max_abs_error": e["max_abs_error"],
             "max_relative_error": e["max_relative_error"], "meets_criterion": e["meets_criterion"]}
        r.update(e["theta"])
        r.update({"sim:" + m.id: v for m, v in zip(cal.data, e["simulated"])})
        ev_rows.append(r)
    _write_csv(os.path.join(out_dir, "evaluations.csv"), ev_rows)
    _atomic_json(os.path.join(out_dir, "calibration.json"), dict(res))
    tmp = os.path.join(out_dir, "surrogate.pkl.tmp")
    with open(tmp, "wb") as f:
        pickle.dump({_group_name(g): {"gp": s.gp, "inputs": s.input_names + s.numeric_conditions,
                                      "ranges": s.ranges, "cond_ranges": s.cond_ranges}
                     for g, s in cal.surrogates.items()}, f)
    os.replace(tmp, os.path.join(out_dir, "surrogate.pkl"))
    from yadeext.calibration import report as plots
    pngs = plots.plot_all(out_dir, cal, res)
    res["plots"] = pngs
    _atomic_json(os.path.join(out_dir, "calibration.json"), dict(res))
    if write_report:
        _atomic_write(os.path.join(out_dir, "report.md"), plots.report_md(res))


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
