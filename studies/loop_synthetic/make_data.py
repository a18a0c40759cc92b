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
REPLICATES = 2                       # rows per level
PACKINGS_PER_ROW = 2                 # a row is the mean of this many packings (a lab's repeated tests)
# size: its own material (friction 1.0). Default: the two ends of the size range, 4 rows x 3 packings
# each (full: 7 levels x 2 x 3). One packing scatters by +-3 deg on a 6 d_max heap, in the data and in
# the model's runs alike, so the trend must be large against it: with three levels (1, 1.5, 2) x 3 rows
# the RMSE fell 5.06 -> 2.88 deg (-43 %), the mid level adding scatter and little trend
SIZE_TRUE_FRICTION = 1.0
SIZE_REPLICATES = {"default": 4, "full": 2}
SIZE_PACKINGS_PER_ROW = 3
UNCERTAINTY_DEG = 1.0                # what the "lab" reports as its 1-sigma reading uncertainty

# moisture: capillary cohesion, force fraction 0 (dry) to 1.44 x weight (12 %), 1 mm adhesive distance
# (2.4 x weight at 12 % gave 62.6 and 35.6 deg from two packings: heaps that cohesive are irregular)
MOISTURE_LEVELS_PCT = {"default": [0.0, 4.0, 8.0, 12.0], "full": [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]}
MOISTURE_FRACTION_PER_PCT = 0.12
# size: rolling resistance 0.02 at the card's size to 1.0 at twice the size (model C). With friction 0.6
# the reduced heap's angle saturated above mu_r ~ 0.5 (0.05 -> 26.3 deg, 0.7 -> 37.2 deg: too small a
# trend for the model's packing scatter); with friction 1.0, 0.02 -> 25.8 deg and 1.0 -> 40.3 deg
SIZE_LEVELS = {"default": [1.0, 2.0], "full": [1.0, 1.1667, 1.3333, 1.5, 1.6667, 1.8333, 2.0]}
ROLLING_AT_SIZE_1, ROLLING_AT_SIZE_2 = 0.02, 1.0
# control: no hidden effect, repeats, two irrelevant columns
CONTROL_REPEATS = {"default": 8, "full": 14}


def datasets(out, size="default"):
    """The three datasets; size "default" (the default tests) or "full" (YADEEXT_LONG=1)."""
    slope = ROLLING_AT_SIZE_2 - ROLLING_AT_SIZE_1
    return {
        "moisture": dict(out_csv=os.path.join(out, "moisture.csv"), condition="moisture_pct",
                         levels=MOISTURE_LEVELS_PCT[size],
                         hidden={"interaction.particle_particle.adhesion.force_fraction": (0.0, MOISTURE_FRACTION_PER_PCT)},
                         hidden_fixed={"interaction.particle_particle.adhesion.model": "constant",
                                       "interaction.particle_particle.adhesion.adhesive_distance": 0.001}),
        "size": dict(out_csv=os.path.join(out, "size.csv"), condition="size_scale", levels=SIZE_LEVELS[size],
                     packings_per_row=SIZE_PACKINGS_PER_ROW, replicates=SIZE_REPLICATES[size],
                     truth={"friction": SIZE_TRUE_FRICTION},
                     hidden={"interaction.particle_particle.rolling_friction": (ROLLING_AT_SIZE_1 - slope, slope)}),
        "control": dict(out_csv=os.path.join(out, "control.csv"), condition=None, levels=[None],
                        replicates=CONTROL_REPEATS[size], extra={"sample_batch": "random_number", "operator": "random_label"}),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "data"))
    ap.add_argument("--only", choices=["moisture", "size", "control"], default=None)
    ap.add_argument("--size", choices=["default", "full"], default="default",
                    help="default: the committed files (moisture 4 levels x 2 rows, size 2 x 4, control 8 rows); "
                         "full: 7 levels x 2 rows, control 14 (the opt-in tests)")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    study = calibration.load_study(STUDY)
    from yadeext.calibration.executor import Executor
    with Executor(os.path.join(a.out, "runs"), label="synthetic") as ex:
        for name, kw in datasets(a.out, a.size).items():
            if a.only and name != a.only:
                continue
            kw = dict(kw)
            kw.setdefault("replicates", REPLICATES)
            kw.setdefault("packings_per_row", PACKINGS_PER_ROW)
            kw.setdefault("truth", {"friction": TRUE_FRICTION})
            synthetic.make_dataset(study, uncertainty=UNCERTAINTY_DEG,
                                   executor=ex, **kw)
            print("wrote", kw["out_csv"])


if __name__ == "__main__":
    main()
