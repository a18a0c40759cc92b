"""Does a residual depend on a condition?  Permutation tests that catch any dependence.

For every condition column the residuals (in tolerances) are tested with several statistics at
once, each sensitive to another shape of dependence:

* numeric column: ``R^2`` of a straight line (linear), Spearman's rho^2 (monotone), ``R^2`` of a
  parabola (one turning point: rises then falls), eta^2 over its distinct values when values repeat
  (any shape across levels) and the squared distance correlation (any dependence);
* categorical column: eta^2 (between-group share of the sum of squares) and its rank version.

The column's p-value is that of the *smallest* per-statistic p-value, taken over the same
permutations (the min-p method of Westfall & Young 1993), so using several statistics costs no
extra multiple-testing correction inside a column; Bonferroni then runs over the columns.  Every
permutation statistic is computed as one matrix product over all permutations (no Python loop per
permutation).

A flag also needs a held-out gain: leave-one-out predictions of the row by the forms a statistic
stands for (line, parabola, isotonic, level means) against the others' mean; the best form's gain
1 - MSE_form/MSE_mean must reach ``min_cv_gain`` (a pattern that only overfits gains nothing).
"""
import itertools
import math

import numpy as np

EXACT_LIMIT = 50000  # n! up to this: every permutation is enumerated

# the predictor each statistic stands for in the held-out check
STATISTIC_FORM = {"linear_r2": "line", "spearman_rho2": "isotonic", "quadratic_r2": "parabola",
                  "levels_eta2": "level_means", "eta2": "level_means", "rank_eta2": "level_means"}

NUMERIC_STATISTICS = ("linear_r2", "spearman_rho2", "quadratic_r2", "levels_eta2", "distance_corr2")
CATEGORICAL_STATISTICS = ("eta2", "rank_eta2")


def _ranks(v):
    """Average ranks (ties share their mean rank), 0-based."""
    v = np.asarray(v, float)
    order = np.argsort(v, kind="mergesort")
    r = np.empty(len(v))
    r[order] = np.arange(len(v), dtype=float)
    for val in np.unique(v):
        idx = v == val
        if idx.sum() > 1:
            r[idx] = r[idx].mean()
    return r


def permutations(n, n_random, rng):
    """(P, exact): an array of row permutations (identity first when exact)."""
    if math.factorial(n) <= EXACT_LIMIT:
        return np.array(list(itertools.permutations(range(n))), dtype=np.int64), True
    P = rng.permuted(np.tile(np.arange(n, dtype=np.int64), (n_random, 1)), axis=1)
    return P, False


def _r2_projection(X, Y):
    """R^2 of regressing every row of Y (B x n) on the columns of X (n x k, with intercept)."""
    Q, _ = np.linalg.qr(np.column_stack([np.ones(X.shape[0]), X]))
    Yc = Y - Y.mean(axis=1, keepdims=True)
    tot = np.einsum("bi,bi->b", Yc, Yc)
    fit = Y @ Q
    fit = np.einsum("bk,bk->b", fit, fit) - Y.sum(axis=1) ** 2 / Y.shape[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        r2 = np.where(tot > 0, fit / tot, 0.0)
    return np.clip(r2, 0.0, 1.0)


def _eta2(onehot, Y):
    """Between-group share of the sum of squares for every row of Y; onehot is n x g."""
    counts = onehot.sum(axis=0)
    sums = Y @ onehot
    mean = Y.mean(axis=1, keepdims=True)
    between = (sums ** 2 / counts).sum(axis=1) - Y.shape[1] * mean[:, 0] ** 2
    Yc = Y - mean
    tot = np.einsum("bi,bi->b", Yc, Yc)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.clip(np.where(tot > 0, between / tot, 0.0), 0.0, 1.0)


def _double_centred(d):
    return d - d.mean(axis=0) - d.mean(axis=1)[:, None] + d.mean()


def _dcor2(x, Y_perm_index, y):
    """Squared distance correlation of x with y[p] for every permutation p (rows of the index)."""
    A = _double_centred(np.abs(x[:, None] - x[None, :]))
    Bm = _double_centred(np.abs(y[:, None] - y[None, :]))
    daa = (A * A).mean()
    dbb = (Bm * Bm).mean()
    if daa <= 0 or dbb <= 0:
        return np.zeros(len(Y_perm_index))
    # permuting y permutes B's rows and columns: dCov^2(x, y[p]) = mean(A * B[p][:, p])
    out = np.empty(len(Y_perm_index))
    step = 2048
    for s in range(0, len(Y_perm_index), step):
        P = Y_perm_index[s:s + step]
        Bp = Bm[P[:, :, None], P[:, None, :]]
        out[s:s + step] = np.einsum("ij,bij->b", A, Bp) / A.size
    return np.clip(out / math.sqrt(daa * dbb), 0.0, 1.0)


def statistics(kind, x, y, P):
    """Every statistic of the column's kind, for y permuted by each row of P: dict name -> (B,)."""
    Y = y[P]
    out = {}
    if kind == "numeric":
        xs = (x - x.mean()) / (x.std() or 1.0)
        out["linear_r2"] = _r2_projection(xs[:, None], Y)
        ry = _ranks(y)
        out["spearman_rho2"] = _r2_projection(_ranks(x)[:, None], ry[P])
        if len(np.unique(x)) >= 3:
            out["quadratic_r2"] = _r2_projection(np.column_stack([xs, xs ** 2]), Y)
        levels = np.unique(x)
        if 2 <= len(levels) < len(x):  # values repeat: any shape across the levels
            out["levels_eta2"] = _eta2((x[:, None] == levels[None, :]).astype(float), Y)
        out["distance_corr2"] = _dcor2(x, P, y)
    else:
        levels = sorted(set(x))
        onehot = np.array([[1.0 if v == lv else 0.0 for lv in levels] for v in x])
        out["eta2"] = _eta2(onehot, Y)
        out["rank_eta2"] = _eta2(onehot, _ranks(y)[P])
    return out


def _upper_tail_counts(s):
    """For each entry s[b]: how many entries are >= it (ties within a relative 1e-10)."""
    order = np.sort(s)
    tol = 1e-10 * max(1.0, float(np.max(np.abs(s))))
    return len(s) - np.searchsorted(order, s - tol, side="left")


def min_p_test(stats_perm, obs_index, exact):
    """Min-p permutation test.  stats_perm: name -> statistic over the permutations, the observed
    value at obs_index.  Returns (p of the column, per-statistic p, smallest achievable p)."""
    names = list(stats_perm)
    B = len(stats_perm[names[0]])
    per_p = {}
    minp = np.ones(B)
    for nm in names:
        cnt = _upper_tail_counts(stats_perm[nm])
        p_b = cnt / B
        per_p[nm] = float(p_b[obs_index])
        minp = np.minimum(minp, p_b)
    tol = 1e-12
    count_le = np.searchsorted(np.sort(minp), minp + tol, side="right")  # how many have minp <= this
    if exact:
        p_col = float(count_le[obs_index] / B)
        p_min = float(count_le.min() / B)
    else:
        # the observed statistics are in the array as one more "permutation" (obs_index)
        p_col = float(count_le[obs_index] / B)
        p_min = float(max(count_le.min(), 1) / B)
    return p_col, per_p, p_min


# ----------------------------------------------------------------------------- held-out forms

def _isotonic(xt, yt, increasing):
    """Pool-adjacent-violators fit on sorted x: returns (x sorted unique, fitted values)."""
    xs = np.unique(xt)
    vals = [yt[xt == v].mean() for v in xs]
    w = [float(np.sum(xt == v)) for v in xs]
    sign = 1.0 if increasing else -1.0
    blocks = []  # [value, weight, count of x]
    for v, ww in zip(vals, w):
        blocks.append([sign * v, ww, 1])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            v2, w2, c2 = blocks.pop()
            v1, w1, c1 = blocks.pop()
            blocks.append([(v1 * w1 + v2 * w2) / (w1 + w2), w1 + w2, c1 + c2])
    fit = []
    for v, _, c in blocks:
        fit += [sign * v] * c
    return xs, np.array(fit)


def _pred_isotonic(xt, yt, x0):
    if np.ptp(xt) == 0:
        return yt.mean()
    rho = np.corrcoef(_ranks(xt), _ranks(yt))[0, 1] if np.ptp(yt) > 0 else 0.0
    xs, fit = _isotonic(xt, yt, rho >= 0)
    return float(np.interp(x0, xs, fit))


def _loo_projection(X, y):
    """Leave-one-out residuals of least squares on the columns of X (with intercept), closed form
    e_i / (1 - h_ii); None when a row has leverage 1 (it alone fixes a coefficient)."""
    A = np.column_stack([np.ones(len(y)), X])
    Q, R = np.linalg.qr(A)
    if np.min(np.abs(np.diag(R))) < 1e-10 * max(1.0, np.max(np.abs(np.diag(R)))):
        return None
    h = np.einsum("ij,ij->i", Q, Q)
    if np.any(h > 1.0 - 1e-10):
        return None
    e = y - Q @ (Q.T @ y)
    return e / (1.0 - h)


def heldout_gains(kind, x, y):
    """LOO gain 1 - MSE_form / MSE_mean of each form that the column's statistics stand for."""
    n = len(y)
    e_mean = (y - y.mean()) * n / (n - 1.0)  # closed form of predicting each row by the others' mean
    mse_0 = float(np.mean(e_mean ** 2))
    errs = {}
    if kind == "numeric":
        xs = (x - x.mean()) / (x.std() or 1.0)
        lv = np.unique(x)
        e = _loo_projection(xs[:, None], y)
        errs["line"] = e if e is not None else e_mean
        if len(lv) >= 4:  # a parabola on three levels interpolates them: no held-out test
            e = _loo_projection(np.column_stack([xs, xs ** 2]), y)
            errs["parabola"] = e if e is not None else e_mean
        errs["isotonic"] = np.array([y[i] - _pred_isotonic(np.delete(x, i), np.delete(y, i), x[i])
                                     for i in range(n)])
        if len(lv) < n:
            errs["level_means"] = _loo_levels(x, y, e_mean)
    else:
        errs["level_means"] = _loo_levels(x, y, e_mean)
    out = {}
    for nm, e in errs.items():
        mse_f = float(np.mean(np.square(e)))
        out[nm] = {"gain": (1.0 - mse_f / mse_0) if mse_0 > 0 else 0.0, "mse_form": mse_f, "mse_mean": mse_0}
    return out


def _loo_levels(x, y, e_mean):
    """Each row predicted by the mean of the other rows of its level (the others' mean if alone)."""
    e = np.empty(len(y))
    for v in set(x.tolist()):
        idx = np.nonzero(x == v)[0]
        k = len(idx)
        if k == 1:
            e[idx] = e_mean[idx]
        else:
            m = y[idx].mean()
            e[idx] = (y[idx] - m) * k / (k - 1.0)
    return e


# ----------------------------------------------------------------------------- one column

def column_kind(values):
    return "numeric" if all(isinstance(v, float) for v in values) else "categorical"


def test_column(values, y, settings, rng, alpha, lazy_gain=False):
    """Test one column.  values: the kept rows' condition values (floats, or labels); y: their
    residuals in tolerances.  Returns a dict (see dependence_tests).  lazy_gain: skip the held-out
    gains when the permutation test alone already rules a flag out (the false-flag measurement)."""
    kind = column_kind(values)
    if kind == "numeric":
        x = np.array(values, float)
    else:
        x = np.array([str(v) for v in values], dtype=object)
    n = len(y)
    P, exact = permutations(n, settings["permutations"], rng)
    if not exact:
        P = np.vstack([np.arange(n)[None, :], P])  # the observed order as one more member
    stats = statistics(kind, x, y, P)
    p_col, per_p, p_min = min_p_test(stats, 0, exact)
    observed = {nm: float(v[0]) for nm, v in stats.items()}
    if lazy_gain and p_col > alpha:
        gains = {"line" if kind == "numeric" else "level_means": {"gain": 0.0, "mse_form": 0.0, "mse_mean": 0.0}}
    else:
        gains = heldout_gains(kind, x, y)
    best_stat = min(per_p, key=lambda k: (per_p[k], -observed[k]))
    # the held-out gain of the form behind the strongest statistic (the pattern that made the test
    # significant); distance correlation has no form of its own: the best of the forms stands for it
    own = STATISTIC_FORM.get(best_stat)
    best_form = own if own in gains else max(gains, key=lambda k: gains[k]["gain"])
    g = gains[best_form]
    # the size of the pattern, in tolerances: the spread of the level means (or of the line / the
    # isotonic fit over the data's range)
    if kind == "numeric":
        lv = np.unique(x)
        if len(lv) < n:
            means = [y[x == v].mean() for v in lv]
            amplitude = float(max(means) - min(means))
        else:
            b, a = np.polyfit(x, y, 1) if np.ptp(x) > 0 else (0.0, y.mean())
            amplitude = float(abs(b) * np.ptp(x))
    else:
        means = [y[x == lv].mean() for lv in sorted(set(x))]
        amplitude = float(max(means) - min(means))
    powered = p_min <= alpha
    if powered:
        flagged = p_col <= alpha and g["gain"] >= settings["min_cv_gain"]
        basis = ("min-p permutation test over %s (p <= %.3g after Bonferroni) and held-out gain >= %g"
                 % ("/".join(stats), alpha, settings["min_cv_gain"]))
    else:
        flagged = amplitude >= settings["magnitude_tolerances"]
        basis = ("magnitude only: %d rows cannot reach p <= %.3g in a permutation test; flagged when the "
                 "split is >= %g tolerances" % (n, alpha, settings["magnitude_tolerances"]))
    return {"kind": kind, "rows": n, "statistics": observed, "statistic_p_values": per_p,
            "strongest_statistic": best_stat, "statistic_name": best_stat, "statistic": observed[best_stat],
            "p_value": p_col, "exact_permutation": exact, "permutations": int(len(P)),
            "min_achievable_p": p_min, "alpha": alpha, "cv_gain": float(g["gain"]), "cv_form": best_form,
            "cv_gains": {k: float(v["gain"]) for k, v in gains.items()},
            "cv_mse_model": g["mse_form"], "cv_mse_mean": g["mse_mean"],
            "amplitude_tolerances": amplitude, "powered": bool(powered), "flagged": bool(flagged),
            "basis": basis}


# ----------------------------------------------------------------------------- every column

def condition_columns(rows, reserved=()):
    """name -> (values per row, kept row indices) for the test type and every condition column with
    at least two distinct values; ``reserved`` columns (e.g. ``convention``) are never tested."""
    names = ["test"] + sorted({c for m in rows for c in m.conditions if c not in reserved})
    cols = {}
    for name in names:
        vals = [m.test if name == "test" else m.conditions.get(name) for m in rows]
        keep = [i for i, v in enumerate(vals) if v is not None]
        if len({str(vals[i]) for i in keep}) < 2:
            continue
        cols[name] = (vals, keep)
    return cols


def _partition(vals, keep, n):
    canon = {}
    lab = tuple(str(vals[i]) if i in keep else None for i in range(n))
    return tuple(canon.setdefault(v, len(canon)) for v in lab)


def association(a_vals, b_vals):
    """Strength of association of two columns on the rows both give, in [0, 1]: |Pearson r| for two
    numeric columns, the correlation ratio sqrt(eta^2) for a numeric and a categorical one, and
    Cramer's V for two categorical ones.  None when fewer than three rows are shared."""
    pairs = [(a, b) for a, b in zip(a_vals, b_vals) if a is not None and b is not None]
    if len(pairs) < 3:
        return None
    A, B = [p[0] for p in pairs], [p[1] for p in pairs]
    num_a, num_b = column_kind(A) == "numeric", column_kind(B) == "numeric"
    if num_a and num_b:
        x, y = np.array(A, float), np.array(B, float)
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            return 0.0
        return float(abs(np.corrcoef(x, y)[0, 1]))
    if num_a != num_b:
        x, lab = (np.array(A, float), [str(b) for b in B]) if num_a else (np.array(B, float), [str(a) for a in A])
        levels = sorted(set(lab))
        onehot = np.array([[1.0 if v == lv else 0.0 for lv in levels] for v in lab])
        return float(math.sqrt(_eta2(onehot, x[None, :])[0]))
    la, lb = [str(a) for a in A], [str(b) for b in B]
    ua, ub = sorted(set(la)), sorted(set(lb))
    table = np.array([[sum(1 for p, q in zip(la, lb) if p == u and q == v) for v in ub] for u in ua], float)
    n = table.sum()
    expected = table.sum(1, keepdims=True) * table.sum(0, keepdims=True) / n
    chi2 = float(((table - expected) ** 2 / expected).sum())
    k = min(len(ua), len(ub)) - 1
    return float(math.sqrt(chi2 / (n * k))) if k > 0 else 0.0


def dependence_tests(rows, residuals, tolerances, settings, seed=0, reserved=(), lazy_gain=False):
    """Test the residuals' dependence on every condition column and on the test type.

    rows: Measurements; residuals: their errors (simulated - measured; 0 inside an interval);
    tolerances: each row's criterion width.  The residuals are divided by the tolerances so that tests
    and quantities share one scale.  Returns one dict per column (test_column's keys plus
    ``condition``, ``confounded_with`` -- columns that split the rows identically -- and
    ``associated_with`` -- {column: strength} for columns associated at >= 0.5), flagged first, then
    by p."""
    y = np.asarray(residuals, float) / np.asarray(tolerances, float)
    cols = condition_columns(rows, reserved)
    n_tests = max(1, len(cols))
    alpha = settings["alpha"] / n_tests  # Bonferroni over the columns tested
    rng = np.random.default_rng(seed)
    out = []
    for name, (vals, keep) in cols.items():
        r = test_column([vals[i] for i in keep], y[keep], settings, rng, alpha, lazy_gain)
        r["condition"] = name
        r["bonferroni_columns"] = n_tests
        out.append(r)
    parts = {name: _partition(vals, keep, len(rows)) for name, (vals, keep) in cols.items()}
    for r in out:
        c = r["condition"]
        r["confounded_with"] = sorted(o for o in parts if o != c and parts[o] == parts[c])
        assoc = {}
        for o, (vals, _) in cols.items():
            if o == c or o in r["confounded_with"]:
                continue
            s = association(cols[c][0], vals)
            if s is not None and s >= 0.5:
                assoc[o] = round(s, 3)
        r["associated_with"] = assoc
    return sorted(out, key=lambda r: (not r["flagged"], r["p_value"], -r["cv_gain"]))


def misfit_ratio(errors, sigmas):
    """RMS of the rows' errors in units of their expected scatter (measurement and simulation):
    about 1 for a model that fits within the scatter."""
    e = np.asarray(errors, float) / np.asarray(sigmas, float)
    return float(math.sqrt(np.mean(e ** 2)))


def false_flag_rate(rows, residuals, tolerances, settings, relabellings=200, seed=0, reserved=()):
    """Family-wise false-flag rate measured on fixed residuals: every condition column (and the test
    type) is shuffled across the rows, independently, ``relabellings`` times, and the share of
    relabellings in which any column is flagged is returned with its binomial standard error.

    A shuffled column has no relation to the residuals by construction, so every flag is false."""
    rng = np.random.default_rng(seed)
    names = list(condition_columns(rows, reserved))
    hits = 0
    per_column = {n: 0 for n in names}
    for k in range(relabellings):
        shuffled = []
        perms = {n: rng.permutation(len(rows)) for n in names}
        for i, m in enumerate(rows):
            cond = dict(m.conditions)
            test = m.test
            for n in names:
                src = rows[perms[n][i]]
                if n == "test":
                    test = src.test
                else:
                    cond[n] = src.conditions.get(n)
            shuffled.append(_Row(test, cond))
        res = dependence_tests(shuffled, residuals, tolerances, settings, seed=seed + 1 + k, reserved=reserved,
                               lazy_gain=True)
        flagged = [r["condition"] for r in res if r["flagged"]]
        hits += bool(flagged)
        for n in flagged:
            per_column[n] += 1
    rate = hits / relabellings
    return {"relabellings": relabellings, "family_wise_false_flag_rate": rate,
            "standard_error": math.sqrt(max(rate * (1 - rate), 1e-12) / relabellings),
            "per_column": {n: c / relabellings for n, c in per_column.items()},
            "alpha": settings["alpha"], "columns": names}


class _Row:
    """The two things dependence_tests reads of a measurement."""

    def __init__(self, test, conditions):
        self.test, self.conditions = test, conditions
