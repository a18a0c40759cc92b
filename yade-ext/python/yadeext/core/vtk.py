"""ParaView-readable output of a DEM scene (VTK XML files plus ``.pvd`` time series).

Files written
-------------
* ``write_spheres_vtu`` -- a VTK XML UnstructuredGrid (``.vtu``): one point per sphere,
  one ``VTK_VERTEX`` cell per point, and point fields (``radius``, ``diameter``, plus
  whatever is passed: velocity, angular_velocity, id, material_id, ...).
  In ParaView: *Glyph* filter, Glyph Type *Sphere*, Scale Array ``diameter`` with
  Scale Factor 1 (ParaView's sphere glyph has radius 0.5), or ``radius`` with factor 2;
  Glyph Mode *All Points*.  ``radius`` is also the active scalar array.
* ``write_walls_vtp`` -- a VTK XML PolyData (``.vtp``) of triangles with cell fields
  (``write_step`` writes ``wall_id``).
* ``PvdSeries`` -- the ``.pvd`` collection that ties the files to simulation times;
  re-opening an existing ``.pvd`` keeps its entries, so a run restarted from a
  checkpoint appends to the same series.
* ``write_step`` -- all of the above for one output step of a scene.

Implementation choice
---------------------
The ``.vtu``/``.vtp`` files are written by VTK's own XML writers (Debian package
``python3-vtk9``, imported as ``vtkmodules``), not by meshio and not by hand, because:

* they are the reference implementation ParaView reads, for both ``.vtu`` and ``.vtp``
  (meshio 5 writes ``.vtu`` but has no PolyData ``.vtp`` writer, so it would cover
  only half of the output);
* they write raw binary *appended* data with zlib compression and 64-bit headers
  (arrays over 4 GiB are fine), which is both compact and fast to load;
* the data types of the arrays are kept (float64 stays Float64, int64 ids stay Int64).

VTK is imported lazily, on the first write, so ``import yadeext.vtk`` costs only NumPy
and the standard library; a missing VTK raises ``ImportError`` naming the package.
The ``.pvd`` file is simple XML and is written by hand (``xml.etree.ElementTree``).

Every file is written atomically: first to a hidden temporary file in the target
folder, then moved over the target with ``os.replace``, so a reader (ParaView, a
restart) never sees a half-written file.  The ``.pvd`` is also ``fsync``-ed before
the rename.

Inputs are checked (shapes, finite values, index ranges); a bad one raises
``ValueError`` naming the argument.
"""

from __future__ import annotations

import math
import numbers
import os
import re
import xml.etree.ElementTree as ET
from typing import Dict, Iterable, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from yadeext.util import atomic_path, write_text_atomic

__all__ = [
    "write_spheres_vtu",
    "write_walls_vtp",
    "PvdSeries",
    "write_step",
    "plane_quad",
]

# VTK cell type ids (vtkCellType.h); fixed by the file format.
VTK_VERTEX = 1
VTK_TRIANGLE = 5

_vtk = None  # lazily imported namespace of the VTK classes in use


def _vtk_modules():
    """Import the VTK pieces used here, once."""
    global _vtk
    if _vtk is None:
        try:
            from vtkmodules.vtkCommonCore import vtkPoints
            from vtkmodules.vtkCommonDataModel import (
                vtkCellArray,
                vtkPolyData,
                vtkUnstructuredGrid,
            )
            from vtkmodules.vtkIOXML import (
                vtkXMLPolyDataWriter,
                vtkXMLUnstructuredGridWriter,
            )
            from vtkmodules.util import numpy_support
        except ImportError as exc:  # pragma: no cover - depends on the system
            raise ImportError(
                "yadeext.vtk needs VTK's Python bindings (module 'vtkmodules'); "
                "on Debian/Ubuntu: apt-get install python3-vtk9"
            ) from exc

        class _NS:
            pass

        ns = _NS()
        ns.vtkPoints = vtkPoints
        ns.vtkCellArray = vtkCellArray
        ns.vtkPolyData = vtkPolyData
        ns.vtkUnstructuredGrid = vtkUnstructuredGrid
        ns.vtkXMLPolyDataWriter = vtkXMLPolyDataWriter
        ns.vtkXMLUnstructuredGridWriter = vtkXMLUnstructuredGridWriter
        ns.numpy_support = numpy_support
        _vtk = ns
    return _vtk


# --------------------------------------------------------------------------- checks

_BAD_NAME = re.compile(r'[\x00-\x1f"&<>]')


def _as_float_array(name: str, value, shape: Tuple[Optional[int], ...]) -> np.ndarray:
    """``value`` as a C-contiguous float64 array of ``shape`` (None = any length), finite."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: expected a numeric array, got {type(value).__name__} ({exc})") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1)) if arr.ndim else []
        raise ValueError(f"{name}: values must be finite (NaN/inf in row(s) {list(bad[:5])})")
    return np.ascontiguousarray(arr)


def _as_index_array(name: str, value, ncols: int, upper: int) -> np.ndarray:
    """``value`` as an (M, ncols) int64 array with entries in [0, upper)."""
    arr = np.asarray(value)
    if arr.size == 0 and arr.dtype.kind not in "iu":
        arr = arr.astype(np.int64)  # e.g. np.asarray([]) is float64
    if arr.size == 0 and arr.ndim == 1:
        arr = arr.reshape(0, ncols)
    if arr.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected an integer array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != ncols:
        raise ValueError(f"{name}: expected shape (T, {ncols}), got {arr.shape}")
    arr = arr.astype(np.int64, copy=False)
    if arr.size and (arr.min() < 0 or arr.max() >= upper):
        raise ValueError(
            f"{name}: vertex indices must lie in [0, {upper}), got range [{arr.min()}, {arr.max()}]"
        )
    return np.ascontiguousarray(arr)


def _check_field_name(arg: str, key) -> str:
    if not isinstance(key, str) or not key or _BAD_NAME.search(key):
        raise ValueError(
            f"{arg}: field names must be non-empty strings without control characters or "
            f'\'"&<>\', got {key!r}'
        )
    return key


def _as_field(arg: str, key: str, value, n: int, label: Optional[str] = None) -> np.ndarray:
    """One data field: (n,) or (n, C) of a numeric dtype; floats must be finite."""
    label = label or f"{arg}[{key!r}]"
    arr = np.asarray(value)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    elif arr.dtype.kind in "iu":
        pass
    elif arr.dtype.kind == "f":
        if arr.dtype not in (np.float32, np.float64):
            arr = arr.astype(np.float64)
    else:
        try:
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{label}: expected a numeric array, got dtype {arr.dtype}") from None
    if arr.ndim not in (1, 2) or arr.shape[0] != n or (arr.ndim == 2 and arr.shape[1] < 1):
        raise ValueError(f"{label}: expected shape ({n},) or ({n}, C), got {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{label}: values must be finite")
    return np.ascontiguousarray(arr)


def _check_fields(arg: str, fields: Optional[Mapping], n: int, reserved: Iterable[str] = ()) -> Dict[str, np.ndarray]:
    if fields is None:
        return {}
    if not isinstance(fields, Mapping):
        raise ValueError(f"{arg}: expected a dict of name -> array, got {type(fields).__name__}")
    reserved = set(reserved)
    out = {}
    for key, value in fields.items():
        _check_field_name(arg, key)
        if key in reserved:
            raise ValueError(f"{arg}: field name {key!r} is reserved (written automatically)")
        out[key] = _as_field(arg, key, value, n)
    return out


def _check_path(name: str, path) -> str:
    try:
        path = os.fspath(path)
    except TypeError:
        raise ValueError(f"{name}: expected a file path, got {type(path).__name__}") from None
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not path or os.path.isdir(path):
        raise ValueError(f"{name}: expected a file path, got {path!r}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{name}: folder {folder!r} does not exist")
    return path


# --------------------------------------------------------------------------- atomic writes

def _write_vtk_atomic(writer_cls, data, path: str) -> None:
    """Write ``data`` with a VTK XML writer to a temp file, then rename it onto ``path``."""
    writer = writer_cls()
    writer.SetInputData(data)
    writer.SetDataModeToAppended()  # raw binary, appended after the XML header
    writer.EncodeAppendedDataOff()  # no base64
    writer.SetCompressorTypeToZLib()
    writer.SetHeaderTypeToUInt64()  # arrays > 4 GiB
    with atomic_path(path) as tmp:
        writer.SetFileName(tmp)
        ok = writer.Write()
        if ok != 1 or writer.GetErrorCode() != 0 or not os.path.isfile(tmp):
            raise OSError(f"VTK could not write {path!r} (error code {writer.GetErrorCode()})")


# --------------------------------------------------------------------------- VTK helpers

def _vtk_array(name: str, arr: np.ndarray):
    ns = _vtk_modules().numpy_support
    varr = ns.numpy_to_vtk(arr, deep=1)
    varr.SetName(name)
    return varr


def _vtk_points(xyz: np.ndarray):
    v = _vtk_modules()
    pts = v.vtkPoints()
    pts.SetDataTypeToDouble()
    pts.SetData(v.numpy_support.numpy_to_vtk(xyz, deep=1))
    return pts


def _vtk_cells(connectivity: np.ndarray, per_cell: int):
    """vtkCellArray of ``len(connectivity) // per_cell`` cells with ``per_cell`` points each."""
    v = _vtk_modules()
    ncell = connectivity.size // per_cell
    offsets = np.arange(0, (ncell + 1) * per_cell, per_cell, dtype=np.int64)
    cells = v.vtkCellArray()
    cells.SetData(
        v.numpy_support.numpy_to_vtkIdTypeArray(offsets, deep=1),
        v.numpy_support.numpy_to_vtkIdTypeArray(np.ascontiguousarray(connectivity, dtype=np.int64).ravel(), deep=1),
    )
    return cells


# --------------------------------------------------------------------------- writers

def write_spheres_vtu(path, positions, radii, point_data: Optional[Mapping] = None) -> str:
    """Write spheres as a VTK XML UnstructuredGrid of ``VTK_VERTEX`` cells.

    path        -- target ``.vtu`` file (its folder must exist); replaced atomically.
    positions   -- (N, 3) sphere centres (m).
    radii       -- (N,) radii (m), > 0.
    point_data  -- optional {name: (N,) or (N, C) array}, e.g. ``velocity`` (N,3),
                   ``angular_velocity`` (N,3), ``id`` (N,) int, ``material_id`` (N,) int.
                   Integer arrays keep their integer type; bools are written as UInt8.
                   ``radius`` and ``diameter`` are added automatically (reserved names).
    N = 0 is allowed (an empty grid).  Returns ``path``.
    """
    path = _check_path("path", path)
    pos = _as_float_array("positions", positions, (None, 3))
    n = pos.shape[0]
    rad = _as_float_array("radii", radii, (n,))
    if n and rad.min() <= 0.0:
        raise ValueError(f"radii: must be > 0, got min {rad.min()!r} at index {int(rad.argmin())}")
    fields = _check_fields("point_data", point_data, n, reserved=("radius", "diameter"))

    v = _vtk_modules()
    grid = v.vtkUnstructuredGrid()
    grid.SetPoints(_vtk_points(pos))
    grid.SetCells(VTK_VERTEX, _vtk_cells(np.arange(n, dtype=np.int64), 1))
    pd = grid.GetPointData()
    pd.AddArray(_vtk_array("radius", rad))
    pd.AddArray(_vtk_array("diameter", 2.0 * rad))
    for key, arr in fields.items():
        pd.AddArray(_vtk_array(key, arr))
    pd.SetActiveScalars("radius")
    _write_vtk_atomic(v.vtkXMLUnstructuredGridWriter, grid, path)
    return path


def write_walls_vtp(path, vertices, triangles, cell_data: Optional[Mapping] = None) -> str:
    """Write a triangle surface as VTK XML PolyData.

    path       -- target ``.vtp`` file (its folder must exist); replaced atomically.
    vertices   -- (V, 3) vertex coordinates (m).
    triangles  -- (T, 3) integer vertex indices into ``vertices``.
    cell_data  -- optional {name: (T,) or (T, C) array}, one value per triangle,
                  e.g. ``wall_id`` (T,) int.
    V = T = 0 is allowed (an empty surface).  Returns ``path``.
    """
    path = _check_path("path", path)
    verts = _as_float_array("vertices", vertices, (None, 3))
    tris = _as_index_array("triangles", triangles, 3, verts.shape[0])
    fields = _check_fields("cell_data", cell_data, tris.shape[0])

    v = _vtk_modules()
    poly = v.vtkPolyData()
    poly.SetPoints(_vtk_points(verts))
    poly.SetPolys(_vtk_cells(tris, 3))
    cd = poly.GetCellData()
    for key, arr in fields.items():
        cd.AddArray(_vtk_array(key, arr))
    if "wall_id" in fields:
        cd.SetActiveScalars("wall_id")
    _write_vtk_atomic(v.vtkXMLPolyDataWriter, poly, path)
    return path


def plane_quad(point, normal, half_size: float) -> Tuple[np.ndarray, np.ndarray]:
    """A finite square (2 triangles) standing for an infinite plane, for ``wall_meshes()``.

    point      -- (3,) a point on the plane; the square is centred on it.
    normal     -- (3,) plane normal (any length > 0); the triangles wind counter-clockwise
                  seen from the side it points to.
    half_size  -- half the side length of the square (m), > 0.
    Returns (vertices (4, 3), triangles (2, 3)).
    """
    p = _as_float_array("point", point, (3,))
    nrm = _as_float_array("normal", normal, (3,))
    length = float(np.linalg.norm(nrm))
    if length == 0.0:
        raise ValueError("normal: must be non-zero")
    nrm = nrm / length
    h = float(half_size)
    if not math.isfinite(h) or h <= 0.0:
        raise ValueError(f"half_size: must be finite and > 0, got {half_size!r}")
    helper = np.eye(3)[int(np.argmin(np.abs(nrm)))]
    u = np.cross(nrm, helper)
    u /= np.linalg.norm(u)
    w = np.cross(nrm, u)
    verts = np.array([p + h * (-u - w), p + h * (u - w), p + h * (u + w), p + h * (-u + w)])
    tris = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64)
    return verts, tris


# --------------------------------------------------------------------------- .pvd series

class PvdSeries:
    """A ParaView ``.pvd`` collection: a list of (time, part, file) entries.

    ``PvdSeries(path)`` loads ``path`` if it exists (so a restarted run appends to the
    same series), else starts empty.  ``add()`` records an entry in memory; ``write()``
    writes the collection atomically.  Entries are written sorted by (time, part).

    Adding an entry whose (file, part) or (time, part) is already recorded replaces
    the old entry, so re-writing steps after a restart does not duplicate them;
    ``truncate(time)`` drops entries later than ``time`` (e.g. the frames written
    after the checkpoint a run restarts from).
    """

    def __init__(self, path):
        try:
            path = os.fspath(path)
        except TypeError:
            raise ValueError(f"path: expected a file path, got {type(path).__name__}") from None
        if isinstance(path, bytes):
            path = os.fsdecode(path)
        if not path or os.path.isdir(path):
            raise ValueError(f"path: expected a file path, got {path!r}")
        self.path = path
        self._entries: List[Tuple[float, int, str]] = []
        if os.path.exists(path):
            self._entries = self._read(path)

    # -- reading
    @staticmethod
    def _read(path: str) -> List[Tuple[float, int, str]]:
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise ValueError(f"path: {path!r} is not a valid .pvd file ({exc})") from None
        coll = root.find("Collection")
        if root.tag != "VTKFile" or root.get("type") != "Collection" or coll is None:
            raise ValueError(f"path: {path!r} is not a VTK Collection (.pvd) file")
        entries = []
        for ds in coll.findall("DataSet"):
            try:
                t = float(ds.get("timestep", "0"))
                part = int(ds.get("part", "0"))
            except ValueError:
                raise ValueError(f"path: {path!r} has a DataSet with a bad timestep/part") from None
            f = ds.get("file")
            if not f:
                raise ValueError(f"path: {path!r} has a DataSet without a file")
            entries.append((t, part, f))
        return entries

    # -- access
    @property
    def entries(self) -> List[Tuple[float, int, str]]:
        """(time, part, file) tuples, sorted by (time, part)."""
        return sorted(self._entries, key=lambda e: (e[0], e[1]))

    @property
    def times(self) -> List[float]:
        return [e[0] for e in self.entries]

    def __len__(self) -> int:
        return len(self._entries)

    # -- editing
    def add(self, time: float, relative_file, part: int = 0) -> None:
        """Record ``relative_file`` (relative to the .pvd's folder) at ``time`` for ``part``."""
        if isinstance(time, bool) or not isinstance(time, numbers.Real):
            raise ValueError(f"time: expected a real number, got {time!r}")
        t = float(time)
        if not math.isfinite(t):
            raise ValueError(f"time: must be finite, got {time!r}")
        if isinstance(part, bool) or not isinstance(part, numbers.Integral) or part < 0:
            raise ValueError(f"part: expected an integer >= 0, got {part!r}")
        part = int(part)
        try:
            f = os.fspath(relative_file)
        except TypeError:
            raise ValueError(f"relative_file: expected a path, got {type(relative_file).__name__}") from None
        if isinstance(f, bytes):
            f = os.fsdecode(f)
        if not f or re.search(r"[\x00-\x1f]", f):
            raise ValueError(f"relative_file: expected a non-empty file name, got {relative_file!r}")
        if os.path.isabs(f):
            f = os.path.relpath(f, os.path.dirname(os.path.abspath(self.path)))
        f = f.replace(os.sep, "/")
        self._entries = [
            e for e in self._entries if not (e[1] == part and (e[2] == f or e[0] == t))
        ]
        self._entries.append((t, part, f))

    def truncate(self, time: float) -> None:
        """Drop the entries with a time later than ``time``."""
        t = float(time)
        if math.isnan(t):
            raise ValueError("time: must not be NaN")
        self._entries = [e for e in self._entries if e[0] <= t]

    def write(self) -> str:
        """Write the collection to ``path`` atomically; returns ``path``."""
        folder = os.path.dirname(os.path.abspath(self.path))
        if not os.path.isdir(folder):
            raise FileNotFoundError(f"path: folder {folder!r} does not exist")
        root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
        coll = ET.SubElement(root, "Collection")
        for t, part, f in self.entries:
            ET.SubElement(coll, "DataSet", timestep=repr(t), group="", part=str(part), file=f)
        if hasattr(ET, "indent"):  # Python >= 3.9
            ET.indent(root)
        text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
        write_text_atomic(self.path, text)
        return self.path


# --------------------------------------------------------------------------- one step

def _scene_value(scene, name: str, required: bool = True):
    if not hasattr(scene, name):
        if required:
            raise ValueError(f"scene: has no attribute {name!r}")
        return None
    value = getattr(scene, name)
    if callable(value) and not isinstance(value, np.ndarray):
        value = value()
    return value


# (scene attribute, field name) written when the scene has them
_OPTIONAL_SPHERE_FIELDS = (
    ("ids", "id"),
    ("material_ids", "material_id"),
    ("forces", "force"),
    ("torques", "torque"),
)


def write_step(scene, folder, index: int) -> Tuple[str, str]:
    """Write one output step of ``scene`` into ``folder`` and update the .pvd series.

    ``scene`` needs ``positions`` (N,3), ``radii`` (N,), ``velocities`` (N,3),
    ``angular_velocities`` (N,3), ``time`` and a method ``wall_meshes()`` returning a
    list of (vertices (V,3), triangles (T,3)) per wall (planes as a finite quad, see
    ``plane_quad``); the list position is the wall id.  If the scene also has ``ids``,
    ``material_ids``, ``forces`` or ``torques`` they are written as the fields ``id``,
    ``material_id``, ``force``, ``torque``; without ``ids``, ``id`` is 0..N-1.

    Writes ``folder/spheres_{index:06d}.vtu`` and ``folder/walls_{index:06d}.vtp``
    (``folder`` is created if missing) and adds them at ``scene.time`` to
    ``folder/spheres.pvd`` and ``folder/walls.pvd`` (existing series are appended to;
    an entry with the same file or time replaces the old one).
    Returns the two data file paths.
    """
    if isinstance(index, bool) or not isinstance(index, numbers.Integral) or index < 0:
        raise ValueError(f"index: expected an integer >= 0, got {index!r}")
    index = int(index)
    try:
        folder = os.fspath(folder)
    except TypeError:
        raise ValueError(f"folder: expected a path, got {type(folder).__name__}") from None
    time = _scene_value(scene, "time")
    if isinstance(time, bool) or not isinstance(time, numbers.Real) or not math.isfinite(float(time)):
        raise ValueError(f"scene.time: expected a finite real number, got {time!r}")

    positions = _as_float_array("scene.positions", _scene_value(scene, "positions"), (None, 3))
    n = positions.shape[0]
    radii = _scene_value(scene, "radii")
    fields = {
        "velocity": _as_float_array("scene.velocities", _scene_value(scene, "velocities"), (n, 3)),
        "angular_velocity": _as_float_array(
            "scene.angular_velocities", _scene_value(scene, "angular_velocities"), (n, 3)
        ),
    }
    for attr, key in _OPTIONAL_SPHERE_FIELDS:
        value = _scene_value(scene, attr, required=False)
        if value is not None:
            fields[key] = _as_field("scene", attr, value, n, label=f"scene.{attr}")
    if "id" not in fields:
        fields["id"] = np.arange(n, dtype=np.int64)

    if not callable(getattr(scene, "wall_meshes", None)):
        raise ValueError("scene: has no method 'wall_meshes()'")
    meshes = scene.wall_meshes()
    all_v, all_t, all_id = [], [], []
    offset = 0
    for k, mesh in enumerate(meshes):
        try:
            verts, tris = mesh
        except (TypeError, ValueError):
            raise ValueError(f"scene.wall_meshes()[{k}]: expected (vertices, triangles)") from None
        verts = _as_float_array(f"scene.wall_meshes()[{k}] vertices", verts, (None, 3))
        tris = _as_index_array(f"scene.wall_meshes()[{k}] triangles", tris, 3, verts.shape[0])
        all_v.append(verts)
        all_t.append(tris + offset)
        all_id.append(np.full(tris.shape[0], k, dtype=np.int32))
        offset += verts.shape[0]
    verts = np.concatenate(all_v) if all_v else np.zeros((0, 3))
    tris = np.concatenate(all_t) if all_t else np.zeros((0, 3), dtype=np.int64)
    wall_id = np.concatenate(all_id) if all_id else np.zeros(0, dtype=np.int32)

    os.makedirs(folder, exist_ok=True)
    sph_name = f"spheres_{index:06d}.vtu"
    wall_name = f"walls_{index:06d}.vtp"
    sph_path = write_spheres_vtu(os.path.join(folder, sph_name), positions, radii, fields)
    cell = {"wall_id": wall_id}
    # per-triangle loads (Scene.wall_cell_data: one dict per wall, or None where there are none)
    get_cells = getattr(scene, "wall_cell_data", None)
    if callable(get_cells):
        per_wall = get_cells()
        for name in sorted({n for d in per_wall if d for n in d}):
            cols = []
            for k, d in enumerate(per_wall):
                a = None if not d else d.get(name)
                cols.append(np.zeros(all_t[k].shape[0]) if a is None else np.asarray(a, dtype=float).reshape(-1))
            cell[name] = np.concatenate(cols) if cols else np.zeros(0)
    wall_path = write_walls_vtp(os.path.join(folder, wall_name), verts, tris, cell)

    for pvd_name, data_name in (("spheres.pvd", sph_name), ("walls.pvd", wall_name)):
        series = PvdSeries(os.path.join(folder, pvd_name))
        series.add(float(time), data_name)
        series.write()
    return sph_path, wall_path
