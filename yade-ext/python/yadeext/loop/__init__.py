"""Closing the loop (``yadeext loop <study.toml> --data <measurements.csv> --out DIR``).

    1. calibrate the study's declared model against the data (yadeext.calibration);
    2. residual of every measurement: against the best simulated set (RMSE, max error) and, for the
       dependence tests, against the surrogates' latent mean there (the packing scatter removed);
    3. test the residuals' dependence on every condition column and on the test type with
       permutation tests that catch linear, monotone, non-monotone and any other dependence
       (dependence), Bonferroni over the columns, a held-out gain against overfitting; when
       nothing is flagged but the misfit is several times the rows' scatter, say so and try the
       test-independent effects;
    4. candidates by what the data can support (catalog, effects): every catalog effect in every form
       the flagged column's kind allows (numeric: linear, saturating, hinge, per level; categorical:
       per level; the test type: one value on every test), a name match only ordering them;
    5. screening (screening): a few runs per effect at the declared best set, every form fitted
       to the residual pattern on the surrogates, ranked by BIC; the best ``max_candidates`` are
       re-calibrated in full;
    6. acceptance on the held-out error (leave-one-row-out on the surrogates) by a stated margin and
       on BIC (a cost for parameters), ties to the simpler model; forward selection: after an effect
       is added the dependence tests run again and a second flagged condition may add a second;
    7. loop.json and report.md with the evidence and the plots.

Held-out errors are leave-one-out on the surrogates: each measurement is left out, the parameters
refitted to the others on the final surrogates, and the left-out one predicted.  They measure how
well the calibrated model predicts a measurement it was not fitted to; they are not new runs.

Modules: catalog (the physics a bulk-solids engineer would try, its forms and ranges), effects (the
candidates of a flagged column, ranges from the study's materials, LoopError), dependence (the
residual tests, false-flag measurement), screening (the cheap ranking), report (plots, report.md),
driver (run_loop, settings, held-out errors, acceptance), synthetic (synthetic data with a hidden
effect).

May import: yadeext.calibration and everything calibration may import. Nothing from equipment.
"""
from yadeext.loop.dependence import dependence_tests, false_flag_rate
from yadeext.loop.driver import LOOP_DEFAULTS, RESERVED_COLUMNS, heldout_errors, loop_settings, run_loop
from yadeext.loop.effects import EFFECT_CATALOG, LoopError, candidate_effects
from yadeext.loop.report import report_md

__all__ = ["EFFECT_CATALOG", "LOOP_DEFAULTS", "RESERVED_COLUMNS", "dependence_tests", "false_flag_rate",
           "candidate_effects", "heldout_errors", "loop_settings", "run_loop", "report_md", "LoopError"]
