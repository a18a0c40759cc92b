"""Power of the loop's dependence test: how many rows an effect of a given size needs.

    .venv/bin/python studies/loop_discovery/power_table.py [--sims 100] [--out studies/loop_discovery/power]

For an effect whose spread across the condition's levels is S (in units of a row's standard error)
and rows spread evenly over L levels, the share of simulated data sets in which the column is
flagged (the loop's min-p permutation test at alpha / m with m condition columns tested, and its
held-out gain) is the power.  Shapes: a straight line, a saturating (logistic) step and a rise-and-
fall bump, each scaled so that its level means span S.  Writes power.csv and power.png.
"""
import argparse
import csv
import os

import numpy as np

from yadeext.loop import dependence
from yadeext import loop

HERE = os.path.dirname(os.path.abspath(__file__))
# rows spread evenly over the levels; 8 rows or fewer make the permutation test exact (8! orderings),
# seconds per data set, so the table starts at 12 rows
LAYOUTS = ((4, 3), (6, 2), (4, 4), (8, 2))
SHAPES = {
    "linear": lambda u: u,
    "logistic": lambda u: 1.0 / (1.0 + np.exp(-(u - 0.45) / 0.1)),
    "bump": lambda u: np.sin(np.pi * u),
}


def power(shape, spread, levels, per_level, columns, sims, rng, settings):
    u = np.repeat(np.linspace(0.0, 1.0, levels), per_level)
    f = SHAPES[shape](u)
    f = (f - f.min()) / (np.ptp(f) or 1.0) * spread
    n = len(u)
    hits = 0
    for _ in range(sims):
        y = f + rng.standard_normal(n)
        rows = [_Row({"c": float(x), **{"d%d" % k: float(rng.uniform()) for k in range(columns - 1)}}) for x in u]
        res = {r["condition"]: r for r in dependence.dependence_tests(rows, y, np.ones(n), settings,
                                                                      seed=int(rng.integers(1 << 30)))}
        hits += res["c"]["flagged"]
    return hits / sims


class _Row:
    def __init__(self, conditions):
        self.test, self.conditions = "t", conditions


def plot(rows, path):
    """Power against the effect's spread, one panel a shape, one line a layout (levels x rows a level)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharey=True)
    for ax, shape in zip(axes, SHAPES):
        for levels, per_level in LAYOUTS:
            for columns, style in ((1, "o-"), (3, "s--")):
                sel = sorted((r for r in rows if r["shape"] == shape and int(r["levels"]) == levels
                              and int(r["rows_per_level"]) == per_level and int(r["columns_tested"]) == columns),
                             key=lambda r: float(r["spread_se"]))
                if sel:
                    ax.plot([float(r["spread_se"]) for r in sel], [float(r["power"]) for r in sel], style,
                            label="%d levels x %d rows, %d column%s" % (levels, per_level, columns,
                                                                        "s" if columns > 1 else ""))
        ax.axhline(0.8, color="0.6", ls=":")
        ax.set_title("%s effect" % shape)
        ax.set_xlabel("spread of the level means / SE of a row")
    axes[0].set_ylabel("power (share flagged)")
    axes[-1].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sims", type=int, default=100)
    ap.add_argument("--out", default=os.path.join(HERE, "power"))
    ap.add_argument("--replot", action="store_true", help="redraw power.png from power.csv, no simulation")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    if a.replot:
        with open(os.path.join(a.out, "power.csv")) as fh:
            plot(list(csv.DictReader(fh)), os.path.join(a.out, "power.png"))
        return 0
    settings = dict(loop.LOOP_DEFAULTS, permutations=999)
    rng = np.random.default_rng(2026)
    rows = []
    for shape in SHAPES:
        for levels, per_level in LAYOUTS:
            for spread in (2.0, 3.0, 4.0, 6.0):
                for columns in (1, 3):
                    p = power(shape, spread, levels, per_level, columns, a.sims, rng, settings)
                    rows.append({"shape": shape, "levels": levels, "rows_per_level": per_level,
                                 "rows": levels * per_level, "spread_se": spread, "columns_tested": columns,
                                 "power": p})
                    print(rows[-1], flush=True)
    with open(os.path.join(a.out, "power.csv.tmp"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(os.path.join(a.out, "power.csv.tmp"), os.path.join(a.out, "power.csv"))
    plot(rows, os.path.join(a.out, "power.png"))
    return 0


if __name__ == "__main__":
    main()
