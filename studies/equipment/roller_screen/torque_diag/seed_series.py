"""Diagnostic (issue 16 item 4): one paired realisation of parity.toml (feed.seed = SEED), the per-chunk torque
series of both engines (YADE read every step), saved to JSON for the distribution comparison.
    python seed_series.py SEED OUT.json [--per-triangle]"""
import json, sys, time
import numpy as np
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys
from yadeext.equipment.yade_chute import yade_flow

seed, out = int(sys.argv[1]), sys.argv[2]
per_tri = "--per-triangle" in sys.argv
st = eq.load_study("studies/equipment/roller_screen/parity.toml")
st["run"]["duration_s"] = 3.0
st["feed"]["seed"] = seed
dev = ys.parity_device(st)
dev.scene.wall_contact_per_triangle = per_tri
sched = ys.feed_schedule(st, dev)
t0 = time.time()
nat = ys.run_point_native(st, sched, dev)
print("native", time.time() - t0, flush=True)
dev2 = ys.parity_device(st)
desc, flow = ys.yade_flow_spec(st, dev2, sched, torque_every_steps=1)
t0 = time.time()
res = yade_flow(st, desc, flow, timeout=3600)
print("yade", time.time() - t0, flush=True)
nat_rows = [{k: v for k, v in r.items() if k.startswith("torque_impulse") or k in ("t_s",)} for r in nat["series"]]
yad_rows = [{"t_s": r["t_s"], "torque_N_m": r["torque_N_m"], "n": r["torque_readings"]} for r in res["series"]]
json.dump({"seed": seed, "per_triangle": per_tri, "native": nat_rows, "yade": yad_rows}, open(out, "w"))
