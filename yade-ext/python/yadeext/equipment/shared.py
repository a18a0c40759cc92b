"""Helpers every equipment kind shares (moved here from transfer_chute.py when the roller screen needed
them): an axis-aligned rectangle wall and the headless matplotlib figure handling."""
import numpy as np

__all__ = ["axis_rectangle", "pyplot", "save_figure"]


def axis_rectangle(lo, hi, axis):
    """An axis-aligned rectangle (two triangles) in the plane axis = lo[axis] (= hi[axis])."""
    a, b = [k for k in range(3) if k != axis]
    c = np.array(lo, float)
    corners = []
    for ua, ub in ((0, 0), (1, 0), (1, 1), (0, 1)):
        p = c.copy()
        p[a] = lo[a] if ua == 0 else hi[a]
        p[b] = lo[b] if ub == 0 else hi[b]
        corners.append(p)
    return np.array(corners), np.array([[0, 1, 2], [0, 2, 3]])


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path):
    from yadeext.util import atomic_path
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=110)
    fig.clf()
