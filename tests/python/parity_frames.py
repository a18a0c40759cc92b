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
    """yade_runner.run_yade once per key of `cache` (one dict per test module); skip (not fail) if
    YADE is installed but does not import."""
    import pytest
    from yadeext import yade_runner
    if key not in cache:
        try:
            cache[key] = yade_runner.run_yade(desc, threads=1, timeout=timeout)
        except RuntimeError as e:
            if "ModuleNotFoundError" in str(e) or "ImportError" in str(e):
                pytest.skip("YADE is installed but does not import: %s" % str(e)[-300:])
            raise
    return cache[key]
