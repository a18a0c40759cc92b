"""Screening: rank every candidate effect cheaply before any full re-calibration.

For each catalog entry (physics) the response of every simulated case to the effect's value is
measured at the declared model's best set: a few runs with the value spread over the entry's range
(``screen_values``, the same packing seed as the declared runs, so the differences carry little
packing noise).  A quadratic through them, minus its value at the declared model's own value of that
input (0 for a cohesion the model lacks; the test file's value for rolling resistance), is the
effect's contribution Delta_case(v).  An entry that sets a parameter the declared model already
calibrates (particle friction, say) needs no runs: the declared surrogates already vary it.

Every form the flagged column supports is then fitted to the data on

    prediction_row = mu_declared,row(theta) + Delta_case(row)(v_form(condition_row; phi))

(the declared surrogates' mean plus the effect's contribution: an additive approximation near the
best set, good enough to rank), over the declared parameters theta and the form's parameters phi,
by the joint negative log-likelihood the calibration uses.  The screen score is the BIC difference
to the declared model on the same surrogates, 2 (NLL - NLL_declared) + (k - k_declared) ln n:
lower is better, below 0 the candidate explains more than its parameters cost.
"""
import math
import os

import numpy as np

from yadeext import calibration as cal_mod

SCREEN_POINTS = 4  # effect values per entry and case, spread over its range


def _declared_value(study, test_name, entry, eff_range):
    """The value the declared model runs with on the entry's first path: the entry's ``reference``
    (0 for a cohesion the test file does not have), the test file's, or the bottom of the range
    (JKR's "no cohesion")."""
    if "reference" in entry:
        return float(entry["reference"])
    v = cal_mod.get_path(study["tests"][test_name]["test"], entry["sets"][0])
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else float(eff_range[0])


def screen_values(lo, hi, n=SCREEN_POINTS):
    return [float(v) for v in np.linspace(lo, hi, n)]


class Response:
    """An entry's contribution Delta_case(v) for every case of the declared calibration."""

    def __init__(self, entry_name, lo, hi, replaces):
        self.entry, self.lo, self.hi, self.replaces = entry_name, lo, hi, replaces
        self.curves = {}  # case key -> (coefficients of the quadratic in v, v_ref, points)

    def add(self, case_key, values, results, v_ref):
        pts = [(v, y) for v, y in zip(values, results) if y is not None and math.isfinite(y)]
        if len(pts) >= 3:
            c = np.polyfit([p[0] for p in pts], [p[1] for p in pts], 2)
        elif len(pts) == 2:
            c = np.concatenate([[0.0], np.polyfit([p[0] for p in pts], [p[1] for p in pts], 1)])
        else:
            c = None  # too few measurable heaps: the entry cannot be screened on this case
        self.curves[case_key] = (c, v_ref, pts)

    def usable(self):
        return all(c is not None for c, _, _ in self.curves.values())

    def delta(self, case_key, v):
        c, v_ref, _ = self.curves[case_key]
        return np.polyval(c, v) - np.polyval(c, v_ref)

    def to_dict(self):
        return {"entry": self.entry, "range": [self.lo, self.hi],
                "cases": [{"case": str(k), "reference_value": v_ref,
                           "points": [{"value": v, "simulated": y} for v, y in pts],
                           "quadratic": None if c is None else [float(x) for x in c]}
                          for k, (c, v_ref, pts) in self.curves.items()]}

    @classmethod
    def from_dict(cls, d):
        """The Response that to_dict wrote (loop.json's screens), case keys as their strings."""
        r = cls(d["entry"], d["range"][0], d["range"][1], [])
        for cs in d["cases"]:
            r.curves[cs["case"]] = (np.array(cs["quadratic"]) if cs["quadratic"] else None, cs["reference_value"],
                                    [(p["value"], p["simulated"]) for p in cs["points"]])
        return r


def measure_response(study, calib, best_theta, entry, eff_range, fixed, executor, replaces):
    """Runs at the declared best set with the entry's value spread over its range, every case."""
    resp = Response(entry["name"], eff_range[0], eff_range[1], replaces)
    if replaces:
        return resp, []  # the declared surrogates vary this input already
    probe = cal_mod.Effect("screen_" + entry["name"], None, "constant", eff_range[0], eff_range[1],
                           entry["sets"], fixed=fixed)
    model = calib.model.extended(probe)
    values = screen_values(*eff_range)
    tests, index = [], []
    for key, case in calib.cases.items():
        inp = calib.model.inputs(best_theta, case["conditions"])
        for v in values:
            t = cal_mod.build_run(study, model, case["test"], dict(inp, **{probe.name: v}), case["modelled"])
            tests.append(t)
            index.append((key, v))
    results = executor.run(tests, tags=["screen:" + entry["name"]] * len(tests)) if tests else []
    by_case = {}
    runs = []
    for (key, v), t, res in zip(index, tests, results):
        q = [cal_mod.reading_key(study, m) for m, k in zip(calib.data, calib.row_case) if k == key][0]
        y = cal_mod.simulated_value(res, q) if res.get("status") == "ok" else None
        by_case.setdefault(key, []).append((v, y))
        runs.append((calib.cases[key]["test"], t, res))
    for key, vy in by_case.items():
        v_ref = _declared_value(study, calib.cases[key]["test"], entry, eff_range)
        resp.add(key, [p[0] for p in vy], [p[1] for p in vy], v_ref)
    return resp, runs


def _declared_prediction(calib, th, override=None):
    """Declared surrogates' mean of every row for many parameter sets: th maps each declared
    parameter to an array (one entry per set); ``override``: (input name, array (sets x rows))
    replacing one input row by row (an entry on a declared path)."""
    B = len(next(iter(th.values())))
    mu = np.zeros((B, len(calib.data)))
    by_case = {}
    for i, key in enumerate(calib.row_case):
        by_case.setdefault((key, cal_mod.group_of(calib.study, calib.data[i])), []).append(i)
    for (key, g), rows in by_case.items():
        case = calib.cases[key]
        inp = calib.model.inputs_array(th, case["conditions"])
        if override is None:
            m_ = calib.surrogates[g].predict(calib.surrogates[g].x_array(inp, case["conditions"]))[0]
            for i in rows:
                mu[:, i] = m_
            continue
        for i in rows:
            inp_i = dict(inp, **{override[0]: override[1][:, i]})
            mu[:, i] = calib.surrogates[g].predict(calib.surrogates[g].x_array(inp_i, case["conditions"]))[0]
    return mu


def row_nll_matrix(calib, mu):
    """(sets x rows) negative log-likelihood of every row for every predicted set ``mu``."""
    J = np.zeros(mu.shape)
    for i, m in enumerate(calib.data):
        J[:, i] = cal_mod.row_nll(m, mu[:, i], calib.sigma_sim(cal_mod.group_of(calib.study, m)))
    return J


def _joint_nll(calib, mu):
    rows = row_nll_matrix(calib, mu)
    J = np.zeros(mu.shape[0])
    for i in range(rows.shape[1]):  # row by row, the order the sums always had
        J += rows[:, i]
    return J


class FormFit:
    """The box a form's screen fit searches: the declared parameters kept, then the form's own."""

    def __init__(self, calib, effect, replaces):
        self.calib, self.effect = calib, effect
        self.kept = [p for p in calib.model.parameters if p.name not in replaces]
        self.form_params = effect.parameters()
        self.params = self.kept + self.form_params
        self.replaced_input = None
        if replaces:
            # the replaced parameter is the one declared input that the entry's paths overlap
            paths = calib.model.input_paths()
            self.replaced_input = [n for n in paths if set(paths[n]) & set(effect.sets)][0]

    def arrays(self, U, fill):
        """Parameter arrays of the box's points: the declared model's (a replaced one at its fill
        value) and the form's own."""
        th = {p.name: np.asarray(p.from_unit(U[:, j]), float) for j, p in enumerate(self.params)}
        B = len(U)
        decl = {p.name: th[p.name] if p.name in th else np.full(B, float(fill[p.name]))
                for p in self.calib.model.parameters}
        return decl, th

    def theta(self, u):
        return {p.name: float(p.from_unit(x)) for p, x in zip(self.params, u)}

    def objective(self, U, response, best_theta):
        decl, th = self.arrays(U, best_theta)
        V = np.column_stack([self.effect.value_array(th, m.conditions) * np.ones(len(U)) for m in self.calib.data])
        if self.replaced_input is not None:
            mu = _declared_prediction(self.calib, decl, override=(self.replaced_input, V))
        else:
            mu = _declared_prediction(self.calib, decl)
            for i, key in enumerate(self.calib.row_case):
                mu[:, i] += response.delta(key, V[:, i])
        return _joint_nll(self.calib, mu), mu


def minimise(fun, d, seed, n0=1024, rounds=3, n_local=256):
    """Sobol points in the unit box, then local Gaussian clouds around the best one."""
    from scipy.stats import qmc
    U = qmc.Sobol(d, scramble=True, seed=seed).random(n0)
    J = fun(U)
    rng = np.random.default_rng(seed)
    for r in range(rounds):
        k = int(np.argmin(J))
        loc = np.clip(U[k] + (0.08 / (r + 1)) * rng.standard_normal((n_local, d)), 0.0, 1.0)
        Jl = fun(loc)
        U, J = np.vstack([U, loc]), np.concatenate([J, Jl])
    k = int(np.argmin(J))
    return U[k], float(J[k])


def declared_fit(calib, seed):
    """Smallest joint NLL of the declared model on its own surrogates."""
    params = calib.model.parameters

    def fun(U):
        th = {p.name: np.asarray(p.from_unit(U[:, j]), float) for j, p in enumerate(params)}
        return _joint_nll(calib, _declared_prediction(calib, th))
    u, J = minimise(fun, len(params), seed)
    return calib.model.theta(u), J


def fit_form(calib, effect, replaces, response, best_theta, seed):
    """Fit one candidate (an Effect with its form, bound to the data) on the screen; returns
    (nll, fitted theta of the form's box, number of parameters)."""
    ff = FormFit(calib, effect, replaces)

    def fun(U):
        return ff.objective(U, response, best_theta)[0]
    u, J = minimise(fun, len(ff.params), seed)
    return J, ff.theta(u), len(ff.params)


def bic(nll, k, n):
    return 2.0 * nll + k * math.log(n)


def plot_responses(responses, path, quantity_label="angle of repose [deg]"):
    """One panel per screened entry: the simulated cases against the entry's value."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rs = [r for r in responses if r.curves]
    if not rs:
        return None
    cols = min(3, len(rs))
    rows = int(math.ceil(len(rs) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
    for ax, r in zip(axes.flat, rs):
        for k, (c, v_ref, pts) in r.curves.items():
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], "o", ms=4)
            if c is not None:
                vv = np.linspace(r.lo, r.hi, 50)
                ax.plot(vv, np.polyval(c, vv), "-", lw=1)
            ax.axvline(v_ref, color="0.6", lw=0.8, ls=":")
        ax.set_title(r.entry, fontsize=9)
        ax.set_xlabel("value at the declared best set")
        ax.set_ylabel(quantity_label, fontsize=8)
    for ax in list(axes.flat)[len(rs):]:
        ax.axis("off")
    fig.suptitle("Screening: response of each case to each candidate effect (dotted: declared value)", fontsize=10)
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)
    return path
