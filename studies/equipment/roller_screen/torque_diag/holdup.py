"""Diagnostic (issue 16 item 4): one paired realisation (feed.seed = SEED, native one contact per triangle),
per chunk on both engines each shaft's torque and the number of spheres per size class in the two valleys
where the jams form (between shaft i's disc tips and shaft i+1's hub, above the gap) and the hold-up.
    PYTHONPATH=yade-ext/python python holdup.py SEED OUT.json"""
import json, sys, time
import numpy as np
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys
from yadeext.equipment.yade_chute import yade_flow

seed, out = int(sys.argv[1]), sys.argv[2]
st = eq.load_study("studies/equipment/roller_screen/parity.toml")
st["run"]["duration_s"] = 3.0
st["feed"]["seed"] = seed
dev = ys.parity_device(st)
dev.scene.wall_contact_per_triangle = True
sched = ys.feed_schedule(st, dev)
BOXES = [[[0.10, -1.0, -0.03], [0.20, 1.0, 0.12]], [[0.335, -1.0, -0.03], [0.435, 1.0, 0.12]]]
EDGES = [0.0, 0.03, 0.04, 0.051]


def counts(x, d):
    return [np.histogram(d[np.all((x >= np.array(lo)) & (x <= np.array(hi)), axis=1)], bins=EDGES)[0].tolist()
            for lo, hi in BOXES]


def extra(row):
    s = dev.scene
    row["region_counts"] = counts(s.positions, 2 * s.radii) if s.num_spheres else [[0] * 3] * 2


t0 = time.time()
shaft_walls = [dev.wall_ids[sh["label"]] for sh in dev.geo.shafts]


def extra2(row):
    extra(row)
    for i, w in enumerate(shaft_walls):
        row["torque_impulse_shaft_%d_N_m_s" % i] = -float(dev.scene.wall_impulse(w)["torque_N_m_s"][1])


from yadeext.equipment.yade_chute import run_point_native_schedule
nat = run_point_native_schedule(st, sched, dev, extra=extra2)
print("native %.0f s" % (time.time() - t0), flush=True)
desc, flow = ys.yade_flow_spec(st, ys.parity_device(st), sched)
flow["region_counts"] = {"boxes": BOXES, "diameter_edges": EDGES}
res = yade_flow(st, desc, flow, timeout=3600)
print("yade %.0f s" % (time.time() - t0), flush=True)
json.dump({"seed": seed, "boxes": BOXES, "edges": EDGES,
           "native": [{k: r[k] for k in ("t_s", "mass_in_system_kg", "particles", "region_counts",
                                         "torque_impulse_shaft_0_N_m_s", "torque_impulse_shaft_1_N_m_s",
                                         "torque_impulse_shaft_2_N_m_s")} for r in nat["series"]],
           "yade": [{k: r[k] for k in ("t_s", "mass_in_system_kg", "particles", "region_counts", "torque_N_m",
                                       "torque_readings")} for r in res["series"]]}, open(out, "w"))
