"""Diagnostic (issue 16 item 4, not a test): one paired realisation of parity.toml (feed.seed = SEED) with each
shaft's resisting torque split by facet class, angle, normal/tangential, inside-solid and overlap
(flow_worker.ShaftBins) on both engines, every 10 steps from 1.5 s.
    PYTHONPATH=yade-ext/python python split_torque.py SEED OUT.json [--per-triangle] [--spike N_m]"""
import argparse, json, time
import numpy as np
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys
from yadeext.equipment.yade_chute import yade_flow
from yadeext.yade.flow_worker import ShaftBins

ap = argparse.ArgumentParser()
ap.add_argument("seed", type=int)
ap.add_argument("out")
ap.add_argument("--per-triangle", action="store_true")
ap.add_argument("--spike", type=float, default=float("inf"))
ap.add_argument("--every", type=int, default=10)
ap.add_argument("--duration", type=float, default=3.0)
ap.add_argument("--no-native", action="store_true")
ap.add_argument("--no-yade", action="store_true")
a = ap.parse_args()
T0 = 1.5

st = eq.load_study("studies/equipment/roller_screen/parity.toml")
st["run"]["duration_s"] = a.duration
st["feed"]["seed"] = a.seed
dev = ys.parity_device(st)
dev.scene.wall_contact_per_triangle = a.per_triangle
sched = ys.feed_schedule(st, dev)
p = dev.geo.parameters
shafts = [{"wall": k, "center": list(map(float, sh["center"])), "disc_radius": 0.5 * p["disc_diameter_m"],
           "hub_radius": 0.5 * p["hub_diameter_m"], "disc_y": list(map(float, sh["disc_y_m"])),
           "thickness": p["disc_thickness_m"]} for k, sh in enumerate(dev.geo.shafts)]
out = {"seed": a.seed, "per_triangle": a.per_triangle, "every": a.every, "t0_s": T0}

if not a.no_native:
    scene = dev.scene
    walls = [dev.wall_ids[sh["label"]] for sh in dev.geo.shafts]
    bins = [ShaftBins(s["center"], s["disc_radius"], s["hub_radius"], s["disc_y"], s["thickness"]) for s in shafts]
    check = []

    def sample():
        c = scene.contacts()
        j = np.asarray(c["j"])
        x, r = scene.positions, scene.radii
        for k, w in enumerate(walls):
            m = j == -1 - w
            i = np.asarray(c["i"])[m]
            tot = bins[k].add(np.asarray(c["wall_point"])[m], -np.asarray(c["force"])[m], np.asarray(c["normal"])[m],
                              x[i], r[i], np.asarray(c["overlap"])[m])
            if len(check) < 2000:
                check.append((tot, -float(scene.wall_torque(w)[1])))

    class Proxy:
        def __init__(self, s):
            object.__setattr__(self, "_s", s)

        def __getattr__(self, k):
            return getattr(self._s, k)

        def __setattr__(self, k, v):
            setattr(self._s, k, v)

        def run(self, steps):
            left = int(steps)
            while left > 0:
                n = min(left, a.every - (self._s.steps % a.every))
                self._s.run(steps=n)
                left -= n
                if self._s.steps % a.every == 0 and self._s.time >= T0:
                    sample()
    dev.scene = Proxy(scene)
    t0 = time.time()
    nat = ys.run_point_native(st, sched, dev)
    fn = ys.window_figures(nat["series"], T0, a.duration, 3)
    ck = np.array(check)
    print("native %.0f s; window torque %s; check split vs wall_torque max |diff| %.3g (of max %.3g)"
          % (time.time() - t0, ["%.3f" % v for v in fn["torque_mean_N_m"]],
             np.abs(ck[:, 0] - ck[:, 1]).max() if len(ck) else -1, np.abs(ck[:, 1]).max() if len(ck) else -1),
          flush=True)
    out["native"] = {"window": fn, "shafts": [b.result() for b in bins],
                     "hold": [(r["t_s"], r["mass_in_system_kg"], r.get("particles")) for r in nat["series"]]}

if not a.no_yade:
    dev2 = ys.parity_device(st)
    desc, flow = ys.yade_flow_spec(st, dev2, sched, torque_every_steps=a.every)
    flow["contact_diagnostic"] = {"every": a.every, "t0_s": T0, "shafts": shafts, "spike_N_m": a.spike,
                                  "max_dumps": 400}
    t0 = time.time()
    res = yade_flow(st, desc, flow, timeout=3600)
    series = []
    for r in res["series"]:
        row = {"t_s": r["t_s"], "mass_fed_kg": r["mass_fed_kg"], "mass_undersize_kg": r["removed_kg"]["undersize"],
               "mass_overflow_kg": r["removed_kg"]["overflow"], "torque_readings": r["torque_readings"]}
        for i in range(3):
            row["torque_shaft_%d_N_m" % i] = -r["torque_N_m"][str(i)] if r["torque_N_m"][str(i)] is not None else 0.0
        series.append(row)
    fy = ys.window_figures(series, T0, a.duration, 3)
    print("yade %.0f s; window torque %s" % (time.time() - t0, ["%.3f" % v for v in fy["torque_mean_N_m"]]), flush=True)
    out["yade"] = {"window": fy, **res["contact_diagnostic"],
                   "hold": [(r["t_s"], r["mass_in_system_kg"], r["particles"]) for r in res["series"]]}
json.dump(out, open(a.out, "w"))
