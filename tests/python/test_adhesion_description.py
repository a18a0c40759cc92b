"""The Rocky-style adhesive-distance models through the neutral scene description.

The interaction block {"adhesion": {"model": "constant", "adhesive_distance": d_a,
"force_fraction": f}} / {"model": "linear", "adhesive_distance": d_a, "stiffness_fraction": f}
(scene_description.py) is validated, mapped by native_runner to Scene.set_interaction(
adhesion_model=..., adhesive_distance=..., adhesive_force_fraction / adhesive_stiffness_fraction
=...) and refused by yade_runner (YADE has no adhesive-distance law).  The engine-level tests of
the models are in test_adhesion.py; here every scene goes through run_native(desc, parity=None).

Run with

    .venv/bin/python -m pytest -q tests/python/test_adhesion_description.py

Scale: spheres R = 2^-8 m (3.9 mm), rho = 2600 kg/m^3, E = 1e7 Pa, nu = 0.3 (E* = E/(2(1 - nu^2))
for like materials), d_a = 2^-10 m (0.98 mm); dt = 0.2 x the Rayleigh time (6.9e-5 s).

Reading run_native's frames (leapfrog, module docstring of native_runner): frame k holds x(t_k)
and v(t_k - dt/2), and the contacts computed from x(t_{k-1}).  So (v[k+1] - v[k]) / dt is the
acceleration from the forces at the positions of frame k, exactly (no finite-difference error).
"""

import copy
import math
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

from yadeext import scene_description as sd  # noqa: E402
from yadeext import yade_runner  # noqa: E402
from yadeext.core.native_runner import build_scene, run_native, UnsupportedPhysicsError  # noqa: E402

R = 2.0 ** -8
D_A = 2.0 ** -10
RHO = 2600.0
E_MOD = 1e7
NU = 0.3
G = 9.81
E_STAR = E_MOD / (2.0 * (1.0 - NU ** 2))
MAT = {"name": "m", "density": RHO, "young_modulus": E_MOD, "poisson_ratio": NU}


def _mass(r):
    return RHO * 4.0 / 3.0 * math.pi * r ** 3


def _block(model, frac, d_a=D_A):
    key = "force_fraction" if model == "constant" else "stiffness_fraction"
    return {"model": model, "adhesive_distance": d_a, key: frac}


def _desc(adhesion, partner="plane", r_top=R, r_bottom=R, gravity=(0.0, 0.0, -G), gap=0.0,
          steps=10, record_every=1, bottom_blocked=False):
    """A sphere hanging under a partner: a horizontal plate (plane wall z = 0, normal -z) or a
    fixed sphere of radius r_top centred at z = 0; the free sphere (radius r_bottom) starts at rest
    with its surface `gap` below the partner's.  The sphere is placed off the plate's diagonal
    (the square is two triangles).  Sphere indices: under a plate 0 = the hanging sphere; under a
    sphere 0 = the fixed top sphere, 1 = the hanging one (the last sphere hangs in both)."""
    it = {"materials": ["m", "m"], "restitution": 0.3, "friction_static": 0.3,
          "friction_dynamic": 0.3, "rolling_model": "none", "rolling_friction": 0.0,
          "adhesion": adhesion}
    if partner == "plane":
        spheres = {"centers": [[2e-3, 5e-3, -(r_bottom + gap)]], "radii": [r_bottom],
                   "materials": ["m"], "blocked_dofs": ["xyzXYZ" if bottom_blocked else ""]}
        walls = [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, -1.0],
                  "material": "m", "half_size": 0.02}]
    else:
        spheres = {"centers": [[0.0, 0.0, 0.0], [0.0, 0.0, -(r_top + r_bottom + gap)]],
                   "radii": [r_top, r_bottom], "materials": ["m", "m"],
                   "blocked_dofs": ["xyzXYZ", "xyzXYZ" if bottom_blocked else ""]}
        walls = []
    d = {"gravity": list(gravity), "dt": 1e-7, "materials": [dict(MAT)], "interactions": [it],
         "spheres": spheres, "walls": walls, "run": {"steps": steps, "record_every": record_every}}
    d["dt"] = build_scene(d, parity=None).rayleigh_time_step(0.2)
    return d


def _r_eff(partner, r_top, r_bottom):
    return r_bottom if partner == "plane" else r_top * r_bottom / (r_top + r_bottom)


def _m_ref(partner, r_top, r_bottom):
    """The constant model's reference mass: the smaller of the two spheres, the sphere's own
    against a wall (a blocked sphere keeps its mass)."""
    return _mass(r_bottom) if partner == "plane" else min(_mass(r_top), _mass(r_bottom))


# ---------------------------------------------------------------------------------- validation

def test_block_normalised_and_round_trip():
    for blk, want in (
            (_block("constant", 2), {"model": "constant", "adhesive_distance": D_A,
                                     "force_fraction": 2.0}),
            (_block("linear", 0), {"model": "linear", "adhesive_distance": D_A,
                                   "stiffness_fraction": 0.0}),
            ({"model": "constant", "adhesive_distance": 1, "force_fraction": 1000},
             {"model": "constant", "adhesive_distance": 1.0, "force_fraction": 1000.0}),
            ({"model": "jkr", "surface_energy": 0.25}, {"model": "jkr", "surface_energy": 0.25})):
        d = _desc(blk)
        v = sd.validate(d)
        got = v["interactions"][0]["adhesion"]
        assert got == want
        assert all(type(x) is float for k, x in got.items() if k != "model")
        assert sd.adhesion_of(d["interactions"][0]) == want
        assert sd.validate(sd.loads(sd.dumps(d))) == v


@pytest.mark.parametrize("blk,match", [
    ({"model": "constant", "adhesive_distance": D_A},
     r"'interactions\[0\]\.adhesion\.force_fraction': is required"),
    ({"model": "constant", "force_fraction": 1.0},
     r"'interactions\[0\]\.adhesion\.adhesive_distance': is required"),
    ({"model": "linear", "adhesive_distance": D_A},
     r"'interactions\[0\]\.adhesion\.stiffness_fraction': is required"),
    ({"model": "constant", "adhesive_distance": 0.0, "force_fraction": 1.0},
     r"adhesion\.adhesive_distance': must be in \(0, 1\] m"),
    ({"model": "constant", "adhesive_distance": -1e-3, "force_fraction": 1.0},
     r"adhesion\.adhesive_distance': must be in \(0, 1\] m"),
    ({"model": "linear", "adhesive_distance": 1.5, "stiffness_fraction": 1.0},
     r"adhesion\.adhesive_distance': must be in \(0, 1\] m"),
    ({"model": "linear", "adhesive_distance": float("nan"), "stiffness_fraction": 1.0},
     r"adhesion\.adhesive_distance': must be a finite real number in \(0, 1\] m"),
    ({"model": "constant", "adhesive_distance": True, "force_fraction": 1.0},
     r"adhesion\.adhesive_distance': must be a finite real number"),
    ({"model": "constant", "adhesive_distance": D_A, "force_fraction": -0.1},
     r"adhesion\.force_fraction': must be in \[0, 1e3\]"),
    ({"model": "constant", "adhesive_distance": D_A, "force_fraction": 1000.5},
     r"adhesion\.force_fraction': must be in \[0, 1e3\]"),
    ({"model": "linear", "adhesive_distance": D_A, "stiffness_fraction": float("inf")},
     r"adhesion\.stiffness_fraction': must be a finite real number in \[0, 1e3\]"),
    ({"model": "linear", "adhesive_distance": D_A, "stiffness_fraction": "1"},
     r"adhesion\.stiffness_fraction': must be a finite real number"),
    # keys of another model, the engine's keyword names, and stray keys are refused
    ({"model": "constant", "adhesive_distance": D_A, "force_fraction": 1.0,
      "stiffness_fraction": 1.0}, r"unknown key\(s\) \['stiffness_fraction'\]"),
    ({"model": "linear", "adhesive_distance": D_A, "force_fraction": 1.0},
     r"unknown key\(s\) \['force_fraction'\]"),
    ({"model": "constant", "adhesive_distance": D_A, "adhesive_force_fraction": 1.0},
     r"unknown key\(s\) \['adhesive_force_fraction'\]"),
    ({"model": "constant", "adhesive_distance": D_A, "force_fraction": 1.0,
      "surface_energy": 0.5}, r"unknown key\(s\) \['surface_energy'\]"),
    ({"model": "dmt", "surface_energy": 0.5, "adhesive_distance": D_A},
     r"unknown key\(s\) \['adhesive_distance'\]"),
    ({"model": "rocky", "adhesive_distance": D_A},
     r"adhesion\.model': must be one of \['none', 'jkr', 'dmt', 'constant', 'linear'\]"),
])
def test_block_validation_errors(blk, match):
    d = _desc({"model": "none"})
    d["interactions"][0]["adhesion"] = blk
    with pytest.raises(ValueError, match=match):
        sd.validate(d)


def test_block_and_flat_keys_exclusive():
    d = _desc(_block("constant", 1.2))
    d["interactions"][0]["adhesive_distance"] = D_A
    with pytest.raises(ValueError, match="cannot be combined with the flat adhesion key"):
        sd.validate(d)


# ---------------------------------------------------------------------------------- YADE refuses

@pytest.mark.parametrize("model", ["constant", "linear"])
def test_yade_runner_refuses_adhesive_distance(model):
    d = _desc(_block(model, 1.2), partner="sphere")
    v = sd.validate(d)
    msg = r"adhesion model '%s'.*YADE has no adhesive-distance law" % model
    with pytest.raises(UnsupportedPhysicsError, match=msg):
        yade_runner.check_supported(v)
    with pytest.raises(UnsupportedPhysicsError, match=msg):
        yade_runner.run_yade(d)   # refused before any YADE process is started
    with pytest.raises(UnsupportedPhysicsError, match="parity='yade'.*" + msg):
        run_native(d, parity="yade")
    # also where another pair carries DMT (not reported as a mere per-pair difference)
    d2 = copy.deepcopy(d)
    d2["materials"].append(dict(MAT, name="w"))
    d2["walls"] = [{"type": "plane", "point": [0.0, 0.0, 1.0], "normal": [0.0, 0.0, -1.0],
                    "material": "w", "half_size": 0.02}]
    d2["interactions"].append(dict(d["interactions"][0], materials=["m", "w"],
                                   adhesion={"model": "dmt", "surface_energy": 0.5}))
    with pytest.raises(UnsupportedPhysicsError, match=msg):
        yade_runner.check_supported(sd.validate(d2))


# ---------------------------------------------------------------------------------- native physics

def test_native_mapping_reaches_engine():
    """The block becomes set_interaction(adhesion_model, adhesive_distance, fraction) on the pair,
    with the adhesive damping default ("exact"; the engine refuses "edem" with adhesion)."""
    for model, key in (("constant", "adhesive_force_fraction"),
                       ("linear", "adhesive_stiffness_fraction")):
        s = build_scene(_desc(_block(model, 0.75)), parity=None)
        kw = [k for op, k in s._log if op == "set_interaction"][-1]
        assert kw["adhesion_model"] == model and kw["adhesive_distance"] == D_A
        assert kw[key] == 0.75 and kw["damping_model"] == "exact"
        assert s.interaction_gap("m", "m", R) == D_A
        assert s.native_runner_info["adhesive_damping_model"] == "exact"
        with pytest.raises(ValueError, match="damping_model"):
            build_scene(_desc(_block(model, 0.75)), parity=None, damping_model="edem")


GAPS = ((0.5, True), (1.0 - 1e-9, True), (1.0 + 1e-9, False), (1.5, False))  # x d_a, attracts?


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -G), (3.0, 0.0, -4.0), (0.0, 0.0, 0.0)])
@pytest.mark.parametrize("partner", ["plane", "sphere"])
def test_constant_force_static(partner, gravity):
    """Both bodies fixed at a gap of 0.5 d_a and d_a (1 - 1e-9): the contact record's attraction
    equals fraction x m_ref |g| (|g| = 5 for the oblique gravity; the engine's nominal 9.81 for zero
    gravity) to 1e-9 relative (rounding only; measured ~1e-16), along the line of centres; overlap
    = -gap to 1e-12 m.  Gap d_a (1 + 1e-9) and 1.5 d_a: no contact, no force, no motion.  (1e-9 d_a
    = 1e-12 m is far above the ~1e-18 m by which the engine's gap may round differently.)"""
    frac = 1.7
    r_top, r_bot = 1.5 * R, R
    g_abs = math.sqrt(sum(c * c for c in gravity)) or 9.81
    for x, attracts in GAPS:
        gap = x * D_A
        d = _desc(_block("constant", frac), partner, r_top, r_bot, gravity, gap=gap,
                  steps=3, bottom_blocked=True)
        o = run_native(d, parity=None)
        c = o["frames"][-1]["contacts"]
        if not attracts:
            assert c == [], x
            assert o["frames"][-1]["positions"] == o["frames"][0]["positions"]
            continue
        assert len(c) == 1, x
        fn = np.array(c[0]["normal_force"])          # on body2 = the hanging sphere
        n = np.array(c[0]["normal"])                  # body1 -> body2: downwards
        assert n == pytest.approx([0.0, 0.0, -1.0], abs=1e-15)
        pull = -float(fn @ n)
        assert pull == pytest.approx(frac * _m_ref(partner, r_top, r_bot) * g_abs, rel=1e-9)
        assert np.linalg.norm(fn + pull * n) <= 1e-12 * pull
        assert c[0]["overlap"] == pytest.approx(-gap, abs=1e-12)


@pytest.mark.parametrize("partner", ["plane", "sphere"])
def test_linear_force_static(partner):
    """As test_constant_force_static for the linear model (gravity -g, fraction 0.01): attraction
    k_c (d_a - gap), k_c = fraction (4/3) E* sqrt(R* d_a), to 1e-9 of k_c d_a (the force vanishes
    at d_a, so its rounding is bounded against the pull in contact), and > 0 just inside d_a;
    nothing at or beyond d_a (1 + 1e-9)."""
    frac = 0.01
    r_top, r_bot = 1.5 * R, R
    k_c = frac * 4.0 / 3.0 * E_STAR * math.sqrt(_r_eff(partner, r_top, r_bot) * D_A)
    for x, attracts in GAPS:
        gap = x * D_A
        d = _desc(_block("linear", frac), partner, r_top, r_bot, gap=gap, steps=3,
                  bottom_blocked=True)
        c = run_native(d, parity=None)["frames"][-1]["contacts"]
        if not attracts:
            assert c == [], x
            continue
        assert len(c) == 1, x
        pull = -float(np.dot(c[0]["normal_force"], c[0]["normal"]))
        assert pull > 0.0
        assert pull == pytest.approx(k_c * (D_A - gap), abs=1e-9 * k_c * D_A)


def _accelerations(o, idx):
    """(gap of frame k, z-acceleration from the forces at frame k's positions) for each k."""
    z = np.array([f["positions"][idx][2] for f in o["frames"]])
    vz = np.array([f["velocities"][idx][2] for f in o["frames"]])
    return z[:-1], np.diff(vz) / o["dt"]


@pytest.mark.parametrize("partner,r_top,r_bot,model", [
    ("plane", R, R, "constant"),
    ("sphere", 1.5 * R, R, "constant"),     # m_ref = the hanging sphere's mass
    ("sphere", R / 1.25, R, "constant"),    # m_ref = the fixed top sphere's (smaller) mass
    ("plane", R, R, "linear"),
    ("sphere", 1.5 * R, R, "linear"),
])
def test_release_attraction_then_free_fall(partner, r_top, r_bot, model):
    """A sphere released at rest touching its partner from below, with an attraction weaker than
    its weight: at every step with gap < d_a its acceleration is -g + F/m with F the model's
    attraction (constant: fraction m_ref g; linear: k_c (d_a - gap), k_c = fraction (4/3) E*
    sqrt(R* d_a)) to 1e-9 relative (linear: or 1e-9 of its pull in contact, k_c d_a, as the force
    vanishes at d_a; measured 1e-15 and 1e-10 relative), and from the first step with gap >= d_a on it is exactly free
    fall (|a + g| <= 1e-9 g) and no contact is recorded; contacts are recorded (with overlap =
    -gap) exactly while the gap is below d_a.  Tolerances: the accelerations are exact leapfrog
    differences, so only rounding of v (1e-17 m/s against a dt ~ 1e-4 m/s) enters, ~1e-12; no
    step lands within 1e-9 d_a of d_a (checked)."""
    m = _mass(r_bot)
    r_eff = _r_eff(partner, r_top, r_bot)
    k_hertz = 4.0 / 3.0 * E_STAR * math.sqrt(r_eff * D_A)
    if model == "constant":
        m_ref = _m_ref(partner, r_top, r_bot)
        frac = 0.8 if m_ref == m else 1.2   # 1.2 x the small top sphere's weight: still < m g
        assert frac * m_ref < m
    else:
        frac = 0.5 * m * G / (k_hertz * D_A)   # pull in contact = half the weight
    d = _desc(_block(model, frac), partner, r_top, r_bot, steps=700, record_every=1)
    o = run_native(d, parity=None)
    idx = len(d["spheres"]["radii"]) - 1
    surface = 0.0 if partner == "plane" else -r_top   # the partner's lowest point
    z, a = _accelerations(o, idx)
    gaps = surface - (z + r_bot)
    assert gaps[0] == 0.0
    assert np.all(np.abs(gaps / D_A - 1.0) > 1e-9)
    inside = gaps < D_A
    n_in = int(np.argmin(inside))
    assert n_in > 50 and not inside[n_in:].any(), "the gap must pass d_a once and stay beyond"
    assert len(gaps) - n_in > 50
    if model == "constant":
        want_f = frac * m_ref * G * np.ones(n_in)
    else:
        want_f = frac * k_hertz * (D_A - gaps[:n_in])
    # linear: the force falls to 0 at d_a, so its rounding is bounded against the pull in contact
    atol = 0.0 if model == "constant" else 1e-9 * frac * k_hertz * D_A / m
    np.testing.assert_allclose(a[:n_in] + G, want_f / m, rtol=1e-9, atol=atol)
    assert np.all(np.abs(a[n_in:] + G) <= 1e-9 * G)
    for k in range(len(gaps)):
        c = o["frames"][k + 1]["contacts"]     # computed from the positions of frame k
        if inside[k]:
            assert len(c) == 1 and c[0]["overlap"] == pytest.approx(-gaps[k], abs=1e-12)
        else:
            assert c == []


@pytest.mark.parametrize("partner", ["plane", "sphere"])
@pytest.mark.parametrize("frac", [1.2, 0.8])
def test_constant_holds_or_drops_hanging_sphere(partner, frac):
    """Sphere hanging from a plate or a fixed larger sphere (m_ref = its own mass), 0.3 s: fraction
    1.2 holds it (settled Hertz overlap ((f - 1) m g / (4/3 E* sqrt(R*)))^(2/3) within 1e-3,
    speed < 1e-9 m/s, net normal force on it = its weight, pulling, within 1e-6: e = 0.3 damps the
    start-up oscillation by many orders in 0.3 s); fraction 0.8 lets it fall (no contact, gap from
    the kinematics (1 - f) g up to d_a, then g, within 1e-3: one-step timing of the switch,
    dt/t ~ 3e-4)."""
    r_top, r_bot = 1.5 * R, R
    d = _desc(_block("constant", frac), partner, r_top, r_bot, steps=1, record_every=1)
    steps = int(0.3 / d["dt"])
    d["run"] = {"steps": steps, "record_every": steps}
    o = run_native(d, parity=None)
    f = o["frames"][-1]
    idx = len(d["spheres"]["radii"]) - 1
    m = _mass(r_bot)
    z, vz = f["positions"][idx][2], f["velocities"][idx][2]
    surface = 0.0 if partner == "plane" else -r_top
    if frac > 1.0:
        k = 4.0 / 3.0 * E_STAR * math.sqrt(_r_eff(partner, r_top, r_bot))
        d_eq = ((frac - 1.0) * m * G / k) ** (2.0 / 3.0)
        assert len(f["contacts"]) == 1
        c = f["contacts"][0]
        assert c["overlap"] == pytest.approx(d_eq, rel=1e-3)
        assert (z + r_bot) - surface == pytest.approx(d_eq, rel=1e-3)
        assert abs(vz) < 1e-9
        assert -float(np.dot(c["normal_force"], c["normal"])) == pytest.approx(m * G, rel=1e-6)
    else:
        a1 = (1.0 - frac) * G
        t1 = math.sqrt(2.0 * D_A / a1)
        t = o["frames"][-1]["time"] - t1
        gap_th = D_A + a1 * t1 * t + 0.5 * G * t * t
        assert f["contacts"] == []
        assert surface - (z + r_bot) == pytest.approx(gap_th, rel=1e-3)
        assert vz < 0.0
