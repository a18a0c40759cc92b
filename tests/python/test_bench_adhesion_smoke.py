"""Smoke test of the adhesion benchmark: `bench/adhesion --quick` runs and ends with its JSON line.

No timing assertions: the numbers depend on the machine and its load. Takes a few seconds (600-sphere
packing from bench/.cache/, settled there first if missing).
"""

import json
import os
import subprocess

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
ADHESION = os.path.join(ROOT, "bench", "adhesion")

KEYS = ("jkr_cost_ratio", "adhesive_distance_cost_ratio", "plain_psps", "jkr_psps", "adhesive_distance_psps",
        "neighbour_pairs", "interacting_pairs", "touching_contacts", "pairs", "work_of_adhesion", "load")
CASES = ("plain", "jkr", "distance")


def test_bench_adhesion_quick():
    p = subprocess.run([ADHESION, "--quick"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                       timeout=900)
    assert p.returncode == 0, f"bench/adhesion --quick failed (rc {p.returncode}):\n{p.stderr[-3000:]}"
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) > 1, "expected progress lines before the JSON line"
    result = json.loads(lines[-1])
    assert isinstance(result, dict)
    for k in KEYS:
        assert k in result, f"missing key {k}"
    for k in ("jkr_cost_ratio", "adhesive_distance_cost_ratio", "plain_psps", "jkr_psps", "adhesive_distance_psps"):
        assert isinstance(result[k], float) and result[k] > 0, k
    for c in CASES:
        assert isinstance(result["neighbour_pairs"][c], int) and result["neighbour_pairs"][c] > 0
        assert isinstance(result["interacting_pairs"][c], int) and result["interacting_pairs"][c] > 0
    # not timing: the 10 mm adhesive distance makes many more pairs interact than touch
    assert result["interacting_pairs"]["distance"] > result["interacting_pairs"]["plain"]
    assert result["neighbour_pairs"]["distance"] > result["neighbour_pairs"]["plain"]
