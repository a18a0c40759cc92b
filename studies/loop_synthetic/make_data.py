"""Make the loop's synthetic "measured" data: yade-ext runs of the study's reduced cylinder lift with
effects the study's declared model (friction only) lacks.  The CSVs hold what a lab would report;
each hidden effect is in <csv>.truth.json, which the loop never reads.

    .venv/bin/python studies/loop_synthetic/make_data.py [--out studies/loop_synthetic/data]

tests/python/test_loop_synthetic.py runs the loop on these files (and re-runs one row of each to
check the files still match the code); YADEEXT_LONG=1 regenerates them all first.
"""
import argparse
import os

from yadeext import calibration, synthetic

HERE = os.path.dirname(os.path.abspath(__file__))
STUDY = os.path.join(HERE, "study.toml")
TRUE_FRICTION = 0.6                  # the declared parameter's true value
REPLICATES = 2                       # packing seeds per level (as repeated lab tests)
UNCERTAINTY_DEG = 1.0                # what the "lab" reports as its 1-sigma reading uncertainty

# moisture: capillary cohesion, force fraction 0 (dry) to 1.44 x weight (12 %), 1 mm adhesive distance
MOISTURE_LEVELS_PCT = [0.0, 4.0, 8.0, 12.0]
MOISTURE_FRACTION_PER_PCT = 0.12
# size: rolling resistance 0.02 at the card's size to 1.0 at twice the size (model C)
SIZE_LEVELS = [1.0, 1.3333, 1.6667, 2.0]
ROLLING_AT_SIZE_1, ROLLING_AT_SIZE_2 = 0.02, 1.0
# control: no hidden effect, 8 repeats, two irrelevant columns
CONTROL_REPEATS = 8


def datasets(out):
    slope = ROLLING_AT_SIZE_2 - ROLLING_AT_SIZE_1
    return {
        "moisture": dict(out_csv=os.path.join(out, "moisture.csv"), condition="moisture_pct",
                         levels=MOISTURE_LEVELS_PCT,
                         hidden={"interaction.particle_particle.adhesion.force_fraction": (0.0, MOISTURE_FRACTION_PER_PCT)},
                         hidden_fixed={"interaction.particle_particle.adhesion.model": "constant",
                                       "interaction.particle_particle.adhesion.adhesive_distance": 0.001}),
        "size": dict(out_csv=os.path.join(out, "size.csv"), condition="size_scale", levels=SIZE_LEVELS,
                     hidden={"interaction.particle_particle.rolling_friction": (ROLLING_AT_SIZE_1 - slope, slope)}),
        "control": dict(out_csv=os.path.join(out, "control.csv"), condition=None, levels=[None],
                        replicates=CONTROL_REPEATS, extra={"sample_batch": "random_number", "operator": "random_label"}),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "data"))
    ap.add_argument("--only", choices=["moisture", "size", "control"], default=None)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    study = calibration.load_study(STUDY)
    from yadeext.executor import Executor
    with Executor(os.path.join(a.out, "runs"), label="synthetic") as ex:
        for name, kw in datasets(a.out).items():
            if a.only and name != a.only:
                continue
            kw = dict(kw)
            kw.setdefault("replicates", REPLICATES)
            synthetic.make_dataset(study, truth={"friction": TRUE_FRICTION}, uncertainty=UNCERTAINTY_DEG,
                                   executor=ex, **kw)
            print("wrote", kw["out_csv"])


if __name__ == "__main__":
    main()
