"""Diagnostic (not a test) of the torque miss of the roller screen's parity run (YADE +65 % at 24 panels):
the parity rig's paired runs (parity.toml, seeds 1..R, window [1.5, 3.0] s, as tests/python/test_screen_parity.py)
with one thing changed.

    .venv/bin/python studies/equipment/roller_screen/parity_variants.py [--segments N] [--per-triangle] [--seeds R]

--segments N: the discs' and hubs' polygons made of N panels instead of 24 (with finer polygons a sphere touches
  more panels' edges, where YADE gives one contact per facet and the native engine by default one).
--per-triangle: the native side with Scene.wall_contact_per_triangle (one contact per triangle, as YADE).
Written after the miss; the statistic is the test's (paired Delta, its SE)."""
import argparse
import math
import os

import numpy as np

from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys

HERE = os.path.dirname(os.path.abspath(__file__))
T0_S, T_S = 1.5, 3.0

ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
ap.add_argument("--segments", type=int, default=24)
ap.add_argument("--per-triangle", action="store_true")
ap.add_argument("--seeds", type=int, default=8)
a = ap.parse_args()

rows = []
for seed in range(1, a.seeds + 1):
    st = eq.load_study(os.path.join(HERE, "parity.toml"))
    st["geometry"]["disc_segments"] = a.segments
    st["run"]["duration_s"] = T_S
    st["feed"]["seed"] = seed
    dev = ys.parity_device(st)
    dev.scene.wall_contact_per_triangle = bool(a.per_triangle)
    sched = ys.feed_schedule(st, dev)
    nat = ys.run_point_native(st, sched, dev)
    yad = ys.run_point_yade(st, sched, ys.parity_device(st), timeout=3600)
    fn = ys.window_figures(nat["series"], T0_S, T_S, 3)
    fy = ys.window_figures(yad["series"], T0_S, T_S, 3)
    rows.append((fn["outflow_kg_s"], fy["outflow_kg_s"], fn["torque_total_mean_N_m"], fy["torque_total_mean_N_m"]))
    print("seed %d: Q native %.3f yade %.3f kg/s; torque per shaft native %s yade %s N m; YADE %.3g s/step"
          % (seed, fn["outflow_kg_s"], fy["outflow_kg_s"], ["%.3f" % v for v in fn["torque_mean_N_m"]],
             ["%.3f" % v for v in fy["torque_mean_N_m"]], yad["seconds_per_step"]), flush=True)
x = np.array(rows)
for name, i in (("outflow", 0), ("torque", 2)):
    d = x[:, i + 1] - x[:, i]
    se = float(np.std(d, ddof=1) / math.sqrt(len(d))) if len(d) > 1 else float("nan")
    print("%s (%d panels, native %s): native %.4f yade %.4f, mean Delta %.4f (%.1f %% of native), SE %.4f"
          % (name, a.segments, "one contact per triangle" if a.per_triangle else "merged contacts", x[:, i].mean(),
             x[:, i + 1].mean(), d.mean(), 100 * d.mean() / x[:, i].mean(), se))
