"""Diagnostic (not a test; run: .venv/bin/python studies/equipment/roller_screen/torque_drops.py [N], ~8 min): single spheres dropped one at a time onto the parity screen's turning shafts, on
both engines, torque impulse per drop window. Design before the run: 20 drops, r = 20 mm canga, every 0.3 s,
x = shaft 1 +- 0.06 m, y in [0.03, 0.18] m, released at rest from z = 0.25 m (seed 7). If the mean resisting
torque gap of the flow runs (YADE +65 %) comes from sphere-facet contacts on turning meshes, it shows here
with one sphere at a time; if the per-drop means agree within ~10 %, the gap is a many-body effect."""
import math, os, sys
import numpy as np
from yadeext.equipment import scene_setup as ss, study as eq, yade_screen as ys
from yadeext.yade.yade_runner import run_yade_flow

N, EVERY, R = int(sys.argv[1]) if len(sys.argv) > 1 else 20, 0.3, 0.02
HERE = os.path.dirname(os.path.abspath(__file__))
st = eq.load_study(os.path.join(HERE, "parity.toml"))
st["run"]["duration_s"] = N * EVERY
dev = ys.parity_device(st)
rng = np.random.default_rng(7)
k_chunk = max(1, int(round(st["run"]["chunk_s"] / dev.dt)))
chunk = k_chunk * dev.dt
mat = "canga"
rho = next(c for c, _ in ss.feed_components(st) if c.material == mat).density_kg_m3
sched = {"t_s": [], "centers": [], "radii": [], "materials": [], "velocities": []}
for k in range(N):
    t = round(k * EVERY / chunk) * chunk
    sched["t_s"].append(t)
    sched["centers"].append([0.235 + rng.uniform(-0.06, 0.06), rng.uniform(0.03, 0.18), 0.25])
    sched["radii"].append(R)
    sched["materials"].append(mat)
    sched["velocities"].append([0.0, 0.0, 0.0])
sched["masses_kg"] = [rho * math.pi / 6 * (2 * R) ** 3] * N
sched.update(mass_rate_kg_s=0.0, chunk_s=chunk, chunk_steps=k_chunk, dt_s=dev.dt, duration_s=round(N * EVERY / chunk) * chunk,
             gap_fraction=0.05, backlog_kg=0.0)
nat = ys.run_point_native(st, sched, dev)
dev2 = ys.parity_device(st)
desc, flow = ys.yade_flow_spec(st, dev2, sched, torque_every_steps=1)
res = run_yade_flow(desc, flow, threads=1, timeout=1800, quiet=True)
tn = np.array([r["t_s"] for r in nat["series"]])
imp_n = np.array([[r["torque_impulse_shaft_%d_N_m_s" % i] for i in range(3)] for r in nat["series"]])
ty = np.array([r["t_s"] for r in res["series"]])
my = np.array([[-(r["torque_N_m"][str(i)] or 0.0) for i in range(3)] for r in res["series"]])
imp_y = np.cumsum(my * chunk, axis=0)
rows = []
for k in range(N):
    a, b = k * EVERY, (k + 1) * EVERY - 1e-9
    ia, ib = np.searchsorted(tn, a - 1e-9), np.searchsorted(tn, b) - 1
    ja, jb = np.searchsorted(ty, a - 1e-9), np.searchsorted(ty, b) - 1
    dn = imp_n[ib] - (imp_n[ia - 1] if ia > 0 else 0)
    dy = imp_y[jb] - (imp_y[ja - 1] if ja > 0 else 0)
    rows.append((k, sched["centers"][k], dn.tolist(), dy.tolist()))
    print("drop %2d x %.3f y %.3f | native %s | yade %s" % (k, sched["centers"][k][0], sched["centers"][k][1],
          " ".join("%+.4f" % v for v in dn), " ".join("%+.4f" % v for v in dy)))
tot_n = np.array([sum(r[2]) for r in rows]); tot_y = np.array([sum(r[3]) for r in rows])
d = tot_y - tot_n
print("total impulse per drop: native %.5f yade %.5f N m s, mean diff %.5f SE %.5f" % (tot_n.mean(), tot_y.mean(), d.mean(), d.std(ddof=1) / math.sqrt(N)))
