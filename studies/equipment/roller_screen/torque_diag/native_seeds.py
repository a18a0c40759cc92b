"""Diagnostic (issue 16 item 4): the native engine alone (one contact per triangle, as YADE's facets) over many
feed seeds of parity.toml: each shaft's window mean [1.5, 3.0] s, to see how often a shaft-0 reading as large as
YADE's (a jam of a lump between shaft 0's disc tips and shaft 1) comes up on native by chance.
    python native_seeds.py FIRST LAST [--merged] [--max-overlap F]
--max-overlap F: the overlap guard (run.max_overlap_fraction, 0.35 in parity.toml) raised to F, as YADE has none."""
import sys
from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys

a, b = int(sys.argv[1]), int(sys.argv[2])
for seed in range(a, b + 1):
    st = eq.load_study("studies/equipment/roller_screen/parity.toml")
    st["run"]["duration_s"] = 3.0
    st["feed"]["seed"] = seed
    dev = ys.parity_device(st)
    dev.scene.wall_contact_per_triangle = "--merged" not in sys.argv
    if "--max-overlap" in sys.argv:
        dev.scene.max_overlap_fraction = float(sys.argv[sys.argv.index("--max-overlap") + 1])
    try:
        nat = ys.run_point_native(st, ys.feed_schedule(st, dev), dev)
    except Exception as e:          # the overlap guard: a lump squeezed in a jam (imposed speeds)
        print("seed %d: stopped: %s" % (seed, str(e).splitlines()[0][:200]), flush=True)
        continue
    f = ys.window_figures(nat["series"], 1.5, 3.0, 3)
    print("seed %d: Q %.3f torque %s total %.3f" % (seed, f["outflow_kg_s"], " ".join("%+.3f" % v for v in f["torque_mean_N_m"]),
                                                 f["torque_total_mean_N_m"]), flush=True)
