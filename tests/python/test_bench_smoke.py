"""Smoke test of the stepping benchmark: `bench/engine --quick` runs and ends with its JSON line.

No timing assertions: the numbers depend on the machine and its load. Takes ~15-45 s (the
first run also settles the small packing into bench/.cache/; a loaded machine slows the
2-thread runs a lot). Uses YADE when it is installed, else --no-yade.
"""

import json
import os
import subprocess

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
ENGINE = os.path.join(ROOT, "bench", "engine")
HAVE_YADE = os.path.isdir("/usr/lib/x86_64-linux-gnu/yade-double/py/yade")

KEYS = ("native_psps_1t", "yade_psps_1t", "ratio_1t", "native_psps_2t", "yade_psps_2t", "ratio_2t", "scaling")


def test_bench_engine_quick():
    cmd = [ENGINE, "--quick"] + ([] if HAVE_YADE else ["--no-yade"])
    p = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=900)
    assert p.returncode == 0, f"bench/engine --quick failed (rc {p.returncode}):\n{p.stderr[-3000:]}"
    lines = [ln for ln in p.stdout.splitlines() if ln.strip()]
    assert len(lines) > 1, "expected progress lines before the JSON line"
    result = json.loads(lines[-1])
    assert isinstance(result, dict)
    for k in KEYS:
        assert k in result, f"missing key {k}"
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
    p = subprocess.run([ENGINE, "--quick", "--no-yade", "--threads", "1", "--scaling", "none"], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    result = json.loads(p.stdout.strip().splitlines()[-1])
    assert result["yade_psps_1t"] is None and result["ratio_1t"] is None and result["native_psps_1t"] > 0
