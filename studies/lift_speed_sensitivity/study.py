"""Does the cylinder-lift angle depend on the lift speed? (Roessler & Katterfeld 2018: only slow lifts
give a speed-independent, scale-invariant static angle.)

    .venv/bin/python studies/lift_speed_sensitivity/study.py [--out DIR] [--diameter-dmax 6] [--seeds 1 2]

Protocol: the main job's test file (studies/repose/cylinder_lift_hematite_friable.toml), on a
reduced cylinder (default 6 d_max instead of 10, to keep the study to minutes), lifted at each speed
below, for each random seed (a new cloud and size sample); everything else identical. Writes
results.csv (one row per run), angle_vs_lift_speed.png, summary.json, and each run's outputs in
runs/<speed>_<seed>/ (result.json, heap profile; no VTK).
"""
import argparse
import csv
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
TEST_FILE = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable.toml")
LIFT_SPEEDS_M_S = [0.025, 0.05, 0.1, 0.2]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=HERE)
    ap.add_argument("--diameter-dmax", type=float, default=6.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    from yadeext import repose
    rows = []
    for seed in a.seeds:
        for v in LIFT_SPEEDS_M_S:
            test = repose.load_test(TEST_FILE)
            test["rig"].update(inner_diameter_dmax=a.diameter_dmax, lift_speed_m_s=v)
            test["particles"]["seed"] = seed
            test["run"]["threads"] = a.threads
            out = os.path.join(a.out, "runs", "v%g_seed%d" % (v, seed))
            print("[lift_speed] v = %g m/s, seed %d" % (v, seed), flush=True)
            r = repose.run_test(test, out_dir=out, progress=False, write_vtk=False)
            rows.append({"lift_speed_m_s": v, "seed": seed, "angle_of_repose_deg": r["angle_of_repose_deg"],
                         "angle_spread_deg": r["angle_spread_deg"], "particle_count": r["particle_count"],
                         "bulk_density_kg_m3": r["bulk_density_kg_m3"], "settled": r["settled"],
                         "simulated_time_s": r["simulated_time_s"], "wall_time_s": r["wall_time_s"]})
            print("[lift_speed]   angle %s deg, spread %s" % (r["angle_of_repose_deg"], r["angle_spread_deg"]), flush=True)
    path = os.path.join(a.out, "results.csv")
    with open(path + ".tmp", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(path + ".tmp", path)
    ok = [r for r in rows if r["angle_of_repose_deg"] is not None]
    v = np.array([r["lift_speed_m_s"] for r in ok])
    ang = np.array([r["angle_of_repose_deg"] for r in ok])
    slope = float(np.polyfit(np.log(v), ang, 1)[0]) if len(set(v)) > 1 else None
    summary = {"test_file": os.path.relpath(TEST_FILE, ROOT), "diameter_dmax": a.diameter_dmax,
               "seeds": a.seeds, "lift_speeds_m_s": LIFT_SPEEDS_M_S,
               "angle_change_per_e_fold_of_speed_deg": slope, "runs": rows}
    with open(os.path.join(a.out, "summary.json.tmp"), "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(os.path.join(a.out, "summary.json.tmp"), os.path.join(a.out, "summary.json"))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4), dpi=120)
    for r in ok:
        ax.errorbar(r["lift_speed_m_s"], r["angle_of_repose_deg"], yerr=r["angle_spread_deg"], fmt="o",
                    color="C%d" % (a.seeds.index(r["seed"]) % 10), capsize=3)
    ax.set_xscale("log")
    ax.set_xlabel("lift speed [m/s]")
    ax.set_ylabel("angle of repose [deg] (bars: sector spread)")
    ax.set_title("Cylinder lift, friable hematite, %g d_max cylinder" % a.diameter_dmax)
    ax.grid(alpha=0.3)
    png = os.path.join(a.out, "angle_vs_lift_speed.png")
    fig.savefig(png + ".tmp.png")
    plt.close(fig)
    os.replace(png + ".tmp.png", png)
    print(json.dumps({k: summary[k] for k in ("diameter_dmax", "seeds", "angle_change_per_e_fold_of_speed_deg")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
