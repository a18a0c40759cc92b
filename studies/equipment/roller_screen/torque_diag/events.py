"""Split each shaft's readings (split_torque.py JSON, every 10 steps from 1.5 s) into the bulk and the large
events: an event is a run of readings with |torque| > THR N m joined across gaps shorter than GAP readings; the
window mean = bulk part + event part (both per the window's whole reading count). Also the 'winsorized' mean
(every reading clipped to +-THR).
    python events.py THR file.json ..."""
import json, sys
import numpy as np

THR = float(sys.argv[1])
GAP = 30
rows = []
for path in sys.argv[2:]:
    d = json.load(open(path))
    line = []
    for eng in ("native", "yade"):
        if eng not in d:
            continue
        for k in range(3):
            x = np.array(d[eng]["shafts"][k]["total"])
            n = len(x)
            big = np.flatnonzero(np.abs(x) > THR)
            ev = []
            for i in big:
                if ev and i - ev[-1][1] <= GAP:
                    ev[-1][1] = i
                else:
                    ev.append([i, i])
            mask = np.zeros(n, bool)
            for a, b in ev:
                mask[a:b + 1] = True
            peaks = [float(np.abs(x[a:b + 1]).max()) for a, b in ev]
            contrib = [float(x[a:b + 1].sum() / n) for a, b in ev]
            top = sorted(contrib, key=abs, reverse=True)[:3]
            print("seed %d %-6s shaft %d: mean %+.3f = bulk %+.3f + events %+.3f (%d events, %d with peak > 10 N m; "
                  "largest contributions %s); winsorized %+.3f"
                  % (d["seed"], eng, k, x.mean(), x[~mask].sum() / n, x[mask].sum() / n, len(ev),
                     sum(p > 10 for p in peaks), ["%+.3f" % c for c in top], np.clip(x, -THR, THR).mean()))
            rows.append((d["seed"], eng, k, x.mean(), x[~mask].sum() / n, x[mask].sum() / n, np.clip(x, -THR, THR).mean()))
import collections
tot = collections.defaultdict(lambda: np.zeros(4))
for s, e, k, m, b, ev, w in rows:
    tot[(s, e)] += [m, b, ev, w]
print("summed over shafts (mean, bulk, events, winsorized):")
for (s, e), v in sorted(tot.items()):
    print("  seed %d %-6s %+.3f %+.3f %+.3f %+.3f" % (s, e, *v))
