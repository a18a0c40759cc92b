"""Paired native vs YADE statistics over split_torque.py JSON files (one per seed; summed over the three shafts):
the window mean from the readings, the bulk (readings outside the events of events.py, threshold THR), the mean
without each shaft's single largest event, the winsorized mean (clip +-THR), the number of events whose
contribution exceeds 0.05 N m; paired Delta (YADE - native), its SE over seeds.
    python paired.py THR files..."""
import json, math, sys
import numpy as np

THR, GAP = float(sys.argv[1]), 30


def stats(x):
    n = len(x)
    big = np.flatnonzero(np.abs(x) > THR)
    ev = []
    for i in big:
        if ev and i - ev[-1][1] <= GAP:
            ev[-1][1] = i
        else:
            ev.append([i, i])
    mask = np.zeros(n, bool)
    c = []
    for a, b in ev:
        mask[a:b + 1] = True
        c.append(x[a:b + 1].sum() / n)
    c = np.array(c) if c else np.zeros(1)
    top = c[np.argmax(np.abs(c))]
    return np.array([x.mean(), x[~mask].sum() / n, x.mean() - top, np.clip(x, -THR, THR).mean(), (np.abs(c) > 0.05).sum()])


names = ["mean", "bulk", "w/o top event", "winsorized", "events > 0.05"]
rows = {}
for p in sys.argv[2:]:
    d = json.load(open(p))
    if "native" not in d or "yade" not in d:
        continue
    rows[d["seed"]] = {e: sum(stats(np.array(d[e]["shafts"][k]["total"])) for k in range(3)) for e in ("native", "yade")}
seeds = sorted(rows)
print("seeds", seeds, "threshold %g N m" % THR)
for j, nm in enumerate(names):
    a = np.array([rows[s]["native"][j] for s in seeds])
    b = np.array([rows[s]["yade"][j] for s in seeds])
    dd = b - a
    se = dd.std(ddof=1) / math.sqrt(len(dd)) if len(dd) > 1 else float("nan")
    print("%-14s native %s | yade %s | mean native %.3f yade %.3f Delta %+.3f (%+.0f %%) SE %.3f"
          % (nm, " ".join("%.3f" % v for v in a), " ".join("%.3f" % v for v in b), a.mean(), b.mean(), dd.mean(),
             100 * dd.mean() / a.mean(), se))
