#!/usr/bin/env bash
# Set up (if needed), build, and run the main job on the built-in default study: the cylinder-lift
# (static angle of repose) test of friable hematite on the native engine. Outputs in out/ (or $1):
# result.json, VTK series (spheres.pvd, walls.pvd), heap_profile.png.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash tools/setup.sh
exec .venv/bin/yadeext run studies/repose/cylinder_lift_hematite_friable.toml \
  --out "${1:-out/cylinder_lift_hematite_friable}"
