"""Diagnostic (issue 16 item 4, not a test): the same state on both engines. One realisation of parity.toml
(feed.seed = SEED) is run on ENGINE (yade or native) with the spheres' state recorded at the steps where the
shafts' 24-gons are back in their initial pose (t = k / 24 s, k = K0..K1, the nearest step); each state is then
run for REPLAY steps on BOTH engines from fresh scenes (no contact histories, meshes at their initial pose, the
same spheres, velocities and spins), no feed, and each shaft's mean resisting torque over the replay is compared.
    PYTHONPATH=yade-ext/python python replay.py SEED ENGINE OUT.json [--k0 36 --k1 71 --replay 1110]"""
import argparse, json, time
import numpy as np
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys
from yadeext.equipment.yade_chute import yade_flow

ap = argparse.ArgumentParser()
ap.add_argument("seed", type=int)
ap.add_argument("engine", choices=("yade", "native"))
ap.add_argument("out")
ap.add_argument("--k0", type=int, default=36)
ap.add_argument("--k1", type=int, default=71)
ap.add_argument("--replay", type=int, default=1110)
ap.add_argument("--snapshots", help="reuse the snapshots of an earlier OUT.json")
ap.add_argument("--k-step", type=int, default=1)
a = ap.parse_args()


def study():
    st = eq.load_study("studies/equipment/roller_screen/parity.toml")
    st["run"]["duration_s"] = 3.0
    st["feed"]["seed"] = a.seed
    return st


st = study()
dev = ys.parity_device(st)
dev.scene.wall_contact_per_triangle = True
dt = dev.dt
steps = sorted({int(round(k / 24.0 / dt)) for k in range(a.k0, a.k1 + 1, a.k_step)})
sched = ys.feed_schedule(st, dev)
t0 = time.time()
if a.snapshots:
    snaps = json.load(open(a.snapshots))["snapshots"]
elif a.engine == "yade":
    desc, flow = ys.yade_flow_spec(st, ys.parity_device(st), sched, torque_every_steps=10)
    flow["duration_s"] = (max(steps) + 2 * sched["chunk_steps"]) * dt
    flow["snapshot_steps"] = steps
    res = yade_flow(st, desc, flow, timeout=3600)
    snaps = res["snapshots"]
else:
    scene = dev.scene
    snaps = []

    class Proxy:
        def __init__(self, s):
            object.__setattr__(self, "_s", s)

        def __getattr__(self, k):
            return getattr(self._s, k)

        def __setattr__(self, k, v):
            setattr(self._s, k, v)

        def run(self, steps=1):
            left = int(steps)
            while left > 0:
                nxt = sorted(s for s in want if s > self._s.steps)
                n = min(left, nxt[0] - self._s.steps) if nxt else left
                self._s.run(steps=n)
                left -= n
                if self._s.steps in want:
                    s = self._s
                    mats = [s.material_name(int(m)) for m in s.material_ids]
                    snaps.append({"iter": int(s.steps), "t_s": float(s.time), "centers": s.positions.tolist(),
                                  "radii": s.radii.tolist(), "materials": mats, "velocities": s.velocities.tolist(),
                                  "angular_velocities": s.angular_velocities.tolist()})
    want = set(steps)
    st2 = study()
    st2["run"]["duration_s"] = (max(steps) + 2 * sched["chunk_steps"]) * dt
    dev.scene = Proxy(scene)
    ys.run_point_native(st2, ys.feed_schedule(st2, dev), dev)
print("snapshots: %d from %s in %.0f s" % (len(snaps), a.engine, time.time() - t0), flush=True)

rows = []
for sn in snaps:
    # native replay
    d2 = ys.parity_device(study())
    d2.scene.wall_contact_per_triangle = True
    sc = d2.scene
    walls = [d2.wall_ids[sh["label"]] for sh in d2.geo.shafts]
    for m in sorted(set(sn["materials"])):
        k = [i for i, x in enumerate(sn["materials"]) if x == m]
        sc.add_spheres(np.array(sn["centers"])[k], np.array(sn["radii"])[k], m, velocities=np.array(sn["velocities"])[k],
                       angular_velocities=np.array(sn["angular_velocities"])[k])
    i0 = [-float(sc.wall_impulse(w)["torque_N_m_s"][1]) for w in walls]
    sc.run(steps=a.replay)
    tn = [(-float(sc.wall_impulse(w)["torque_N_m_s"][1]) - i0[j]) / (a.replay * dt) for j, w in enumerate(walls)]
    # YADE replay
    d3 = ys.parity_device(study())
    fake = {"t_s": [0.0] * len(sn["radii"]), "centers": sn["centers"], "radii": sn["radii"], "materials": sn["materials"],
            "velocities": sn["velocities"], "duration_s": a.replay * dt, "chunk_steps": a.replay // 10}
    desc, flow = ys.yade_flow_spec(st, d3, fake, torque_every_steps=1)
    flow["schedule"]["angular_velocities"] = sn["angular_velocities"]
    res = yade_flow(st, desc, flow, timeout=600)
    w = np.array([r["torque_readings"] for r in res["series"]], float)
    ty = [float(-np.sum(w * np.array([r["torque_N_m"][str(j)] for r in res["series"]])) / np.sum(w)) for j in range(3)]
    rows.append({"iter": sn["iter"], "t_s": sn["t_s"], "n": len(sn["radii"]), "native": tn, "yade": ty})
    print("t %.4f n %d native %s yade %s" % (sn["t_s"], len(sn["radii"]), ["%+.3f" % v for v in tn],
                                          ["%+.3f" % v for v in ty]), flush=True)
json.dump({"seed": a.seed, "engine": a.engine, "replay_steps": a.replay, "snapshots": snaps, "rows": rows}, open(a.out, "w"))
tn = np.array([r["native"] for r in rows]).sum(axis=1)
ty = np.array([r["yade"] for r in rows]).sum(axis=1)
d = ty - tn
print("summed over shafts: native %.3f yade %.3f, paired Delta %+.3f SE %.3f over %d states"
      % (tn.mean(), ty.mean(), d.mean(), d.std(ddof=1) / np.sqrt(len(d)), len(d)))
