"""Reading triangle meshes (STL) for walls. Uses meshio (Debian python3-meshio); vertices that STL
stores once per triangle are welded so that edges and vertices are shared (needed for contact
de-duplication on shared features)."""
import os

import numpy as np


def weld_vertices(points, triangles, tolerance):
    """Merge vertices closer than `tolerance` (grid snapping) and drop triangles that collapse."""
    pts = np.asarray(points, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    if tolerance <= 0:
        raise ValueError("weld tolerance must be > 0")
    keys = np.round(pts / tolerance).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    new_pts = pts[first]
    new_tri = inverse[tri]
    ok = (new_tri[:, 0] != new_tri[:, 1]) & (new_tri[:, 1] != new_tri[:, 2]) & (new_tri[:, 0] != new_tri[:, 2])
    return new_pts, new_tri[ok], int((~ok).sum())


def read_stl(path, scale=1.0, weld_tolerance=None):
    """Return (vertices (V,3) in m, triangles (T,3)) of an STL file; raises ValueError naming the file."""
    if not os.path.isfile(path):
        raise ValueError(f"{path}: STL file not found")
    if not (float(scale) > 0):
        raise ValueError(f"{path}: scale must be > 0, got {scale!r}")
    import meshio
    try:
        m = meshio.read(path, file_format="stl")
    except Exception as exc:  # meshio raises assorted errors on broken files
        raise ValueError(f"{path}: cannot read as STL ({exc})") from exc
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if not tris or len(m.points) == 0:
        raise ValueError(f"{path}: STL holds no triangles")
    pts = np.asarray(m.points, dtype=float) * float(scale)
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{path}: non-finite vertex coordinates")
    tri = np.concatenate(tris).astype(np.int64)
    extent = float(np.ptp(pts, axis=0).max())
    tol = weld_tolerance if weld_tolerance is not None else max(extent * 1e-9, 1e-12)
    pts, tri, collapsed = weld_vertices(pts, tri, tol)
    area2 = np.linalg.norm(np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]]), axis=1)
    degenerate = np.nonzero(area2 <= (tol * tol))[0]
    if collapsed or degenerate.size:
        raise ValueError(f"{path}: {collapsed + degenerate.size} degenerate (zero-area) triangle(s), "
                         f"e.g. triangle {int(degenerate[0]) if degenerate.size else 'collapsed on welding'}")
    return pts, tri
