"""Diagnostic (not a test; run: .venv/bin/python studies/equipment/roller_screen/torque_segments.py SEGMENTS [R]):
the parity rig's paired runs (parity.toml, seeds 1..R, window [1.5, 3.0] s, as tests/python/test_screen_parity.py)
with the discs' and hubs' polygons made of SEGMENTS panels instead of 24. Written after the torque miss of the
long parity run (YADE +65 % at 24 panels): YADE gives a sphere one contact per facet it touches on a shared edge,
the native engine one contact; with finer polygons a sphere touches more panels' edges, so a gap that comes from
those contacts should change with SEGMENTS, and one that does not change points elsewhere."""
import math
import os
import sys

import numpy as np

from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys

HERE = os.path.dirname(os.path.abspath(__file__))
SEGMENTS = int(sys.argv[1]) if len(sys.argv) > 1 else 72
R = int(sys.argv[2]) if len(sys.argv) > 2 else 8
T0_S, T_S = 1.5, 3.0

rows = []
for seed in range(1, R + 1):
    st = eq.load_study(os.path.join(HERE, "parity.toml"))
    st["geometry"]["disc_segments"] = SEGMENTS
    st["run"]["duration_s"] = T_S
    st["feed"]["seed"] = seed
    dev = ys.parity_device(st)
    sched = ys.feed_schedule(st, dev)
    nat = ys.run_point_native(st, sched, dev)
    yad = ys.run_point_yade(st, sched, ys.parity_device(st), timeout=3600)
    fn = ys.window_figures(nat["series"], T0_S, T_S, 3)
    fy = ys.window_figures(yad["series"], T0_S, T_S, 3)
    rows.append((fn["outflow_kg_s"], fy["outflow_kg_s"], fn["torque_total_mean_N_m"], fy["torque_total_mean_N_m"]))
    print("seed %d: Q native %.3f yade %.3f kg/s; torque per shaft native %s yade %s N m; YADE %.3g s/step"
          % (seed, fn["outflow_kg_s"], fy["outflow_kg_s"], ["%.3f" % v for v in fn["torque_mean_N_m"]],
             ["%.3f" % v for v in fy["torque_mean_N_m"]], yad["seconds_per_step"]), flush=True)
a = np.array(rows)
for name, i in (("outflow", 0), ("torque", 2)):
    d = a[:, i + 1] - a[:, i]
    se = float(np.std(d, ddof=1) / math.sqrt(len(d)))
    print("%s (%d panels): native %.4f yade %.4f, mean Delta %.4f (%.1f %% of native), SE %.4f"
          % (name, SEGMENTS, a[:, i].mean(), a[:, i + 1].mean(), d.mean(), 100 * d.mean() / a[:, i].mean(), se))
