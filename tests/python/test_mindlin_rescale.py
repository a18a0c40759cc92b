"""Tangential model "mindlin_rescale" through the engine (docs/models.md, "Tangential history on unloading").

* A contact loaded tangentially at a fixed overlap (a blocked, spinning sphere), then unloaded along its
  normal with no tangential motion: with mindlin_rescale the stored tangential force follows
  |F_t| = |F_t,loaded| sqrt(delta/delta_1) (a/a_1, a = sqrt(R* delta)); with the default "mindlin" it
  stays |F_t,loaded| to the last bit. Sphere-sphere (the pair pass) and sphere-plane (the wall pass).
* A checkpoint of a heap with the option on restarts bitwise (the previous S_t is saved with the
  histories); a checkpoint without that field (older files) still loads.
* Bad input is refused naming the field and the allowed values.

Run:  .venv/bin/python -m pytest -q tests/python/test_mindlin_rescale.py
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
from yadeext import models  # noqa: E402
from yadeext.core.geometry_primitives import open_box_mesh  # noqa: E402
from yadeext.description import scene_description as sd  # noqa: E402
from yadeext.description import yade_profile  # noqa: E402

R = 0.005          # sphere radius, m
DT = 1e-6          # s
DELTA_1 = 1e-5     # overlap while loading, m
OMEGA = 2.0        # spin of the loading phase, rad/s (contact point ~0.01 m/s)
N_LOAD, N_UNLOAD = 100, 1000
V_UNLOAD = 0.0075  # m/s along the normal: the overlap falls to ~2.5e-6 m; slow, so that the normal
                   # damping keeps the Coulomb limit (mu 5 x F_n) above the stored force all the way


def _contact(kind, tangential_model):
    """Two blocked spheres (or a blocked sphere on a plane), the moving one spinning about y at a fixed
    overlap, then pulled straight out along the normal (z) with no spin. Returns (|F_t| loaded, overlap
    loaded, |F_t| unloaded, overlap unloaded, G*, R*, lever)."""
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    m = s.add_material("glass", density=2500.0, young_modulus=1e8, poisson_ratio=0.3)
    s.set_interaction(m, m, restitution=0.9, friction_static=5.0, tangential_damping=False,
                      tangential_model=tangential_model)
    if kind == "pair":
        ids = s.add_spheres([[0.0, 0.0, 0.0], [0.0, 0.0, 2 * R - DELTA_1]], [R, R], m)
        moving, r_eff, lever = 1, R / 2, R - DELTA_1 / 2
    else:
        s.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), m)
        ids = s.add_spheres([[0.0, 0.0, R - DELTA_1]], [R], m)
        moving, r_eff, lever = 0, R, R - DELTA_1
    s.block_dofs(ids, "xyzXYZ")
    s.dt = DT
    s.energy_runaway_factor = 1e30  # prescribed motion: its kinetic energy is set, not earned
    w = np.zeros((len(ids), 3))
    w[moving] = (0.0, OMEGA, 0.0)
    s.set_angular_velocities(w)
    s.run(steps=N_LOAD)
    c = s.contacts()
    f1, d1 = float(np.linalg.norm(c["tangential_force"][0])), float(c["overlap"][0])
    v = np.zeros((len(ids), 3))
    v[moving] = (0.0, 0.0, V_UNLOAD)
    s.set_angular_velocities(np.zeros((len(ids), 3)))
    s.set_velocities(v)
    s.run(steps=N_UNLOAD)
    c = s.contacts()
    assert len(c["i"]) == 1
    f2, d2 = float(np.linalg.norm(c["tangential_force"][0])), float(c["overlap"][0])
    return f1, d1, f2, d2, s.effective_moduli(m, m)[1], r_eff, lever, c


@pytest.mark.parametrize("kind", ["pair", "plane"])
def test_unloading_follows_the_contact_radius_with_rescale(kind):
    f1, d1, f2, d2, g_star, r_eff, lever, c = _contact(kind, "mindlin_rescale")
    assert d1 == pytest.approx(DELTA_1, rel=1e-9)
    # loading at a fixed overlap: N steps of S_t v_t dt, S_t = 8 G* sqrt(R* delta), v_t = omega x lever
    # (measured within 1.3e-15: 100 float sums)
    kt1 = 8.0 * g_star * math.sqrt(r_eff * d1)
    assert f1 == pytest.approx(N_LOAD * kt1 * OMEGA * lever * DT, rel=1e-12)
    assert d2 < 0.3 * d1  # unloaded to ~a quarter of the overlap
    # a product of 1000 ratios S_t(n)/S_t(n-1) telescopes to a/a_1; measured within 3.8e-15 (rounding)
    assert f2 / f1 == pytest.approx(math.sqrt(d2 / d1), rel=1e-12)
    # the history field holds this step's S_t
    assert c["tangential_stiffness_prev"][0] == pytest.approx(8.0 * g_star * math.sqrt(r_eff * d2), rel=1e-12)


@pytest.mark.parametrize("kind", ["pair", "plane"])
def test_default_mindlin_keeps_the_stored_force(kind):
    f1, d1, f2, d2, *_rest, c = _contact(kind, "mindlin")
    assert d2 < 0.3 * d1
    assert f2 == f1  # bit for bit: no tangential motion, nothing scaled
    assert c["tangential_stiffness_prev"][0] == 0.0  # the default never writes the field


def _heap(tangential_model="mindlin_rescale"):
    """120 spheres r ~ 5 mm falling into an oscillating open box, random spins: many contacts load and
    unload. Both contact families (pairs, triangles) use the option."""
    s = ye.Scene(gravity=(0.0, 0.0, -9.81))
    g = s.add_material("g", density=2600.0, young_modulus=1e7, poisson_ratio=0.3)
    s.set_interaction(g, g, restitution=0.3, friction_static=0.5, friction_dynamic=0.4,
                      tangential_model=tangential_model)
    rng = np.random.default_rng(11)
    xs = (np.arange(5) - 2) * 0.0109
    X = np.array([[x, y, 0.0056 + 0.0109 * k] for x in xs for y in xs for k in range(5)])[:120]
    s.add_spheres(X, rng.uniform(0.0045, 0.0055, len(X)), g, velocities=0.1 * rng.normal(size=X.shape),
                  angular_velocities=3.0 * rng.normal(size=X.shape))
    box = s.add_mesh(*open_box_mesh((-0.035, -0.035, 0.0), (0.035, 0.035, 0.08)), g)
    s.set_oscillation(box, amplitude=(0.002, 0.0, 0.001), frequency_hz=10.0)
    s.dt = s.rayleigh_time_step(0.2)
    return s


def _state(s):
    c = s.contacts()
    return [s.positions, s.velocities, s.angular_velocities, s.forces, c["i"], c["j"], c["tangential_force"],
            c["tangential_stiffness_prev"]]


def test_checkpoint_round_trip_with_rescale_is_bitwise(tmp_path):
    ref = _heap().run(steps=300)
    kp = ref.contacts()["tangential_stiffness_prev"]
    assert (kp > 0).sum() > 20  # the field is in use (pairs and walls)
    path = str(tmp_path / "ck.npz")
    ref.save_checkpoint(path)
    ref.run(steps=300)
    back = ye.Scene.load_checkpoint(path)
    back.run(steps=300)
    for x, y in zip(_state(ref), _state(back)):
        assert np.array_equal(x, y)


def test_checkpoint_without_the_field_loads_as_zero(tmp_path):
    """A file written before the option existed has no contact_kt_prev: it was a default-model run, where
    the field is always 0, so loading it with zeros continues it bitwise."""
    ref = _heap("mindlin").run(steps=200)
    path = str(tmp_path / "ck.npz")
    ref.save_checkpoint(path)
    with np.load(path) as z:
        assert not np.any(z["contact_kt_prev"])
        old = {k: z[k] for k in z.files if k != "contact_kt_prev"}
    old_path = str(tmp_path / "old.npz")
    np.savez(old_path, **old)
    ref.run(steps=200)
    back = ye.Scene.load_checkpoint(old_path)
    back.run(steps=200)
    for x, y in zip(_state(ref), _state(back)):
        assert np.array_equal(x, y)


def test_registered_and_bad_values_refused():
    assert models.TANGENTIAL.names == ("mindlin", "mindlin_rescale")
    s = ye.Scene()
    m = s.add_material("glass", density=2500.0, young_modulus=1e8, poisson_ratio=0.3)
    with pytest.raises(ValueError, match=r"tangential_model = 'rescale'; allowed: \['mindlin', 'mindlin_rescale'\]"):
        s.set_interaction(m, m, restitution=0.5, friction_static=0.5, tangential_model="rescale")
    from yadeext import _yadeext
    spec = _yadeext.PairSpec()
    assert spec.tangential_model == "mindlin"
    with pytest.raises(ValueError, match="tangential_model = 'x'; registered: 'mindlin', 'mindlin_rescale'"):
        spec.tangential_model = "x"


def _desc(**extra):
    it = dict({"materials": ["a", "a"], "restitution": 0.5, "friction_static": 0.5}, **extra)
    return {"gravity": [0, 0, -9.81], "dt": 1e-5,
            "materials": [{"name": "a", "density": 2500.0, "young_modulus": 1e8, "poisson_ratio": 0.3}],
            "interactions": [it],
            "spheres": {"centers": [[0, 0, 0.01]], "radii": [0.005], "materials": ["a"]},
            "walls": [], "run": {"steps": 1}}


def test_scene_description_key():
    assert "tangential_model" not in sd.validate(_desc())["interactions"][0]  # default: as before
    assert "tangential_model" not in sd.validate(_desc(tangential_model="mindlin"))["interactions"][0]
    d = sd.validate(_desc(tangential_model="mindlin_rescale"))
    assert d["interactions"][0]["tangential_model"] == "mindlin_rescale"
    with pytest.raises(ValueError, match=r"tangential_model.*must be one of \['mindlin', 'mindlin_rescale'\]"):
        sd.validate(_desc(tangential_model="lammps"))
    with pytest.raises(sd.UnsupportedPhysicsError, match="tangential_model 'mindlin_rescale' is not available in YADE"):
        yade_profile.check_supported(d)


def test_equipment_studies_pass_the_key_on():
    """A material card's generic set (checked by check_interaction) keeps the key on its way to
    Scene.set_interaction (equipment studies)."""
    from yadeext.equipment import scene_setup
    it = sd.check_interaction({"restitution": 0.5, "friction_static": 0.5, "tangential_model": "mindlin_rescale"})
    assert scene_setup._generic_kwargs(it)["tangential_model"] == "mindlin_rescale"
    assert "tangential_model" not in scene_setup._generic_kwargs(sd.check_interaction(
        {"restitution": 0.5, "friction_static": 0.5}))


def test_spatial_sort_carries_the_field():
    """The re-ordering of spheres (Engine.spatial_sort, also the path of remove_spheres) queues every
    history with the new numbering: one step later each contact has the S_t and the tangential force of
    the unsorted copy (one step from the same per-contact inputs; a lost S_t,prev would skip that step's
    rescale). A pair the sort turns round (i > j) takes its springs negated; its law then runs with i and j
    swapped, so its numbers agree to rounding (1e-12 relative), the others bit for bit."""
    import tempfile
    ref = _heap().run(steps=300)
    before = ref.contacts()  # (a loaded scene lists its contacts only after its first build)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "ck.npz")
        ref.save_checkpoint(path)
        a, b = ye.Scene.load_checkpoint(path), ye.Scene.load_checkpoint(path)
    order = np.asarray(b._e.spatial_sort())  # order[new] = old
    assert not np.array_equal(order, np.arange(len(order)))
    a.run(steps=1)
    b.run(steps=1)

    def by_pair(c, old_of):
        out = {}
        for k in range(len(c["i"])):
            i, j = int(old_of[c["i"][k]]), int(c["j"][k])
            j = int(old_of[j]) if j >= 0 else j
            key = (min(i, j), max(i, j)) if j >= 0 else (i, j)
            out.setdefault(key, []).append((float(c["tangential_stiffness_prev"][k]),
                                            float(np.linalg.norm(c["tangential_force"][k]))))
        return {k: sorted(v) for k, v in out.items()}

    ca, cb = by_pair(a.contacts(), np.arange(len(order))), by_pair(b.contacts(), order)
    assert ca.keys() == cb.keys()
    for key in ca:
        np.testing.assert_allclose(np.array(cb[key]), np.array(ca[key]), rtol=1e-12, atol=0, err_msg=str(key))
    kp_before = dict(((min(i, j), max(i, j)) if j >= 0 else (i, j), kp) for i, j, kp in
                     zip(before["i"], before["j"], before["tangential_stiffness_prev"]))
    unloading = sum(1 for key, v in ca.items() if key in kp_before and 0 < v[0][0] < kp_before[key] and v[0][1] > 0)
    assert unloading > 5
