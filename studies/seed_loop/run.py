"""The loop on the seed's own rows (issue 5, item 5): can a cohesionless model reach both the static
(cylinder lift, 32.4-39.6 deg) and the drained (47.07-55.5 deg) angle of friable hematite, does the
residual split by test, and does adhesion close it?

    .venv/bin/python studies/seed_loop/run.py [--quick] [--workers N] [--scheduler ADDR]

The declared model is the default calibration study's (studies/calibration/hematite_friable):
particle friction and rolling resistance, no cohesion. The run cache is shared with the main job
(out/calibration_hematite_friable[_quick]/runs), so the loop's first calibration reuses the main
job's runs. Outputs: studies/seed_loop/results[_quick]/ (loop.json, report.md, plots; the run cache
stays in out/). The findings are in studies/seed_loop/report.md.
"""
import argparse
import os
import shutil

from yadeext import calibration, loop

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
STUDY = os.path.join(ROOT, "studies", "calibration", "hematite_friable", "study.toml")
DATA = os.path.join(ROOT, "materials", "measurements", "seed_carajas.csv")


def main():
    ap = argparse.ArgumentParser(description="the loop on the seed's static and drained angles")
    ap.add_argument("--quick", action="store_true", help="the study's [quick] settings")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--scheduler", default=None)
    a = ap.parse_args()
    study = calibration.load_study(STUDY, quick=a.quick)
    suffix = "_quick" if a.quick else ""
    out = os.path.join(HERE, "results" + suffix)
    cache = os.path.join(ROOT, "out", study["name"] + suffix, "runs")
    work = os.path.join(ROOT, "out", "seed_loop" + suffix)
    res = loop.run_loop(study, DATA, work, scheduler=a.scheduler, n_workers=a.workers, cache_dir=cache)
    # the committed results: the loop's files without the per-calibration folders' run data
    os.makedirs(out, exist_ok=True)
    for name in os.listdir(work):
        src = os.path.join(work, name)
        if os.path.isfile(src):
            shutil.copy2(src, os.path.join(out, name))
        elif os.path.isdir(src):
            dst = os.path.join(out, name)
            os.makedirs(dst, exist_ok=True)
            for f in os.listdir(src):
                if f.endswith((".json", ".md", ".png", ".csv")):
                    shutil.copy2(os.path.join(src, f), os.path.join(dst, f))
    print("flagged:", [f["condition"] for f in res["flagged_conditions"]],
          "added:", res["added_effect"]["name"] if res["added_effect"] else None,
          "rmse %.3g -> %.3g" % (res["rmse_before"], res["rmse_after"]))


if __name__ == "__main__":
    main()
