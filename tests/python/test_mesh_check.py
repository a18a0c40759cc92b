"""User mesh checks (yadeext.mesh_check, CGAL module _meshcheck): clean meshes pass with the right
boundary-loop counts; each defect raises MeshError naming the mesh (file), the problem and the face.
Meshes and STL files (ASCII and binary, written here byte by byte) are generated in the test."""
import re
import struct

import numpy as np
import pytest

from yadeext import mesh_check as mc
from yadeext.core.geometry_primitives import closed_box_mesh, open_box_mesh
from yadeext.core.mesh_io import read_stl

try:
    mc.native()
except ImportError as exc:  # the README set-up builds it (libcgal-dev): missing is a failure
    raise ImportError(f"_meshcheck not built ({exc}): run tools/setup.sh, which installs CGAL and builds it") \
        from exc

MeshError = mc.MeshError


def cube():
    """Unit closed cube, normals into the box (geometry_primitives' convention)."""
    v, t = closed_box_mesh((0, 0, 0), (1, 1, 1))
    return v.copy(), t.copy()


def tube(n=16, r=0.1, h=0.3):
    """Open cylinder tube (no caps), n segments, consistently oriented: 2n triangles, 2 rims."""
    a = 2 * np.pi * np.arange(n) / n
    ring = np.c_[r * np.cos(a), r * np.sin(a)]
    v = np.vstack([np.c_[ring, np.zeros(n)], np.c_[ring, np.full(n, h)]])
    t = []
    for i in range(n):
        j = (i + 1) % n
        t += [[i, j, n + j], [i, n + j, n + i]]
    return v, np.array(t)


def tetra(shift):
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) + shift
    return v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def write_ascii_stl(path, corners):
    with open(path, "w") as f:
        f.write("solid test\n")
        for tri in corners:
            f.write("  facet normal 0 0 0\n    outer loop\n")
            for p in tri:
                f.write(f"      vertex {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid test\n")


def write_binary_stl(path, corners):
    with open(path, "wb") as f:
        f.write(b"binary test".ljust(80, b" "))
        f.write(struct.pack("<I", len(corners)))
        for tri in corners:
            f.write(struct.pack("<12fH", 0, 0, 0, *np.asarray(tri, np.float32).ravel(), 0))


def facets(v, t):
    return np.asarray(v, float)[np.asarray(t)]


def raises(match, fn, *a, **kw):
    with pytest.raises(MeshError) as ei:
        fn(*a, **kw)
    msg = str(ei.value)
    assert re.search(match, msg, re.DOTALL), msg
    return ei.value


# ---- clean meshes

def test_closed_cube_passes_inward_and_outward():
    v, t = cube()
    rep = mc.check_mesh(v, t, name="cube", expect_closed=True, expected_orientation="inward")
    assert rep["closed"] and rep["boundary_loops"] == 0 and rep["problems"] == []
    assert rep["orientation"] == "inward" and rep["volumes"][0]["signed_volume"] == pytest.approx(-1.0)
    assert rep["self_intersections"] == 0 and rep["is_polygon_mesh"]
    e = raises(r"cube: .*point out of the enclosed volume.*inward", mc.check_mesh, v, t, name="cube",
               expected_orientation="outward")
    assert e.name == "cube" and e.report["orientation"] == "inward"
    rep = mc.check_mesh(v, t[:, ::-1], expect_closed=True, expected_orientation="outward")
    assert rep["orientation"] == "outward" and rep["volumes"][0]["signed_volume"] == pytest.approx(1.0)


def test_open_tube_and_open_box_boundary_loops():
    v, t = tube(n=16, r=0.1)
    rep = mc.check_mesh(v, t, name="tube", expected_boundary_loops=2, expect_closed=False)
    assert rep["boundary_loops"] == 2 and rep["closed"] is False and rep["components"] == 1
    rim = 16 * 2 * 0.1 * np.sin(np.pi / 16)  # perimeter of the 16-gon
    assert [lp["edges"] for lp in rep["loops"]] == [16, 16]
    assert [lp["length"] for lp in rep["loops"]] == pytest.approx([rim, rim])
    raises(r"tube: .*expected 1 boundary loop, found 2: loop 1: 16 edges", mc.check_mesh, v, t, name="tube",
           expected_boundary_loops=1)
    raises(r"tube: .*should be closed but has 2 boundary loops", mc.check_mesh, v, t, name="tube", expect_closed=True)
    raises(r"expected_orientation='outward' cannot be checked: the mesh is not closed", mc.check_mesh, v, t,
           expected_orientation="outward")
    ov, ot = open_box_mesh((0, 0, 0), (1, 2, 0.5))
    rep = mc.check_mesh(ov, ot, expected_boundary_loops=1)
    assert rep["loops"][0]["edges"] == 4 and rep["loops"][0]["length"] == pytest.approx(6.0)
    cv, ct = cube()
    raises(r"expected an open mesh .* it is closed", mc.check_mesh, cv, ct, expect_closed=False)


# ---- defects

def test_degenerate_faces():
    v, t = cube()
    raises(r"box\.stl: .*1 degenerate face .*face 12: repeated vertex index.*\(0, 0, 0\)", mc.check_mesh,
           v, np.vstack([t, [0, 0, 1]]), name="box.stl")
    # collinear corners: a vertex on the middle of edge 0-1
    v2 = np.vstack([v, [0.5, 0, 0]])
    raises(r"face 12: collinear or coincident corners .*\(0\.5, 0, 0\)", mc.check_mesh, v2, np.vstack([t, [0, 8, 1]]))
    # not collinear, but its area (5e-14 m^2) is below 1e-12 x diagonal^2 = 3e-12 m^2
    v3 = np.vstack([v, [0.5, 1e-13, 0]])
    e = raises(r"face 12: area below the threshold \(area 5e-14\)", mc.check_mesh, v3, np.vstack([t, [0, 8, 1]]))
    assert e.report["degenerate"][0]["face"] == 12 and e.report["min_area"] == pytest.approx(3e-12)
    # with a tolerance of 0 only exact degeneracy counts: the sliver is then a third face on the edge 0-1
    e = raises(r"non-manifold edge .*edge \(0, 1\)", mc.check_mesh, v3, np.vstack([t, [0, 8, 1]]), area_tolerance=0.0)
    assert e.report["degenerate_faces"] == 0


def test_duplicate_faces_either_orientation():
    v, t = cube()
    raises(r"mesh A: .*1 duplicate face: face 12 repeats face 3 \(same orientation\), vertices \(0, 5, 1\)",
           mc.check_mesh, v, np.vstack([t, t[3]]), name="mesh A")
    e = raises(r"face 12 repeats face 3 \(opposite orientation\)", mc.check_mesh, v, np.vstack([t, t[3][::-1]]))
    assert e.report["duplicate_faces"] == 1 and len(e.problems) == 1  # the copy is left out of the other checks


def test_flipped_face():
    v, t = cube()
    t[7] = t[7][::-1]
    e = raises(r"flipped\.stl: .*inconsistent orientation: 3 edges .*"
               r"1 flipped face \(against the majority of its connected part\): 7 at", mc.check_mesh, v, t,
               name="flipped.stl")
    assert "faces 1 and 7 both run from vertex 2 (1, 1, 0) to vertex 3 (0, 1, 0)" in str(e)
    assert [d["face"] for d in e.report["flipped"]] == [7] and not e.report["is_polygon_mesh"]
    rep = mc.check_mesh(v, t, allow_inconsistent_orientation=True)
    assert rep["flipped_faces"] == 1 and rep["closed"] and rep["orientation"] is None
    # the majority decides, whichever face comes first
    t2 = cube()[1][:, ::-1].copy()
    t2[0] = t2[0][::-1]
    e = raises(r"1 flipped face .*: 0 at", mc.check_mesh, v, t2)
    assert [d["face"] for d in e.report["flipped"]] == [0]


def test_hole_in_closed_mesh():
    v, t = cube()
    holed = np.delete(t, 5, axis=0)  # a triangle of the x = x1 side
    e = raises(r"lid\.stl: .*should be closed but has 1 boundary loop \(holes\): loop 1: 3 edges, length 3\.41421",
               mc.check_mesh, v, holed, name="lid.stl", expect_closed=True)
    assert sorted(e.report["loops"][0]["faces"]) == [0, 4, 5]  # the faces around the hole (numbers after the delete)
    assert mc.check_mesh(v, holed)["boundary_loops"] == 1  # without an expectation a hole is reported, not an error


def test_non_manifold_edge():
    v, t = cube()
    v2 = np.vstack([v, [0.5, -1.0, 0.0]])  # a fin on the edge 0-1 of the floor
    e = raises(r"fin: .*1 non-manifold edge .*edge \(0, 1\) from \(0, 0, 0\) to \(1, 0, 0\) shared by faces 0, 3, 12",
               mc.check_mesh, v2, np.vstack([t, [0, 1, 8]]), name="fin")
    assert e.report["boundary_loops"] is None  # not evaluated on a non-manifold surface


def test_non_manifold_vertex_and_self_intersection():
    va, ta = tetra(0.0)  # outward normals, vertex 0 at the origin
    mirrored = np.array([[-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    v = np.vstack([va, mirrored])
    tb = np.array([[0, 4, 5], [0, 5, 6], [0, 6, 4], [4, 6, 5]])  # the mirror image, touching at the origin only
    t = np.vstack([ta, tb])
    rep = mc.check_mesh(v, t, name="bowtie")  # touching at a vertex is no self-intersection
    assert rep["non_manifold_vertices"] == 1 and rep["self_intersections"] == 0 and rep["closed"]
    assert rep["components"] == 2 and rep["orientation"] == "outward"
    raises(r"bowtie: .*1 non-manifold vertex .*vertex 0 at \(0, 0, 0\) \(2 separate fans", mc.check_mesh, v, t,
           name="bowtie", expect_closed=True)
    # two interpenetrating cubes
    cv, ct = cube()
    v2, t2 = np.vstack([cv, cv + 0.5]), np.vstack([ct, ct + 8])
    e = raises(r"two cubes: .*self-intersecting face pairs: faces \d+ \(.*\) and \d+", mc.check_mesh, v2, t2,
               name="two cubes")
    assert e.report["self_intersections"] > 0
    rep = mc.check_mesh(v2, t2, allow_self_intersections=True)
    assert rep["self_intersections"] is None and rep["closed"]


def test_bad_input_and_arguments():
    v, t = cube()
    raises(r"m: face 11 refers to vertex indices \(4, 7, 9\), but there are 8 vertices",
           mc.check_mesh, v, np.vstack([t[:11], [4, 7, 9]]), name="m")
    raises(r"non-finite", mc.check_mesh, np.vstack([v[:7], [np.nan, 0, 0]]), t)
    raises(r"integer vertex indices", mc.check_mesh, v, t.astype(float))
    with pytest.raises(ValueError, match="contradicts"):
        mc.check_mesh(v, t, expect_closed=True, expected_boundary_loops=2)
    with pytest.raises(ValueError, match="expected_orientation"):
        mc.check_mesh(v, t, expected_orientation="up")


# ---- STL files

def test_stl_ascii_and_binary_read_and_match_read_stl(tmp_path):
    v, t = tube(n=12, r=0.05, h=0.2)
    corners = facets(v, t)
    a, b = tmp_path / "tube_ascii.stl", tmp_path / "tube_binary.stl"
    write_ascii_stl(a, corners)
    write_binary_stl(b, corners)
    assert not b.read_bytes().startswith(b"solid")
    for path in (a, b):
        rep = mc.check_stl(path, expected_boundary_loops=2)
        assert rep["n_faces"] == 24 and rep["n_vertices"] == 24 and rep["name"] == str(path)
        pts, tri = read_stl(str(path))  # the same welding as the wall reader
        assert len(pts) == rep["n_vertices"] and len(tri) == rep["n_faces"]
    rep = mc.check_stl(b, scale=1000.0, expected_boundary_loops=2)  # mm -> the loops scale too
    assert rep["loops"][0]["length"] == pytest.approx(1000 * 12 * 2 * 0.05 * np.sin(np.pi / 12), rel=1e-6)


def test_unwelded_stl(tmp_path):
    v, t = cube()
    corners = facets(v, t)
    rng = np.random.default_rng(1)
    noisy = corners + rng.uniform(-1e-7, 1e-7, corners.shape)  # each facet's corners written slightly apart
    path = tmp_path / "unwelded_cube.stl"
    write_ascii_stl(path, noisy)
    raises(rf"{re.escape(str(path))} \(12 facets, corners welded within 1e-09 m\): .*no two faces share an "
           r"edge \(all 36 edges are borders\): the vertices look unwelded", mc.check_stl, path, expect_closed=True)
    rep = mc.check_stl(path, weld_tolerance=1e-5, expect_closed=True, expected_orientation="inward")
    assert rep["n_vertices"] == 8 and rep["weld_tolerance"] == 1e-5
    # a clean file without welding shows the same symptom
    clean = tmp_path / "cube.stl"
    write_binary_stl(clean, corners)
    raises(r"corners not welded\): .*look unwelded", mc.check_stl, clean, weld_tolerance=0)
    assert mc.check_stl(clean, expect_closed=True)["n_vertices"] == 8
    # one corner off by more than the tolerance: a partial weld leaves a hole, named by facet
    part = corners.copy()
    part[4, 2] += 1e-4
    write_ascii_stl(path, part)
    raises(r"should be closed but has 1 boundary loop .*along faces .*4", mc.check_stl, path, weld_tolerance=1e-6,
           expect_closed=True)


def test_stl_degenerate_facet_named_by_file_and_facet(tmp_path):
    v, t = cube()
    corners = facets(v, t)
    corners = np.concatenate([corners, [[[1, 1, 1], [1, 1, 1 + 1e-10], [0, 0, 0]]]])  # corners merge on welding
    path = tmp_path / "collapsing.stl"
    write_ascii_stl(path, corners)
    e = raises(rf"{re.escape(str(path))} .*1 degenerate face .*face 12: repeated vertex index", mc.check_stl, path,
               weld_tolerance=1e-6, expect_closed=True)
    assert e.name == str(path)
    with pytest.raises(MeshError, match="STL file not found"):
        mc.check_stl(tmp_path / "missing.stl")


def test_scene_add_stl_runs_the_check_and_can_skip_it(tmp_path):
    """Scene.add_stl checks by default: a mesh with a flipped face (consistent winding broken) is
    refused with a MeshError naming the file; check=False loads it (the engine's triangles are
    two-sided), and check options pass through (a closed mesh expected from an open one fails)."""
    from yadeext import Scene
    from yadeext.core.mesh_check import MeshError
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * 0.1
    T = np.array([[0, 1, 2], [0, 3, 2]])        # the second triangle wound the other way
    path = str(tmp_path / "flipped.stl")
    write_ascii_stl(path, V[T])
    s = Scene()
    s.add_material("steel", 7850.0, 100e9, 0.3)
    with pytest.raises(MeshError, match="flipped.stl"):
        s.add_stl(path, "steel")
    assert s.num_walls == 0
    s.add_stl(path, "steel", check=False)
    assert s.num_walls == 1
    good = str(tmp_path / "good.stl")
    write_ascii_stl(good, V[np.array([[0, 1, 2], [0, 2, 3]])])
    s.add_stl(good, "steel", expected_boundary_loops=1)
    with pytest.raises(MeshError, match="good.stl"):
        s.add_stl(good, "steel", expect_closed=True)
    with pytest.raises(ValueError, match="check=False"):
        s.add_stl(good, "steel", check=False, expect_closed=True)

