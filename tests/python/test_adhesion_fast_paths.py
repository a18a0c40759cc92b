"""The engine's fast paths for adhesion give the physics of the full contact path.

* Far list: adhesive-distance pairs (constant, linear) that were at least a skin apart at the last
  neighbour build cannot touch before the next one; the engine evaluates them in a separate loop
  (attraction only, two pairs per SIMD step) and non-touching pairs of the near list take a cheap
  path too. Both use the same operations as the full path, so every pair's force is the same bits;
  only the order of the per-sphere sums changes.
* JKR: pair constants cached per neighbour-list entry and the a(delta) solve warm-started from the
  contact's previous contact radius (kept in the history and in checkpoints).

Each test states its tolerance and why. Never timings.

Run:  .venv/bin/python -m pytest -q tests/python/test_adhesion_fast_paths.py
"""

import math
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

import yadeext as ye  # noqa: E402
from yadeext.core.geometry_primitives import open_box_mesh  # noqa: E402

G = 9.81
RHO = 2600.0
R = 0.005
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3


def _heap(case, threads=1, far=True, integrator="leapfrog"):
    """196 spheres r ~ 5 mm (+-10 %) on a 10.9 mm grid in an oscillating open box (some touching), random
    velocities and spins, friction; adhesion for sphere-sphere and sphere-wall pairs:
    'constant' (10 mm, fraction 0.5), 'linear' (10 mm, stiffness fraction 1e-3) or 'jkr'
    (w = 2 J/m^2, about twice the weight as pull-off force)."""
    s = ye.Scene(gravity=(0.0, 0.0, -G))
    g = s.add_material("g", density=RHO, young_modulus=1e7, poisson_ratio=0.3)
    kw = dict(restitution=0.3, friction_static=0.5, friction_dynamic=0.4, damping_model="exact")
    if case == "constant":
        kw.update(adhesion_model="constant", adhesive_distance=0.01, adhesive_force_fraction=0.5)
    elif case == "linear":
        kw.update(adhesion_model="linear", adhesive_distance=0.01, adhesive_stiffness_fraction=1e-3)
    else:
        kw.update(adhesion_model="jkr", work_of_adhesion=2.0)
    s.set_interaction(g, g, **kw)
    rng = np.random.default_rng(7)
    xs = (np.arange(7) - 3) * 0.0109
    X = np.array([[x, y, 0.0056 + 0.0109 * k] for x in xs for y in xs for k in range(4)])
    radii = rng.uniform(0.0045, 0.0055, len(X))  # grid 10.9 mm: touching, near and far pairs
    s.add_spheres(X, radii, g, velocities=0.1 * rng.normal(size=X.shape),
                  angular_velocities=3.0 * rng.normal(size=X.shape))
    box = s.add_mesh(*open_box_mesh((-0.045, -0.045, 0.0), (0.045, 0.045, 0.08)), g)
    s.set_oscillation(box, amplitude=(0.002, 0.0, 0.001), frequency_hz=10.0)
    s.dt = s.rayleigh_time_step(0.2)
    s.threads = threads
    s.integrator = integrator
    s._e.far_pair_list = far
    s.max_overlap_fraction = 0.2  # the pull of ~30 neighbours squeezes this soft heap; not a stiffness test
    return s


def _state(s):
    return [s.positions, s.velocities, s.angular_velocities, s.orientations]


@pytest.mark.parametrize("case", ["constant", "linear"])
def test_far_list_gives_the_full_path_forces(case):
    """The same heap with and without the far list: after one step the forces agree to 1e-13 of the
    largest force (the same per-pair bits summed in another order: a few ulp), the torques exactly
    (far pairs carry none), and the contact export is identical (same pairs, normals, overlaps,
    normal forces, forces, histories). The far list must exist and hold most of the interacting pairs."""
    a, b = _heap(case), _heap(case, far=False)
    a.run(steps=1)
    b.run(steps=1)
    scale = np.abs(b.forces).max()
    assert np.abs(a.forces - b.forces).max() <= 1e-13 * scale
    np.testing.assert_array_equal(a.torques, b.torques)
    ca, cb = a.contacts(), b.contacts()
    for k in ("i", "j", "normal", "overlap", "normal_force", "force", "tangential_force", "rolling_torque", "flags"):
        np.testing.assert_array_equal(ca[k], cb[k], err_msg=k)
    ss = ca["j"] >= 0
    gap = ss & (ca["overlap"] < 0)
    assert gap.sum() > 3 * (ss & (ca["overlap"] > 0)).sum()  # most sphere-sphere interactions are across a gap
    # energies: the same terms, summed in another order
    ea, eb = a.energy(), b.energy()
    assert abs(ea["elastic"] - eb["elastic"]) <= 1e-12 * abs(eb["elastic"])


@pytest.mark.parametrize("case", ["constant", "linear"])
def test_far_list_follows_the_full_path_over_a_run(case):
    """400 steps (the box shakes, pairs enter and leave range, neighbour lists are rebuilt): positions
    with and without the far list stay within 1e-9 m (the runs differ only by the rounding of the force
    sums, which a dense frictional packing amplifies slowly), and the energy books agree to 1e-6."""
    a, b = _heap(case), _heap(case, far=False)
    a.run(steps=400)
    b.run(steps=400)
    assert a.neighbour_builds > 1
    assert np.abs(a.positions - b.positions).max() < 1e-9
    ea, eb = a.energy(), b.energy()
    for k in ("elastic", "kinetic", "damping_dissipated", "friction_dissipated"):
        assert abs(ea[k] - eb[k]) <= 1e-6 * (abs(eb[k]) + abs(eb["elastic"])), k


@pytest.mark.parametrize("case", ["constant", "jkr"])
def test_adhesive_runs_bitwise_for_1_and_2_threads(case):
    """The adhesive heap run twice with 1 thread and once with 2: bitwise identical states and forces
    after 300 steps (far forces are summed per sphere in row order, JKR warm starts are per pair)."""
    a = _heap(case, 1).run(steps=300)
    b = _heap(case, 1).run(steps=300)
    t2 = _heap(case, 2).run(steps=300)
    for x, y, z in zip(_state(a), _state(b), _state(t2)):
        assert np.array_equal(x, y)
        assert np.array_equal(x, z)
    np.testing.assert_array_equal(a.forces, t2.forces)


@pytest.mark.parametrize("case", ["constant", "jkr"])
@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
def test_adhesive_checkpoint_restart_is_bitwise(tmp_path, case, integrator):
    """save_checkpoint after 150 steps, load, continue 200 steps: bitwise the uninterrupted run
    (the JKR warm start is saved with the contact histories)."""
    ref = _heap(case, integrator=integrator).run(steps=150)
    path = str(tmp_path / "ck.npz")
    ref.save_checkpoint(path)
    ref.run(steps=200)
    back = ye.Scene.load_checkpoint(path)
    back.run(steps=200)
    for x, y in zip(_state(ref), _state(back)):
        assert np.array_equal(x, y)
