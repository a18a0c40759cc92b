"""A simulation's bits do not depend on the machine's libm (the committed data depend on the bits).

glibc chooses its sin, cos, exp, log, pow ... by CPU when it loads (FMA, AVX2 or SSE2 code), NumPy
calls them or its own SIMD versions, BLAS picks kernels by CPU, and their last bits differ. A heap is
chaotic, so one such bit in a vertex, a radius or a damping factor moved the committed repose angles
by 2-5 deg between machines (docs/performance.md, "Portable bits"). Everything that feeds a simulation
now uses correctly rounded functions (yadeext.core.crmath, MPFR) and products instead of powers.

The check: tests/python/libm_flip/flip_libm.c, preloaded, flips the last bit of every libm result in
the process -- a libm rounding differently everywhere at once. Run under it, a scene must give the same
bits as without it, and the committed rows must come out as committed. What it cannot reach: NumPy's
AVX-512 code paths, which bypass libm (this machine has no AVX-512); the scene code avoids NumPy's
transcendental functions by rule, not only where this test sees them.
"""
import csv
import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
CHILD = os.path.join(HERE, "portable_bits_child.py")


@pytest.fixture(scope="module")
def flip_lib(tmp_path_factory):
    # gcc comes with build-essential (tools/setup.sh): a missing compiler fails the test
    out = str(tmp_path_factory.mktemp("libm_flip") / "flip_libm.so")
    subprocess.run(["gcc", "-O2", "-fno-builtin", "-shared", "-fPIC", "-o", out,
                    os.path.join(HERE, "libm_flip", "flip_libm.c"), "-ldl"], check=True)
    return out


def _child(what, flip_lib=None, tmp_path=None):
    env = dict(os.environ)
    report = None
    if flip_lib:
        report = str(tmp_path / ("flipped_%s.txt" % what))
        env["LD_PRELOAD"] = flip_lib
        env["FLIP_LIBM_REPORT"] = report
    p = subprocess.run([sys.executable, CHILD, what], env=env, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr[-3000:]
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    flipped = None
    if report:
        flipped = sum(int(x) for x in open(report).read().split())
    return json.loads(line[len("RESULT "):]), flipped


def test_moving_walls_scene_is_the_same_with_libm_flipped(flip_lib, tmp_path):
    plain, _ = _child("walls")
    flipped, n = _child("walls", flip_lib, tmp_path)
    assert n > 0, "the flip library was not active"
    assert flipped["sha256"] == plain["sha256"]


def test_committed_moisture_row_reproduces_with_libm_flipped(flip_lib, tmp_path):
    got, n = _child("moisture", flip_lib, tmp_path)
    assert n > 0, "the flip library was not active"
    with open(os.path.join(ROOT, "studies", "loop_synthetic", "data", "moisture.csv")) as f:
        row = next(csv.DictReader(f))
    assert got["id"] == row["id"]
    assert got["value"] == pytest.approx(float(row["value"]), rel=1e-9, abs=1e-9)


def test_committed_drained_row_reproduces_with_libm_flipped(flip_lib, tmp_path):
    got, n = _child("two_test", flip_lib, tmp_path)
    assert n > 0, "the flip library was not active"
    truth = json.load(open(os.path.join(ROOT, "studies", "loop_discovery", "data", "two_test.csv.truth.json")))
    assert got["status"] == "ok"
    assert got["value"] == truth["rows"][0]["packings"][0]


# The modules whose code builds scenes or measures their results. Scanned for the constructs that round
# by CPU: NumPy's and math's transcendental functions, ** (pow), @ and np.linalg.norm without an axis
# (BLAS). A line that is not part of a scene (a likelihood, a report) says so with "# not in a scene".
SCENE_MODULES = [
    "yade-ext/python/yadeext/lab/packing.py", "yade-ext/python/yadeext/lab/psd.py",
    "yade-ext/python/yadeext/lab/repose.py", "yade-ext/python/yadeext/lab/angle.py",
    "yade-ext/python/yadeext/lab/materials.py", "yade-ext/python/yadeext/lab/measurements.py",
    "yade-ext/python/yadeext/lab/rigs/*.py",
    "yade-ext/python/yadeext/lab/blend.py", "yade-ext/python/yadeext/lab/repose_pairs.py",
    "yade-ext/python/yadeext/core/scene.py", "yade-ext/python/yadeext/core/timestep.py",
    "yade-ext/python/yadeext/core/native_runner.py", "yade-ext/python/yadeext/core/geometry_primitives.py",
    "yade-ext/python/yadeext/core/mesh_io.py",
    "yade-ext/python/yadeext/calibration/model.py", "yade-ext/python/yadeext/calibration/forms.py",
    "yade-ext/python/yadeext/loop/effects.py",
    "yade-ext/python/yadeext/equipment/transfer_chute.py", "yade-ext/python/yadeext/equipment/hopper.py",
    "yade-ext/python/yadeext/equipment/roller_screen.py", "yade-ext/python/yadeext/equipment/shared.py",
    "yade-ext/python/yadeext/equipment/flow.py", "yade-ext/python/yadeext/equipment/scene_setup.py",
    "yade-ext/python/yadeext/description/scene_description.py",
    "studies/loop_synthetic/make_data.py", "studies/loop_discovery/make_data.py",
]
_NP = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "arcsinh",
       "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "power",
       "float_power", "hypot", "cbrt", "radians", "deg2rad", "degrees", "rad2deg", "dot", "inner", "matmul"}
_MATH = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh",
         "atanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "pow", "hypot", "erf", "erfc",
         "cbrt", "dist"}


def _cpu_rounded(path):
    import ast
    src = open(path).read()
    lines = src.splitlines()
    found = []
    for n in ast.walk(ast.parse(src)):
        what = None
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name):
            if (n.value.id == "np" and n.attr in _NP) or (n.value.id == "math" and n.attr in _MATH):
                what = "%s.%s" % (n.value.id, n.attr)
        elif isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "norm" \
                and not any(k.arg == "axis" for k in n.keywords):
            what = "np.linalg.norm without axis"
        elif isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow) and not (
                isinstance(n.left, ast.Constant) and isinstance(n.right, ast.Constant)
                and isinstance(n.left.value, int) and isinstance(n.right.value, int)):
            what = "**"
        elif isinstance(n, ast.BinOp) and isinstance(n.op, ast.MatMult):
            what = "@"
        if what and "# not in a scene" not in lines[n.lineno - 1]:
            found.append("%s:%d %s" % (os.path.relpath(path, ROOT), n.lineno, what))
    return found


def test_scene_code_calls_nothing_that_rounds_by_cpu():
    import glob
    paths = sorted(p for pattern in SCENE_MODULES for p in glob.glob(os.path.join(ROOT, pattern)))
    assert len(paths) >= len(SCENE_MODULES)
    found = [f for p in paths for f in _cpu_rounded(p)]
    assert not found, ("use yadeext.core.crmath and products (docs/architecture.md, 'Portable bits'), or "
                       "mark a line that builds no scene with '# not in a scene':\n" + "\n".join(found))
