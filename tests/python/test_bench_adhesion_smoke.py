"""Smoke test of the adhesion benchmark: `bench/adhesion --quick` runs and ends with its JSON line.

No timing assertions: the numbers depend on the machine and its load. Takes a few seconds (600-sphere
packing from bench/.cache/, settled there first if missing).
"""

from bench_json import run_bench


KEYS = ("jkr_cost_ratio", "adhesive_distance_cost_ratio", "plain_psps", "jkr_psps", "adhesive_distance_psps",
        "neighbour_pairs", "interacting_pairs", "touching_contacts", "pairs", "work_of_adhesion", "load")
CASES = ("plain", "jkr", "distance")


def test_bench_adhesion_quick():
    result = run_bench("adhesion", "--quick", keys=KEYS)
    for k in ("jkr_cost_ratio", "adhesive_distance_cost_ratio", "plain_psps", "jkr_psps", "adhesive_distance_psps"):
        assert isinstance(result[k], float) and result[k] > 0, k
    for c in CASES:
        assert isinstance(result["neighbour_pairs"][c], int) and result["neighbour_pairs"][c] > 0
        assert isinstance(result["interacting_pairs"][c], int) and result["interacting_pairs"][c] > 0
    # not timing: the 10 mm adhesive distance makes many more pairs interact than touch
    assert result["interacting_pairs"]["distance"] > result["interacting_pairs"]["plain"]
    assert result["neighbour_pairs"]["distance"] > result["neighbour_pairs"]["plain"]
