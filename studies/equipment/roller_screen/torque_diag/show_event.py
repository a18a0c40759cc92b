"""The largest event of one shaft on YADE (split_torque.py JSON with --spike dumps): its time span, contribution
and, per dumped reading in it, the contacts of that shaft (sphere, facet, radius, overlap, force, normal, point
and centre relative to the shaft's axis)."""
import json, sys
import numpy as np
path, shaft = sys.argv[1], int(sys.argv[2])
d = json.load(open(path))
x = np.array(d["yade"]["shafts"][shaft]["total"])
dt = 3.602940540469619e-05 * d["every"]
t = d["t0_s"] + dt * np.arange(len(x))
big = np.flatnonzero(np.abs(x) > 3)
ev = []
for i in big:
    if ev and i - ev[-1][1] <= 30:
        ev[-1][1] = i
    else:
        ev.append([i, i])
ev.sort(key=lambda e: -abs(x[e[0]:e[1] + 1].sum()))
a, b = ev[0]
print("largest event: t %.4f-%.4f s, contribution %+.3f N m, peak %.1f N m" % (t[a], t[b], x[a:b + 1].sum() / len(x), np.abs(x[a:b + 1]).max()))
C = np.array([[0, 0, 0], [0.235, 0, 0], [0.47, 0, 0]], float)
step = max(1, int(sys.argv[3]) if len(sys.argv) > 3 else 10)
sel = [u for u in d["yade"]["dumps"] if u["shaft"] == shaft and t[a] - 1e-9 <= u["t_s"] <= t[b] + 1e-9]
for u in sel[::step]:
    print("t %.5f torque %+.1f" % (u["t_s"], u["torque_N_m"]))
    for sid, fid, p, f, n, xc, r, ov in u["contacts"]:
        if np.linalg.norm(f) > 1:
            print("   sphere %d fid %d r %.4f ov %.1f%% |F| %.0f n %s p-c %s x-c %s" % (sid, fid, r, 100 * ov / r, np.linalg.norm(f), np.round(n, 2), np.round(np.array(p) - C[shaft], 4), np.round(np.array(xc) - C[shaft], 4)))
