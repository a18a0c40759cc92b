"""Mechanics tests of the native engine through the Python Scene API.

Covers: mesh contacts without double counting (shadow rule), prescribed wall motion and the wall
velocity in the contact, contact detection against a brute-force search, determinism (runs, thread
counts), checkpoint/restart, error reporting, STL input and VTK output.

Every test states its tolerance and why. Units SI. The material is deliberately soft
(E = 1e7 Pa, r = 1 cm -> dt ~ 1.8e-4 s) so that each scene needs only a few thousand steps.

Run:  .venv/bin/python -m pytest -q tests/python/test_engine_mechanics.py --durations=10

Several tests here first failed on real bugs (fine-mesh candidate cap, stale wall pose with leapfrog,
velocity-Verlet checkpoint restart, gravity lost on checkpoint, IndexError for bad wall ids); they
now guard those fixes.
"""

import math
import os
import struct
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

import yadeext as ye  # noqa: E402
from yadeext.core.geometry_primitives import closed_box_mesh, open_box_mesh, rectangle_mesh  # noqa: E402

G = 9.81
R = 0.01  # sphere radius used by most single-sphere tests, m


# ----------------------------------------------------------------------------- helpers

def make_scene(gravity=(0.0, 0.0, -G), restitution=0.2, mu_s=0.5, mu_d=None, young=1e7):
    """A scene with a soft sphere material 'g' and a stiff wall material 'w' (both pairs set)."""
    s = ye.Scene(gravity=gravity)
    g = s.add_material("g", density=2600.0, young_modulus=young, poisson_ratio=0.3)
    w = s.add_material("w", density=7800.0, young_modulus=2e11, poisson_ratio=0.3)
    for b in (g, w):
        s.set_interaction(g, b, restitution=restitution, friction_static=mu_s, friction_dynamic=mu_d)
    return s, g, w


def sphere_mass(r=R, rho=2600.0):
    return rho * 4.0 / 3.0 * math.pi * r ** 3


def hertz_force(scene, a, b, overlap, r_eff):
    e_star, _ = scene.effective_moduli(a, b)
    return 4.0 / 3.0 * e_star * math.sqrt(r_eff) * overlap ** 1.5


def hertz_overlap(scene, a, b, force, r_eff):
    """Overlap at which the Hertz force equals `force` (sphere on a wall: r_eff = r)."""
    e_star, _ = scene.effective_moduli(a, b)
    return (3.0 * force / (4.0 * e_star * math.sqrt(r_eff))) ** (2.0 / 3.0)


def flat_grid(n, half, z=0.0):
    """n x n squares over [-half, half]^2 at height z, each split along its (i,j)-(i+1,j+1) diagonal.
    Vertices are shared: an interior vertex belongs to 6 triangles, an interior edge to 2."""
    xs = np.linspace(-half, half, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), np.full(X.size, z)]
    T = []
    for i in range(n):
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            T += [[a, b, b + 1], [a, b + 1, a + 1]]
    return V, np.array(T, dtype=np.int64)


def wall_contacts(scene):
    c = scene.contacts()
    sel = c["j"] < 0
    return {k: v[sel] for k, v in c.items()}


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


# ============================================================================ 1. mesh contacts

def _grid_points():
    V, _ = flat_grid(20, 0.05)
    n1 = 21
    k = 10 * n1 + 10                       # interior vertex (shared by 6 triangles)
    v = V[k]
    axis_edge = 0.5 * (V[k] + V[k + n1])    # midpoint of an axis-aligned edge (2 triangles of 2 cells)
    diag_edge = 0.5 * (V[k] + V[k + n1 + 1])  # midpoint of a cell diagonal (2 triangles of 1 cell)
    face = V[k] + np.array([0.0031, 0.0012, 0.0])  # inside one triangle
    return {"vertex": v[:2], "axis_edge": axis_edge[:2], "diag_edge": diag_edge[:2], "face": face[:2]}


_GP = _grid_points()
RESTING_CASES = {
    "plane": ("plane", (0.0123, -0.0071)),
    "rect_shared_diagonal": ("rect", (0.0, 0.0)),          # (0,0) lies on the rectangle's diagonal
    "rect_face": ("rect", (0.02, -0.01)),
    "grid20_vertex": ("grid", tuple(_GP["vertex"])),
    "grid20_axis_edge": ("grid", tuple(_GP["axis_edge"])),
    "grid20_diag_edge": ("grid", tuple(_GP["diag_edge"])),
    "grid20_face": ("grid", tuple(_GP["face"])),
}


def _add_floor(s, w, kind):
    if kind == "plane":
        return s.add_plane((0, 0, 0), (0, 0, 1), w)
    if kind == "rect":
        return s.add_mesh(*rectangle_mesh((0, 0, 0), (0.05, 0, 0), (0, 0.05, 0)), w)
    if kind == "grid":
        return s.add_mesh(*flat_grid(20, 0.05), w)
    raise AssertionError(kind)


@pytest.mark.parametrize("case", sorted(RESTING_CASES))
def test_resting_sphere_same_force_on_plane_and_meshes(case):
    """A sphere dropped from 0.2 mm onto a plane, a 2-triangle rectangle or a 20x20 triangulated
    patch (over a shared vertex, a shared edge, a face) settles with one contact carrying its weight.

    Tolerances: contact force = m g within 1e-6 relative (the brief's figure; the contact is fully
    settled after 0.4 s, e = 0.2, and measured residuals are ~1e-16, so 1e-6 only leaves room for
    rounding); horizontal force < 1e-9 m g and normal within 1e-12 of +z (a flat surface; any
    double-counted neighbour contact would tilt or add force at the 1e-2 level); overlap = the Hertz
    equilibrium overlap within 1e-6 relative (F ~ overlap^1.5 so 1e-6 in F is 0.7e-6 in overlap);
    horizontal drift < 1e-9 m (no spurious tangential force)."""
    kind, xy = RESTING_CASES[case]
    s, g, w = make_scene()
    _add_floor(s, w, kind)
    x0 = np.array([xy[0], xy[1], R + 2e-4])
    s.add_spheres([x0], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.4)
    m = sphere_mass()
    f = s.forces[0]
    wc = wall_contacts(s)
    assert len(wc["i"]) == 1, f"{case}: {len(wc['i'])} wall contacts, normals {wc['normal']}"
    assert abs(f[2] / (m * G) - 1.0) < 1e-6, f"{case}: Fz/mg - 1 = {f[2] / (m * G) - 1.0:.3e}"
    assert np.hypot(f[0], f[1]) < 1e-9 * m * G, f"{case}: horizontal force {f[:2]}"
    assert np.abs(wc["normal"][0] - [0, 0, 1]).max() < 1e-12
    d_eq = hertz_overlap(s, g, w, m * G, R)
    assert abs(wc["overlap"][0] / d_eq - 1.0) < 1e-6
    assert abs(wc["normal_force"][0] / (m * G) - 1.0) < 1e-6
    assert np.abs(s.positions[0][:2] - x0[:2]).max() < 1e-9


def test_resting_sphere_on_very_fine_patch():
    """A sphere at its Hertz equilibrium overlap over a 20x20 patch of 0.2 mm squares (the contact
    zone, radius sqrt(2 r delta) ~ 0.6 mm, covers ~80 triangles): one contact, force = m g.
    Tolerance 1e-6 relative as above (placed at the analytic equilibrium, the residual is rounding)."""
    s, g, w = make_scene()
    s.add_mesh(*flat_grid(20, 0.002), w)
    m = sphere_mass()
    d_eq = hertz_overlap(s, g, w, m * G, R)
    s.add_spheres([[0.00013, 0.00031, R - d_eq]], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=1)
    wc = wall_contacts(s)
    f = s.forces[0]
    assert len(wc["i"]) == 1, f"{len(wc['i'])} contacts, normals {wc['normal']}, F/mg = {f / (m * G)}"
    assert abs(f[2] / (m * G) - 1.0) < 1e-6
    assert np.hypot(f[0], f[1]) < 1e-9 * m * G


_A = math.radians(20.0)  # roof: two faces sloping down at 20 degrees from a ridge along y
_ROOF_V = np.array([[-0.05, -0.05, -0.05 * math.tan(_A)], [0, -0.05, 0], [0, 0.05, 0],
                    [-0.05, 0.05, -0.05 * math.tan(_A)], [0.05, -0.05, -0.05 * math.tan(_A)],
                    [0.05, 0.05, -0.05 * math.tan(_A)]])
_ROOF_T = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
_BOX = closed_box_mesh((-0.05, -0.05, -0.1), (0.05, 0.05, 0.0))  # top at z = 0, seen from outside
_D = 2e-5  # overlap imposed in the single-step feature tests, m


def _feature_case(name):
    """(mesh, contact point on the mesh, outward direction from it to the sphere centre)."""
    left_n = np.array([-math.sin(_A), 0, math.cos(_A)])
    th = math.radians(10.0)
    return {
        "ridge_top": ((_ROOF_V, _ROOF_T), np.array([0, 0.01, 0]), np.array([0, 0, 1.0])),
        "ridge_10deg": ((_ROOF_V, _ROOF_T), np.array([0, 0.01, 0]), np.array([math.sin(th), 0, math.cos(th)])),
        # on the left face 0.3 mm from the ridge: the ridge (right face) is also within r -> shadowed
        "roof_face_near_ridge": ((_ROOF_V, _ROOF_T), np.array([-3e-4, 0.01, -3e-4 * math.tan(_A)]), left_n),
        "box_edge_45deg": (_BOX, np.array([0.05, 0.01, 0]), unit([1, 0, 1])),
        "box_edge_70deg": (_BOX, np.array([0.05, 0.01, 0]), np.array([math.cos(1.2217), 0, math.sin(1.2217)])),
        "box_top_edge_from_above": (_BOX, np.array([0.05, 0.0, 0]), np.array([0, 0, 1.0])),
        "box_face_near_edge": (_BOX, np.array([0.05 - 3e-4, 0.0, 0]), np.array([0, 0, 1.0])),
        "box_vertex_diagonal": (_BOX, np.array([0.05, 0.05, 0]), unit([1, 1, 1])),
        "box_vertex_skew": (_BOX, np.array([0.05, 0.05, 0]), unit([1, 2, 3])),
        "box_vertex_from_above": (_BOX, np.array([0.05, 0.05, 0]), np.array([0, 0, 1.0])),
    }[name]


@pytest.mark.parametrize("name", ["ridge_top", "ridge_10deg", "roof_face_near_ridge", "box_edge_45deg",
                                  "box_edge_70deg", "box_top_edge_from_above", "box_face_near_edge",
                                  "box_vertex_diagonal", "box_vertex_skew", "box_vertex_from_above"])
def test_convex_edge_and_vertex_give_one_contact(name):
    """A sphere at overlap 2e-5 m on a convex ridge, a box edge or a box corner (from outside), and on
    a face next to such a feature (where the neighbouring face's closest point, the edge, is also
    within r): exactly one contact, along the outward direction, with the Hertz force of the overlap.

    Zero gravity and velocity, one step, so the force is purely elastic. Tolerances: normal within
    1e-12, overlap within 1e-12 m (geometry in double precision), Fn = 4/3 E* sqrt(r) delta^1.5 and
    |F| = Fn within 1e-12 relative (rounding only; a second contact would add O(1))."""
    mesh, p, n = _feature_case(name)
    s, g, w = make_scene(gravity=(0, 0, 0))
    s.add_mesh(*mesh, w)
    s.add_spheres([p + (R - _D) * n], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=1)
    wc = wall_contacts(s)
    assert len(wc["i"]) == 1, f"{name}: {len(wc['i'])} contacts, normals {wc['normal']}"
    assert np.abs(wc["normal"][0] - n).max() < 1e-12
    assert abs(wc["overlap"][0] - _D) < 1e-12
    fh = hertz_force(s, g, w, wc["overlap"][0], R)
    assert abs(wc["normal_force"][0] / fh - 1.0) < 1e-12
    assert abs(np.linalg.norm(s.forces[0]) / fh - 1.0) < 1e-12
    assert np.abs(unit(s.forces[0]) - n).max() < 1e-12


@pytest.mark.parametrize("walls", [1, 2])
def test_concave_corner_gives_one_contact_per_face(walls):
    """A sphere in the concave corner of open_box_mesh touching the floor and 1 or 2 side walls at
    overlap 2e-5 m: one contact per face, normals +z, +x (, +y), each with the Hertz force of its
    overlap. Tolerances as in the convex test (1e-12: elastic, one step, rounding only)."""
    s, g, w = make_scene(gravity=(0, 0, 0))
    s.add_mesh(*open_box_mesh((-0.05, -0.05, 0), (0.05, 0.05, 0.1)), w)
    y = -0.05 + R - _D if walls == 2 else 0.0
    s.add_spheres([[-0.05 + R - _D, y, R - _D]], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=1)
    wc = wall_contacts(s)
    expected = [[0, 0, 1], [1, 0, 0]] + ([[0, 1, 0]] if walls == 2 else [])
    assert len(wc["i"]) == len(expected), f"normals {wc['normal']}"
    got = sorted(map(tuple, np.round(wc["normal"], 9)))
    assert got == sorted(map(tuple, np.array(expected, dtype=float)))
    fh = hertz_force(s, g, w, _D, R)
    np.testing.assert_allclose(wc["overlap"], _D, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wc["normal_force"], fh, rtol=1e-12)
    np.testing.assert_allclose(s.forces[0], fh * np.sum(expected, axis=0), rtol=1e-12, atol=1e-12 * fh)


def test_concave_corner_equilibrium_under_tilted_gravity():
    """Frictionless sphere pushed by tilted gravity g = (-3, 0, -9.81) into the floor/wall corner of
    open_box_mesh: after settling, two contacts whose normal forces are m|g_x| (wall) and m|g_z|
    (floor). Without friction the static problem is determinate. Tolerance 1e-6 relative (as the
    resting test: settled 0.4 s, residual rounding-level)."""
    gx, gz = -3.0, -G
    s, g, w = make_scene(gravity=(gx, 0, gz), mu_s=0.0)
    s.add_mesh(*open_box_mesh((-0.05, -0.05, 0), (0.05, 0.05, 0.1)), w)
    s.add_spheres([[-0.05 + R + 1e-4, 0.0, R + 1e-4]], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.4)
    m = sphere_mass()
    wc = wall_contacts(s)
    assert len(wc["i"]) == 2
    by_normal = {tuple(np.round(n, 6)): fn for n, fn in zip(wc["normal"], wc["normal_force"])}
    assert abs(by_normal[(0.0, 0.0, 1.0)] / (m * -gz) - 1) < 1e-6
    assert abs(by_normal[(1.0, 0.0, 0.0)] / (m * -gx) - 1) < 1e-6


# ============================================================================ 2. wall motion

def _rotate(v, axis, angle):
    k = unit(axis)
    c, s_ = math.cos(angle), math.sin(angle)
    return c * v + s_ * np.cross(k, v) + (1 - c) * np.outer(v @ k, k)


def _window(t, t0, t1):
    return min(max(t - t0, 0.0), t1 - t0)


MOTIONS = {
    "translation": lambda s, m: s.set_translation(m, velocity=(0.1, -0.05, 0.02), t_start=0.01, t_stop=0.03),
    "rotation": lambda s, m: s.set_rotation(m, center=(0.01, 0.02, 0.0), axis=(1, 1, 2), angular_speed=7.0,
                                            t_start=0.01, t_stop=0.03),
    "oscillation": lambda s, m: s.set_oscillation(m, amplitude=(0.002, 0.0, 0.001), frequency_hz=40.0,
                                                  phase=0.3, t_start=0.01, t_stop=0.03),
}


def _analytic_vertices(kind, V0, t):
    if kind == "translation":
        return V0 + _window(t, 0.01, 0.03) * np.array([0.1, -0.05, 0.02])
    if kind == "rotation":
        c = np.array([0.01, 0.02, 0.0])
        return _rotate(V0 - c, (1, 1, 2), 7.0 * _window(t, 0.01, 0.03)) + c
    tau = _window(t, 0.01, 0.03)
    return V0 + (math.sin(2 * math.pi * 40.0 * tau + 0.3) - math.sin(0.3)) * np.array([0.002, 0.0, 0.001])


def _pose_run(kind, integrator):
    s, g, w = make_scene(gravity=(0, 0, 0))
    V0, T = open_box_mesh((-0.05, -0.05, 0), (0.05, 0.05, 0.1))
    m = s.add_mesh(V0, T, w)
    MOTIONS[kind](s, m)
    s.add_spheres([[1.0, 1.0, 1.0]], R, g)  # far away: sets dt, touches nothing
    s.dt = s.rayleigh_time_step(0.2)
    s.integrator = integrator
    out = []
    for _ in range(6):  # t = 0.007 ... 0.042 s: before, inside and after the window [0.01, 0.03)
        s.run(steps=40)
        out.append((s.time, s.wall_meshes()[m][0], _analytic_vertices(kind, V0, s.time)))
    return out


@pytest.mark.parametrize("kind", sorted(MOTIONS))
def test_wall_pose_follows_analytic_motion(kind):
    """Mesh vertices from scene.wall_meshes() equal the analytic pose (translation, rotation about
    a tilted axis through an off-origin centre, harmonic oscillation with phase), each with a
    [t_start, t_stop) window, sampled before, during and after the window (velocity-Verlet, whose
    last wall update is at scene.time). Tolerance 1e-12 m on 0.1 m coordinates: the engine uses the
    same closed forms, so only rounding (~1e-17 m) separates them."""
    for t, got, want in _pose_run(kind, "velocity_verlet"):
        assert np.abs(got - want).max() < 1e-12, f"{kind} at t = {t}: {np.abs(got - want).max():.3e} m"


def test_wall_pose_at_scene_time_with_leapfrog():
    """Same check as above with leapfrog; tolerance 1e-12 m."""
    for t, got, want in _pose_run("translation", "leapfrog"):
        assert np.abs(got - want).max() < 1e-12, f"t = {t}: {np.abs(got - want).max():.3e} m"


def test_rotating_plane_pose():
    """A plane rotated about the x axis through (0, 0, 0.01) at 2 rad/s for 0.05 s: the quad that
    wall_meshes() draws for it has the rotated normal and a centre on the rotated point. Tolerance
    1e-12 (closed forms, rounding only); velocity-Verlet for a pose at scene.time."""
    s, g, w = make_scene(gravity=(0, 0, 0))
    p = s.add_plane((0, 0, 0), (0, 0, 1), w)
    s.set_rotation(p, center=(0, 0, 0.01), axis=(1, 0, 0), angular_speed=2.0, t_start=0.0, t_stop=0.05)
    s.add_spheres([[1.0, 1.0, 1.0]], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.integrator = "velocity_verlet"
    s.run(duration=0.1)
    V, T = s.wall_meshes()[p]
    n = unit(np.cross(V[T[0][1]] - V[T[0][0]], V[T[0][2]] - V[T[0][0]]))
    ang = 2.0 * 0.05
    want_n = np.array([0, -math.sin(ang), math.cos(ang)])
    want_p = np.array([0, 0, 0.01]) + _rotate(np.array([[0, 0, -0.01]]), (1, 0, 0), ang)[0]
    assert np.abs(n - want_n).max() < 1e-12
    assert abs((V.mean(axis=0) - want_p) @ want_n) < 1e-12


@pytest.mark.parametrize("floor", ["plane", "mesh"])
@pytest.mark.parametrize("rotation", ["blocked", "free"])
def test_moving_floor_carries_sphere(floor, rotation):
    """A sphere resting on a floor that translates at V = 0.1 m/s along x from t = 0.05 to 0.3 s
    (mu = 0.5). Rotations blocked: carried at V. Free: it ends rolling without slip on the floor,
    v = V / (1 + (r - delta)^2 m / I) = V / (1 + 2.5 (1 - delta/r)^2) (the engine's lever arm is
    r - delta), about 2/7 V. After the floor stops, friction brings the sphere to rest.
    Tolerances: 1e-6 relative on the carried speed (steady state, no tangential force, the
    transient is damped out after 0.2 s; measured 0 and 1.6e-15); 1e-9 m/s residual speed after
    stopping (measured 1e-16)."""
    V = 0.1
    s, g, w = make_scene()
    if floor == "plane":
        wid = s.add_plane((0, 0, 0), (0, 0, 1), w)
    else:
        wid = s.add_mesh(*rectangle_mesh((0, 0, 0), (0.5, 0, 0), (0, 0.5, 0)), w)
    m = sphere_mass()
    d_eq = hertz_overlap(s, g, w, m * G, R)
    ids = s.add_spheres([[0, 0, R - d_eq]], R, g)
    if rotation == "blocked":
        s.block_dofs(ids, "XYZ")
    s.set_translation(wid, velocity=(V, 0, 0), t_start=0.05, t_stop=0.3)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.29)
    v = s.velocities[0]
    if rotation == "blocked":
        want = V
    else:
        delta = wall_contacts(s)["overlap"][0]
        want = V / (1.0 + 2.5 * (1.0 - delta / R) ** 2)
        # rolling without slip on the floor: contact point moves with the floor
        w_y = s.angular_velocities[0][1]
        assert abs((v[0] - w_y * (R - delta)) / V - 1.0) < 1e-6
    assert abs(v[0] / want - 1.0) < 1e-6, f"v = {v}, want {want}"
    assert abs(v[1]) < 1e-9 and abs(v[2]) < 1e-9
    s.run(duration=0.2)
    assert np.abs(s.velocities[0]).max() < 1e-9


@pytest.mark.parametrize("floor", ["plane", "mesh"])
def test_turntable_gives_omega_cross_r(floor):
    """A sphere (rotations blocked, mu = 0.5) at 5 cm from the axis of a floor that starts turning
    at omega = 3 rad/s about z at t = 0.02 s (centripetal 0.45 m/s^2 < mu g, so it sticks): after
    0.3 s its velocity is omega x r. The plate stops at t = 0.4 s and the sphere stops with it.
    Tolerances: |v - omega x r| < 1e-3 omega rho (the tangential spring carries the centripetal load
    and its damped oscillation; measured 1.3e-5); radius drift < 1e-4 m (spring stretch, measured
    7.8e-6 m); residual speed after the stop < 1e-9 m/s (measured 1e-16)."""
    om = 3.0
    s, g, w = make_scene()
    if floor == "plane":
        wid = s.add_plane((0, 0, 0), (0, 0, 1), w)
    else:
        wid = s.add_mesh(*rectangle_mesh((0, 0, 0), (0.5, 0, 0), (0, 0.5, 0)), w)
    d_eq = hertz_overlap(s, g, w, sphere_mass() * G, R)
    ids = s.add_spheres([[0.05, 0, R - d_eq]], R, g)
    s.block_dofs(ids, "XYZ")
    s.set_rotation(wid, center=(0, 0, 0), axis=(0, 0, 1), angular_speed=om, t_start=0.02, t_stop=0.4)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.3)
    x, v = s.positions[0], s.velocities[0]
    want = np.cross([0, 0, om], x)
    assert np.linalg.norm(v - want) < 1e-3 * om * 0.05, f"v = {v}, omega x r = {want}"
    assert abs(np.hypot(x[0], x[1]) - 0.05) < 1e-4
    assert np.hypot(x[0], x[1]) > 0.0 and math.atan2(x[1], x[0]) > 0.5  # it went round with the plate
    s.run(duration=0.3)
    assert np.linalg.norm(s.velocities[0]) < 1e-9


@pytest.mark.parametrize("floor", ["plane", "mesh"])
@pytest.mark.parametrize("gamma", [0.5, 2.0])
def test_vibrating_floor_throws_sphere_only_above_one_g(floor, gamma):
    """A floor oscillating vertically, z = A sin(omega tau), at 20 Hz with A = gamma g / omega^2 from
    t = 0.05 to 0.3 s. Gamma = A omega^2 / g = 0.5: the sphere never leaves it (a wall contact at
    every step, and never above the floor), and once the start transient has decayed (tau > 0.05 s)
    the normal force follows the quasi-static m (g + a_floor(t)) within 3 % of m g (20 Hz is far below
    the ~1 kHz contact frequency; measured 1.1 %). Gamma = 2: it is thrown: more than 20 % of the steps
    without contact and a gap above the floor of more than 0.2 A (measured: 78 % and 1.83 A).
    Velocity-Verlet so that contacts, positions and the floor pose refer to the same time."""
    f_hz = 20.0
    om = 2 * math.pi * f_hz
    A = gamma * G / om ** 2
    s, g, w = make_scene()
    if floor == "plane":
        wid = s.add_plane((0, 0, 0), (0, 0, 1), w)
    else:
        wid = s.add_mesh(*rectangle_mesh((0, 0, 0), (0.5, 0, 0), (0, 0.5, 0)), w)
    m = sphere_mass()
    d_eq = hertz_overlap(s, g, w, m * G, R)
    s.add_spheres([[0, 0, R - d_eq]], R, g)
    s.set_oscillation(wid, amplitude=(0, 0, A), frequency_hz=f_hz, t_start=0.05, t_stop=0.3)
    s.dt = s.rayleigh_time_step(0.2)
    s.integrator = "velocity_verlet"
    s.run(duration=0.05)
    steps = int(0.25 / s.dt)
    no_contact, max_gap, max_dev = 0, -1.0, 0.0
    for _ in range(steps):
        s.run(steps=1)
        wc = wall_contacts(s)
        zf = s.wall_meshes()[wid][0][:, 2].mean()
        assert abs(zf - A * math.sin(om * (s.time - 0.05))) < 1e-12
        max_gap = max(max_gap, s.positions[0][2] - R - zf)
        if len(wc["i"]) == 0:
            no_contact += 1
        elif s.time - 0.05 > 0.05:
            a_floor = -A * om ** 2 * math.sin(om * (s.time - 0.05))
            max_dev = max(max_dev, abs(wc["normal_force"].sum() - m * (G + a_floor)) / (m * G))
    if gamma < 1:
        assert no_contact == 0, f"lost contact in {no_contact} of {steps} steps"
        assert max_gap <= 0.0
        assert max_dev < 0.03, f"normal force deviates from m (g + a_floor) by {max_dev:.3f} m g"
    else:
        assert no_contact > 0.2 * steps, f"{no_contact} of {steps} steps without contact"
        assert max_gap > 0.2 * A


# ============================================================================ 3. contact detection

def _cloud(n, rmin, seed):
    """Polydisperse cloud (radii rmin..3 rmin), built by attaching spheres to earlier ones at
    overlaps of up to 1 % of the smaller radius (or gaps of as much), plus 10 % placed at random."""
    rng = np.random.default_rng(seed)
    radii = rng.uniform(rmin, 3 * rmin, n)
    X = np.zeros((n, 3))
    k = 1
    while k < n:
        if rng.random() < 0.9:
            j = rng.integers(k)
            d = unit(rng.normal(size=3))
            x = X[j] + d * (radii[j] + radii[k] - min(radii[j], radii[k]) * rng.uniform(-0.01, 0.01))
        else:
            x = rng.uniform(-1, 1, 3) * rmin * n ** (1 / 3) * 2
        ov = radii[:k] + radii[k] - np.linalg.norm(X[:k] - x, axis=1)
        if np.all(ov < 0.015 * np.minimum(radii[:k], radii[k])):
            X[k] = x
            k += 1
    return X, radii


def _brute_force_pairs(X, radii):
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < radii[:, None] + radii[None, :], 1))
    return set(zip(i.tolist(), j.tolist())), {(a, b): radii[a] + radii[b] - d[a, b] for a, b in zip(i, j)}


@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
@pytest.mark.parametrize("skin", [0.0, 1e-6, None, 0.05])
def test_contact_list_equals_brute_force(skin, integrator):
    """300 spheres (size ratio 3, ~140 initial contacts, zero gravity) converging at ~0.2 m/s: the
    engine's sphere-sphere contact list equals an O(N^2) overlap search at the positions where the
    forces were evaluated (leapfrog: before the last drift; velocity-Verlet: the current ones),
    initially and after 60 ... 300 steps, for skin 0 (rebuild every step), 1e-6 m, the default
    (0.1 r_min) and 0.05 m (~8 r_max: every pair is a neighbour, one build).
    Tolerances: the pair sets must be identical (an exact test; distances are never within rounding
    of r_i + r_j here); overlaps equal within 1e-15 m (the same arithmetic in a different order).
    max_overlap_fraction is raised to 0.5: this test is about detection, not stiffness."""
    X, radii = _cloud(300, 0.002, seed=1)
    s, g, w = make_scene(gravity=(0, 0, 0))
    rng = np.random.default_rng(2)
    s.add_spheres(X, radii, g, velocities=-10.0 * X + 0.1 * rng.normal(size=X.shape))
    s.dt = s.rayleigh_time_step(0.2)
    if skin is not None:
        s.skin = skin
    s.max_overlap_fraction = 0.5
    s.integrator = integrator
    seen = []
    for k in range(6):
        if k:
            s.run(steps=59)
        before = s.positions
        s.run(steps=1)
        at = s.positions if integrator == "velocity_verlet" else before
        c = s.contacts()
        sel = c["j"] >= 0
        eng = set(zip(c["i"][sel].tolist(), c["j"][sel].tolist()))
        ref, ref_ov = _brute_force_pairs(at, radii)
        assert eng == ref, (f"step {s.steps}: engine-only {sorted(eng - ref)[:5]}, "
                            f"missed {sorted(ref - eng)[:5]}")
        for i, j, ov in zip(c["i"][sel], c["j"][sel], c["overlap"][sel]):
            assert abs(ov - ref_ov[(i, j)]) < 1e-15
        seen.append(len(eng))
    assert min(seen) > 30 and max(seen) > 100  # the test exercised a changing, non-trivial contact set
    if skin == 0.0:
        assert s.neighbour_builds >= s.steps
    if skin == 0.05:
        assert s.neighbour_builds == 1


# ============================================================================ 4. determinism

def _packing_scene(threads, integrator="leapfrog", gravity=(0.0, 0.0, -G)):
    """~200 frictional spheres in an oscillating open box, touching from the start (overlaps up to
    2 % of r), with random velocities and spins; sphere-sphere and sphere-mesh contacts, sliding."""
    s, g, w = make_scene(gravity=gravity, restitution=0.3, mu_s=0.6, mu_d=0.4)
    rng = np.random.default_rng(5)
    xs = (np.arange(7) - 3) * 0.0099
    X = np.array([[x, y, 0.005 + 0.0099 * k] for x in xs for y in xs for k in range(4)])
    radii = rng.uniform(0.0045, 0.005, len(X))
    X[:, 2] += radii - 0.005 - 1e-5
    s.add_spheres(X, radii, g, velocities=0.2 * rng.normal(size=X.shape),
                  angular_velocities=5.0 * rng.normal(size=X.shape))
    box = s.add_mesh(*open_box_mesh((-0.0346, -0.0346, 0.0), (0.0346, 0.0346, 0.08)), w)
    s.set_oscillation(box, amplitude=(0.002, 0.0, 0.001), frequency_hz=10.0)
    s.dt = s.rayleigh_time_step(0.2)
    s.threads = threads
    s.integrator = integrator
    return s


def _state(s):
    return [s.positions, s.velocities, s.angular_velocities, s.orientations]


@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
def test_determinism_runs_and_threads(integrator):
    """The same scene run twice with 1 thread, and once with 2 threads, gives bitwise identical
    positions, velocities, angular velocities and orientations after 300 steps (the engine
    computes pair forces per pair and gathers them per sphere in a fixed order, so the thread count
    must not change a bit). Tolerance: exact (np.array_equal)."""
    steps = 300  # kept short: with 2 OpenMP threads on a loaded 2-core machine a step costs ~10 ms
    a = _packing_scene(1, integrator).run(steps=steps)
    c0 = a.contacts()
    assert (c0["j"] >= 0).sum() > 100 and (c0["j"] < 0).sum() > 20 and c0["sliding"].sum() > 0
    b = _packing_scene(1, integrator).run(steps=steps)
    t2 = _packing_scene(2, integrator).run(steps=steps)
    for x, y, name in zip(_state(a), _state(b), ("positions", "velocities", "angular_velocities", "orientations")):
        assert np.array_equal(x, y), f"threads=1 twice: {name} differ by {np.abs(x - y).max():.3e}"
    for x, y, name in zip(_state(a), _state(t2), ("positions", "velocities", "angular_velocities", "orientations")):
        assert np.array_equal(x, y), f"threads=1 vs 2: {name} differ by {np.abs(x - y).max():.3e}"
    np.testing.assert_array_equal(a.forces, t2.forces)


# ============================================================================ 5. checkpoint

def _checkpoint_scene(integrator, gravity=(1.5, 0.0, -G)):
    """The packing plus three single spheres on the plane z = -0.2 under tilted gravity (slope
    8.7 deg): one sticking (static tangential spring), one sliding (rotations blocked, launched at
    0.5 m/s against the slope), one resting on another (frictional sphere-sphere contact)."""
    s = _packing_scene(1, integrator, gravity=gravity)
    g, w = s.material_id("g"), s.material_id("w")
    s.add_plane((0, 0, -0.2), (0, 0, 1), w)
    d = 1.75e-5
    z = -0.2 + R - d
    ids = s.add_spheres([[0.2, 0, z], [0.3, 0, z], [0.4, 0, z], [0.4, 0, z + 2 * R - 2 * d]], R, g,
                        velocities=[[0, 0, 0], [-0.5, 0, 0], [0, 0, 0], [0, 0, 0]])
    s.block_dofs(ids[1:2], "XYZ")
    return s


def _checkpoint_roundtrip(tmp_path, integrator, n1=250, n2=400):
    ref = _checkpoint_scene(integrator).run(steps=n1)
    c = ref.contacts()
    path = str(tmp_path / "ck.npz")
    ref.save_checkpoint(path)
    ref.run(steps=n2)
    back = ye.Scene.load_checkpoint(path)
    back.run(steps=n2)
    return ref, back, c, path


@pytest.mark.parametrize("integrator", [
    "leapfrog",
    "velocity_verlet"])
def test_checkpoint_restart_is_bitwise(tmp_path, integrator):
    """save_checkpoint at step 250, load_checkpoint, continue 400 steps: positions, velocities, spins
    and orientations are bitwise equal to the uninterrupted run (tolerance: exact -- the saved state
    is the full state at a step boundary, forces are recomputed from it in the same order, so
    nothing should differ; the restored run rebuilds its neighbour list at another step, which only
    adds or drops zero-force pairs). The checkpoint holds sliding and sticking contacts with
    non-zero tangential springs (sphere-sphere, sphere-mesh, sphere-plane), and a restart with those
    springs zeroed is shown to differ, so the histories are what is being checked."""
    ref, back, c, path = _checkpoint_roundtrip(tmp_path, integrator)
    ft = np.linalg.norm(c["tangential_force"], axis=1)
    ss, sw = c["j"] >= 0, c["j"] < 0
    assert (ft[ss] > 0).sum() > 50 and (ft[sw] > 0).sum() > 10
    assert c["sliding"][ss].sum() > 0 and c["sliding"][sw].sum() > 0
    assert (c["sliding"][sw] == 0).sum() > 0
    assert back.steps == ref.steps and back.time == ref.time
    for x, y, name in zip(_state(ref), _state(back), ("positions", "velocities", "angular_velocities", "orientations")):
        assert np.array_equal(x, y), f"{name} differ by {np.abs(x - y).max():.3e}"

    # sensitivity: the same restart without the tangential histories does not reproduce the run
    z = dict(np.load(path))
    z["contact_ft"] = np.zeros_like(z["contact_ft"])
    z["contact_flags"] = np.zeros_like(z["contact_flags"])
    path0 = path.replace(".npz", "_nohist.npz")
    np.savez(path0, **z)
    nohist = ye.Scene.load_checkpoint(path0)
    nohist.run(steps=400)
    assert np.abs(nohist.positions - ref.positions).max() > 1e-9


def test_checkpoint_keeps_gravity_set_after_construction(tmp_path):
    """Gravity changed through the property before saving must survive the checkpoint (exact)."""
    s, g, w = make_scene()
    s.gravity = (1.5, 0.0, -G)
    s.add_spheres([[0, 0, 0.1]], R, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=10)
    s.save_checkpoint(str(tmp_path / "g.npz"))
    back = ye.Scene.load_checkpoint(str(tmp_path / "g.npz"))
    np.testing.assert_array_equal(back.gravity, s.gravity)


# ============================================================================ 6. errors

def test_time_step_above_rayleigh_time_raises_physics_error():
    s, g, w = make_scene()
    s.add_spheres([[0, 0, 0.1]], R, g)
    s.dt = 1.5 * s.rayleigh_time()
    with pytest.raises(ye.PhysicsError, match="time step"):
        s.run(steps=1)


@pytest.mark.parametrize("target", ["wall", "sphere"])
def test_fast_impact_raises_overlap_error(target):
    """A sphere hitting a plane at 10 m/s (or two spheres colliding head-on at 2 x 10 m/s) overlaps
    by far more than max_overlap_fraction = 0.05 of the radius in one step (Hertz would allow
    ~0.25 r at that speed for E = 1e7 Pa) -> PhysicsError naming the overlap."""
    s, g, w = make_scene(gravity=(0, 0, 0))
    if target == "wall":
        s.add_plane((0, 0, 0), (0, 0, 1), w)
        s.add_spheres([[0, 0, R + 1e-4]], R, g, velocities=[[0, 0, -10.0]])
    else:
        s.add_spheres([[0, 0, 0], [2 * R + 1e-4, 0, 0]], R, g, velocities=[[10.0, 0, 0], [-10.0, 0, 0]])
    s.dt = s.rayleigh_time_step(0.2)
    with pytest.raises(ye.PhysicsError, match="overlap") as ei:
        s.run(steps=50)
    assert "max_overlap_fraction" in str(ei.value)


def _err_scene():
    return make_scene()


@pytest.mark.parametrize("what, call, word", [
    ("negative radius", lambda s, g, w: s.add_spheres([[0, 0, 0]], -0.01, g), "radii"),
    ("zero radius", lambda s, g, w: s.add_spheres([[0, 0, 0]], 0.0, g), "radii"),
    ("restitution 0", lambda s, g, w: s.set_interaction(g, w, restitution=0.0, friction_static=0.5), "restitution"),
    ("restitution > 1", lambda s, g, w: s.set_interaction(g, w, restitution=1.01, friction_static=0.5), "restitution"),
    ("mu_d > mu_s", lambda s, g, w: s.set_interaction(g, w, restitution=0.5, friction_static=0.5,
                                                      friction_dynamic=0.6), "friction_dynamic"),
    ("rolling model", lambda s, g, w: s.set_interaction(g, w, restitution=0.5, friction_static=0.5,
                                                        rolling_model="B"), "rolling_model"),
    ("triangle index", lambda s, g, w: s.add_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], w), "index"),
    ("negative triangle index", lambda s, g, w: s.add_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, -1]], w),
     "index"),
    ("collinear triangle", lambda s, g, w: s.add_mesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], w),
     "degenerate"),
    ("repeated vertex", lambda s, g, w: s.add_mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 1]], w),
     "degenerate"),
    ("material id", lambda s, g, w: s.add_plane((0, 0, 0), (0, 0, 1), 7), "material"),
])
def test_bad_input_raises_value_error_naming_field(what, call, word):
    s, g, w = _err_scene()
    with pytest.raises(ValueError, match=word):
        call(s, g, w)


@pytest.mark.parametrize("wall_material", [False, True])
def test_missing_interaction_raises_value_error(wall_material):
    """No parameters for a material pair that can touch -> ValueError naming both materials."""
    s = ye.Scene()
    a = s.add_material("sand", 2600, 1e7, 0.3)
    b = s.add_material("steel", 7800, 2e11, 0.3)
    s.set_interaction(a, a, restitution=0.5, friction_static=0.5)
    s.add_spheres([[0, 0, 0.1]], R, a)
    if wall_material:
        s.add_plane((0, 0, 0), (0, 0, 1), b)
    else:
        s.add_spheres([[0.1, 0, 0.1]], R, b)
        s.set_interaction(b, b, restitution=0.5, friction_static=0.5)
    s.dt = s.rayleigh_time_step(0.2)
    with pytest.raises(ValueError, match="no interaction set for materials 'sand' and 'steel'"):
        s.run(steps=1)


def test_wall_id_out_of_range_raises_value_error():
    s, g, w = _err_scene()
    s.add_plane((0, 0, 0), (0, 0, 1), w)
    with pytest.raises(ValueError, match="wall"):
        s.set_translation(99, velocity=(1, 0, 0))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_velocity_raises_value_error(bad):
    s, g, w = _err_scene()
    s.add_spheres([[0, 0, 0.1], [0.1, 0, 0.1]], R, g)
    v = np.zeros((2, 3))
    v[1, 0] = bad
    with pytest.raises(ValueError, match="velocities"):
        s.set_velocities(v)
    np.testing.assert_array_equal(s.velocities, 0.0)  # nothing was written


# ============================================================================ 7. STL

def write_ascii_stl(path, V, T):
    with open(path, "w") as f:
        f.write("solid test\n")
        for t in T:
            a, b, c = V[t]
            n = np.cross(b - a, c - a)
            nn = np.linalg.norm(n)
            n = n / nn if nn > 0 else n
            f.write(f"  facet normal {n[0]:.9e} {n[1]:.9e} {n[2]:.9e}\n    outer loop\n")
            for p in (a, b, c):
                f.write(f"      vertex {p[0]:.12e} {p[1]:.12e} {p[2]:.12e}\n")
            f.write("    endloop\n  endfacet\n")
        f.write("endsolid test\n")


def write_binary_stl(path, V, T):
    with open(path, "wb") as f:
        f.write(b"binary STL written by test_engine_mechanics".ljust(80, b" "))
        f.write(struct.pack("<I", len(T)))
        for t in T:
            a, b, c = V[t]
            f.write(struct.pack("<12fH", *np.cross(b - a, c - a), *a, *b, *c, 0))


@pytest.mark.parametrize("fmt", ["ascii", "binary"])
def test_stl_mesh_welded_and_carries_resting_sphere(tmp_path, fmt):
    """A 4x4 grid (25 vertices, 32 triangles; STL stores 96 vertex copies) written as ASCII or
    binary STL: add_stl welds it back to 25 vertices and 32 triangles, the vertices equal the
    source exactly (multiples of 1/32 m: exact in float32 and in the decimal text), and a
    sphere settles on it with one contact carrying its weight (1e-6 relative, as the resting test;
    the sphere sits over a shared vertex so welding matters for the shadow rule)."""
    V, T = flat_grid(4, 0.0625)  # coordinates multiples of 1/32: exact in float32 and in decimal
    path = str(tmp_path / f"grid_{fmt}.stl")
    (write_ascii_stl if fmt == "ascii" else write_binary_stl)(path, V, T)
    s, g, w = make_scene()
    wid = s.add_stl(path, w)
    Vs, Ts = s.wall_meshes()[wid]
    assert Vs.shape == (25, 3) and Ts.shape == (32, 3)
    assert {tuple(p) for p in Vs} == {tuple(p) for p in V}
    s.add_spheres([[0.0, 0.0, R + 2e-4]], R, g)  # (0, 0) is the grid's central vertex
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.4)
    m = sphere_mass()
    assert len(wall_contacts(s)["i"]) == 1
    assert abs(s.forces[0][2] / (m * G) - 1) < 1e-6
    # scale: an STL in mm read with scale = 1e-3 gives the same mesh
    path_mm = str(tmp_path / f"grid_mm_{fmt}.stl")
    (write_ascii_stl if fmt == "ascii" else write_binary_stl)(path_mm, V * 1000.0, T)
    s2, _, w2 = make_scene()
    wid2 = s2.add_stl(path_mm, w2, scale=1e-3)
    np.testing.assert_allclose(np.sort(s2.wall_meshes()[wid2][0], axis=0), np.sort(Vs, axis=0), rtol=0, atol=1e-15)


def _bad_stls(tmp_path):
    V, T = flat_grid(2, 0.05)
    out = {}
    p = str(tmp_path / "repeated_vertex.stl")
    write_ascii_stl(p, V, np.vstack([T, [[0, 0, 1]]]))
    out["repeated_vertex_ascii"] = p
    p = str(tmp_path / "repeated_vertex_bin.stl")
    write_binary_stl(p, V, np.vstack([T, [[0, 0, 1]]]))
    out["repeated_vertex_binary"] = p
    V3 = np.vstack([V, [[-0.05, 0.2, 0.0]]])  # collinear with vertices 0 and 1 (x = -0.05)
    p = str(tmp_path / "collinear.stl")
    write_ascii_stl(p, V3, np.vstack([T, [[0, 1, len(V3) - 1]]]))
    out["collinear"] = p
    p = str(tmp_path / "garbage.stl")
    with open(p, "w") as f:
        f.write("solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0\n  endloop\nendsolid\n")
    out["garbage_ascii"] = p
    good = str(tmp_path / "good.stl")
    write_binary_stl(good, V, T)
    p = str(tmp_path / "truncated.stl")
    with open(good, "rb") as f, open(p, "wb") as g:
        g.write(f.read()[:150])
    out["truncated_binary"] = p
    p = str(tmp_path / "empty.stl")
    open(p, "wb").close()
    out["empty"] = p
    out["missing"] = str(tmp_path / "does_not_exist.stl")
    return out


@pytest.mark.parametrize("case", ["repeated_vertex_ascii", "repeated_vertex_binary", "collinear",
                                  "garbage_ascii", "truncated_binary", "empty", "missing"])
def test_bad_stl_raises_value_error_naming_file(tmp_path, case):
    path = _bad_stls(tmp_path)[case]
    s, g, w = make_scene()
    with pytest.raises(ValueError) as ei:
        s.add_stl(path, w)
    assert os.path.basename(path) in str(ei.value)
    if case.startswith(("repeated", "collinear")):
        assert "degenerate" in str(ei.value)
    assert s.num_walls == 0


# ============================================================================ 8. VTK

def test_vtk_write_step_counts(tmp_path):
    """write_step for a scene with an open-box mesh (8 vertices, 10 triangles), a plane (drawn as a
    2-triangle quad) and 30 spheres: VTK's XML readers see 30 points with radius/velocity arrays in
    the .vtu and 12 points / 12 triangles with wall_id 0 x 10, 1 x 2 in the .vtp; the .pvd series
    lists both steps at their times. Coordinates equal the scene's (exact: written as float64)."""
    import vtkmodules.vtkIOXML as vtkIOXML  # python3-vtk9, installed by tools/setup.sh
    from vtkmodules.util.numpy_support import vtk_to_numpy
    import xml.etree.ElementTree as ET

    s, g, w = make_scene()
    s.add_mesh(*open_box_mesh((-0.05, -0.05, 0), (0.05, 0.05, 0.1)), w)
    s.add_plane((0, 0, -0.01), (0, 0, 1), w)
    X = np.array([[x, y, z] for x in (-0.03, -0.01, 0.01) for y in (-0.02, 0.0, 0.02, 0.04)
                  for z in (0.006, 0.03, 0.06)][:30])
    assert len(X) == 30
    s.add_spheres(X, 0.005, g)
    s.dt = s.rayleigh_time_step(0.2)
    s.integrator = "velocity_verlet"
    out = tmp_path / "vtk"
    times = []
    for i in range(2):
        s.run(steps=20)
        ye.vtk.write_step(s, str(out), i)
        times.append(s.time)
    r = vtkIOXML.vtkXMLUnstructuredGridReader()
    r.SetFileName(str(out / "spheres_000001.vtu"))
    r.Update()
    ug = r.GetOutput()
    assert ug.GetNumberOfPoints() == 30 and ug.GetNumberOfCells() == 30
    np.testing.assert_array_equal(vtk_to_numpy(ug.GetPoints().GetData()), s.positions)
    np.testing.assert_array_equal(vtk_to_numpy(ug.GetPointData().GetArray("radius")), s.radii)
    assert vtk_to_numpy(ug.GetPointData().GetArray("velocity")).shape == (30, 3)
    p = vtkIOXML.vtkXMLPolyDataReader()
    p.SetFileName(str(out / "walls_000001.vtp"))
    p.Update()
    pd = p.GetOutput()
    assert pd.GetNumberOfPoints() == 8 + 4 and pd.GetNumberOfPolys() == 10 + 2
    wid = vtk_to_numpy(pd.GetCellData().GetArray("wall_id"))
    assert (wid == 0).sum() == 10 and (wid == 1).sum() == 2
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetPoints().GetData())[:8], s.wall_meshes()[0][0])
    for name in ("spheres.pvd", "walls.pvd"):
        ds = ET.parse(out / name).getroot().find("Collection").findall("DataSet")
        assert [float(d.get("timestep")) for d in ds] == pytest.approx(times, rel=1e-15)
        assert len(ds) == 2
