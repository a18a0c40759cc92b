"""Does Table 6 as printed reproduce Fig. 8? The cylinder lift of the seed's 60/40 canga/friable-hematite
blend with every pair from Table 6, against the seed's Rocky result of 38.7-43.32 deg (report.md).

    .venv/bin/python studies/blend_60_40_lift/study.py            # run both readings (3 packings each), summarise
    .venv/bin/python studies/blend_60_40_lift/study.py --summarise-only

Runs each test file of this folder (its own run.packings, seeds 1, 2, 3) into results/<reading>/ with
repose.run_test (result.json per packing and for the set, heap profiles, packings.png; no VTK), then
writes results/results.csv (one row per packing and convention) and results/summary.json (per reading
and convention: mean, SD, SE, the Student-t 95 % interval of the mean and where it lies against Fig. 8).
"""
import argparse
import csv
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
# reading of Table 6's "Dynamic Friction" column (conflict 1) -> test file
READINGS = {"table6_rolling_resistance": "cylinder_lift_blend_table6.toml",
            "table6_dynamic_friction": "cylinder_lift_blend_table6_mud.toml"}
FIG8_DEG = (38.7, 43.32)   # seed Fig. 8 text: "Varying from 38.7 deg to 43.32 deg" (Rocky, the blend, steel)


def verdict(mean, half_width, lo=FIG8_DEG[0], hi=FIG8_DEG[1]):
    """Where the interval mean +- half_width lies against [lo, hi]: inside, above, below, or not
    decided at this scatter (it straddles a bound)."""
    a, b = mean - half_width, mean + half_width
    if a >= lo and b <= hi:
        return "inside"
    if a > hi:
        return "above"
    if b < lo:
        return "below"
    return "not decided at this scatter"


def summarise(results_dir=RESULTS):
    from scipy import stats
    rows, summary = [], {"fig8_range_deg": list(FIG8_DEG), "interval": "Student-t 95 % of the mean over packings",
                         "readings": {}}
    for reading, test_file in READINGS.items():
        path = os.path.join(results_dir, reading, "result.json")
        if not os.path.exists(path):
            continue
        r = json.load(open(path))
        entry = {"test_file": test_file, "packings": r["packings"], "particle_count": r["particle_count"],
                 "convention_reported": r["convention"], "settled": r["settled"],
                 "bulk_density_kg_m3": r["bulk_density_kg_m3"], "wall_time_s": r["wall_time_s"],
                 "blend_per_packing": [], "conventions": {}}
        for name, a in r["angles"].items():
            n, se = a["n"], a["se_deg"]
            hw = stats.t.ppf(0.975, n - 1) * se if n >= 2 and se is not None else None
            entry["conventions"][name] = {
                "mean_deg": a["mean_deg"], "sd_deg": a["sd_deg"], "se_deg": se, "n": n,
                "t95_half_width_deg": hw,
                "verdict": (verdict(a["mean_deg"], hw) if hw is not None else
                            "no slope on any packing (the heap flowed flat)" if n == 0 else "one packing: not decided")}
        for p in r["packing_results"]:
            sub = json.load(open(os.path.join(results_dir, reading, p["folder"], "result.json")))
            entry["blend_per_packing"].append(
                {"seed": p["seed"], "largest_particle_mass_share": sub["blend"]["largest_particle_mass_share"],
                 "components": [{k: c[k] for k in ("material", "target_mass_fraction", "realised_mass_fraction",
                                                   "count")} for c in sub["blend"]["components"]]})
            for name, ang in p["angles_deg"].items():
                rows.append({"reading": reading, "seed": p["seed"], "convention": name, "angle_deg": ang,
                             "sector_spread_deg": sub["angles"][name]["sector_spread_deg"],
                             "particle_count": p["particle_count"], "particles_left_on_rig": sub["particles_left_on_rig"],
                             "bulk_density_kg_m3": p["bulk_density_kg_m3"],
                             "heap_height_m": (sub.get("angle_measurement") or {}).get("heap_height_m"),
                             "realised_canga_mass_fraction": next(c["realised_mass_fraction"] for c in sub["blend"]["components"]
                                                                  if c["material"] == "canga"),
                             "settled": sub["settled"], "simulated_time_s": sub["simulated_time_s"],
                             "wall_time_s": sub["wall_time_s"]})
        summary["readings"][reading] = entry
    os.makedirs(results_dir, exist_ok=True)
    with open(os.path.join(results_dir, "results.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(results_dir, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    return summary


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--summarise-only", action="store_true")
    ap.add_argument("--readings", nargs="+", default=list(READINGS), choices=list(READINGS))
    a = ap.parse_args(argv)
    if not a.summarise_only:
        from yadeext import repose
        for reading in a.readings:
            print("[blend_60_40_lift] %s" % reading, flush=True)
            repose.run_test(os.path.join(HERE, READINGS[reading]), out_dir=os.path.join(RESULTS, reading),
                            write_vtk=False)
    s = summarise()
    for reading, e in s["readings"].items():
        for name, c in e["conventions"].items():
            print("%-26s %-14s %6.2f +- %.2f (SE, n = %d) deg: %s" % (
                reading, name, math.nan if c["mean_deg"] is None else c["mean_deg"],
                math.nan if c["se_deg"] is None else c["se_deg"], c["n"], c["verdict"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
