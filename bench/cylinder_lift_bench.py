"""Cylinder-lift test on both engines, same scene and threads: wall time, ratio, angles.

    bench/cylinder_lift [--quick] [--threads N] [--test FILE] [--out DIR]

The test file (default studies/repose/cylinder_lift_hematite_friable_crosscheck.toml) is run by
yadeext.repose.run_test once on the native engine and once on YADE (a real YADE scene built from
the same description, in a subprocess). Timed: the whole staged run (fill, lift, settle) as the
user waits for it, excluding the measurement and the output files (write_vtk off). The two
engines see the same initial cloud, the same dt and the same stage criteria; their simulated times
can differ because the kinetic-energy criteria end the fill and settle stages on each engine's own
state, so the Cundall numbers (particle-steps per second) are printed beside the wall times.
--quick: a 5 d_max cylinder lifted at 0.2 m/s with short settle limits (a smoke test, ~1 min).
"""
import argparse
import json
import os
import sys
import time

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
DEFAULT_TEST = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable_crosscheck.toml")
QUICK = {"rig": {"inner_diameter_dmax": 5.0, "lift_speed_m_s": 0.2},
         "run": {"max_fill_s": 1.0, "max_settle_s": 1.0}}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--test", default=DEFAULT_TEST)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None, help="keep each engine's outputs under DIR/<engine>")
    a = ap.parse_args(argv)
    if a.threads < 1:
        ap.error("--threads must be >= 1")
    from yadeext import repose
    test = repose.load_test(a.test)
    if a.quick:
        for sec, vals in QUICK.items():
            test[sec].update(vals)
    print("[cylinder_lift] uptime:", os.popen("uptime").read().strip(), flush=True)
    res = {}
    for engine in ("native", "yade"):
        print("[cylinder_lift] running %s ..." % engine, flush=True)
        t0 = time.perf_counter()
        out = os.path.join(a.out, engine) if a.out else None
        r = repose.run_test(test, engine=engine, out_dir=out, threads=a.threads, progress=True,
                            write_vtk=False)
        r["bench_wall_s"] = time.perf_counter() - t0
        res[engine] = r
        ang = r["angle_of_repose_deg"]
        print("[cylinder_lift] %s: %d spheres, %.2f s simulated, %d steps, wall %.1f s, %.3g particle-steps/s, "
              "angle %s deg (spread %s)" % (engine, r["particle_count"], r["simulated_time_s"], r["steps"],
                                             r["engine_wall_time_s"], r["particle_steps_per_s"],
                                             "%.2f" % ang if ang is not None else "n/a",
                                             "%.2f" % r["angle_spread_deg"] if ang is not None else "n/a"),
              flush=True)
    n, y = res["native"], res["yade"]
    out = {"test": test["test"]["name"], "quick": bool(a.quick), "threads": a.threads,
           "particle_count": n["particle_count"],
           "native_wall_s": n["engine_wall_time_s"], "yade_wall_s": y["engine_wall_time_s"],
           "ratio": y["engine_wall_time_s"] / n["engine_wall_time_s"],
           "native_simulated_s": n["simulated_time_s"], "yade_simulated_s": y["simulated_time_s"],
           "native_particle_steps_per_s": n["particle_steps_per_s"],
           "yade_particle_steps_per_s": y["particle_steps_per_s"],
           "cundall_ratio": n["particle_steps_per_s"] / y["particle_steps_per_s"],
           "native_angle_deg": n["angle_of_repose_deg"], "yade_angle_deg": y["angle_of_repose_deg"],
           "native_spread_deg": n["angle_spread_deg"], "yade_spread_deg": y["angle_spread_deg"],
           "native_bulk_density_kg_m3": n["bulk_density_kg_m3"], "yade_bulk_density_kg_m3": y["bulk_density_kg_m3"]}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
