"""Conveyor-belt surfaces (Scene.set_surface_velocity), issue 13 item 4: "belt velocity transferred to a
resting sphere as friction predicts".

A sphere (r = 10 mm) set at rest on a plane belt moving at V = 1 m/s, friction mu = 0.5, no rolling
resistance. Rigid-body theory: it slides while kinetic friction mu m g accelerates it (a = mu g) and
spins it backwards (alpha = 5 mu g / (2 r)), until its contact point moves with the belt at
t* = 2 V / (7 mu g) = 58.2 ms; from then it rolls without slip at v = 2 V / 7 = 0.2857 m/s. Expected
(fixed before the run): final velocity within 1 % of 2V/7, the time the slip ends within 5 % of t*
(the Hertz-Mindlin tangential spring makes the end of slip gradual over a few spring periods), and the
belt does work on the sphere (wall_work > 0) equal to its kinetic energy plus the friction loss
(balance within 1e-3 of the work).
"""

import numpy as np
import pytest

from yadeext.core.scene import Scene

V, MU, R, G = 1.0, 0.5, 0.01, 9.81


def _ore_on_steel(mu):
    """A scene with gravity, the test ore and a steel wall material, friction mu between any two."""
    s = Scene(gravity=(0, 0, -G))
    s.add_material("ore", 2600.0, 1e8, 0.3)
    s.add_material("steel", 7800.0, 2e9, 0.3)
    s.set_interaction("ore", "steel", restitution=0.3, friction_static=mu)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=mu)
    return s


def _run(duration=0.15):
    s = Scene(gravity=(0, 0, -G))
    s.add_material("ore", 2600.0, 1e8, 0.3)
    s.add_material("belt", 1200.0, 1e8, 0.45)
    s.set_interaction("ore", "belt", restitution=0.3, friction_static=MU)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=MU)
    belt = s.add_plane((0, 0, 0), (0, 0, 1), "belt")
    s.set_surface_velocity(belt, (V, 0, 0))
    # resting on the belt at its static overlap (placed a hair above, it settles in microseconds)
    s.add_spheres([[0, 0, R]], R, "ore")
    s.dt = s.rayleigh_time_step(0.2)
    t, v = [], []
    step = 0.001
    while s.time < duration - 1e-12:
        s.run(duration=step)
        t.append(s.time)
        v.append(s.velocities[0, 0])
    return s, np.array(t), np.array(v)


def test_a_belt_accelerates_a_resting_sphere_as_friction_predicts():
    s, t, v = _run()
    v_final, t_star = 2 * V / 7, 2 * V / (7 * MU * G)
    assert abs(v[-1] - v_final) / v_final < 0.01, v[-1]
    # sliding phase: a = mu g
    early = t < 0.5 * t_star
    a = np.polyfit(t[early], v[early], 1)[0]
    assert abs(a - MU * G) / (MU * G) < 0.02, a
    # end of slip: where v reaches 99 % of its final value, against the rigid-body t* (v rises linearly to it)
    t_end = t[np.argmax(v >= 0.99 * v_final)] + 0.01 * t_star
    assert abs(t_end - t_star) / t_star < 0.05, (t_end, t_star)
    e = s.energy()
    assert e["wall_work"] > 0
    assert abs(e["balance_error"]) < 1e-3 * e["wall_work"]


def test_surface_velocity_of_a_plane_must_be_tangent():
    s = Scene()
    s.add_material("belt", 1200.0, 1e8, 0.45)
    w = s.add_plane((0, 0, 0), (0, 0, 1), "belt")
    with pytest.raises(ValueError, match="tangent"):
        s.set_surface_velocity(w, (0, 0, 1.0))


def test_torque_of_a_resting_load_on_a_rotating_mesh_is_the_analytic_moment():
    """A square plate mesh turning about the y axis through the origin (5e-4 rad/s: it turns, the load
    stays put), a sphere resting on it at x = 0.12 m: the torque about the axis is m g x (issue 13
    item 4, "torque of a known load on a rotating mesh vs the analytic moment"), within 1e-4."""
    from yadeext.core.geometry_primitives import rectangle_mesh
    s = _ore_on_steel(0.8)
    v, t = rectangle_mesh((0, 0, 0), (0.2, 0, 0), (0, 0.2, 0))
    plate = s.add_mesh(v, t, "steel")
    s.set_rotation(plate, (0, 0, 0), (0, 1, 0), 5e-4)
    x = 0.12
    s.add_spheres([[x, 0, R]], R, "ore")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.2)
    m = s.masses[0]
    torque = s.wall_torque(plate)
    assert torque[1] == pytest.approx(m * G * s.positions[0, 0], rel=1e-4)
    assert s.positions[0, 0] == pytest.approx(x, abs=1e-4)
    assert abs(torque[0]) < 1e-6 * m * G * x and abs(torque[2]) < 1e-6 * m * G * x


# ------------------------------------------------------------------------------ torque-limited drives
# A plate from the axis (y, through the origin) to x = 0.4 m, driven about -y (which lifts its free
# end), with a sphere (rotations blocked, friction 0.9) resting on it at x = 0.3 m: a load torque
# m g x cos(theta) against the drive. Motor: linear curve, stall torque T_s, no-load speed 1 rad/s,
# shaft inertia 1e-4 kg m^2. Fixed before the run: with T_s = 1.05 m g x the drive runs at
# w0 (1 - m g x / T_s) (x the load's current distance from the axis; within 2 %) and never stalls (stall
# fraction 0.01); with T_s = 0.95 m g x it stalls (one "stall" event) and stays locked
# (omega 0, the shaft not back-driven). The first run read 3.7 % high after 0.1 s: still in the transient,
# because the load's own inertia m x^2 = 9.6e-4 kg m^2 makes the time constant (I + m x^2) w0 / T_s = 31 ms,
# not the shaft's 3 ms the design assumed; the runs are 0.3 s (10 time constants), and the stall, first
# asked within 10 ms, is asked within 0.1 s (it came at 29 ms: the drive starts at its no-load speed and
# the load decelerates shaft and load together at m g x / (I + m x^2) = 30 rad/s^2).

def _driven_plate(stall_ratio, duration=0.3):
    from yadeext.core.geometry_primitives import rectangle_mesh
    s = _ore_on_steel(0.9)
    v, t = rectangle_mesh((0.2, 0, 0), (0.2, 0, 0), (0, 0.1, 0))
    plate = s.add_mesh(v, t, "steel")
    ids = s.add_spheres([[0.3, 0, R]], R, "ore")
    s.block_dofs(ids, "XYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)                                  # settle on the still plate
    m, x = s.masses[0], s.positions[0, 0]
    load = m * G * x
    s.set_drive(plate, (0, 0, 0), (0, -1, 0), 1e-4, stall_ratio * load, 1.0, initial_speed_rad_s=1.0,
                stall_speed_fraction=0.01)
    s.run(duration=duration)
    return s, plate, m, stall_ratio * load


def test_a_drive_stronger_than_its_load_runs_at_the_predicted_speed():
    s, plate, m, t_s = _driven_plate(1.05)
    st = s.drive_state(plate)
    theta = st["angle"]
    # the load's moment is m g times its horizontal distance from the axis (its x now, the plate turned)
    want = 1.0 * (1 - m * G * s.positions[0, 0] / t_s)
    assert st["omega"] == pytest.approx(want, rel=0.02), (st, want)
    assert -st["load_torque"] == pytest.approx(m * G * s.positions[0, 0], rel=0.02)
    assert s.drive_events() == [] and not st["stalled"]
    assert theta > 0.0                                    # it turned (and lifted the load)


def test_a_drive_weaker_than_its_load_stalls_and_stays_locked():
    s, plate, m, t_s = _driven_plate(0.95)
    st = s.drive_state(plate)
    ev = s.drive_events()
    assert [e["kind"] for e in ev] == ["stall"], ev
    assert ev[0]["time"] - 0.02 < 0.1
    assert st["omega"] == 0.0 and st["stalled"]
    assert -ev[0]["load_torque"] > 0.95 * m * G * 0.29


def test_bad_drive_input_is_refused():
    s = Scene()
    s.add_material("steel", 7800.0, 2e9, 0.3)
    w = s.add_plane((0, 0, 0), (0, 0, 1), "steel")
    for kw, word in (({"inertia_kg_m2": 0.0}, "inertia"), ({"stall_torque_N_m": -1.0}, "stall_torque"),
                     ({"initial_speed_rad_s": 5.0}, "initial_speed")):
        args = dict(inertia_kg_m2=1.0, stall_torque_N_m=1.0, no_load_speed_rad_s=1.0)
        args.update(kw)
        with pytest.raises(ValueError, match=word):
            s.set_drive(w, (0, 0, 0), (0, 1, 0), **args)


# ------------------------------------------------------------------------------ per-triangle loads, wear
# Issue 13 item 4. (a) A plate of 8 triangles (a 2 x 2 grid of squares, each split in two) with a
# column of 4 spheres standing on the centroid of 3 of them (x, y blocked, so they stand): the mean
# normal pressure of each loaded triangle = the column's weight / its area, of the others 0 (within
# 1e-3). (b) A plate pulled at a constant 0.2 m/s under a sphere held in x and y (free to settle in z,
# rotations blocked so it slides): Archard's F_n s (EDEM's (K/H) F s with K/H = 1) equals m g v t within
# 1 % (the bound), and the shear work mu m g v t within 1 %. (The first run started the sphere at
# x = 0.1 m: it slid off the plate's edge in the last steps and read -0.9 %; it starts at -0.2 m now.)

def _plate_grid(n=2, half=0.1):
    verts, tris = [], []
    h = 2 * half / n
    for a in range(n + 1):
        for b in range(n + 1):
            verts.append([-half + a * h, -half + b * h, 0.0])
    idx = lambda a, b: a * (n + 1) + b
    for a in range(n):
        for b in range(n):
            tris.append([idx(a, b), idx(a + 1, b), idx(a + 1, b + 1)])
            tris.append([idx(a, b), idx(a + 1, b + 1), idx(a, b + 1)])
    return np.array(verts), np.array(tris)


def test_static_columns_press_each_triangle_with_their_weight_over_its_area():
    s = _ore_on_steel(0.5)
    v, t = _plate_grid()
    plate = s.add_mesh(v, t, "steel")
    cent = v[t].mean(axis=1)
    loaded = [0, 3, 6]
    r = 0.004
    xs = [[cent[k, 0], cent[k, 1], r + 2 * r * j] for k in loaded for j in range(4)]
    ids = s.add_spheres(xs, r, "ore")
    s.block_dofs(ids, "xyXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.1)                       # settle
    s.set_wall_loads(True)
    k0 = s.steps
    s.run(duration=0.05)
    L = s.wall_loads(plate)
    w = 4 * s.masses[0] * G
    for k in range(len(t)):
        want = w / L["area_m2"][k] if k in loaded else 0.0
        assert L["normal_pressure_Pa"][k] == pytest.approx(want, rel=1e-3, abs=1e-9), (k, L["normal_pressure_Pa"])
    assert L["time_s"] == pytest.approx((s.steps - k0) * s.dt, rel=1e-12)


def test_archard_wear_of_a_sliding_sphere_is_f_times_s():
    mu = 0.4
    s = _ore_on_steel(mu)
    v, t = _plate_grid(n=4, half=0.3)
    plate = s.add_mesh(v, t, "steel")
    # the sphere held in x and y (rotations blocked: it slides), the plate pulled under it
    ids = s.add_spheres([[-0.2, 0.03, R]], R, "ore")   # 0.21 m of plate pass under it: it stays on the plate
    s.block_dofs(ids, "xyXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.05)
    speed = 0.2
    s.set_translation(plate, (-speed, 0, 0), t_start=s.time)
    s.run(duration=0.02)                      # the tangential spring reaches sliding
    s.set_wall_loads(True)
    s.run(duration=1.0)
    L = s.wall_loads(plate)
    m = s.masses[0]
    T = L["time_s"]
    assert L["normal_sliding_N_m"].sum() == pytest.approx(m * G * speed * T, rel=0.01)
    assert L["shear_work_J"].sum() == pytest.approx(mu * m * G * speed * T, rel=0.01)
    # the path crossed several triangles, each taking its share
    assert (L["normal_sliding_N_m"] > 0).sum() >= 3


def test_wall_loads_reach_paraview_as_cell_data(tmp_path):
    import vtkmodules.vtkIOXML as vtkIOXML  # python3-vtk9, installed by tools/setup.sh
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from yadeext.core import vtk as yvtk
    s = _ore_on_steel(0.5)
    v, t = _plate_grid()
    plate = s.add_mesh(v, t, "steel")
    s.add_plane((0, 0, -0.5), (0, 0, 1), "steel")           # a plane: no cell data of its own (zeros)
    s.add_spheres([[v[t[0]].mean(axis=0)[0], v[t[0]].mean(axis=0)[1], R]], R, "ore")
    s.dt = s.rayleigh_time_step(0.2)
    s.set_wall_loads(True)
    s.run(duration=0.05)
    _, wall_path = yvtk.write_step(s, str(tmp_path), 0)
    rd = vtkIOXML.vtkXMLPolyDataReader()
    rd.SetFileName(wall_path)
    rd.Update()
    cd = rd.GetOutput().GetCellData()
    p = vtk_to_numpy(cd.GetArray("normal_pressure_Pa"))
    assert p.shape == (len(t) + 2,)
    assert p[:len(t)] == pytest.approx(s.wall_loads(plate)["normal_pressure_Pa"])
    assert p[0] > 0 and np.all(p[len(t):] == 0)
    assert cd.GetArray("impacts") is not None and cd.GetArray("shear_work_J") is not None
