"""Closing the loop (``yadeext loop <study.toml> --data <measurements.csv> --out DIR``).

    1. calibrate the study's declared model against the data (yadeext.calibration);
    2. residual of every measurement: against the best simulated set (RMSE, max error) and, for the
       dependence tests, against the surrogates' latent mean there (the packing scatter removed);
    3. test the residuals' dependence on every condition column -- the test type included --
       with a permutation test (exact for n! <= 50 000) and leave-one-out cross-validation of the
       explaining model against the mean (so a pattern that only overfits is not flagged);
    4. map each flagged condition to candidate effects from EFFECT_CATALOG (docs/loop.md):
       moisture -> capillary cohesion growing with moisture, particle size / scale -> rolling
       resistance changing with size, wall material -> wall friction per wall, lift speed -> damping, test type
       -> cohesion the declared model lacks (acts on every test, differently);
    5. add the best candidate as a parametrised effect (e.g. surface energy linear in moisture),
       re-calibrate, and keep it only if it lowers the simulated error;
    6. write loop.json (flagged_conditions, added_effect, rmse/max error before and after, held-out
       errors) and report.md with the evidence and the plots.

Held-out errors are leave-one-out on the surrogates: each measurement is left out, the parameters
refitted to the others on the final surrogates, and the left-out one predicted.  They measure how
well the calibrated model predicts a measurement it was not fitted to; they are not new runs.

Modules: effects (EFFECT_CATALOG, candidate effects), dependence (the residual tests), report
(plots, report.md), driver (run_loop, held-out errors), synthetic (synthetic data with a hidden
effect, the loop's test bed).

May import: yadeext.calibration and everything calibration may import. Nothing from equipment.
"""
from yadeext.loop.dependence import dependence_tests
from yadeext.loop.driver import LOOP_DEFAULTS, heldout_errors, loop_settings, run_loop
from yadeext.loop.effects import EFFECT_CATALOG, LoopError, candidate_effects
from yadeext.loop.report import report_md

__all__ = ["EFFECT_CATALOG", "LOOP_DEFAULTS", "dependence_tests", "candidate_effects", "heldout_errors",
           "loop_settings", "run_loop", "report_md", "LoopError"]
