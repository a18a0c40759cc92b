"""Does a residual depend on a condition? Permutation tests with leave-one-out cross-validation.

dependence_tests tests the residuals (in tolerances) against every condition column and the test
type: R^2 (numeric) or eta^2 (categorical), an exact or sampled permutation p-value with a
Bonferroni correction, and the leave-one-out gain of the explaining model over the mean, so a
pattern that only overfits is not flagged; with too few rows for any permutation to reach the level
it falls back to the size of the split, and says so.
"""
import itertools
import math
from collections import Counter

import numpy as np

__all__ = ["dependence_tests"]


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
    sizes = Counter(counts)
    same *= np.prod([math.factorial(k) for k in sizes.values()])
    return min(1.0, same / math.factorial(n))
