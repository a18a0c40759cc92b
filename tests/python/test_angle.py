"""Tests of yadeext.angle: angle of repose recovered from synthetic sphere heaps of known angle.

The heaps are built with NumPy (no DEM): a jittered lattice fills the material under a known
surface h(x, y) (each sphere at least its radius inside), and a surface layer of spheres of
radii 10-16 mm lies on it, each sunk by up to half a mean diameter below the tangent plane
and with ~1.5 % bare cells where buried spheres show: particle-size roughness.  Heap radii
are 21 mean diameters (>= 15 asked by the issue).

Tolerance: 0.5 deg on the angle is issue 4's requirement (and the IMSBC reading precision).
Scatter of the synthetic construction itself (20 other seeds of each cone, crater, box
wedge and trough at each angle): largest error 0.45 deg, standard deviation 0.06-0.17 deg,
mean within 0.07 deg; so the fixed seeds used here are not lucky picks.
"""

import json
import math
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

from yadeext import angle  # noqa: E402

TOL_DEG = 0.5  # issue 4 requirement
ANGLES = (25.0, 35.0, 45.0, 60.0)
R_LO, R_HI = 0.010, 0.016   # sphere radii [m]
D_MEAN = R_LO + R_HI        # mean diameter [m]
LATTICE_M = 0.025           # interior lattice spacing [m] (solid fraction ~0.6)
SUNK_MAX = 0.5 * D_MEAN     # surface spheres sit up to this far below the tangent plane
HEAP_R = 0.55               # heap radius [m] = 21 mean diameters


def synthetic_heap(h, lo, hi, seed, coverage=1.3):
    """Spheres under the surface z = h(x, y) over the rectangle lo..hi (h <= 0: no material).

    Returns centers (N, 3), radii (N,)."""
    rng = np.random.default_rng(seed)
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 300), np.linspace(lo[1], hi[1], 300))
    hmax = float(h(gx, gy).max())
    axes = [np.arange(lo[0], hi[0], LATTICE_M), np.arange(lo[1], hi[1], LATTICE_M),
            np.arange(0.0, hmax, LATTICE_M)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    g += rng.uniform(0.0, LATTICE_M, g.shape)
    r = rng.uniform(R_LO, R_HI, len(g))

    def grad(x, y, e=1e-6):
        return ((h(x + e, y) - h(x - e, y)) / (2 * e), (h(x, y + e) - h(x, y - e)) / (2 * e))

    hx, hy = grad(g[:, 0], g[:, 1])
    inside = (h(g[:, 0], g[:, 1]) - g[:, 2]) / np.sqrt(1 + hx ** 2 + hy ** 2) >= r
    # Surface layer: uniform per true surface area (thinned from 2x by cos of the slope).
    n = int(2.0 * coverage * (hi[0] - lo[0]) * (hi[1] - lo[1]) / D_MEAN ** 2)
    xy = rng.uniform(lo, hi, (n, 2))
    hs = h(xy[:, 0], xy[:, 1])
    sx, sy = grad(xy[:, 0], xy[:, 1])
    norm = np.sqrt(1 + sx ** 2 + sy ** 2)
    keep = (rng.uniform(0.0, 1.0, n) < 0.5 * norm) & (hs > 0)
    xy, hs, sx, sy, norm = xy[keep], hs[keep], sx[keep], sy[keep], norm[keep]
    rs = rng.uniform(R_LO, R_HI, len(xy))
    depth = rs + rng.uniform(0.0, SUNK_MAX, len(xy))
    nrm = np.stack([-sx, -sy, np.ones_like(sx)], -1) / norm[:, None]
    c = np.column_stack([xy, hs]) - depth[:, None] * nrm
    c[:, 2] = np.maximum(c[:, 2], rs)  # at the toe, surface spheres rest on the floor
    return np.vstack([g[inside], c]), np.concatenate([r[inside], rs])


def cone_h(theta_deg, radius=HEAP_R):
    t = math.tan(math.radians(theta_deg))
    return lambda x, y: radius * t - np.hypot(x, y) * t


def cone(theta_deg, seed=1):
    R = HEAP_R
    return synthetic_heap(cone_h(theta_deg), (-R, -R), (R, R), seed)


# ----------------------------------------------------------------------------- cone

@pytest.mark.parametrize("theta", ANGLES)
def test_cone_recovers_angle(theta):
    x, r = cone(theta, seed=int(theta))
    res = angle.measure_cone(x, r)
    assert abs(res.angle_deg - theta) < TOL_DEG, res.to_dict()
    assert abs(res.pooled_angle_deg - theta) < TOL_DEG
    assert res.sectors_used == res.sectors_total == 8
    assert res.spread_deg < 1.0  # symmetric cone: sectors agree
    t = math.tan(math.radians(theta))
    # Tops of the top spheres lie about a radius off the surface: height and toe to ~1.5 d.
    assert abs(res.heap_height_m - HEAP_R * t) < 1.5 * D_MEAN
    assert abs(res.heap_radius_m - HEAP_R) < 1.5 * D_MEAN / t
    assert 0 < res.fit_residual_m < D_MEAN


def test_asymmetric_cone_has_large_spread():
    # 30 deg where x < 0, 45 deg where x >= 0, one apex; sector borders at +-90 deg split them.
    H = 0.55
    t30, t45 = math.tan(math.radians(30)), math.tan(math.radians(45))

    def h(x, y):
        return H - np.hypot(x, y) * np.where(x < 0, t30, t45)

    x, r = synthetic_heap(h, (-H / t30, -H / t30), (H / t45, H / t30), seed=7)
    res = angle.measure_cone(x, r, sectors=8)
    assert res.sectors_used == 8
    by_sector = dict(zip(res.sector_ids_used, res.sector_angles_deg))
    for k, a in by_sector.items():
        expect = 30.0 if k in (0, 1, 6, 7) else 45.0  # sectors 0,1,6,7: azimuth beyond +-90
        assert abs(a - expect) < 1.0, (k, a)
    assert res.spread_deg > 6.0  # std of four 30s and four 45s is 8.0
    assert abs(res.angle_deg - 37.5) < TOL_DEG


def test_rounded_crest_and_long_toe_are_excluded():
    # Straight 35 deg flank between r = 0.12 m and 0.45 m; a parabolic crest (tangent at
    # 0.12 m) and an exponential toe tail beyond 0.45 m: a plain fit of all points is lower.
    theta = 35.0
    t = math.tan(math.radians(theta))
    H, rc, rt = HEAP_R * t, 0.12, 0.45
    ht = H - rt * t

    def h(x, y):
        rho = np.hypot(x, y)
        return np.where(rho < rc, H - t * (rc / 2 + rho ** 2 / (2 * rc)),
                        np.where(rho > rt, ht * np.exp(-(rho - rt) * t / ht), H - rho * t))

    x, r = synthetic_heap(h, (-0.8, -0.8), (0.8, 0.8), seed=3)
    res = angle.measure_cone(x, r)
    assert abs(res.angle_deg - theta) < TOL_DEG
    full = angle.measure_cone(x, r, band=(0.0, 1.0))  # toe to crest: the rounding counts
    assert full.angle_deg < theta - 1.0


def test_scattered_and_lost_particles_do_not_bias():
    theta = 35.0
    x, r = cone(theta, seed=11)
    clean = angle.measure_cone(x, r)
    rng = np.random.default_rng(5)
    # On the plate around the heap, one layer.
    n = 400
    rho = rng.uniform(HEAP_R + 0.05, 1.6 * HEAP_R, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    rp = rng.uniform(R_LO, R_HI, n)
    plate = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rp])
    # Fell off the plate (below base_z) and a stream still falling beyond r_max_m.
    below = np.column_stack([rng.uniform(-1, 1, (200, 2)), rng.uniform(-0.5, -0.05, 200)])
    stream = np.column_stack([np.full(150, 1.9 * HEAP_R), rng.uniform(-0.02, 0.02, 150),
                              rng.uniform(0.1, 0.8, 150)])
    xs = np.vstack([x, plate, below, stream])
    rs = np.concatenate([r, rp, rng.uniform(R_LO, R_HI, 350)])
    res = angle.measure_cone(xs, rs, r_max_m=1.7 * HEAP_R)
    assert abs(res.angle_deg - theta) < TOL_DEG
    assert abs(res.angle_deg - clean.angle_deg) < 0.1
    assert res.method["n_below_base"] == 200
    assert res.method["n_outside_range"] == 150


def test_empty_sectors_are_skipped_and_counted():
    theta = 40.0
    h0 = cone_h(theta)
    x, r = synthetic_heap(lambda x, y: np.where(x > 0, h0(x, y), -1.0),
                          (0.0, -HEAP_R), (HEAP_R, HEAP_R), seed=2)
    res = angle.measure_cone(x, r)
    assert res.sectors_used == 4 and res.sector_ids_used == [2, 3, 4, 5]
    assert abs(res.angle_deg - theta) < TOL_DEG
    assert all(p["reason"] for p in res.profile if not p["used"])


def test_fewer_than_two_usable_sectors_raises():
    theta = 40.0
    h0 = cone_h(theta)

    def wedge_of_cone(x, y):  # azimuth 5..40 deg: inside sector 4 only
        phi = np.degrees(np.arctan2(y, x))
        return np.where((phi > 5) & (phi < 40), h0(x, y), -1.0)

    x, r = synthetic_heap(wedge_of_cone, (0.0, 0.0), (HEAP_R, HEAP_R), seed=4)
    with pytest.raises(ValueError, match=r"only 1 of 8 sectors usable"):
        angle.measure_cone(x, r)


def test_too_few_particles_raises():
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.1, 0.1, (30, 3)) + [0, 0, 0.1]
    with pytest.raises(ValueError, match="sectors usable"):
        angle.measure_cone(x, 0.012)
    with pytest.raises(ValueError, match="no particle left"):
        angle.measure_cone(x - [0, 0, 1], 0.012)


@pytest.mark.parametrize("kwargs, word", [
    ({"band": (0.8, 0.2)}, "band"), ({"band": (0.1, 1.2)}, "band"),
    ({"sectors": 1}, "sectors"), ({"sectors": 2.5}, "sectors"),
    ({"bin_width_m": 0.0}, "bin_width_m"), ({"r_max_m": -1.0}, "r_max_m"),
    ({"base_z": float("nan")}, "base_z"), ({"axis_xy": (0, 0, 0, 0)}, "axis_xy")])
def test_bad_arguments_raise(kwargs, word):
    x, r = cone(35.0)
    with pytest.raises(ValueError, match=word):
        angle.measure_cone(x, r, **kwargs)


def test_bad_particles_raise():
    with pytest.raises(ValueError, match="centers"):
        angle.measure_cone(np.zeros((5, 2)), 0.01)
    with pytest.raises(ValueError, match="radii"):
        angle.measure_cone(np.zeros((5, 3)), -0.01)
    with pytest.raises(ValueError, match="r_min_m"):
        angle.measure_crater(np.zeros((5, 3)) + 0.1, 0.01, r_min_m=0.5, r_max_m=0.4)


# ----------------------------------------------------------------------------- crater

CRATER_RW, CRATER_RO = 0.6, 0.05  # drained cylinder radius, orifice radius [m]


def crater(theta_deg, seed):
    """Drained cylinder: slope from the orifice edge to the fill level 0.45 m farther out,
    flat beyond; plus spheres falling through the orifice (above and below the floor)."""
    t = math.tan(math.radians(theta_deg))
    rw, ro, run = CRATER_RW, CRATER_RO, 0.45

    def h(x, y):
        rho = np.hypot(x, y)
        return np.where(rho > rw, -1.0, np.clip((rho - ro) * t, 0.0, run * t))

    x, r = synthetic_heap(h, (-rw, -rw), (rw, rw), seed=seed)
    rng = np.random.default_rng(seed + 1)
    drop = np.column_stack([rng.uniform(-0.03, 0.03, (120, 2)), rng.uniform(-0.6, 0.3, 120)])
    return np.vstack([x, drop]), np.concatenate([r, rng.uniform(R_LO, R_HI, 120)])


BOX_L, BOX_W = 1.0, 0.6  # box-test box: length from the gate, width [m]


def box_wedge(theta_deg, seed):
    """Box test: the slope meets the gate (x = 0) 0.05 m above the floor and rises for 0.7 m
    to a plateau; what slumped out lies in front of the gate (x < 0)."""
    t = math.tan(math.radians(theta_deg))
    run, h_gate = 0.7, 0.05

    def h(x, y):
        inside = np.clip(h_gate + x * t, 0.0, h_gate + run * t)
        return np.where(x >= 0, inside, 0.06 * np.exp(x / 0.15))  # the slumped tongue

    return synthetic_heap(h, (-0.4, 0.0), (BOX_L, BOX_W), seed=seed)


TROUGH_HALF = 0.03  # half width of the slot orifice [m]


def trough(theta_deg, seed):
    """Slot orifice along y at x = 0: a V with theta sides, flat 0.7 m from the slot."""
    t = math.tan(math.radians(theta_deg))
    half, run = TROUGH_HALF, 0.7

    def h(x, y):
        v = np.clip((np.abs(x) - half) * t, 0.0, run * t)
        return np.where(np.abs(x) < half, -1.0, v)

    return synthetic_heap(h, (-0.8, 0.0), (0.8, 0.6), seed=seed)


@pytest.mark.parametrize("theta", ANGLES)
def test_crater_recovers_angle(theta):
    xs, rs = crater(theta, seed=100 + int(theta))
    res = angle.measure_crater(xs, rs, r_min_m=CRATER_RO, r_max_m=CRATER_RW)
    assert abs(res.angle_deg - theta) < TOL_DEG, res.to_dict()
    assert res.sectors_used == 8 and res.spread_deg < 1.0
    with pytest.raises(ValueError, match="sectors usable"):
        angle.measure_cone(xs, rs, r_max_m=CRATER_RW)  # a crater is no heap: no falling slope


# ----------------------------------------------------------------------------- wedge

@pytest.mark.parametrize("theta", ANGLES)
def test_box_wedge_recovers_angle(theta):
    x, r = box_wedge(theta, seed=200 + int(theta))
    res = angle.measure_wedge(x, r, origin=(0.0, 0.0), direction=(1.0, 0.0),
                              width_axis=(0.0, 1.0), base_z=0.0, x_range_m=(0.0, BOX_L))
    assert abs(res.angle_deg - theta) < TOL_DEG, res.to_dict()
    assert res.sectors_used == 4 and res.spread_deg < 1.0
    assert res.method["n_outside_range"] > 0
    # Toe clamped at the gate (the slope meets it above the floor).
    assert abs(res.heap_radius_m) < 2 * D_MEAN


def test_v_trough_both_sides():
    theta = 40.0
    x, r = trough(theta, seed=31)
    for direction in ((1.0, 0.0), (-1.0, 0.0)):
        res = angle.measure_wedge(x, r, origin=(0.0, 0.0), direction=direction,
                                  width_axis=(0.0, 1.0), x_range_m=(TROUGH_HALF, 0.8))
        assert abs(res.angle_deg - theta) < TOL_DEG
        assert res.sectors_used == 4


def test_wedge_falling_and_bad_axes():
    theta = 30.0
    t = math.tan(math.radians(theta))

    def h(x, y):
        return np.clip((0.6 - x) * t, 0.0, 0.5 * t)  # rises towards -x

    x, r = synthetic_heap(h, (0.0, 0.0), (0.6, 0.5), seed=5)
    res = angle.measure_wedge(x, r, (0, 0), (1, 0), (0, 1), rising=False)
    assert abs(res.angle_deg - theta) < 1.0  # a short slope: noisier (this checks the sign)
    with pytest.raises(ValueError, match="strips usable"):
        angle.measure_wedge(x, r, (0, 0), (1, 0), (0, 1), rising=True)
    with pytest.raises(ValueError, match="perpendicular"):
        angle.measure_wedge(x, r, (0, 0), (1, 0), (1, 1))
    with pytest.raises(ValueError, match="horizontal"):
        angle.measure_wedge(x, r, (0, 0), (1, 0, 1), (0, 1, 0))
    with pytest.raises(ValueError, match="x_range_m"):
        angle.measure_wedge(x, r, (0, 0), (1, 0), (0, 1), x_range_m=(0.5, 0.1))


# ----------------------------------------------------------------------------- output

def test_to_dict_is_json_and_plot_is_written(tmp_path):
    x, r = cone(45.0)
    res = angle.measure_cone(x, r)
    d = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert d["sectors_used"] == 8 and "coord_m" not in d["sectors"][0]
    full = json.loads(json.dumps(res.to_dict(include_profile=True), allow_nan=False))
    assert len(full["sectors"][0]["coord_m"]) == res.profile[0]["n_cells"]
    out = tmp_path / "profile.png"
    assert angle.plot_profile(res, out, title="45 deg cone") == str(out)
    with open(out, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert os.path.getsize(out) > 10_000
    assert sorted(os.listdir(tmp_path)) == ["profile.png"]  # no temporary left behind
    with pytest.raises(ValueError, match="folder"):
        angle.plot_profile(res, tmp_path / "missing" / "p.png")


# ----------------------------------------------------------------------------- bulk density

def _sc_lattice(a, n):
    k = np.arange(-n, n + 1) * a
    return np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)


def _fcc_lattice(a, n):
    base = np.array([[0, 0, 0], [0, .5, .5], [.5, 0, .5], [.5, .5, 0]]) * a
    return (_sc_lattice(a, n)[:, None, :] + base[None]).reshape(-1, 3)


def test_bulk_density_simple_cubic():
    # Touching spheres (r = a/2): solid fraction pi/6.  Each box face lies on a plane of
    # centres (+ 0.005 a) or midway between two (lengths 10.5 a, ...): the lattice holds
    # exactly the mean fraction there, so only the cut accounting is tested.  Counting
    # whole spheres by their centre is 14 % off on the same box: the test has teeth.
    a, rho_s = 0.02, 2600.0
    x = _sc_lattice(a, 16)
    lo = np.array([-3.0, -5.0, -2.0]) * a + 0.005 * a
    hi = lo + np.array([10.5, 11.5, 9.5]) * a
    exact = rho_s * math.pi / 6
    got = angle.bulk_density_kg_m3(x, a / 2, rho_s, angle.box_region(lo, hi))
    assert abs(got / exact - 1) < 0.01
    by_centre = angle.bulk_density_kg_m3(
        x, a / 2, rho_s, lambda p: np.all((p >= lo) & (p <= hi), axis=1),
        region_volume_m3=float(np.prod(hi - lo)))
    assert abs(by_centre / exact - 1) > 0.05


def test_bulk_density_fcc_box_and_cylinder():
    a, rho_s = 0.04, 3000.0
    r = a / (2 * math.sqrt(2))  # touching along face diagonals: fraction pi/(3 sqrt 2)
    x = _fcc_lattice(a, 8)
    exact = rho_s * math.pi / (3 * math.sqrt(2))
    rng = np.random.default_rng(3)
    for _ in range(3):
        lo = rng.uniform(-2 * a, 0, 3)
        hi = lo + np.array([7, 6, 8]) * a  # whole cells, arbitrary offset
        got = angle.bulk_density_kg_m3(x, r, rho_s, angle.box_region(lo, hi))
        assert abs(got / exact - 1) < 0.01
    z0 = rng.uniform(-a, 0)
    cyl = angle.cylinder_region((0.013, -0.007), 5 * a, (z0, z0 + 8 * a))
    got = angle.bulk_density_kg_m3(x, r, rho_s, cyl)
    assert abs(got / exact - 1) < 0.01


def test_bulk_density_cut_volumes_of_one_sphere():
    r, rho_s = 0.01, 1000.0
    mass = rho_s * 4 / 3 * math.pi * r ** 3
    c = np.zeros((1, 3))
    for lo, hi, frac in (((0, -1, -1), (1, 1, 1), 0.5),     # centre on a face
                         ((0, 0, -1), (1, 1, 1), 0.25),     # on an edge
                         ((0, 0, 0), (1, 1, 1), 0.125),     # on a corner
                         ((-0.5 * r, -1, -1), (1, 1, 1), 1 - 0.15625)):  # cap of height r/2
        region = angle.box_region(lo, hi)
        vol = float(np.prod(np.subtract(hi, lo)))
        got = angle.bulk_density_kg_m3(c, r, rho_s, region) * vol
        assert got == pytest.approx(frac * mass, rel=1e-12)
    # A cylinder end plane through the centre halves it too.
    got = angle.bulk_density_kg_m3(c, r, rho_s, angle.cylinder_region((0, 0), 1.0, (0, 1)))
    assert got * math.pi == pytest.approx(0.5 * mass, rel=1e-12)


def test_bulk_density_bad_region():
    x = np.zeros((1, 3))
    with pytest.raises(ValueError, match="region_volume_m3"):
        angle.bulk_density_kg_m3(x, 0.01, 1000.0, lambda p: np.ones(len(p), bool))
    with pytest.raises(ValueError, match="shape"):
        angle.bulk_density_kg_m3(x, 0.01, 1000.0, {"shape": "sphere"})
    with pytest.raises(ValueError, match="keys"):
        angle.bulk_density_kg_m3(x, 0.01, 1000.0, {"shape": "box", "lo": (0, 0, 0)})
    with pytest.raises(ValueError, match="hi > lo"):
        angle.bulk_density_kg_m3(x, 0.01, 1000.0, angle.box_region((0, 0, 0), (1, -1, 1)))
    with pytest.raises(ValueError, match="density_kg_m3"):
        angle.bulk_density_kg_m3(x, 0.01, -5.0, angle.box_region((0, 0, 0), (1, 1, 1)))


# ----------------------------------------------------------------------------- conventions
# Each named reading (angle.CONVENTIONS) on heaps of known shape. On straight slopes all four equal
# the slope's angle (0.5 deg, TOL_DEG). On a mound with a rounded crest and a run-out skirt they
# differ by design; each must then equal its own definition applied to the exact surface h(r)
# (computed here on a fine grid, independently of the measuring code), again within TOL_DEG.

def _readings(res):
    return {k: v["angle_deg"] for k, v in res.conventions.items()}


@pytest.mark.parametrize("theta", ANGLES)
def test_every_convention_reads_a_straight_cone(theta):
    x, r = cone(theta, seed=int(theta))
    got = _readings(angle.measure_cone(x, r))
    assert set(got) == set(angle.CONVENTIONS)
    for name, a in got.items():
        assert abs(a - theta) < TOL_DEG, (name, got)


def test_every_convention_reads_a_straight_crater_and_box_wedge():
    theta = 35.0
    xs, rs = crater(theta, seed=135)
    got = _readings(angle.measure_crater(xs, rs, r_min_m=CRATER_RO, r_max_m=CRATER_RW))
    assert all(abs(a - theta) < TOL_DEG for a in got.values()), got
    x, r = box_wedge(theta, seed=235)
    res = angle.measure_wedge(x, r, origin=(0.0, 0.0), direction=(1.0, 0.0), width_axis=(0.0, 1.0),
                              base_z=0.0, x_range_m=(0.0, BOX_L))
    got = _readings(res)
    assert all(abs(a - theta) < TOL_DEG for a in got.values()), got
    # the slope meets the gate 0.05 m above the floor: the gate's edge is the base point
    assert all(abs(p["conventions"]["height_base"]["base_m"]) < 2 * D_MEAN for p in res.profile)


def _mound(theta):
    """35 deg flank from r = 0.15 to 0.40 m, a parabolic crest tangent to it, and an exponential
    run-out skirt beyond 0.40 m (decay length = its height / tan theta)."""
    t = math.tan(math.radians(theta))
    H0, rc, rt = 0.55 * t, 0.15, 0.40
    ht = H0 - rt * t

    def prof(rho):
        return np.where(rho < rc, H0 - t * (rc / 2 + rho ** 2 / (2 * rc)),
                        np.where(rho > rt, ht * np.exp(-(rho - rt) * t / ht), H0 - rho * t))
    return prof


def test_conventions_on_a_mound_with_rounded_crest_and_skirt_follow_their_definitions():
    theta = 35.0
    prof = _mound(theta)
    x, r = synthetic_heap(lambda a, b: prof(np.hypot(a, b)), (-0.9, -0.9), (0.9, 0.9), seed=3)
    got = _readings(angle.measure_cone(x, r))
    rr = np.linspace(0.0, 0.9, 200001)
    hh = prof(rr)
    top = hh.max()
    # height_band: least squares over 20-80 % of the height; surface cells are uniform in area,
    # so a cone's points weigh with r
    sel = (hh >= 0.2 * top) & (hh <= 0.8 * top)
    slope = np.polyfit(rr[sel], hh[sel], 1, w=np.sqrt(rr[sel]))[0]
    expect = {"central_flank": theta, "pooled": theta, "height_band": math.degrees(math.atan(-slope))}
    hb = angle.BASE_LEVEL_DMEAN * D_MEAN
    r_base, r_top = rr[np.argmax(hh < hb)], rr[np.argmax(hh < top - hb)]
    expect["height_base"] = math.degrees(math.atan((top - 2 * hb) / (r_base - r_top)))
    for name in angle.CONVENTIONS:
        assert abs(got[name] - expect[name]) < TOL_DEG, (name, got, expect)
    # the readings are apart on this heap: which one a lab used matters
    assert got["central_flank"] - got["height_base"] > 2.0


def test_height_base_ignores_a_one_layer_skirt():
    # a 35 deg cone of base radius 0.45 m on a one-particle layer spread to 0.85 m: labs that read
    # the base would not call the monolayer heap; a base contour at 1 d (one layer) would land in it
    theta = 35.0
    t = math.tan(math.radians(theta))
    x, r = synthetic_heap(lambda a, b: np.maximum(0.45 * t - np.hypot(a, b) * t, 0.3 * D_MEAN)
                          * (np.hypot(a, b) < 0.85), (-0.9, -0.9), (0.9, 0.9), seed=11)
    got = _readings(angle.measure_cone(x, r))
    assert abs(got["height_base"] - theta) < TOL_DEG, got
    assert abs(got["height_band"] - theta) < TOL_DEG, got


def test_reading_names_a_convention_and_bad_convention_arguments_raise():
    x, r = cone(35.0, seed=35)
    res = angle.measure_cone(x, r)
    assert res.reading("central_flank") == res.angle_deg
    assert res.reading("pooled") == res.pooled_angle_deg
    with pytest.raises(ValueError, match="convention must be one of"):
        res.reading("visual")
    with pytest.raises(ValueError, match="height_band"):
        angle.measure_cone(x, r, height_band=(0.8, 0.2))
    with pytest.raises(ValueError, match="base_level_dmean"):
        angle.measure_cone(x, r, base_level_dmean=0.0)
    json.dumps(res.to_dict())
