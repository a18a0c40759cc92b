#!/usr/bin/env bash
# Set up (if needed), build, and run every default test: C++ (GoogleTest via ctest) and Python (pytest).
# Long validations are opt-in: YADEEXT_LONG=1 tools/run_tests.sh (see docs/validation.md).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash tools/setup.sh
echo "[tests] C++ unit tests"
ctest --test-dir build --output-on-failure --no-tests=error -j 2
echo "[tests] Python tests"
markers="not long"
[ "${YADEEXT_LONG:-0}" = "1" ] && markers=""
.venv/bin/python -m pytest -q -m "${markers}" tests/python "$@"
