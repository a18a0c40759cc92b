"""Effect of the tangential model mindlin_rescale on one heap (issue 17, item 3).

    nice .venv/bin/python studies/mindlin_rescale/run.py [--out DIR] [--diameter-dmax 6] [--seeds 1 2 3]
                                                         [--from-runs]

Protocol: the main job's cylinder lift (studies/repose/cylinder_lift_hematite_friable.toml) on a reduced
cylinder (default 6 d_max instead of 10, ~430 spheres, as studies/lift_speed_sensitivity), for each
packing seed run twice: tangential_model "mindlin" (the default) and "mindlin_rescale", on both the
particle-particle and the particle-wall pairs; everything else identical (same cloud, same size
sample). Writes results.csv (one row per run), results.json (the rows, per model mean +- SE over the
packings, and the paired differences rescale - default) and each run's result.json and heap profile in
runs/<model>_seed<k>/ (no VTK). Native engine, 1 thread. --from-runs rebuilds results.csv and results.json
from the runs' result.json files without running anything.
"""
import argparse
import csv
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "yade-ext", "python"))
TEST_FILE = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable.toml")
MODELS = ("mindlin", "mindlin_rescale")
CONVENTIONS = ("central_flank", "height_band")


def mean_se(xs):
    xs = [x for x in xs if x is not None]
    n = len(xs)
    if n == 0:
        return {"mean": None, "se": None, "n": 0}
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else None
    return {"mean": m, "se": sd / math.sqrt(n) if sd is not None else None, "n": n}


def row_of(model, seed, r):
    row = {"model": model, "seed": seed, "status": r["status"], "particle_count": r["particle_count"],
           "settled": r["settled"], "simulated_time_s": r["simulated_time_s"], "wall_time_s": r["wall_time_s"],
           "engine_wall_time_s": r["engine_wall_time_s"], "particle_steps_per_s": r["particle_steps_per_s"],
           "bulk_density_kg_m3": r["bulk_density_kg_m3"]}
    for c in CONVENTIONS:
        row[c + "_deg"] = r["angles"][c]["mean_deg"]
        row[c + "_sector_spread_deg"] = r["angles"][c]["sector_spread_deg"]
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=HERE)
    ap.add_argument("--diameter-dmax", type=float, default=6.0)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--from-runs", action="store_true")
    a = ap.parse_args(argv)
    from yadeext import repose
    rows = []
    for seed in a.seeds:
        for model in MODELS:
            test = repose.load_test(TEST_FILE)
            test["rig"].update(inner_diameter_dmax=a.diameter_dmax)
            test["particles"]["seed"] = seed
            test["run"]["threads"] = 1
            for pair in ("particle_particle", "particle_wall"):
                test["interaction"][pair]["tangential_model"] = model
            out = os.path.join(a.out, "runs", "%s_seed%d" % (model, seed))
            if a.from_runs:
                with open(os.path.join(out, "result.json")) as f:
                    r = json.load(f)
            else:
                print("[mindlin_rescale] %s, seed %d" % (model, seed), flush=True)
                r = repose.run_test(test, out_dir=out, progress=False, write_vtk=False)
            row = row_of(model, seed, r)
            rows.append(row)
            print("[mindlin_rescale]   central_flank %s, height_band %s deg, %.1f s"
                  % (row["central_flank_deg"], row["height_band_deg"], row["wall_time_s"]), flush=True)
    with open(os.path.join(a.out, "results.csv.tmp"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    os.replace(os.path.join(a.out, "results.csv.tmp"), os.path.join(a.out, "results.csv"))
    by = {(r["model"], r["seed"]): r for r in rows}
    summary = {"test_file": os.path.relpath(TEST_FILE, ROOT), "diameter_dmax": a.diameter_dmax, "seeds": a.seeds,
               "per_model": {}, "paired_difference_rescale_minus_default": {}, "runs": rows}
    for model in MODELS:
        summary["per_model"][model] = {k: mean_se([by[(model, s)][k] for s in a.seeds])
                                       for k in [c + "_deg" for c in CONVENTIONS] + ["wall_time_s", "engine_wall_time_s",
                                                                                     "simulated_time_s",
                                                                                     "particle_steps_per_s"]}
    for k in [c + "_deg" for c in CONVENTIONS] + ["wall_time_s", "engine_wall_time_s", "particle_steps_per_s"]:
        d = [by[(MODELS[1], s)][k] - by[(MODELS[0], s)][k] for s in a.seeds
             if by[(MODELS[1], s)][k] is not None and by[(MODELS[0], s)][k] is not None]
        summary["paired_difference_rescale_minus_default"][k] = mean_se(d)
    with open(os.path.join(a.out, "results.json.tmp"), "w") as f:
        json.dump(summary, f, indent=2)
    os.replace(os.path.join(a.out, "results.json.tmp"), os.path.join(a.out, "results.json"))
    print(json.dumps({k: v for k, v in summary.items() if k != "runs"}, indent=2))


if __name__ == "__main__":
    main()
