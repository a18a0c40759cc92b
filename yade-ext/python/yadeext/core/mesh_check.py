"""Checks of user wall meshes (usually STL) before they go into a scene: degenerate and duplicate
faces, non-manifold edges and vertices, inconsistent orientation, boundary loops (holes), the
orientation of closed meshes and self-intersections. The geometry and topology are computed by the
CGAL-based native module ``_meshcheck`` (yade-ext/src/mesh_check.cpp); this module decides what is
an error and raises :class:`MeshError` naming the mesh (file), the problem and the first offending
faces with their vertex coordinates. Nothing is repaired. See docs/meshes.md.
"""
import importlib.util
import os

import numpy as np

__all__ = ["MeshError", "check_mesh", "check_stl", "native"]

#: a triangle is degenerate when its area is <= DEGENERATE_AREA_TOLERANCE * (bounding-box diagonal)^2
DEGENERATE_AREA_TOLERANCE = 1e-12

_ORIENTATIONS = (None, "outward", "inward")


class MeshError(ValueError):
    """A mesh failed its check. ``name`` is the mesh (file), ``problems`` one line per problem,
    ``report`` the full report dict of :func:`check_mesh`."""

    def __init__(self, message, name=None, problems=(), report=None):
        super().__init__(message)
        self.name = name
        self.problems = list(problems)
        self.report = report


_native = None


def native():
    """The compiled ``_meshcheck`` module. ``YADEEXT_MESHCHECK_MODULE_DIR``, if set, names a folder
    holding a ``_meshcheck.so`` built elsewhere (a dev build with ``-DYADEEXT_MODULE_DIR=...``);
    otherwise the one next to this file is used. Raises ImportError saying how to build it."""
    global _native
    if _native is not None:
        return _native
    where = os.environ.get("YADEEXT_MESHCHECK_MODULE_DIR")
    try:
        if where:
            path = os.path.join(where, "_meshcheck.so")
            if not os.path.isfile(path):
                raise ImportError(f"YADEEXT_MESHCHECK_MODULE_DIR={where}: no _meshcheck.so there")
            spec = importlib.util.spec_from_file_location("yadeext._meshcheck", path)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
        else:
            from yadeext import _meshcheck as mod
    except ImportError as exc:
        raise ImportError("yadeext._meshcheck is not built: it needs CGAL (Debian libcgal-dev, installed by "
                          "tools/setup.sh) and is built with `cmake --build build --target _meshcheck` "
                          f"({exc})") from exc
    _native = mod
    return mod


def _xyz(p):
    return "(" + ", ".join(f"{float(c):.6g}" for c in p) + ")"


def _corners(coords):
    return ", ".join(_xyz(p) for p in coords)


def _more(count, listed):
    return f" (and {count - listed} more)" if count > listed else ""


def _plural(n, word):
    return f"{n} {word}" + ("" if n == 1 else "s")


def _loops_text(rep):
    out = []
    for k, lp in enumerate(rep["loops"]):
        faces = ", ".join(str(f) for f in lp["faces"])
        out.append(f"loop {k + 1}: {_plural(lp['edges'], 'edge')}, length {lp['length']:.6g}, along faces {faces}, "
                   f"through {_corners(lp['coords'])}")
    return "; ".join(out) + _more(rep["boundary_loops"], len(rep["loops"]))


def check_mesh(vertices, triangles, *, name="<mesh>", expect_closed=None, expected_boundary_loops=None,
               expected_orientation=None, allow_inconsistent_orientation=False, allow_self_intersections=False,
               area_tolerance=DEGENERATE_AREA_TOLERANCE, max_listed=5, context=None):
    """Check a triangle mesh (vertices (N,3), triangles (T,3) vertex indices); return the report dict or
    raise MeshError listing every problem found.

    Always errors: degenerate faces (a repeated vertex index, collinear corners, or area <=
    ``area_tolerance`` x bounding-box diagonal^2), duplicate faces (same vertex set, either
    orientation), non-manifold edges (shared by more than two faces), a mesh where no two faces share
    an edge (unwelded vertices). By default also errors: inconsistent orientation
    (``allow_inconsistent_orientation=True`` to accept) and self-intersections
    (``allow_self_intersections=True`` skips that test, which is the slowest one).
    Stated expectations: ``expect_closed=True``: no boundary loop (hole) and no non-manifold vertex;
    ``expect_closed=False``: at least one boundary loop; ``expected_boundary_loops=k``: exactly k border
    cycles (a tube has 2, an open box 1); ``expected_orientation="outward"``/``"inward"``: the normals of
    a closed mesh point out of / into the volume it bounds (geometry_primitives' boxes are "inward").
    ``name`` names the mesh in messages, ``context`` adds a note to the header (check_stl: the welding).
    """
    if expect_closed not in (None, True, False):
        raise ValueError(f"check_mesh: expect_closed must be None, True or False, got {expect_closed!r}")
    if expected_boundary_loops is not None:
        if isinstance(expected_boundary_loops, bool) or not isinstance(expected_boundary_loops, (int, np.integer)) \
                or expected_boundary_loops < 0:
            raise ValueError("check_mesh: expected_boundary_loops must be an integer >= 0, "
                             f"got {expected_boundary_loops!r}")
        expected_boundary_loops = int(expected_boundary_loops)
        if expect_closed is True and expected_boundary_loops != 0:
            raise ValueError("check_mesh: expect_closed=True contradicts "
                             f"expected_boundary_loops={expected_boundary_loops}")
        if expect_closed is False and expected_boundary_loops == 0:
            raise ValueError("check_mesh: expect_closed=False contradicts expected_boundary_loops=0")
    if expected_orientation not in _ORIENTATIONS:
        raise ValueError(f"check_mesh: expected_orientation must be one of {_ORIENTATIONS}, "
                         f"got {expected_orientation!r}")
    if not (float(area_tolerance) >= 0):
        raise ValueError(f"check_mesh: area_tolerance must be >= 0, got {area_tolerance!r}")
    if int(max_listed) < 1:
        raise ValueError(f"check_mesh: max_listed must be >= 1, got {max_listed!r}")

    header = f"{name}: " if context is None else f"{name} ({context}): "
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3:
        raise MeshError(f"{header}vertices must have shape (N, 3), got {v.shape}", name)
    if t.ndim != 2 or t.shape[1] != 3:
        raise MeshError(f"{header}triangles must have shape (T, 3), got {t.shape}", name)
    if t.shape[0] == 0:
        raise MeshError(f"{header}the mesh has no triangles", name)
    if not np.issubdtype(t.dtype, np.integer):
        raise MeshError(f"{header}triangles must hold integer vertex indices, got dtype {t.dtype}", name)
    bad = np.nonzero(~np.all(np.isfinite(v), axis=1))[0]
    if bad.size:
        raise MeshError(f"{header}vertex {int(bad[0])} has a non-finite coordinate {_xyz(v[bad[0]])}", name)
    out = np.nonzero(np.any((t < 0) | (t >= len(v)), axis=1))[0]
    if out.size:
        f = int(out[0])
        raise MeshError(f"{header}face {f} refers to vertex indices {tuple(int(i) for i in t[f])}, "
                        f"but there are {len(v)} vertices (0..{len(v) - 1})", name)

    rep = dict(native().check(np.ascontiguousarray(v), np.ascontiguousarray(t, dtype=np.int64),
                              float(area_tolerance), not allow_self_intersections, int(max_listed)))
    rep["name"] = name
    problems = []

    n = rep["degenerate_faces"]
    if n:
        items = "; ".join(f"face {d['face']}: {d['reason']} (area {d['area']:.3g}), vertices {d['vertices']} "
                          f"at {_corners(d['coords'])}" for d in rep["degenerate"])
        problems.append(f"{_plural(n, 'degenerate face')} (threshold: area <= {rep['min_area']:.3g}, i.e. "
                        f"{area_tolerance:g} x bounding-box diagonal^2): {items}{_more(n, len(rep['degenerate']))}")
    n = rep["duplicate_faces"]
    if n:
        items = "; ".join(f"face {d['face']} repeats face {d['duplicate_of']} "
                          f"({'same' if d['same_orientation'] else 'opposite'} orientation), vertices {d['vertices']} "
                          f"at {_corners(d['coords'])}" for d in rep["duplicates"])
        problems.append(f"{_plural(n, 'duplicate face')}: {items}{_more(n, len(rep['duplicates']))}")
    n = rep["non_manifold_edges"]
    if n:
        items = "; ".join(f"edge {d['edge']} from {_xyz(d['coords'][0])} to {_xyz(d['coords'][1])} shared by "
                          f"faces {', '.join(str(f) for f in d['faces'])}" for d in rep["non_manifold"])
        problems.append(f"{_plural(n, 'non-manifold edge')} (shared by more than two faces): "
                        f"{items}{_more(n, len(rep['non_manifold']))}")
    n = rep["non_manifold_vertices"]
    if n and expect_closed is True and not rep["non_manifold_edges"]:  # the ends of such an edge are too
        items = "; ".join(f"vertex {d['vertex']} at {_xyz(d['coords'])} ({d['fans']} separate fans of faces)"
                          for d in rep["non_manifold_vertex_list"])
        problems.append(f"{n} non-manifold {'vertex' if n == 1 else 'vertices'} "
                        "(a closed surface must be a manifold): "
                        f"{items}{_more(n, len(rep['non_manifold_vertex_list']))}")
    n = rep["inconsistent_edges"]
    if n and not allow_inconsistent_orientation:
        pairs = "; ".join(f"faces {d['faces'][0]} and {d['faces'][1]} both run from vertex {d['edge'][0]} "
                          f"{_xyz(d['coords'][0])} to vertex {d['edge'][1]} {_xyz(d['coords'][1])}"
                          for d in rep["inconsistent"])
        flipped = ", ".join(f"{d['face']} at {_corners(d['coords'])}" for d in rep["flipped"])
        problems.append(f"inconsistent orientation: {_plural(n, 'edge')} traversed in the same direction by both "
                        f"neighbouring faces ({pairs}{_more(n, len(rep['inconsistent']))}); "
                        f"{_plural(rep['flipped_faces'], 'flipped face')} (against the majority of its connected "
                        "part): "
                        f"{flipped}{_more(rep['flipped_faces'], len(rep['flipped']))}")

    kept = rep["n_faces"] - rep["degenerate_faces"] - rep["duplicate_faces"]
    loops = rep["boundary_loops"]
    unwelded = kept > 1 and rep["border_edges"] == 3 * kept
    if unwelded and expected_boundary_loops != loops:
        problems.append(f"no two faces share an edge (all {rep['border_edges']} edges are borders): the vertices "
                        "look unwelded (STL stores the corners of every facet separately); weld them first "
                        "(check_stl does, see its weld_tolerance)")
    elif loops is not None:
        hint = " (unwelded vertices also leave borders: see check_stl's weld_tolerance)"
        if expect_closed is True and loops > 0:
            problems.append(f"the mesh should be closed but has {_plural(loops, 'boundary loop')} (holes): "
                            f"{_loops_text(rep)}{hint}")
        elif expected_boundary_loops is not None and loops != expected_boundary_loops:
            found = _loops_text(rep) if loops else "the mesh is closed"
            problems.append(f"expected {_plural(expected_boundary_loops, 'boundary loop')}, found {loops}: "
                            f"{found}{hint if loops > expected_boundary_loops else ''}")
        elif expect_closed is False and loops == 0:
            problems.append("expected an open mesh (expect_closed=False), but it is closed (no boundary loop)")

    if expected_orientation is not None:
        if rep["orientation"] is not None and rep["orientation"] != expected_orientation:
            wrong = [d for d in rep["volumes"] if d["outward"] != (expected_orientation == "outward")]
            items = "; ".join(f"the part of {d['faces']} faces that includes face {d['lowest_face']} "
                              f"(signed volume {d['signed_volume']:.6g})" for d in wrong[:max_listed])
            where = {"outward": "out of", "inward": "into"}[expected_orientation]
            problems.append(f"expected the normals to point {where} the enclosed volume "
                            f"(expected_orientation={expected_orientation!r}), but the mesh is {rep['orientation']}: "
                            f"{items}")
        elif rep["orientation"] is None and not problems:
            why = (f"the mesh is not closed ({_plural(loops, 'boundary loop')})" if rep["closed"] is False else
                   "the mesh is not a consistently oriented closed manifold without self-intersections")
            problems.append(f"expected_orientation={expected_orientation!r} cannot be checked: {why}")

    n = rep["self_intersections"]
    if n and not allow_self_intersections:
        items = "; ".join(f"faces {d['faces'][0]} ({_corners(d['coords'][0])}) and {d['faces'][1]} "
                          f"({_corners(d['coords'][1])})" for d in rep["self_intersecting"])
        problems.append(f"{_plural(n, 'self-intersecting face pair')}: "
                        f"{items}{_more(n, len(rep['self_intersecting']))}")

    rep["problems"] = problems
    if problems:
        msg = (f"{header}mesh check failed ({_plural(len(problems), 'problem')}; {rep['n_faces']} faces, "
               f"{rep['n_vertices']} vertices):\n" + "\n".join("  - " + p for p in problems))
        raise MeshError(msg, name, problems, rep)
    return rep


def _stl_facets(path, scale):
    """Corner coordinates (T,3,3) of every STL facet, in file order, scaled (meshio reader)."""
    if not os.path.isfile(path):
        raise MeshError(f"{path}: STL file not found", path)
    if not (float(scale) > 0):
        raise ValueError(f"{path}: scale must be > 0, got {scale!r}")
    import meshio
    try:
        m = meshio.read(path, file_format="stl")
    except Exception as exc:  # meshio raises assorted errors on broken files
        raise MeshError(f"{path}: cannot read as STL ({exc})", path) from exc
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if not tris or len(m.points) == 0:
        raise MeshError(f"{path}: STL holds no triangles", path)
    corners = np.asarray(m.points, dtype=float)[np.concatenate(tris).astype(np.int64)] * float(scale)
    bad = np.nonzero(~np.all(np.isfinite(corners), axis=(1, 2)))[0]
    if bad.size:
        raise MeshError(f"{path}: facet {int(bad[0])} has non-finite vertex coordinates", path)
    return corners


def check_stl(path, scale=1.0, weld_tolerance=None, **kw):
    """Read an STL file and check it with :func:`check_mesh` (keyword arguments pass through).

    STL stores the three corners of every facet separately, so vertices are welded first: corners
    that snap to the same grid cell of size ``weld_tolerance`` (in m, after ``scale``) become one
    vertex, as in yadeext.mesh_io.read_stl (same rule and default: 1e-9 x the largest extent, at least
    1e-12 m; the welded vertices are those read_stl returns). ``weld_tolerance=0`` keeps every corner
    separate (then no two faces share an edge). Unlike read_stl every facet is kept, so face numbers
    in messages are facet numbers in the file (from 0), and a facet that collapses on welding is
    reported as degenerate. Returns the report, with ``weld_tolerance`` added."""
    path = os.fspath(path)
    corners = _stl_facets(path, scale)
    pts = corners.reshape(-1, 3)
    if weld_tolerance is None:
        tol = max(float(np.ptp(pts, axis=0).max()) * 1e-9, 1e-12)
    else:
        tol = float(weld_tolerance)
        if not (tol >= 0):
            raise ValueError(f"{path}: weld_tolerance must be >= 0, got {weld_tolerance!r}")
    if tol > 0:
        keys = np.round(pts / tol).astype(np.int64)
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        vertices, triangles = pts[first], inverse.reshape(-1, 3)
        context = f"{len(corners)} facets, corners welded within {tol:.3g} m"
    else:
        vertices, triangles = pts, np.arange(len(pts), dtype=np.int64).reshape(-1, 3)
        context = f"{len(corners)} facets, corners not welded"
    kw.setdefault("name", path)
    kw.setdefault("context", context)
    rep = check_mesh(vertices, triangles, **kw)
    rep["weld_tolerance"] = tol
    return rep
