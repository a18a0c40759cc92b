"""The angle conventions side by side on the project's own heaps: the three shipped repose tests.

    .venv/bin/python studies/angle_conventions/run.py [--packings 2] [--out studies/angle_conventions/results]

The heaps the calibration fits (below) run natively on PACKINGS packings; every heap is read under
each of yadeext.angle.CONVENTIONS. Writes per test its
run folder (result.json, packing_<k>/ with profiles), conventions.csv (test, convention, mean, SD, SE,
n) and conventions.png. docs/angle_measurement.md quotes the table. No VTK (kept out of the
repository: rerun with --vtk for ParaView).
"""
import argparse
import csv
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))

# ---- parameters -------------------------------------------------------------------------------
# The heaps the calibration fits: its reduced cylinder lift and drained rigs (the overrides of the
# README's main job, studies/calibration/hematite_friable/study.toml), and the shipped box test
# narrowed to 3 d_max (about 830 spheres). Friable hematite, the seed's Table 5 set.
CALIBRATION_STUDY = os.path.join(ROOT, "studies", "calibration", "hematite_friable", "study.toml")
BOX_TEST = os.path.join(ROOT, "studies", "repose", "box_hematite_friable.toml")
BOX_OVERRIDES = {"rig": {"width_dmax": 3.0}, "run": {"threads": 1}, "measure": {"strips": 2}}
PACKINGS = 3        # replicate packings per test (seeds 1, 2, 3)


def tests():
    """[(name, test dict)] of the three heaps."""
    from yadeext.calibration.study import load_study
    from yadeext.lab import repose
    st = load_study(CALIBRATION_STUDY)
    out = [(k, dict(st["tests"][k]["test"])) for k in ("cylinder_lift", "drained")]
    box = dict(repose.load_test(BOX_TEST))
    for sec, kv in BOX_OVERRIDES.items():
        box[sec] = dict(box.get(sec, {}), **kv)
    out.insert(1, ("box", box))
    return out


def main():
    sys.path.insert(0, os.path.join(ROOT, "yade-ext", "python"))
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--packings", type=int, default=PACKINGS)
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    ap.add_argument("--vtk", action="store_true")
    a = ap.parse_args()
    from yadeext.lab import angle, repose

    rows = []
    for name, test in tests():
        test["run"] = dict(test["run"], packings=a.packings)
        res = repose.run_test(test, out_dir=os.path.join(a.out, name), write_vtk=a.vtk)
        for conv in angle.CONVENTIONS:
            s = res["angles"][conv]
            rows.append({"test": name, "kind": res["kind"], "convention": conv, "mean_deg": s["mean_deg"],
                         "sd_deg": s["sd_deg"], "se_deg": s["se_deg"], "n": s["n"],
                         "particles": res["particle_count"]})
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "conventions.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("%.2f" % v if isinstance(v, float) else v) for k, v in r.items()})
    plot(rows, angle.CONVENTIONS, os.path.join(a.out, "conventions.png"))
    for r in rows:
        print("%-34s %-14s %s" % (r["test"], r["convention"],
                                  "-" if r["mean_deg"] is None else "%.1f +- %s (n %d)" % (
                                      r["mean_deg"], "-" if r["se_deg"] is None else "%.1f" % r["se_deg"], r["n"])))


def plot(rows, conventions, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    tests = list(dict.fromkeys(r["kind"] for r in rows))
    fig, ax = plt.subplots(figsize=(8, 4.5))
    w = 0.8 / len(conventions)
    for j, conv in enumerate(conventions):
        sel = [next(r for r in rows if r["kind"] == t and r["convention"] == conv) for t in tests]
        xs = [i + (j - (len(conventions) - 1) / 2) * w for i in range(len(tests))]
        ax.bar(xs, [r["mean_deg"] or 0.0 for r in sel], w, yerr=[r["se_deg"] or 0.0 for r in sel],
               capsize=3, label=conv)
    ax.set_xticks(range(len(tests)), tests)
    ax.set_ylabel("angle of repose [deg] (mean over packings, +- 1 SE)")
    ax.set_title("One heap, four readings: the calibration's reduced rigs (hematite friable, Table 5)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
