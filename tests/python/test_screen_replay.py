"""The roller screen's shaft torques from one state on both engines (issue 16 item 4, after the torque miss of
test_screen_parity.py; docs/validation.md, "The torque is a miss").

Design: the parity rig (studies/equipment/roller_screen/parity.toml, feed seed 7) runs on the native engine (one
contact per triangle, as YADE's facets) to t = 24 / 24 s = 1.0 s, the nearest step to a pose where every shaft's
24-gon is back where it started; the spheres' centres, velocities and spins are then put into two fresh scenes,
native and YADE (flow_worker, the screen's own description: shafts under RotationEngine, chute, dam, splitter,
frictionless side planes), no feed, no contact histories, and both run 1110 steps (40 ms). Each shaft's mean
resisting torque must agree to 5 % of the native value + 0.005 N m. It is meant to catch errors in how the walls,
their motion or the torque reading are mapped to YADE (a missing or one-sided facet, a wrong material or friction
on a wall, a shaft not turning or turning the wrong way, a sign or axis of the reading; not checked by mutation);
a 40 ms replay is short for the chaos of the flow (measured after the miss, 19 states at 1.5-2.6 s from both engines'
runs of seeds 5 and 7, jams of a lump between shaft 0's disc tips and shaft 1 included: summed torques within
1-3 %, studies/equipment/roller_screen/torque_diag/README.md). The bound was set after those measurements.
"""
import os

import numpy as np
import pytest

from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys
from yadeext.equipment.yade_chute import yade_flow

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
STUDY = os.path.join(ROOT, "studies", "equipment", "roller_screen", "parity.toml")
REPLAY = 1110


def _study(duration):
    st = eq.load_study(STUDY)
    st["run"]["duration_s"] = duration
    st["feed"]["seed"] = 7
    return st


@pytest.mark.yade
def test_same_state_same_shaft_torques_on_both_engines():
    dev = ys.parity_device(_study(3.0))
    dt = dev.dt
    n_snap = int(round(1.0 / dt))
    st = _study(n_snap * dt)
    dev = ys.parity_device(st)
    dev.scene.wall_contact_per_triangle = True
    sched = ys.feed_schedule(st, dev)
    # the snapshot step is not a chunk end: run the chunks to the last one before it, then the rest
    k = sched["chunk_steps"]
    st["run"]["duration_s"] = (n_snap // k) * k * dt
    sched = ys.feed_schedule(st, dev)
    ys.run_point_native(st, sched, dev)
    s = dev.scene
    s.run(steps=n_snap - s.steps)
    assert s.steps == n_snap and s.num_spheres > 100
    snap = {"centers": s.positions, "radii": s.radii, "velocities": s.velocities, "spins": s.angular_velocities,
            "materials": [s.material_name(int(m)) for m in s.material_ids]}

    nat = ys.parity_device(_study(3.0))
    nat.scene.wall_contact_per_triangle = True
    sc = nat.scene
    for m in sorted(set(snap["materials"])):
        i = [j for j, x in enumerate(snap["materials"]) if x == m]
        sc.add_spheres(snap["centers"][i], snap["radii"][i], m, velocities=snap["velocities"][i],
                       angular_velocities=snap["spins"][i])
    walls = [nat.wall_ids[sh["label"]] for sh in nat.geo.shafts]
    sc.run(steps=REPLAY)
    t_nat = np.array([-float(sc.wall_impulse(w)["torque_N_m_s"][1]) for w in walls]) / (REPLAY * dt)

    fake = {"t_s": [0.0] * len(snap["radii"]), "centers": snap["centers"].tolist(), "radii": snap["radii"].tolist(),
            "materials": snap["materials"], "velocities": snap["velocities"].tolist(), "duration_s": REPLAY * dt,
            "chunk_steps": REPLAY // 10}
    st3 = _study(3.0)
    desc, flow = ys.yade_flow_spec(st3, ys.parity_device(st3), fake, torque_every_steps=1)
    flow["schedule"]["angular_velocities"] = snap["spins"].tolist()
    res = yade_flow(st3, desc, flow, timeout=600)
    w = np.array([r["torque_readings"] for r in res["series"]], float)
    t_yade = np.array([-np.sum(w * np.array([r["torque_N_m"][str(j)] for r in res["series"]])) / np.sum(w)
                       for j in range(3)])
    print("\nreplay of %d spheres from t = %.4f s, %d steps: native %s, YADE %s N m"
          % (len(snap["radii"]), n_snap * dt, REPLAY, np.round(t_nat, 4), np.round(t_yade, 4)))
    assert np.all(np.abs(t_yade - t_nat) <= 0.05 * np.abs(t_nat) + 0.005), (t_nat, t_yade)
