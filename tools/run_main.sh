#!/usr/bin/env bash
# Set up (if needed), build, and run the main job on the built-in default study.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash tools/setup.sh
exec .venv/bin/python -m yadeext.demo --out "${1:-out/demo}"
