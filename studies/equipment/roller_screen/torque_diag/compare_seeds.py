"""Unpaired comparison of the window-mean torques: native (native_seeds.py logs) against YADE (yade_seeds.py logs
and, for seeds 1-8, the per-triangle runs of parity_variants.py, /work/diag/pertri.log's lines): mean, SD, the
share of realisations with shaft 0 above 0.1 N m, Welch's t on the totals.
    python compare_seeds.py NATIVE_LOGS... -- YADE_LOGS..."""
import math, re, sys
import numpy as np

args = sys.argv[1:]
k = args.index("--")
pat = re.compile(r"seed (\d+): Q [\d.]+ torque ([-+\d. ]+) total")
pt = re.compile(r"seed (\d+): Q native [\d.]+ yade [\d.]+ kg/s; torque per shaft native \[([^\]]*)\] yade \[([^\]]*)\]")


def read(paths, engine):
    out = {}
    for p in paths:
        for line in open(p):
            m = pat.search(line)
            if m:
                out[int(m.group(1))] = np.array([float(v) for v in m.group(2).split()])
            m = pt.search(line)
            if m:
                g = m.group(2) if engine == "native" else m.group(3)
                out[int(m.group(1))] = np.array([float(v.strip(" '")) for v in g.split(",")])
    return out


nat, yad = read(args[:k], "native"), read(args[k + 1:], "yade")
for name, d in (("native", nat), ("yade", yad)):
    x = np.array([v.sum() for v in d.values()])
    s0 = np.array([v[0] for v in d.values()])
    print("%-6s %d realisations (seeds %s): total mean %.3f SD %.3f median %.3f; shaft 0 > 0.1 N m in %d; per shaft %s"
          % (name, len(x), sorted(d), x.mean(), x.std(ddof=1), np.median(x), (s0 > 0.1).sum(),
             np.round(np.mean(list(d.values()), axis=0), 3)))
a = np.array([v.sum() for v in nat.values()])
b = np.array([v.sum() for v in yad.values()])
t = (b.mean() - a.mean()) / math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
print("YADE - native: %+.3f N m (%+.0f %%), Welch t %.2f" % (b.mean() - a.mean(), 100 * (b.mean() / a.mean() - 1), t))
common = sorted(set(nat) & set(yad))
d = np.array([yad[s].sum() - nat[s].sum() for s in common])
print("paired over the common seeds %s: Delta %+.3f SE %.3f" % (common, d.mean(), d.std(ddof=1) / math.sqrt(len(d))))
