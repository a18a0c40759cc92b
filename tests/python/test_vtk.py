"""Tests of yadeext.vtk: write small cases, read them back with VTK's (and meshio's) readers."""

import os
import subprocess
import sys
import types
import xml.etree.ElementTree as ET

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

from yadeext import vtk as yvtk  # noqa: E402

import vtkmodules.vtkIOXML as vtkIOXML  # noqa: E402  (python3-vtk9, installed by tools/setup.sh)
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

RNG = np.random.default_rng(1234)


def read_vtu(path):
    r = vtkIOXML.vtkXMLUnstructuredGridReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def read_vtp(path):
    r = vtkIOXML.vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def pvd_entries(path):
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [
        (float(d.get("timestep")), int(d.get("part")), d.get("file"))
        for d in root.find("Collection").findall("DataSet")
    ]


def no_temp_files(folder):
    return [f for f in os.listdir(folder) if f.endswith(".tmp")] == []


def sphere_case(n=7):
    pos = RNG.uniform(-1, 1, (n, 3))
    rad = RNG.uniform(0.01, 0.05, n)
    vel = RNG.normal(size=(n, 3))
    ang = RNG.normal(size=(n, 3))
    ids = np.arange(100, 100 + n, dtype=np.int64)
    mat = (np.arange(n) % 2).astype(np.int32)
    return pos, rad, {"velocity": vel, "angular_velocity": ang, "id": ids, "material_id": mat}


# ----------------------------------------------------------------------------- spheres

def test_spheres_roundtrip(tmp_path):
    pos, rad, fields = sphere_case()
    path = tmp_path / "s.vtu"
    assert yvtk.write_spheres_vtu(path, pos, rad, fields) == str(path)
    g = read_vtu(path)
    n = len(rad)
    assert g.GetNumberOfPoints() == n
    assert g.GetNumberOfCells() == n
    assert all(g.GetCellType(i) == yvtk.VTK_VERTEX for i in range(n))
    assert all(g.GetCell(i).GetPointId(0) == i for i in range(n))
    np.testing.assert_array_equal(vtk_to_numpy(g.GetPoints().GetData()), pos)
    pd = g.GetPointData()
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("radius")), rad)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("diameter")), 2 * rad)
    for key, arr in fields.items():
        got = vtk_to_numpy(pd.GetArray(key))
        np.testing.assert_array_equal(got, arr)
        assert got.dtype == arr.dtype, key  # ints stay ints, float64 stays float64
    assert pd.GetArray("velocity").GetNumberOfComponents() == 3
    assert pd.GetScalars().GetName() == "radius"
    # binary appended, zlib-compressed
    head = path.read_bytes()[:4000]
    assert b'format="appended"' in head and b"vtkZLibDataCompressor" in head
    assert no_temp_files(tmp_path)


def test_spheres_read_by_meshio(tmp_path):
    import meshio  # python3-meshio, installed by tools/setup.sh
    pos, rad, fields = sphere_case(5)
    path = tmp_path / "s.vtu"
    yvtk.write_spheres_vtu(path, pos, rad, fields)
    m = meshio.read(str(path))
    np.testing.assert_array_equal(m.points, pos)
    assert m.cells[0].type == "vertex" and len(m.cells[0].data) == 5
    np.testing.assert_array_equal(m.point_data["radius"], rad)
    np.testing.assert_array_equal(m.point_data["velocity"], fields["velocity"])


def test_spheres_empty_and_bool(tmp_path):
    path = tmp_path / "e.vtu"
    yvtk.write_spheres_vtu(path, np.zeros((0, 3)), np.zeros(0), {"flag": np.zeros(0, bool)})
    g = read_vtu(path)
    assert g.GetNumberOfPoints() == 0 and g.GetNumberOfCells() == 0
    yvtk.write_spheres_vtu(path, [[0, 0, 0], [1, 0, 0]], [0.1, 0.2], {"flag": [True, False]})
    np.testing.assert_array_equal(vtk_to_numpy(read_vtu(path).GetPointData().GetArray("flag")), [1, 0])


def test_overwrite_is_atomic_replace(tmp_path):
    path = tmp_path / "s.vtu"
    yvtk.write_spheres_vtu(path, [[0, 0, 0]], [0.1])
    yvtk.write_spheres_vtu(path, [[0, 0, 0], [1, 1, 1]], [0.1, 0.2])
    assert read_vtu(path).GetNumberOfPoints() == 2
    assert sorted(os.listdir(tmp_path)) == ["s.vtu"]


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(positions=np.zeros((3, 2)), radii=np.ones(3)), "positions"),
        (dict(positions=np.zeros((3, 3)), radii=np.ones(2)), "radii"),
        (dict(positions=np.full((2, 3), np.nan), radii=np.ones(2)), "positions"),
        (dict(positions=np.zeros((2, 3)), radii=[1.0, np.inf]), "radii"),
        (dict(positions=np.zeros((2, 3)), radii=[1.0, 0.0]), "radii"),
        (dict(positions=np.zeros((2, 3)), radii=np.ones(2), point_data={"v": np.zeros((3, 3))}), "point_data['v']"),
        (dict(positions=np.zeros((2, 3)), radii=np.ones(2), point_data={"v": [0.0, np.nan]}), "point_data['v']"),
        (dict(positions=np.zeros((2, 3)), radii=np.ones(2), point_data={"radius": np.ones(2)}), "reserved"),
        (dict(positions=np.zeros((2, 3)), radii=np.ones(2), point_data={'a"b': np.ones(2)}), "point_data"),
        (dict(positions=np.zeros((2, 3)), radii=np.ones(2), point_data={"s": ["a", "b"]}), "point_data['s']"),
        (dict(positions="abc", radii=np.ones(2)), "positions"),
    ],
)
def test_spheres_validation(tmp_path, kwargs, word):
    with pytest.raises(ValueError) as err:
        yvtk.write_spheres_vtu(tmp_path / "bad.vtu", **kwargs)
    assert word in str(err.value)
    assert os.listdir(tmp_path) == []


def test_missing_folder(tmp_path):
    with pytest.raises(FileNotFoundError):
        yvtk.write_spheres_vtu(tmp_path / "nope" / "s.vtu", [[0, 0, 0]], [1.0])


# ----------------------------------------------------------------------------- walls

def test_walls_roundtrip(tmp_path):
    verts, tris = yvtk.plane_quad((0, 0, 1), (0, 0, 2), 0.5)
    path = tmp_path / "w.vtp"
    yvtk.write_walls_vtp(path, verts, tris, {"wall_id": np.array([3, 3], np.int32)})
    p = read_vtp(path)
    assert p.GetNumberOfPoints() == 4
    assert p.GetNumberOfPolys() == 2
    assert all(p.GetCellType(i) == yvtk.VTK_TRIANGLE for i in range(2))
    got_v = vtk_to_numpy(p.GetPoints().GetData())
    np.testing.assert_allclose(got_v, verts)
    np.testing.assert_allclose(got_v[:, 2], 1.0)
    np.testing.assert_allclose(np.abs(got_v[:, :2]), 0.5)
    conn = vtk_to_numpy(p.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    np.testing.assert_array_equal(conn, tris)
    np.testing.assert_array_equal(vtk_to_numpy(p.GetCellData().GetArray("wall_id")), [3, 3])
    # counter-clockwise seen from the normal (+z)
    a, b, c = verts[tris[0]]
    assert np.cross(b - a, c - a)[2] > 0


@pytest.mark.parametrize(
    "verts, tris, cd, word",
    [
        (np.zeros((3, 2)), [[0, 1, 2]], None, "vertices"),
        (np.zeros((3, 3)), [[0, 1, 3]], None, "triangles"),
        (np.zeros((3, 3)), [[0, 1, -1]], None, "triangles"),
        (np.zeros((3, 3)), [[0.0, 1.0, 2.0]], None, "triangles"),
        (np.zeros((3, 3)), [[0, 1]], None, "triangles"),
        (np.zeros((3, 3)), [[0, 1, 2]], {"wall_id": [0, 1]}, "cell_data['wall_id']"),
    ],
)
def test_walls_validation(tmp_path, verts, tris, cd, word):
    with pytest.raises(ValueError) as err:
        yvtk.write_walls_vtp(tmp_path / "bad.vtp", verts, tris, cd)
    assert word in str(err.value)


def test_plane_quad_validation():
    with pytest.raises(ValueError, match="normal"):
        yvtk.plane_quad((0, 0, 0), (0, 0, 0), 1.0)
    with pytest.raises(ValueError, match="half_size"):
        yvtk.plane_quad((0, 0, 0), (0, 0, 1), 0.0)


# ----------------------------------------------------------------------------- pvd

def test_pvd_write_reopen_append(tmp_path):
    path = tmp_path / "s.pvd"
    s = yvtk.PvdSeries(path)
    assert len(s) == 0
    s.add(0.0, "a_0.vtu")
    s.add(0.1, "a_1.vtu")
    s.write()
    assert pvd_entries(path) == [(0.0, 0, "a_0.vtu"), (0.1, 0, "a_1.vtu")]
    # restart: reopen and append
    s2 = yvtk.PvdSeries(path)
    assert s2.times == [0.0, 0.1]
    s2.add(0.2, "a_2.vtu")
    s2.add(1e-3 / 3, "sub/a_x.vtu", part=1)
    s2.write()
    e = pvd_entries(path)
    assert [x[0] for x in e] == [0.0, 1e-3 / 3, 0.1, 0.2]  # sorted, exact float round trip
    assert (1e-3 / 3, 1, "sub/a_x.vtu") in e
    # same file again -> replaced, not duplicated; truncate for restart from earlier checkpoint
    s3 = yvtk.PvdSeries(path)
    s3.add(0.25, "a_2.vtu")
    s3.truncate(0.1)
    s3.write()
    assert [x[2] for x in pvd_entries(path)] == ["a_0.vtu", "sub/a_x.vtu", "a_1.vtu"]
    assert no_temp_files(tmp_path)


def test_pvd_validation(tmp_path):
    s = yvtk.PvdSeries(tmp_path / "s.pvd")
    for bad in (float("nan"), float("inf"), "1.0", None):
        with pytest.raises(ValueError, match="time"):
            s.add(bad, "f.vtu")
    with pytest.raises(ValueError, match="part"):
        s.add(0.0, "f.vtu", part=-1)
    with pytest.raises(ValueError, match="relative_file"):
        s.add(0.0, "")
    (tmp_path / "junk.pvd").write_text("not xml")
    with pytest.raises(ValueError, match="path"):
        yvtk.PvdSeries(tmp_path / "junk.pvd")


# ----------------------------------------------------------------------------- write_step

class FakeScene:
    def __init__(self, n=6):
        pos, rad, f = sphere_case(n)
        self.positions, self.radii = pos, rad
        self.velocities, self.angular_velocities = f["velocity"], f["angular_velocity"]
        self.material_ids = f["material_id"]
        self.time = 0.0

    def wall_meshes(self):
        floor = yvtk.plane_quad((0, 0, 0), (0, 0, 1), 2.0)
        box_v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
        box_t = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
        return [floor, (box_v, box_t)]


def test_write_step_series_and_restart(tmp_path):
    out = tmp_path / "vtk"
    sc = FakeScene()
    times = [0.0, 0.005, 0.01]
    for i, t in enumerate(times):
        sc.time = t
        sc.positions = sc.positions + 0.01
        sph, wal = yvtk.write_step(sc, out, i)
        assert os.path.basename(sph) == f"spheres_{i:06d}.vtu"
        assert os.path.basename(wal) == f"walls_{i:06d}.vtp"
    assert [e[0] for e in pvd_entries(out / "spheres.pvd")] == times
    assert [e[2] for e in pvd_entries(out / "walls.pvd")] == [f"walls_{i:06d}.vtp" for i in range(3)]

    g = read_vtu(out / "spheres_000002.vtu")
    assert g.GetNumberOfPoints() == 6
    pd = g.GetPointData()
    np.testing.assert_array_equal(vtk_to_numpy(g.GetPoints().GetData()), sc.positions)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("velocity")), sc.velocities)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("angular_velocity")), sc.angular_velocities)
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("id")), np.arange(6))
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetArray("material_id")), sc.material_ids)

    w = read_vtp(out / "walls_000000.vtp")
    assert w.GetNumberOfPoints() == 8 and w.GetNumberOfPolys() == 6
    np.testing.assert_array_equal(vtk_to_numpy(w.GetCellData().GetArray("wall_id")), [0, 0, 1, 1, 1, 1])
    conn = vtk_to_numpy(w.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    assert conn[2:].min() == 4  # second wall's indices offset by the first wall's 4 vertices

    # "restart": a fresh process state appends to the existing series
    sc.time = 0.015
    yvtk.write_step(sc, out, 3)
    assert [e[0] for e in pvd_entries(out / "spheres.pvd")] == times + [0.015]
    assert no_temp_files(out)


def test_write_step_no_walls_and_errors(tmp_path):
    sc = FakeScene(3)
    sc.wall_meshes = lambda: []
    yvtk.write_step(sc, tmp_path, 0)
    assert read_vtp(tmp_path / "walls_000000.vtp").GetNumberOfPolys() == 0
    with pytest.raises(ValueError, match="index"):
        yvtk.write_step(sc, tmp_path, -1)
    sc.velocities = np.zeros((2, 3))
    with pytest.raises(ValueError, match="scene.velocities"):
        yvtk.write_step(sc, tmp_path, 1)
    sc.velocities = np.zeros((3, 3))
    sc.time = float("nan")
    with pytest.raises(ValueError, match="scene.time"):
        yvtk.write_step(sc, tmp_path, 1)
    bare = types.SimpleNamespace(positions=sc.positions, radii=sc.radii, velocities=sc.velocities,
                                 angular_velocities=sc.angular_velocities, time=0.0)
    with pytest.raises(ValueError, match="wall_meshes"):
        yvtk.write_step(bare, tmp_path, 1)
    bare.wall_meshes = lambda: [(np.zeros((3, 3)), [[0, 1, 5]])]
    with pytest.raises(ValueError, match=r"wall_meshes\(\)\[0\] triangles"):
        yvtk.write_step(bare, tmp_path, 1)


# ----------------------------------------------------------------------------- import

def test_import_is_light():
    code = "import sys, yadeext.core.vtk; print('vtkmodules' in sys.modules)"
    env = dict(os.environ, PYTHONPATH=PYDIR)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
