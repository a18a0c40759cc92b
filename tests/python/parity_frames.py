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
