"""What a calibration varies and how a measurement scores a simulated value.

Parameter (a calibrated number, its range and the test-file paths it sets), Effect (a parameter that
depends on a condition column), Model (the constants, the effects and the fixed paths of one
calibration) and row_nll (the measurement likelihood: value +- uncertainty, or an interval).
StudyFileError is here because a model's effects check the data they are bound to.
"""
import math

import numpy as np

__all__ = ["StudyFileError", "Parameter", "Effect", "Model", "row_nll"]


class StudyFileError(ValueError):
    """A study file is malformed; the message names the file, the field and the allowed range."""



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
