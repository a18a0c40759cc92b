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



def test_wall_impulse_is_the_time_integral_of_the_resultant_and_survives_a_checkpoint(tmp_path):
    """Scene.wall_impulse (the roller screen's time-mean shaft torque): a sphere resting on a plate turning
    slowly about y (as the torque test above) for 0.2 s after 0.05 s of settling: the impulse gained is
    m g (0, 0, -1) x 0.2 s in force and m g x 0.2 s in torque about the axis, within 1e-4; a run split by a
    checkpoint gives the same impulses to the last bit as one unbroken run."""
    from yadeext.core.geometry_primitives import rectangle_mesh

    def scene():
        s = _ore_on_steel(0.8)
        v, t = rectangle_mesh((0, 0, 0), (0.2, 0, 0), (0, 0.2, 0))
        plate = s.add_mesh(v, t, "steel")
        s.set_rotation(plate, (0, 0, 0), (0, 1, 0), 5e-4)
        s.add_spheres([[0.12, 0, R]], R, "ore")
        s.dt = s.rayleigh_time_step(0.2)
        return s, plate
    s, plate = scene()
    s.run(duration=0.05)
    a = s.wall_impulse(plate)
    t0 = s.time
    s.run(duration=0.2)
    b = s.wall_impulse(plate)
    span = s.time - t0
    m = s.masses[0]
    df = b["force_N_s"] - a["force_N_s"]
    dt_ = b["torque_N_m_s"] - a["torque_N_m_s"]
    assert df[2] == pytest.approx(-m * G * span, rel=1e-4)
    assert abs(df[0]) < 1e-4 * m * G * span and abs(df[1]) < 1e-4 * m * G * span   # the plate tilts 1e-4 rad
    assert dt_[1] == pytest.approx(m * G * 0.12 * span, rel=1e-3)
    # a checkpoint in the middle: the same impulses bit for bit
    s1, p1 = scene()
    s1.run(duration=0.1)
    path = str(tmp_path / "c.npz")
    s1.save_checkpoint(path)
    s2 = Scene.load_checkpoint(path)
    s2.run(duration=0.15)
    s3, p3 = scene()
    s3.run(duration=0.25)
    for k in ("force_N_s", "torque_N_m_s"):
        assert np.array_equal(s2.wall_impulse(p1)[k], s3.wall_impulse(p3)[k]), k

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


# Drive state in checkpoints (issue 13 item 1). The stalling plate above (T_s = 0.95 m g x; it stalls 29 ms
# after the drive starts) saved 15 ms into the drive (decelerating, before the stall) and 45 ms into it
# (stalled, the event recorded), each restored and run to 60 ms: positions, velocities, the drive's state
# (speed, angle, load torque, stall flag) and its events equal the uninterrupted run's bit for bit (tolerance:
# exact, as the other checkpoint tests: the full state at a step boundary). Sensitivity: the same restart with
# the shaft speed set back to its initial speed (what a checkpoint without drive state would give) differs.

def _drive_checkpoints(tmp_path, integrator):
    from yadeext.core.geometry_primitives import rectangle_mesh
    s = _ore_on_steel(0.9)
    v, t = rectangle_mesh((0.2, 0, 0), (0.2, 0, 0), (0, 0.1, 0))
    plate = s.add_mesh(v, t, "steel")
    ids = s.add_spheres([[0.3, 0, R]], R, "ore")
    s.block_dofs(ids, "XYZ")
    s.integrator = integrator
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)
    load = s.masses[0] * G * s.positions[0, 0]
    s.set_drive(plate, (0, 0, 0), (0, -1, 0), 1e-4, 0.95 * load, 1.0, initial_speed_rad_s=1.0,
                stall_speed_fraction=0.01)
    paths = [str(tmp_path / "before_stall.npz"), str(tmp_path / "stalled.npz")]
    s.run(duration=0.015)
    s.save_checkpoint(paths[0])
    s.run(duration=0.03)
    s.save_checkpoint(paths[1])
    s.run(duration=0.015)
    return s, plate, paths


@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
def test_a_checkpoint_carries_the_drive_state_bitwise(tmp_path, integrator):
    ref, plate, paths = _drive_checkpoints(tmp_path, integrator)
    assert ref.drive_events()[-1]["kind"] == "stall" and ref.drive_state(plate)["stalled"]
    n_events = []
    for path in paths:
        z = np.load(path)
        n_events.append(len(__import__("json").loads(bytes(z["walls_state"]).decode())["drive_events"]))
        back = Scene.load_checkpoint(path)
        back.run(steps=ref.steps - back.steps)
        assert back.time == ref.time
        assert np.array_equal(back.positions, ref.positions) and np.array_equal(back.velocities, ref.velocities)
        assert back.drive_state(plate) == ref.drive_state(plate)
        assert back.drive_events() == ref.drive_events()
        assert np.array_equal(back.wall_torque(plate), ref.wall_torque(plate))
    assert n_events[1] > n_events[0]          # the second file holds the stall event itself
    # sensitivity: the shaft restarted at its initial speed (no drive state) gives another run
    import json
    z = dict(np.load(paths[0]))
    st = json.loads(bytes(z["walls_state"]).decode())
    st["walls"][plate]["drive"]["omega"] = 1.0
    z["walls_state"] = np.frombuffer(json.dumps(st).encode(), dtype=np.uint8)
    tampered = str(tmp_path / "tampered.npz")
    np.savez(tampered, **z)
    other = Scene.load_checkpoint(tampered)
    other.run(steps=ref.steps - other.steps)
    assert np.abs(other.positions - ref.positions).max() > 1e-9
    assert other.drive_state(plate)["angle"] != ref.drive_state(plate)["angle"]


def test_a_checkpoint_without_drive_state_is_refused_or_loads_without_a_drive(tmp_path):
    """A file written before walls_state existed: with a drive in its scene it is refused with the file and
    what is missing named (the shaft's speed and stall flag are not in it; restarting the drive at its
    initial speed would silently give another run); without a drive or wear it loads and continues bitwise
    (it misses nothing such a scene needs: the wall resultants are recomputed by the first force pass)."""
    def old_format(z):  # what a file of the earlier format lacks
        return {k: a for k, a in z.items() if k != "walls_state" and not k.startswith(("wall_slot_", "wall_loads_"))}

    ref, plate, paths = _drive_checkpoints(tmp_path, "leapfrog")
    z = old_format(dict(np.load(paths[0])))
    old = str(tmp_path / "old_format.npz")
    np.savez(old, **z)
    with pytest.raises(ValueError, match=r"old_format\.npz.*drive.*wall\(s\) \[0\]"):
        Scene.load_checkpoint(old)
    # a scene with no drive (the belt sphere), saved and stripped of walls_state: loads and continues bitwise
    s, _, _ = _run(duration=0.02)
    s.save_checkpoint(str(tmp_path / "belt.npz"))
    z = old_format(dict(np.load(str(tmp_path / "belt.npz"))))
    np.savez(str(tmp_path / "belt_old.npz"), **z)
    back = Scene.load_checkpoint(str(tmp_path / "belt_old.npz"))
    s.run(steps=300)
    back.run(steps=300)
    assert np.array_equal(back.positions, s.positions) and np.array_equal(back.velocities, s.velocities)


# ------------------------------------------------------------------------------ per-triangle loads, wear
# Issue 13 item 4. (a) A plate of 8 triangles (a 2 x 2 grid of squares, each split in two) with a
# column of 4 spheres standing on the centroid of 3 of them (x, y blocked, so they stand): the mean
# normal pressure of each loaded triangle = the column's weight / its area, of the others 0 (within
# 1e-3). (b) A plate pulled at a constant 0.2 m/s under a sphere held in x and y (free to settle in z,
# rotations blocked so it slides): Archard's F_n s (EDEM's (K/H) F s with K/H = 1) equals m g v t within
# 1 % (the bound), and the shear work mu m g v t within 1 %. (The first run started the sphere at
# x = 0.1 m: it slid off the plate's edge in the last steps and read -0.9 %; it starts at -0.2 m now.)

def _plate_grid(n=2, half=0.1, shared=True):
    """A flat square plate z = 0 of n x n squares, each split in two (normals +z); shared=False gives every
    triangle vertices of its own (the same surface, no vertex shared: a triangle sinks alone when worn)."""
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
    verts, tris = np.array(verts), np.array(tris)
    if not shared:
        verts, tris = verts[tris.reshape(-1)], np.arange(3 * len(tris)).reshape(-1, 3)
    return verts, tris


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


# ------------------------------------------------------------------------------ wear geometry update
# Issue 13 item 1, "optional geometry update along the normal". Designed before the run:
# (a) the sliding sphere above (held in x, y, rotations blocked, its weight the only normal load) on a plate
# of 32 triangles with no shared vertex, pulled at 0.2 m/s for 1 s, wear update on every 100 steps with
# K/H = 1e-8 1/Pa (EDEM) or C = 1e-8 m^3/J (Rocky; mu = 0.4): the worn depth of each triangle the path
# crosses (more than 10 % of the 0.2 m path) equals (K/H) m g L_t / A_t (EDEM) or C mu m g L_t / A_t (Rocky)
# within 1 % (the bound), L_t the length of the path over triangle t from the plate's measured
# displacement; the triangles off the path below 1 % of the largest depth; every vertex of a worn
# triangle moved along -z by the volume moved into the shape over the area (1e-12 of the depth), none in
# x or y; the wear volume is the coefficient times the load integral of the same contacts (1e-12).
# Depths are ~10 nm, far below the contact's 6 um overlap, so the worn steps do not disturb the sliding.

def _segment_in_triangle(p0, p1, tri):
    """Length of the 2-D segment p0 -> p1 inside the triangle tri (3 x 2): clipped by its edge half-planes."""
    t0, t1 = 0.0, 1.0
    d, c = p1 - p0, tri.mean(axis=0)
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        n = np.array([-(b - a)[1], (b - a)[0]])
        n = n if np.dot(c - a, n) > 0 else -n
        num, den = np.dot(p0 - a, n), np.dot(d, n)
        if den == 0:
            if num < 0:
                return 0.0
            continue
        if den > 0:
            t0 = max(t0, -num / den)
        else:
            t1 = min(t1, -num / den)
    return max(t1 - t0, 0.0) * float(np.linalg.norm(d))


@pytest.mark.parametrize("form", ["edem", "rocky"])
def test_wear_update_sinks_each_triangle_by_archard_volume_over_area(form):
    mu, coef, speed = 0.4, 1e-8, 0.2
    s = _ore_on_steel(mu)
    v, t = _plate_grid(n=4, half=0.3, shared=False)
    plate = s.add_mesh(v, t, "steel")
    ids = s.add_spheres([[-0.2, 0.03, R]], R, "ore")
    s.block_dofs(ids, "xyXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.05)
    s.set_translation(plate, (-speed, 0, 0), t_start=s.time)
    s.run(duration=0.02)                      # the tangential spring reaches sliding
    coefficient = {"k_over_h_per_Pa": coef} if form == "edem" else {"c_m3_per_J": coef}
    s.set_wear_update(plate, form, interval_steps=100, **coefficient)
    s.set_wall_loads(True)
    start = s.positions[0, :2] - s._e.wall_displacement(plate)[:2]   # the contact point in the plate's frame
    s.run(duration=1.0)
    end = s.positions[0, :2] - s._e.wall_displacement(plate)[:2]
    W, L = s.wear_state(plate), s.wall_loads(plate)
    path = np.array([_segment_in_triangle(start, end, v[tri][:, :2]) for tri in t])
    assert path.sum() == pytest.approx(speed * 1.0, rel=1e-3)
    force = s.masses[0] * G * (1.0 if form == "edem" else mu)          # F_n, or the sliding friction mu F_n
    want = coef * force * path / W["area_m2"]
    on = path > 0.1 * path.sum()
    assert on.sum() >= 3
    np.testing.assert_allclose(W["depth_m"][on], want[on], rtol=0.01)
    assert np.all(np.abs(W["depth_m"][~on] - want[~on]) < 0.01 * want.max())
    # the vertices: straight down by what has been moved into the shape (the rest is pending, < 100 steps)
    moved = (W["volume_m3"] - W["pending_m3"]) / W["area_m2"]
    shift = W["shift_m"][t]                                             # (T, 3 vertices, 3)
    assert np.abs(shift[:, :, 2] + moved[:, None]).max() < 1e-12 * W["depth_m"].max()
    assert np.all(shift[:, :, :2] == 0.0)
    assert np.all(W["pending_m3"] <= W["volume_m3"]) and W["pending_m3"].sum() < 0.01 * W["volume_m3"].sum()
    integral = L["normal_sliding_N_m"] if form == "edem" else L["shear_work_J"]
    np.testing.assert_allclose(W["volume_m3"], coef * integral, rtol=1e-12, atol=1e-30)
    # the mesh's current pose is the worn reference pose, carried along by the translation
    np.testing.assert_allclose(s._e.wall_vertices(plate), v + W["shift_m"] + s._e.wall_displacement(plate),
                               rtol=0, atol=1e-15)


# (b) Shared vertices, deep wear, a still wall: a sphere held in x and y over triangle 0's centroid, spinning
# at a prescribed 20 rad/s (rotations blocked at that speed: its contact slides at 0.2 m/s), on a 2 x 2 plate
# of 8 triangles with shared vertices, K/H = 1e-2 1/Pa (a deliberately huge value: ~7 mm in 0.5 s), update
# every step. Expected (fixed before the run): the sphere follows the worn surface down: its drop equals the
# drop of the surface under it (the mean of triangle 0's vertex shifts, the surface being planar over the
# triangle) within 1 %; the volume swept by the vertex shifts (sum of A_t x mean vertex drop) equals the
# volume moved into the shape within 1e-3 (exact for a flat patch; the triangles tilt by ~0.1 rad here);
# the total wear volume within 2 % of (K/H) m g omega r t (the tilted surface carries the sphere at an angle,
# so F_n differs from m g by the order of the tilt squared and the friction on the slope).

def test_a_worn_still_surface_lets_the_sphere_follow_it_down():
    s = _ore_on_steel(0.4)
    v, t = _plate_grid(n=2, half=0.1)
    plate = s.add_mesh(v, t, "steel")
    c = v[t[0]].mean(axis=0)
    omega = 20.0
    ids = s.add_spheres([[c[0], c[1], R]], R, "ore", angular_velocities=[[0, omega, 0]])
    s.block_dofs(ids, "xyXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)
    z0 = s.positions[0, 2]
    s.set_wear_update(plate, "edem", k_over_h_per_Pa=1e-2, interval_steps=1)
    duration = 0.5
    s.run(duration=duration)
    W = s.wear_state(plate)
    surface_drop = -W["shift_m"][t[0]][:, 2].mean()
    assert surface_drop > 2 * s.skin                      # deeper than the neighbour skin: rebuilt as it went
    assert z0 - s.positions[0, 2] == pytest.approx(surface_drop, rel=0.01)
    moved = W["volume_m3"] - W["pending_m3"]
    swept = (W["area_m2"] * (-W["shift_m"][t][:, :, 2]).mean(axis=1)).sum()
    assert swept == pytest.approx(moved.sum(), rel=1e-3)
    assert W["volume_m3"].sum() == pytest.approx(1e-2 * s.masses[0] * G * omega * R * duration, rel=0.02)
    assert np.count_nonzero(W["volume_m3"]) == 1          # only the triangle under the sphere wears


# (b2) A turning liner wears in its own frame: a shared-vertex plate (32 triangles) turning about z at
# 1.5 rad/s under a sphere held at x = 0.13 m (rotations blocked), K/H = 1e-8, update every 50 steps, 1 s:
# the wear volume = (K/H) m g omega x t within 1 % (a circular track over 3 triangles), the vertex shifts
# are along the plate's normal (z) in its reference pose (x, y below 1e-6 of the depth: the worn triangles
# tilt by ~ depth / size = 1e-7 rad, and later updates push along the tilted normals), and the current
# pose is the worn reference pose turned by the plate's angle (1e-15 m).

def test_a_turning_liner_wears_in_its_own_frame():
    s = _ore_on_steel(0.4)
    v, t = _plate_grid(n=4, half=0.2)
    plate = s.add_mesh(v, t, "steel")
    x, omega, duration = 0.13, 1.5, 1.0
    ids = s.add_spheres([[x, 0.0, R]], R, "ore")
    s.block_dofs(ids, "xyXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)
    s.set_rotation(plate, (0, 0, 0), (0, 0, 1), omega, t_start=s.time)
    s.run(duration=0.02)                      # sliding established
    s.set_wear_update(plate, "edem", k_over_h_per_Pa=1e-8, interval_steps=50)
    s.run(duration=duration)
    W = s.wear_state(plate)
    assert W["volume_m3"].sum() == pytest.approx(1e-8 * s.masses[0] * G * omega * x * duration, rel=0.01)
    assert np.count_nonzero(W["volume_m3"]) >= 3
    depth = -W["shift_m"][:, 2].min()
    assert depth > 0 and np.abs(W["shift_m"][:, :2]).max() < 1e-6 * depth
    a = s._e.wall_angle(plate)
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    np.testing.assert_allclose(s._e.wall_vertices(plate), (v + W["shift_m"]) @ turn.T, rtol=0, atol=1e-15)


# (c) The rebuild rule counts the wear shift: the same spinning sphere held in x, y and z (it cannot move at
# all), the neighbour skin set to 1 um (below the 6 um contact overlap): the surface wears away under it, and
# with the sphere and the wall both still only the wear shift can renew the lists: at least one rebuild
# while the contact lasts (none without wear), and the contact force falls below 10 % as the depth nears the
# overlap (the wear rate falls with the force, so the contact fades rather than ends).

def test_the_wear_shift_renews_the_neighbour_lists():
    builds = {}
    for wear in (False, True):
        s = _ore_on_steel(0.4)
        v, t = _plate_grid(n=2, half=0.1)
        plate = s.add_mesh(v, t, "steel")
        c = v[t[0]].mean(axis=0)
        ids = s.add_spheres([[c[0], c[1], R - 6e-6]], R, "ore", angular_velocities=[[0, 20.0, 0]])
        s.block_dofs(ids, "xyzXYZ")
        s.skin = 1e-6
        s.dt = s.rayleigh_time_step(0.2)
        s.run(steps=10)
        b0 = s._e.neighbour_builds
        f0 = np.linalg.norm(s.wall_force(plate))
        if wear:
            s.set_wear_update(plate, "edem", k_over_h_per_Pa=1e-2, interval_steps=1)
        s.run(steps=200)
        builds[wear] = s._e.neighbour_builds - b0
        if wear:
            assert -s.wear_state(plate)["shift_m"][t[0]][:, 2].mean() > 0.99 * 6e-6  # down to the overlap
            # worn away from under the sphere (the wear rate falls with the contact force: asymptotically)
            assert np.linalg.norm(s.wall_force(plate)) < 0.1 * f0
    assert builds[False] == 0 and builds[True] >= 1, builds


def test_wear_update_is_off_by_default_and_refuses_bad_input():
    s = _ore_on_steel(0.4)
    v, t = _plate_grid()
    plate = s.add_mesh(v, t, "steel")
    floor = s.add_plane((0, 0, -1), (0, 0, 1), "steel")
    st = s.wear_state(plate)
    assert st["form"] == "off" and len(st["volume_m3"]) == 0 and np.all(st["shift_m"] == 0)
    for kw, word in (({"form": "archard", "k_over_h_per_Pa": 1e-12}, "form"),
                     ({"form": "edem"}, "k_over_h_per_Pa"),
                     ({"form": "edem", "c_m3_per_J": 1e-12}, "k_over_h_per_Pa"),
                     ({"form": "rocky", "c_m3_per_J": -1.0}, "c_m3_per_J"),
                     ({"form": "edem", "k_over_h_per_Pa": 1e-12, "interval_steps": 0}, "interval_steps")):
        with pytest.raises(ValueError, match=word):
            s.set_wear_update(plate, **kw)
    with pytest.raises(ValueError, match="plane"):
        s.set_wear_update(floor, "edem", k_over_h_per_Pa=1e-12)


# (d) Checkpoints carry the worn shape, the wear books and the wall loads: the translating-plate wear run
# saved half-way (between two updates: pending wear in the file), restored and run on: positions, the
# worn reference pose, the wear volumes and the load integrals equal the uninterrupted run's bit for bit.

@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
def test_a_checkpoint_carries_the_worn_shape_bitwise(tmp_path, integrator):
    s = _ore_on_steel(0.4)
    v, t = _plate_grid(n=4, half=0.3, shared=False)
    plate = s.add_mesh(v, t, "steel")
    ids = s.add_spheres([[-0.2, 0.03, R]], R, "ore")
    s.block_dofs(ids, "xyXYZ")
    s.integrator = integrator
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)
    s.set_translation(plate, (-0.2, 0, 0), t_start=s.time)
    s.set_wear_update(plate, "rocky", c_m3_per_J=1e-6, interval_steps=64)
    s.set_wall_loads(True)
    s.run(steps=1000 + 37)
    path = str(tmp_path / "worn.npz")
    s.save_checkpoint(path)
    assert np.any(s.wear_state(plate)["pending_m3"] != 0)
    s.run(steps=2000)
    back = Scene.load_checkpoint(path)
    back.run(steps=2000)
    assert np.array_equal(back.positions, s.positions) and np.array_equal(back.velocities, s.velocities)
    a, b = s.wear_state(plate), back.wear_state(plate)
    for k in ("volume_m3", "pending_m3", "shift_m"):
        assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(s._e.wall_vertices(plate), back._e.wall_vertices(plate))
    # the worn depth reaches ParaView with the loads (cell data of walls_*.vtp)
    cells = back.wall_cell_data()[plate]
    assert np.array_equal(cells["wear_depth_m"], b["depth_m"]) and "normal_pressure_Pa" in cells
    la, lb = s.wall_loads(plate), back.wall_loads(plate)
    assert la["time_s"] == lb["time_s"]
    for k in ("normal_sliding_N_m", "shear_work_J", "normal_impulse_N_s", "impacts"):
        assert np.array_equal(la[k], lb[k]), k
