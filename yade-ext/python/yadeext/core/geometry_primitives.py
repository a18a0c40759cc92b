"""Simple parametric triangle meshes for walls (vertices shared between triangles)."""
import numpy as np


def open_box_mesh(lo, hi):
    """An open-top box (floor and four sides) from corner lo to corner hi: (vertices (8,3), triangles (10,3)).
    Triangles are wound so that their normals point into the box."""
    x0, y0, z0 = map(float, lo)
    x1, y1, z1 = map(float, hi)
    if not (x1 > x0 and y1 > y0 and z1 > z0):
        raise ValueError(f"open_box_mesh: hi {hi} must exceed lo {lo} in every coordinate")
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]])
    t = np.array([[0, 1, 2], [0, 2, 3],      # floor (normal +z)
                  [0, 4, 5], [0, 5, 1],      # y = y0 side (normal +y)
                  [1, 5, 6], [1, 6, 2],      # x = x1 side (normal -x)
                  [2, 6, 7], [2, 7, 3],      # y = y1 side (normal -y)
                  [3, 7, 4], [3, 4, 0]])     # x = x0 side (normal +x)
    return v, t


def closed_box_mesh(lo, hi):
    """A closed box: open_box_mesh plus a lid (normal -z)."""
    v, t = open_box_mesh(lo, hi)
    return v, np.vstack([t, [[4, 6, 5], [4, 7, 6]]])


def rectangle_mesh(center, u, w):
    """A rectangle center +- u +- w (u, w half-edge vectors) as two triangles, normal along u x w."""
    c, u, w = (np.asarray(a, dtype=float) for a in (center, u, w))
    v = np.array([c - u - w, c + u - w, c + u + w, c - u + w])
    return v, np.array([[0, 1, 2], [0, 2, 3]])
