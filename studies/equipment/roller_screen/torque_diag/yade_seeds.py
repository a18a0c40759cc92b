"""Diagnostic (issue 16 item 4): YADE alone over more feed seeds of parity.toml (torque read every 10 steps, as the
parity test): each shaft's window mean [1.5, 3.0] s; the native values of the same seeds come from native_seeds.py.
    python yade_seeds.py SEED..."""
import sys
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys

for seed in map(int, sys.argv[1:]):
    st = eq.load_study("studies/equipment/roller_screen/parity.toml")
    st["run"]["duration_s"] = 3.0
    st["feed"]["seed"] = seed
    dev = ys.parity_device(st)
    yad = ys.run_point_yade(st, ys.feed_schedule(st, dev), ys.parity_device(st), timeout=3600)
    f = ys.window_figures(yad["series"], 1.5, 3.0, 3)
    print("seed %d: Q %.3f torque %s total %.3f" % (seed, f["outflow_kg_s"], " ".join("%+.3f" % v for v in f["torque_mean_N_m"]),
                                                 f["torque_total_mean_N_m"]), flush=True)
