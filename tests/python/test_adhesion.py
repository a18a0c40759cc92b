"""Verification of the adhesive contact models (JKR, constant and linear adhesive distance) in the engine.

Each test states its tolerance and why.  Run with

    .venv/bin/python -m pytest -q tests/python/test_adhesion.py --durations=10

Reference values come from yadeext.analytic (jkr_*: SciPy root finding and quadrature on the
contact-radius form of JKR, independent of the engine's closed forms in adhesion.hpp).

JKR scale used throughout: two like spheres R = 5 mm, rho = 2600 kg/m^3, E = 1e7 Pa, nu = 0.3,
w = 0.5 J/m^2, so R* = 2.5 mm, E* = E/(2(1 - nu^2)) = 5.49e6 Pa, F_c = 1.5 pi w R* = 5.89 mN,
delta_s = (pi^2 w^2 R*/(64 E*^2))^(1/3) = 1.47 um (delta_c = -3 delta_s = -4.42 um), and the
loop energy Delta E = 4.2098 pi w R* delta_s = 2.43e-8 J.  dt = rayleigh_time_step(0.2) = 8.8e-5 s
unless stated (the JKR contact period near zero load is ~5 ms, ~60 steps).

Notes on reading the engine:
  * scene.contacts() and scene.forces after run(steps=1) belong to the positions at the *start* of
    that step (the force pass comes before the drift), so per-step records pair them with the
    positions read before the step.
  * A blocked sphere keeps the velocity it is given: displacement control = block both spheres and
    prescribe the velocity of one.
  * restitution = 1 gives a damping factor of 0 (checked), i.e. no viscous dissipation.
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
from yadeext import analytic as an  # noqa: E402

R = 5e-3
RHO = 2600.0
E_MOD = 1e7
NU = 0.3
W = 0.5
G = 9.81

E_STAR = E_MOD / (2.0 * (1.0 - NU ** 2))   # like materials (sphere-sphere and sphere-plane of the same material)
M1 = RHO * 4.0 / 3.0 * math.pi * R ** 3


def _r_eff(partner):
    return R / 2.0 if partner == "sphere" else R  # wall_radius_factor = 1 (default)


def _delta_s(w, r_eff):
    return (math.pi ** 2 * w ** 2 * r_eff / (64.0 * E_STAR ** 2)) ** (1.0 / 3.0)


def _zero_load_overlap(w, r_eff):
    """Overlap where the JKR force is 0: a_0^3 = 9 pi w R*^2/(2E*) on delta(a)."""
    a0 = (9.0 * math.pi * w * r_eff ** 2 / (2.0 * E_STAR)) ** (1.0 / 3.0)
    return float(an.jkr_overlap_from_radius(a0, w, r_eff, E_STAR))


def _jkr_scene(jkr_break="displacement", restitution=1.0, gravity=(0.0, 0.0, 0.0), **adh):
    s = ye.Scene(gravity=gravity)
    m = s.add_material("m", RHO, E_MOD, NU)
    if not adh:
        adh = dict(work_of_adhesion=W)
    s.set_interaction(m, m, restitution=restitution, friction_static=0.3, adhesion_model="jkr",
                      jkr_break=jkr_break, damping_model="exact", **adh)
    return s, m


# ---------------------------------------------------------------------------
# 1. Pull-off force under force control
# ---------------------------------------------------------------------------

def _force_controlled_pulloff(partner="sphere", jkr_break="force", rate=0.1, w_start=W, **adh):
    """External load at which the contact fails under a slowly increasing load, N.

    The free sphere starts at rest at the zero-load overlap for w_start (attached, P = 0). Its own weight
    is the external load: gravity points away from the fixed partner and grows linearly, L(t) = m g(t) =
    rate * F_ref * t (F_ref = 1.5 pi w_start R* only sets the unit of the rate). Under force control the
    sphere follows the equilibrium -P(delta) = L down the branch until L passes the minimum of P; no
    equilibrium exists beyond, the sphere runs away and the contact is lost. The load at the first step
    without the contact is the measured pull-off: it is what a force-controlled test reads, and it is
    not the minimum of the force along a prescribed path (a displacement-controlled pull goes through
    that minimum too, since delta_f > delta_c, so reading min(F) would not test force control).
    The partner is a blocked sphere (R* = R/2) or a plate above the sphere (R* = R). `adh`: the
    work_of_adhesion / surface_energy keywords of set_interaction (default w = W)."""
    s, m = _jkr_scene(jkr_break, restitution=0.3, **adh)
    r_eff = _r_eff(partner)
    d0 = _zero_load_overlap(w_start, r_eff)
    if partner == "sphere":
        s.add_spheres([[0.0, 0.0, 0.0], [2.0 * R - d0, 0.0, 0.0]], [R, R], m)
        s.block_dofs([0], "xyzXYZ")
        axis = np.array([1.0, 0.0, 0.0])   # away from sphere 0
        free = 1
    else:
        s.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, -1.0], m)  # plate above, the sphere hangs under it
        s.add_spheres([[0.0, 0.0, -(R - d0)]], [R], m)
        axis = np.array([0.0, 0.0, -1.0])
        free = 0
    s.dt = s.rayleigh_time_step(0.2)
    mass = float(s.masses[free])
    f_ref = 1.5 * math.pi * w_start * r_eff
    chunk = 8
    for _ in range(400000):
        load = rate * f_ref * (s.time + 0.5 * chunk * s.dt)   # load at the middle of the chunk
        s.gravity = (load / mass) * axis
        s.run(steps=chunk)
        if len(s.contacts()["i"]) == 0:
            return rate * f_ref * s.time, r_eff
    raise AssertionError("the contact never failed")


@pytest.mark.parametrize("partner,jkr_break", [("sphere", "force"), ("plane", "force"), ("sphere", "displacement")])
def test_force_controlled_pulloff(partner, jkr_break):
    """Pull-off load = 1.5 pi w R* within 0.5 %.

    Tolerance: the load grows while the sphere crosses the fold at the force minimum (a saddle-node),
    so the measured load overshoots F_c by a dynamic lag that shrinks with the rate (~rate^0.75; measured
    +1.1 % at 6 F_c/s, +0.33 % at 1 F_c/s, +0.02 % at 0.03 F_c/s). At the 0.1 F_c/s used here (113 000
    steps) it is +0.05 % (sphere), +0.04 % (plate) with the force break and +0.19 % with
    jkr_break="displacement" (the contact is then lost only at delta_c, after the run-away from delta_f),
    plus the load resolution of one 8-step chunk (7e-5 F_c). 0.5 % leaves a margin of 2.5x over the worst
    of these; a load below F_c (contact lost early) would be a genuine error."""
    F, r_eff = _force_controlled_pulloff(partner, jkr_break)
    Fc = an.jkr_pulloff_force(W, r_eff)
    err = F / Fc - 1.0
    print(f"force-controlled pull-off {partner} {jkr_break}: {F:.6e} N vs {Fc:.6e} N, error {err:+.2e}")
    assert abs(err) < 5e-3


# ---------------------------------------------------------------------------
# 2. Break under displacement control
# ---------------------------------------------------------------------------

def _pull_apart(schedule, jkr_break):
    """Two blocked spheres, sphere 1 starts at the zero-load overlap and is moved away; `schedule` is a
    list of (steps, overlap decrement per step). Returns the per-step records (steps, overlap,
    normal force) of the last phase up to the break, the scene, and whether it broke."""
    s, m = _jkr_scene(jkr_break)
    d0 = _zero_load_overlap(W, R / 2)
    s.add_spheres([[0.0, 0.0, 0.0], [2.0 * R - d0, 0.0, 0.0]], [R, R], m)
    s.block_dofs([0, 1], "xyzXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    assert s.damping_factor(m, m) == 0.0
    rec = []
    for n, dl in schedule:
        s.set_velocities([[0.0, 0.0, 0.0], [dl / s.dt, 0.0, 0.0]])
        rec = []
        for _ in range(n):
            s.run(steps=1)
            c = s.contacts()
            if len(c["i"]) == 0:
                return rec, s, True
            rec.append((s.steps, c["overlap"][0], c["normal_force"][0]))
    return rec, s, False


@pytest.mark.parametrize("jkr_break", ["displacement", "force"])
def test_displacement_controlled_break(jkr_break):
    """Break overlap delta_c = -(3/4)(pi^2 w^2 R*/E*^2)^(1/3) and force -(5/6) pi w R* (displacement
    break; jkr_break="force" breaks at delta_f with -(3/2) pi w R*), both within 0.5 %.

    Method: the separation is prescribed (both spheres blocked, no damping) and the overlap and force
    are recorded every step. The break lies between the last attached step and the next one; the
    bracket is refined by replaying the same path to the last attached step and continuing with a
    1000x shorter step (three levels: 6e-3, 6e-6, 6e-9 delta_s per step).
    Tolerance: on the first level the last attached force is already 6 % off, because the force has an
    infinite slope at delta_c (P + 5/6 pi w R* ~ 2 pi w R* sqrt((delta - delta_c)/(6 delta_s))); the
    refinement brings it to ~5e-5, so 0.5 % (the issue's figure) tests the model, not the step."""
    dl0 = 6e-3 * _delta_s(W, R / 2)
    sched = [(100000, dl0)]
    for _level in range(3):
        rec, s, broken = _pull_apart(sched, jkr_break)
        assert broken and rec, "no break within the schedule"
        k_last = rec[-1][0]
        n_before = sum(n for n, _ in sched[:-1])
        # positions after k_last - 1 steps give the record k_last (see the module notes)
        sched = sched[:-1] + [(k_last - 1 - n_before, sched[-1][1]), (100000, sched[-1][1] * 1e-3)]
    _, ov_last, f_last = rec[-1]
    d_th = an.jkr_break_overlap(W, R / 2, E_STAR, jkr_break)
    f_th = an.jkr_break_force(W, R / 2, jkr_break)
    err_d, err_f = ov_last / d_th - 1.0, f_last / f_th - 1.0
    print(f"{jkr_break} break: overlap {ov_last:.9e} vs {d_th:.9e} ({err_d:+.1e}), "
          f"force {f_last:.9e} vs {f_th:.9e} ({err_f:+.1e})")
    assert abs(err_d) < 5e-3
    assert abs(err_f) < 5e-3
    # the interaction range the engine tracks is this break distance (1e-9: two closed forms of one root)
    m = s.material_id("m")
    assert s.interaction_gap(m, m, R / 2) == pytest.approx(-d_th, rel=1e-9)
    # and the loop energy was booked at the break (engine's closed form vs SciPy quadrature, 1e-9)
    assert s.energy()["adhesion_dissipated"] == pytest.approx(an.jkr_loop_energy(W, R / 2, E_STAR, jkr_break),
                                                              rel=1e-9)


# ---------------------------------------------------------------------------
# 3. Energy lost in an approach-separation cycle
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("jkr_break,restitution", [("displacement", 1.0), ("force", 1.0), ("displacement", 0.5)])
def test_cycle_energy_equals_loop_area(jkr_break, restitution):
    """Work put in over a quasi-static approach-separation cycle = area of the JKR loop within 1 %.

    Both spheres blocked; sphere 1 starts 0.5 delta_s apart, is driven in to an overlap of 4 delta_s and
    back out past the break, at 1e-3 delta_s per step (12 000 steps). The JKR force is path independent
    between formation (delta = 0) and break, so the net work of the driving constraint over the closed
    cycle is the loop area Delta E (analytic.jkr_loop_energy, quadrature) plus any viscous loss.
    Checked three ways: the engine's constraint_work (minus damping_dissipated with e = 0.5), an
    independent sum of F d(delta) over the per-step records, and adhesion_dissipated (the energy the
    engine books at the break; this one is the engine's closed form and matches to 1e-9).
    Tolerance 1 % (the issue's): the force jumps on at the first step with delta >= 0 and off at the
    first step below the break, so each jump misses at most |F| x one step = 1.3 pi w R* x 1e-3 delta_s,
    3e-4 of Delta E each; measured 2e-4 (displacement) and 4e-4 (force)."""
    s, m = _jkr_scene(jkr_break, restitution=restitution)
    ds = _delta_s(W, R / 2)
    g0, dmax, frac = 0.5, 4.0, 1e-3
    s.add_spheres([[0.0, 0.0, 0.0], [2.0 * R + g0 * ds, 0.0, 0.0]], [R, R], m)
    s.block_dofs([0, 1], "xyzXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    v = frac * ds / s.dt
    gap_break = s.interaction_gap(m, m, R / 2)
    legs = [(-v, int(round((g0 + dmax) / frac))), (v, int(round((dmax + gap_break / ds + g0) / frac)))]
    work = 0.0  # sum of F_n d(delta) over the per-step records
    for vel, n in legs:
        s.set_velocities([[0.0, 0.0, 0.0], [vel, 0.0, 0.0]])
        for _ in range(n):
            s.run(steps=1)
            c = s.contacts()
            if len(c["i"]):
                # this record belongs to the start of the step, during which the overlap grows by
                # d(delta) = -vel dt (sphere 1 sits on +x); work put into the contact = F_n d(delta),
                # F_n > 0 repulsive (a left Riemann sum of the loop integral)
                work += c["normal_force"][0] * (-vel * s.dt)
    assert len(s.contacts()["i"]) == 0, "the contact did not break"
    en = s.energy()
    dE = an.jkr_loop_energy(W, R / 2, E_STAR, jkr_break)
    lost = en["constraint_work"] - en["damping_dissipated"]
    err_cw = lost / dE - 1.0
    err_sum = (work - en["damping_dissipated"]) / dE - 1.0
    print(f"cycle {jkr_break} e={restitution}: constraint work - damping {lost:.6e} J, sum F dd "
          f"{work - en['damping_dissipated']:.6e} J, loop {dE:.6e} J: {err_cw:+.1e}, {err_sum:+.1e}; "
          f"damping {en['damping_dissipated']:.2e} J")
    if restitution < 1.0:
        assert en["damping_dissipated"] > 1e-3 * dE  # the damped case does dissipate
    else:
        assert en["damping_dissipated"] == 0.0
    assert abs(err_cw) < 1e-2
    assert abs(err_sum) < 1e-2
    assert en["adhesion_dissipated"] == pytest.approx(dE, rel=1e-9)
    # the books close: what the constraint put in is what was dissipated (nothing is left stored)
    assert abs(en["balance_error"]) < 1e-3 * dE


# ---------------------------------------------------------------------------
# 4. Sticking below the critical velocity (Thornton & Ning 1998)
# ---------------------------------------------------------------------------

def _collide(v, safety=0.02, max_steps=400000):
    """Two free spheres approach head-on at relative speed v (no damping: e = 1). Returns
    ("stick", scene) or ("rebound", separation speed / v).

    Criterion: after the contact formed, losing it is a rebound; the relative normal velocity turning
    from separating back to approaching while attached is sticking (the turn-around point lies inside
    the well, above the break, and with no dissipation the energy can never reach the break again)."""
    s, m = _jkr_scene("displacement", restitution=1.0)
    g0 = 0.2 * _delta_s(W, R / 2)
    s.add_spheres([[-R - g0 / 2, 0.0, 0.0], [R + g0 / 2, 0.0, 0.0]], [R, R], m,
                  velocities=[[v / 2, 0.0, 0.0], [-v / 2, 0.0, 0.0]])
    s.dt = s.rayleigh_time_step(safety)
    touched, prev = False, None
    for _ in range(max_steps // 4):
        s.run(steps=4)
        vr = s.velocities[1, 0] - s.velocities[0, 0]  # > 0 separating
        if len(s.contacts()["i"]):
            touched = True
            if prev is not None and prev > 0.0 and vr < 0.0:
                return "stick", s
        elif touched:
            return "rebound", vr / v
        prev = vr
    raise AssertionError(f"collision at v = {v} undecided after {max_steps} steps")


def _vs_theory():
    return an.jkr_sticking_velocity(W, R / 2, E_STAR, M1 / 2)


def test_sticking_velocity_formula():
    """The closed form quoted in the analytic helper, v_s = 1.0348 (F_c^5/(E*^2 R* m*^3))^(1/6), agrees
    with sqrt(2 Delta E/m*) to its 5 printed digits (5e-5)."""
    Fc = an.jkr_pulloff_force(W, R / 2)
    m_eff = M1 / 2
    closed = 1.0348 * (Fc ** 5 / (E_STAR ** 2 * (R / 2) * m_eff ** 3)) ** (1.0 / 6.0)
    assert _vs_theory() == pytest.approx(closed, rel=5e-5)
    # W_s = 0.9355 F_c |delta_c| (Thornton & Ning's "0.935")
    assert an.jkr_loop_energy(W, R / 2, E_STAR) == pytest.approx(
        0.9355 * Fc * -an.jkr_break_overlap(W, R / 2, E_STAR), rel=1e-4)


def test_sticking_threshold_bisection():
    """Critical sticking velocity found by bisection within 5 % of v_s = sqrt(2 Delta E/m*).

    Theory (elastic JKR, no viscous damping, Thornton & Ning 1998): the contact forms at delta = 0 with no
    loss (the force jumps to -(4/3) pi w R* at zero overlap), follows the conservative branch in and out,
    and can only break at delta_c after the relative motion has paid the loop energy Delta E
    = 0.9355 F_c |delta_c|; so it rebounds iff 1/2 m* v^2 > Delta E:
        v_s = sqrt(2 Delta E/m*) = 1.0348 (F_c^5/(E*^2 R* m*^3))^(1/6) = 8.457 mm/s here
    (= 1.84 (w^5/(rho^3 E*^2 R^5))^(1/6) for a sphere on a wall, where m* = 4/3 pi rho R^3 and R* = R).
    dt = rayleigh_time_step(0.02) = 8.8e-6 s so that v_s dt = 0.05 delta_s: the force switches on and
    off at step boundaries, which misplaces up to |F| v dt of work per switch (~1.6 % of Delta E here,
    16 % at the usual safety 0.2; measured threshold errors +0.8 % at 0.2, -0.4 % at 0.02).
    Bisection over [0.5, 2] v_s, 11 halvings (bracket 0.07 %); tolerance 5 % as the issue asks."""
    vs = _vs_theory()
    lo, hi = 0.5, 2.0
    assert _collide(lo * vs)[0] == "stick" and _collide(hi * vs)[0] == "rebound"
    for _ in range(11):
        mid = 0.5 * (lo + hi)
        if _collide(mid * vs)[0] == "stick":
            lo = mid
        else:
            hi = mid
    found = 0.5 * (lo + hi)
    print(f"sticking threshold {found * vs:.6e} m/s vs theory {vs:.6e} m/s: {found - 1:+.2e}")
    assert abs(found - 1.0) < 0.05


def test_stick_below_rebound_above():
    """At 0.9 v_s the spheres stay together (still in contact 50 ms, ~10 oscillations, after the
    turn-around); at 1.1 v_s and 2 v_s they rebound with the energy-balance speed ratio
    sqrt(1 - (v_s/v)^2) (0.417 and 0.866) within 2 %.
    Tolerance: the onset/break discretisation error (see the bisection test) is up to ~3 % of Delta E at
    2 v_s (v dt = 0.1 delta_s); in the ratio this is 3 % x (v_s/v)^2 / (2 (1 - (v_s/v)^2)) = 0.5 % at
    2 v_s (measured +0.33 %) but ~4 % at 1.1 v_s, where only the direction is asserted."""
    vs = _vs_theory()
    out, s = _collide(0.9 * vs)
    assert out == "stick"
    s.run(steps=int(0.05 / s.dt))
    assert len(s.contacts()["i"]) == 1
    out, ratio = _collide(1.1 * vs)
    assert out == "rebound" and ratio > 0.0
    out, ratio = _collide(2.0 * vs)
    theory = an.jkr_rebound_ratio(2.0 * vs, W, R / 2, E_STAR, M1 / 2)
    print(f"rebound ratio at 2 v_s: {ratio:.5f} vs {theory:.5f}")
    assert out == "rebound"
    assert ratio == pytest.approx(theory, rel=2e-2)


# ---------------------------------------------------------------------------
# 5. Adhesive distance (constant and linear models)
# ---------------------------------------------------------------------------

# exactly representable sizes: positions and gaps below are exact in binary, so "at the adhesive
# distance" means the engine's gap equals d_a to the last bit
R_A = 2.0 ** -8        # 3.906 mm
D_A = 2.0 ** -10       # adhesive distance 0.977 mm
TINY = 2.0 ** -40      # 9.1e-13 m


def _distance_scene(model, partner, frac=1.0, gravity=(0.0, 0.0, 0.0)):
    s = ye.Scene(gravity=gravity)
    m = s.add_material("m", RHO, E_MOD, NU)
    kw = dict(adhesive_force_fraction=frac) if model == "constant" else dict(adhesive_stiffness_fraction=frac)
    s.set_interaction(m, m, restitution=0.5, friction_static=0.3, adhesion_model=model, adhesive_distance=D_A,
                      damping_model="exact", **kw)
    if partner == "plane":
        s.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], m)
        s.add_spheres([[0.0, 0.0, R_A + D_A]], [R_A], m)
        s.block_dofs([0], "xyzXYZ")
    else:  # a smaller second sphere: the constant model's reference mass is the smaller mass
        s.add_spheres([[0.0, 0.0, 0.0], [0.0, 0.0, R_A + R_A / 2 + D_A]], [R_A, R_A / 2], m)
        s.block_dofs([0, 1], "xyzXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    return s


def _expected_attraction(s, model, partner, gap, frac=1.0):
    if model == "constant":
        m_ref = float(min(s.masses)) if partner == "sphere" else float(s.masses[0])
        return frac * m_ref * G  # zero-g scene: the engine's nominal |g| = 9.81
    r_eff = R_A if partner == "plane" else R_A * (R_A / 2) / (R_A + R_A / 2)
    k_c = frac * 4.0 / 3.0 * E_STAR * math.sqrt(r_eff * D_A)
    return k_c * (D_A - gap)


def _normal_pull(s, partner):
    """Attraction on the upper sphere toward its partner, N (> 0 attractive)."""
    return -float(s.forces[-1][2])


@pytest.mark.parametrize("model", ["constant", "linear"])
@pytest.mark.parametrize("partner", ["plane", "sphere"])
def test_adhesive_distance_onset_static(model, partner):
    """Gap exactly d_a: no force, no listed contact; gap d_a - 9e-13 m: the attraction of the model.
    Tolerance: exact zero at d_a (the engine's test is the strict gap < d_a, and the gap is exact in
    binary); just below, the constant model's F = fraction m_ref g and the linear model's k_c (d_a - gap),
    k_c = fraction (4/3) E* sqrt(R* d_a), to 1e-12 (the gap is exact; only the rounding of the constants
    recomputed here may differ; measured 0)."""
    s = _distance_scene(model, partner)
    s.run(steps=1)
    assert len(s.contacts()["i"]) == 0
    assert np.all(s.forces == 0.0)
    x = s.positions.copy()
    x[-1, 2] -= TINY
    s.set_positions(x)
    s.run(steps=1)
    gap = D_A - TINY
    assert len(s.contacts()["i"]) == 1
    got = _normal_pull(s, partner)
    want = _expected_attraction(s, model, partner, gap)
    assert got > 0.0
    assert got == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("model", ["constant", "linear"])
@pytest.mark.parametrize("partner", ["plane", "sphere"])
def test_adhesive_distance_onset_approach(model, partner):
    """A sphere driven toward its partner at 1e-3 d_a per step from a gap of 1.0505 d_a to 0.9505 d_a:
    the force is zero at every step with gap >= d_a and attractive at every step with gap < d_a.
    Tolerance: exact (no step comes closer to d_a than 5e-4 d_a, far outside the ~1e-13 relative by which
    our gap, z - z_partner - radii in Python, and the engine's may round differently); the attraction
    below d_a to 1e-6 (the driven positions are no longer exact in binary; measured ~1e-10).
    dt = rayleigh_time_step(0.02): at the usual 0.2 the engine's energy-runaway check fires on this
    driven (blocked) sphere as it enters the linear model's range (a false positive, see
    test_runaway_check_blocked_probe_linear); the smaller step keeps the check quiet without touching it."""
    s = _distance_scene(model, partner)
    s.dt = s.rayleigh_time_step(0.02)
    top = s.num_spheres - 1
    bottom_z = 0.0  # the plane, or the centre of the fixed sphere
    reach = R_A if partner == "plane" else R_A + R_A / 2
    x = s.positions.copy()
    x[top, 2] = bottom_z + reach + 1.0505 * D_A
    s.set_positions(x)
    dz = 1e-3 * D_A
    v = np.zeros((s.num_spheres, 3))
    v[top, 2] = -dz / s.dt
    s.set_velocities(v)
    above = below = 0
    for _ in range(100):
        gap = s.positions[top, 2] - bottom_z - reach   # the positions this step's forces belong to
        s.run(steps=1)
        pull = _normal_pull(s, partner)
        assert abs(gap / D_A - 1.0) > 4e-4
        if gap >= D_A:
            assert pull == 0.0, f"force {pull} at gap {gap / D_A} d_a"
            above += 1
        else:
            assert pull > 0.0, f"no attraction at gap {gap / D_A} d_a"
            assert pull == pytest.approx(_expected_attraction(s, model, partner, gap), rel=1e-6)
            below += 1
    assert above == 51 and below == 49


def test_jkr_no_force_before_contact():
    """JKR on approach: nothing across any gap (here 9e-13 m), the jump to -(4/3) pi w R* at zero overlap
    (spheres placed exactly touching). Tolerance 1e-12 (the engine's branch solve at delta = 0 vs the closed
    form: rounding only)."""
    s, m = _jkr_scene()
    r = 2.0 ** -8
    s.add_spheres([[0.0, 0.0, 0.0], [0.0, 0.0, 2 * r + TINY]], [r, r], m)
    s.block_dofs([0, 1], "xyzXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=1)
    assert len(s.contacts()["i"]) == 0 and np.all(s.forces == 0.0)
    s.set_positions([[0.0, 0.0, 0.0], [0.0, 0.0, 2 * r]])
    s.run(steps=1)
    c = s.contacts()
    assert len(c["i"]) == 1 and c["overlap"][0] == 0.0
    assert c["normal_force"][0] == pytest.approx(-4.0 / 3.0 * math.pi * W * r / 2, rel=1e-12)


@pytest.mark.parametrize("frac", [1.2, 0.8])
def test_sphere_hanging_under_plate(frac):
    """A sphere touching a horizontal plate from below (gravity pulls it away; constant model):
    fraction 1.2 holds it (net 0.2 m g presses it into the plate: Hertz overlap (0.2 m g/K)^(2/3)),
    fraction 0.8 lets it fall (0.2 g down until the gap reaches d_a, then free fall).
    Tolerances: the settled overlap within 1e-3 (e = 0.3 damps the start-up oscillation by many orders
    in 0.3 s; measured 1e-9); the fallen gap within 1e-3 of the kinematics (one-step timing of the
    switch at d_a: dt/t ~ 3e-4; measured 1e-4)."""
    s = ye.Scene(gravity=(0.0, 0.0, -G))
    m = s.add_material("m", RHO, E_MOD, NU)
    s.set_interaction(m, m, restitution=0.3, friction_static=0.3, adhesion_model="constant", adhesive_distance=D_A,
                      adhesive_force_fraction=frac, damping_model="exact")
    s.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, -1.0], m)
    s.add_spheres([[0.0, 0.0, -R_A]], [R_A], m)
    s.dt = s.rayleigh_time_step(0.2)
    s.run(steps=int(0.3 / s.dt))
    mass = float(s.masses[0])
    z, vz = float(s.positions[0, 2]), float(s.velocities[0, 2])
    if frac > 1.0:
        k = 4.0 / 3.0 * E_STAR * math.sqrt(R_A)
        d_eq = ((frac - 1.0) * mass * G / k) ** (2.0 / 3.0)
        assert len(s.contacts()["i"]) == 1
        assert R_A + z == pytest.approx(d_eq, rel=1e-3)
        assert abs(vz) < 1e-9
    else:
        a1 = (1.0 - frac) * G
        t1 = math.sqrt(2.0 * D_A / a1)
        t = s.time - t1
        gap_th = D_A + a1 * t1 * t + 0.5 * G * t * t
        assert len(s.contacts()["i"]) == 0
        assert -z - R_A == pytest.approx(gap_th, rel=1e-3)
        assert vz < 0.0


# ---------------------------------------------------------------------------
# 6. Input validation and the surface-energy convention
# ---------------------------------------------------------------------------

def _bare():
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    m = s.add_material("m", RHO, E_MOD, NU)
    return s, m


@pytest.mark.parametrize("kwargs,field", [
    (dict(adhesion_model="jkr"), "work_of_adhesion"),                                          # missing w
    (dict(adhesion_model="dmt"), "work_of_adhesion"),
    (dict(adhesion_model="jkr", work_of_adhesion=0.5, surface_energy=0.25,
          surface_energy_convention="per_surface"), "work_of_adhesion"),                       # both given
    (dict(adhesion_model="jkr", surface_energy=0.25, surface_energy_convention="bogus"),
     "surface_energy_convention"),                                                             # bad convention
    (dict(adhesion_model="jkr", surface_energy=0.25), "surface_energy_convention"),           # convention missing
    (dict(adhesion_model="jkr", work_of_adhesion=0.5, surface_energy_convention="per_surface"),
     "surface_energy_convention"),                                                             # convention for w
    (dict(adhesion_model="jkr", work_of_adhesion=0.0), "work_of_adhesion"),
    (dict(adhesion_model="jkr", work_of_adhesion=-1.0), "work_of_adhesion"),
    (dict(adhesion_model="jkr", work_of_adhesion=float("nan")), "work_of_adhesion"),
    (dict(adhesion_model="jkr", work_of_adhesion=0.5, jkr_break="both"), "jkr_break"),
    (dict(adhesion_model="van_der_waals"), "adhesion_model"),
    (dict(adhesion_model="constant", adhesive_force_fraction=1.0), "adhesive_distance"),
    (dict(adhesion_model="jkr", work_of_adhesion=0.5, adhesive_distance=1e-3), "adhesive_distance"),
    (dict(adhesion_model="none", work_of_adhesion=0.5), "work_of_adhesion"),
    (dict(adhesion_model="constant", adhesive_distance=1e-3, adhesive_stiffness_fraction=1.0),
     "adhesive_stiffness_fraction"),
    (dict(adhesion_model="jkr", work_of_adhesion=0.5, damping_model="edem"), "damping_model"),  # edem refused
    (dict(adhesion_model="constant", adhesive_distance=1e-3, adhesive_force_fraction=1.0, damping_model="edem"),
     "damping_model"),
])
def test_invalid_adhesion_input(kwargs, field):
    """Bad adhesion input raises ValueError whose message names the offending field."""
    s, m = _bare()
    kw = dict(damping_model="exact")
    kw.update(kwargs)
    with pytest.raises(ValueError, match=field):
        s.set_interaction(m, m, restitution=0.5, friction_static=0.3, **kw)


@pytest.mark.parametrize("damping_model", ["exact", "yade"])
@pytest.mark.parametrize("model", ["jkr", "dmt", "constant", "linear"])
def test_adhesion_accepted_with_exact_and_yade_damping(model, damping_model):
    """The documented combinations are accepted (and the pair then has an interaction range > 0 except DMT)."""
    s, m = _bare()
    kw = dict(work_of_adhesion=W) if model in ("jkr", "dmt") else dict(adhesive_distance=1e-3)
    if model == "constant":
        kw["adhesive_force_fraction"] = 1.0
    if model == "linear":
        kw["adhesive_stiffness_fraction"] = 1.0
    s.set_interaction(m, m, restitution=0.5, friction_static=0.3, adhesion_model=model, damping_model=damping_model,
                      **kw)
    gap = s.interaction_gap(m, m, R / 2)
    assert (gap == 0.0) if model == "dmt" else (gap > 0.0)


def test_adhesion_default_damping_is_refused():
    """The default damping_model is "edem", which adhesion refuses: omitting it must raise too."""
    s, m = _bare()
    with pytest.raises(ValueError, match="damping_model"):
        s.set_interaction(m, m, restitution=0.5, friction_static=0.3, adhesion_model="jkr", work_of_adhesion=0.5)


def test_surface_energy_convention_via_pulloff():
    """surface_energy gamma with convention "per_surface" is w = 2 gamma, "work_of_adhesion" is w = gamma,
    checked through the force-controlled pull-off (method and 0.5 % tolerance of test 1), and the
    per_surface and explicit w = 2 gamma scenes give the same load to the last bit (same w)."""
    gamma = 0.25
    f_ps, r_eff = _force_controlled_pulloff(surface_energy=gamma, surface_energy_convention="per_surface")
    f_w, _ = _force_controlled_pulloff(work_of_adhesion=2 * gamma)
    f_wa, _ = _force_controlled_pulloff(surface_energy=2 * gamma, surface_energy_convention="work_of_adhesion")
    assert f_ps == f_w == f_wa
    assert f_ps == pytest.approx(an.jkr_pulloff_force(2 * gamma, r_eff), rel=5e-3)
    # and gamma read as w gives half the pull-off (the other reading, by the same measurement)
    f_half, _ = _force_controlled_pulloff(w_start=gamma, surface_energy=gamma,
                                          surface_energy_convention="work_of_adhesion")
    assert f_half == pytest.approx(an.jkr_pulloff_force(gamma, r_eff), rel=5e-3)


# ---------------------------------------------------------------------------
# 7. Regression tests for two false "energy runaway" stops found while writing these tests (fixed:
#    zero-g floor uses 9.81; one step of external work is allowed as timing slack)
# ---------------------------------------------------------------------------

def _probe(model, v, blocked, gravity, frac=1.0):
    """Sphere R = 5 mm starting 1.01 d_a above a plate (d_a = 1 mm) and moving toward it at v; runs
    until the gap is d_a/2. Returns None, or the PhysicsError message."""
    s = ye.Scene(gravity=gravity)
    m = s.add_material("m", RHO, E_MOD, NU)
    kw = dict(adhesive_force_fraction=frac) if model == "constant" else dict(adhesive_stiffness_fraction=frac)
    s.set_interaction(m, m, restitution=0.5, friction_static=0.3, adhesion_model=model, adhesive_distance=1e-3,
                      damping_model="exact", **kw)
    s.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], m)
    s.add_spheres([[0.0, 0.0, R + 1.01e-3]], [R], m, velocities=[[0.0, 0.0, -v]])
    if blocked:
        s.block_dofs([0], "xyzXYZ")
    s.dt = s.rayleigh_time_step(0.2)
    try:
        for _ in range(20000):
            s.run(steps=1)
            if s.positions[0, 2] - R < 0.5e-3:
                return None
    except ye.PhysicsError as exc:
        return str(exc)
    raise RuntimeError("the probe did not reach the plate")


def test_runaway_check_zero_g_constant():
    assert _probe("constant", 1e-3, blocked=False, gravity=(0.0, 0.0, -G)) is None  # passes with gravity on
    msg = _probe("constant", 1e-3, blocked=False, gravity=(0.0, 0.0, 0.0))
    assert msg is None, msg


def test_runaway_check_blocked_probe_linear():
    msg = _probe("linear", 0.1, blocked=True, gravity=(0.0, 0.0, -G))
    assert msg is None, msg
