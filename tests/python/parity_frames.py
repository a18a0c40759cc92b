"""Helpers shared by the YADE parity tests: contact-force histories from run_yade/run_native frames."""
import numpy as np


def body_force(frame, sphere, comp):
    """Summed contact force (normal_force or shear_force) acting on `sphere` in a frame."""
    f = np.zeros(3)
    for c in frame["contacts"]:
        if c["body2"] == {"sphere": sphere}:
            f += c[comp]
        elif c["body1"] == {"sphere": sphere}:
            f -= c[comp]
    return f


def history(res, sphere, comp):
    return np.array([body_force(fr, sphere, comp) for fr in res["frames"]])


def contact_frames(res):
    return [k for k, fr in enumerate(res["frames"]) if fr["contacts"]]


def rms_error(y, o, sphere, comp, window):
    """RMS of |F_y - F_o| over frames window[0]..window[1], normalised by peak |F_y|."""
    a, b = window
    Fy = history(y, sphere, comp)[a:b + 1]
    Fo = history(o, sphere, comp)[a:b + 1]
    peak = np.linalg.norm(Fy, axis=1).max()
    if peak == 0.0:
        return 0.0 if not np.any(Fo) else float("inf"), 0.0
    return float(np.sqrt(np.mean(np.sum((Fy - Fo) ** 2, axis=1))) / peak), float(peak)


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def cached_run_yade(cache, desc, key, timeout):
    """yade_runner.run_yade once per key of `cache` (one dict per test module). YADE is installed by
    the README's set-up, so a YADE that is missing or does not import fails the test (require_yade)."""
    from yadeext import yade_runner
    require_yade()
    if key not in cache:
        cache[key] = yade_runner.run_yade(desc, threads=1, timeout=timeout)
    return cache[key]


def require_yade():
    """Fail (never skip) when YADE's Python module or interpreter is missing: tools/setup.sh installs
    them (Debian yade, python3-yade), so a missing YADE is a broken set-up, not an optional extra."""
    import os
    import shutil
    import pytest
    from yadeext import yade_runner
    init = os.path.join(yade_runner.YADE_PYPATH, "yade", "__init__.py")
    if not os.path.isfile(init):
        pytest.fail("YADE not installed: %s missing (run tools/setup.sh, which installs Debian's yade and "
                    "python3-yade)" % init, pytrace=False)
    if not (os.path.isfile(yade_runner.YADE_PYTHON) or shutil.which(yade_runner.YADE_PYTHON)):
        pytest.fail("YADE's interpreter %r not found (run tools/setup.sh)" % yade_runner.YADE_PYTHON,
                    pytrace=False)


def needs_yade(test):
    """Decorator: the test fails (never skips) when YADE is missing (require_yade)."""
    import functools

    @functools.wraps(test)
    def wrapped(*args, **kwargs):
        require_yade()
        return test(*args, **kwargs)
    return wrapped
