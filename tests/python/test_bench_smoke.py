"""Smoke test of the stepping benchmark: `bench/engine --quick` runs and ends with its JSON line.

No timing assertions: the numbers depend on the machine and its load. Takes ~15-45 s (the
first run also settles the small packing into bench/.cache/; a loaded machine slows the
2-thread runs a lot). Uses YADE when it is installed, else --no-yade.
"""

import os

from bench_json import run_bench

HAVE_YADE = os.path.isdir("/usr/lib/x86_64-linux-gnu/yade-double/py/yade")

KEYS = ("native_psps_1t", "yade_psps_1t", "ratio_1t", "native_psps_2t", "yade_psps_2t", "ratio_2t", "scaling")


def test_bench_engine_quick():
    result = run_bench("engine", *(["--quick"] + ([] if HAVE_YADE else ["--no-yade"])), keys=KEYS)
    for k in ("native_psps_1t", "native_psps_2t"):
        assert isinstance(result[k], float) and result[k] > 0
    for k in ("yade_psps_1t", "yade_psps_2t", "ratio_1t", "ratio_2t"):
        if HAVE_YADE:
            assert isinstance(result[k], float) and result[k] > 0, k
        else:
            assert result[k] is None
    scaling = result["scaling"]
    assert isinstance(scaling, dict) and scaling
    for n, ns in scaling.items():
        assert int(n) > 0 and isinstance(ns, float) and ns > 0
    if HAVE_YADE:
        c = result["contacts"]
        # same packing, same box in both engines: sphere-sphere contact counts close
        assert abs(c["sphere_sphere_rel_diff"]) < 0.1


def test_bench_engine_no_yade_flag():
    result = run_bench("engine", "--quick", "--no-yade", "--threads", "1", "--scaling", "none")
    assert result["yade_psps_1t"] is None and result["ratio_1t"] is None and result["native_psps_1t"] > 0
