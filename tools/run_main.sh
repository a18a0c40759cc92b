#!/usr/bin/env bash
# Set up (if needed), build, and run the main job on the built-in default study: calibrate friable
# hematite (particle friction and rolling resistance) to the seed's static (cylinder lift) and
# drained angles on yade-ext, with progress, ending with the table of parameters and errors.
#   bash tools/run_main.sh [--quick] [--out DIR] [--workers N] [--scheduler ADDR]
# Outputs (default out/calibration_hematite_friable[_quick]): report.md, calibration.json, runs.csv,
# evaluations.csv, plots, inputs/, the run cache runs/ (a re-run resumes from it).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash tools/setup.sh
exec .venv/bin/yadeext calibrate studies/calibration/hematite_friable/study.toml "$@"
