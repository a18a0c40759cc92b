"""Tests of yadeext.analytic against independent numerics (direct ODE integration in SI units).

Run with Debian's interpreter:  /usr/bin/python3 -m pytest tests/python/test_analytic.py
"""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

try:
    from yadeext import analytic as an  # noqa: E402
except ImportError:  # package __init__ may need the compiled engine; analytic.py does not
    _spec = importlib.util.spec_from_file_location(
        "yadeext_analytic", os.path.join(PYDIR, "yadeext", "analytic.py"))
    an = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(an)


# ---------------------------------------------------------------------------
# Independent numerics: the dimensional impact ODE, m* x'' = -F
# ---------------------------------------------------------------------------

def integrate_impact(m, R, E, v0, c_of_delta=None, clipped=True):
    """Integrate m x'' = -(K x^1.5 + c(x) x') from x = 0, x' = v0 in SI units.

    Returns dict(max_overlap, peak_force, contact_duration, restitution). The contact ends
    at x = 0 or (clipped) where the total force would become attractive.
    """
    K = 4.0 / 3.0 * E * math.sqrt(R)
    d_el = (1.25 * m * v0 ** 2 / K) ** 0.4
    t_scale = d_el / v0
    c_of_delta = c_of_delta or (lambda d: 0.0)

    def force(x, v):
        xp = max(x, 0.0)
        F = K * xp ** 1.5 + c_of_delta(xp) * v
        return max(F, 0.0) if clipped else F

    def rhs(t, z):
        return [z[1], -force(z[0], z[1]) / m]

    def ev_gap(t, z):
        return z[0] / d_el
    ev_gap.terminal, ev_gap.direction = True, -1

    def ev_zero_force(t, z):
        x = max(z[0], 0.0)
        return (K * x ** 1.5 + c_of_delta(x) * z[1]) / (K * d_el ** 1.5)
    ev_zero_force.terminal, ev_zero_force.direction = True, -1

    def ev_vmax(t, z):
        return z[1] / v0

    # start a hair after first touch with the series solution to skip the x^(1/4) kink
    t0 = 1e-10 * t_scale
    z0 = [v0 * t0, v0]
    events = [ev_gap, ev_vmax] + ([ev_zero_force] if clipped else [])
    sol = solve_ivp(rhs, (t0, 200 * t_scale), z0, method="DOP853", rtol=1e-12,
                    atol=[1e-16 * d_el, 1e-16 * v0], events=events, dense_output=True)
    t_end = None
    v_end = None
    for idx in ([0, 2] if clipped else [0]):
        te = sol.t_events[idx]
        if len(te):
            if t_end is None or te[0] < t_end:
                t_end, v_end = te[0], sol.y_events[idx][0][1]
    assert t_end is not None, "no separation"
    t_max = sol.t_events[1][0]
    x_max = sol.sol(t_max)[0]
    ts = np.linspace(t0, t_end, 20001)
    xs, vs = sol.sol(ts)
    Fs = np.array([force(x, v) for x, v in zip(xs, vs)])
    return dict(max_overlap=x_max, peak_force=Fs.max(), contact_duration=t_end,
                restitution=-v_end / v0, t_peak_index=int(Fs.argmax()))


GLASS = dict(E=48e9, nu=0.20, rho=2800.0)
ALU = dict(E=70e9, nu=0.33, rho=2700.0)


# ---------------------------------------------------------------------------
# Elastic constants
# ---------------------------------------------------------------------------

def test_effective_moduli():
    E, nu = 70e9, 0.33
    assert an.effective_modulus(E, nu, E, nu) == pytest.approx(E / (2 * (1 - nu ** 2)), rel=1e-14)
    assert an.effective_modulus(E, nu) == pytest.approx(E / (1 - nu ** 2), rel=1e-14)
    G = an.shear_modulus(E, nu)
    assert G == pytest.approx(E / (2 * (1 + nu)))
    assert an.effective_shear_modulus(G, nu, G, nu) == pytest.approx(G / (2 * (2 - nu)), rel=1e-14)
    assert an.effective_shear_modulus(G, nu) == pytest.approx(G / (2 - nu), rel=1e-14)
    # YADE's form: 1/((2-va)/Ga + (2-vb)/Gb) for two different materials
    E2, nu2 = 380e9, 0.23
    G2 = E2 / (2 * (1 + nu2))
    assert an.effective_shear_modulus(G, nu, G2, nu2) == pytest.approx(
        1 / ((2 - nu) / G + (2 - nu2) / G2), rel=1e-14)
    assert an.effective_radius(0.01, 0.01) == pytest.approx(0.005)
    assert an.effective_radius(0.01) == pytest.approx(0.01)
    assert an.effective_mass(2.0) == 2.0
    assert an.sphere_mass(0.1, 1000.0) == pytest.approx(4 / 3 * math.pi * 1.0)


def test_duration_constants():
    integral = quad(lambda x: 1 / math.sqrt(1 - x ** 2.5), 0, 1, limit=200)[0]
    assert an.HERTZ_DURATION_CONSTANT == pytest.approx(2 * integral, rel=1e-9)
    assert an.HERTZ_DURATION_CONSTANT == pytest.approx(2.943275, abs=2e-6)
    assert an.HERTZ_DURATION_CONSTANT_MASS_FORM == pytest.approx(2.868265, abs=2e-6)


def test_rayleigh_time():
    R, rho, E, nu = 0.005, 2600.0, 0.24e9, 0.3
    G = E / (2 * (1 + nu))
    expected = math.pi * R * math.sqrt(rho / G) / (0.1631 * nu + 0.8766)
    assert an.rayleigh_time(R, rho, G, nu) == pytest.approx(expected, rel=1e-14)
    # the fit 0.1631 nu + 0.8766 approximates c_R/c_s from the Rayleigh-wave equation
    from scipy.optimize import brentq
    for nu in [0.0, 0.2, 0.3, 0.45]:
        k2 = (1 - 2 * nu) / (2 * (1 - nu))
        ray = lambda x: (2 - x * x) ** 2 - 4 * math.sqrt(1 - x * x) * math.sqrt(1 - k2 * x * x)
        ratio = brentq(ray, 0.5, 0.9999)
        t_exact = math.pi * R * math.sqrt(rho / G) / ratio
        assert an.rayleigh_time(R, rho, G, nu) == pytest.approx(t_exact, rel=3e-3)


# ---------------------------------------------------------------------------
# Elastic Hertz impact
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("case", [
    # Chung & Ooi test 1 (two identical glass spheres, R 10 mm, +-10 m/s)
    dict(mat=GLASS, R1=0.01, R2=0.01, v=20.0, plane=False),
    # Chung & Ooi test 2 (Al sphere R 0.1 m on a rigid plane, 0.2 m/s)
    dict(mat=ALU, R1=0.1, R2=np.inf, v=0.2, plane=True),
    # soft small particle
    dict(mat=dict(E=0.24e9, nu=0.3, rho=2600.0), R1=0.005, R2=0.004, v=1.0, plane=False),
])
def test_hertz_impact_against_ode(case):
    mat = case["mat"]
    m1 = an.sphere_mass(case["R1"], mat["rho"])
    if case["plane"]:
        m_eff, E_eff = m1, an.effective_modulus(mat["E"], mat["nu"])
    else:
        m2 = an.sphere_mass(case["R2"], mat["rho"])
        m_eff, E_eff = an.effective_mass(m1, m2), an.effective_modulus(mat["E"], mat["nu"], mat["E"], mat["nu"])
    R_eff = an.effective_radius(case["R1"], case["R2"])
    ref = integrate_impact(m_eff, R_eff, E_eff, case["v"], clipped=False)
    got = an.hertz_impact(m_eff, R_eff, E_eff, case["v"])
    assert got["max_overlap"] == pytest.approx(ref["max_overlap"], rel=1e-6)
    assert got["peak_force"] == pytest.approx(ref["peak_force"], rel=1e-4)  # sampled maximum
    assert got["contact_duration"] == pytest.approx(ref["contact_duration"], rel=1e-6)
    assert ref["restitution"] == pytest.approx(1.0, abs=1e-8)
    # mass form of the duration
    tm = an.HERTZ_DURATION_CONSTANT_MASS_FORM * (m_eff ** 2 / (R_eff * E_eff ** 2 * case["v"])) ** 0.2
    assert got["contact_duration"] == pytest.approx(tm, rel=1e-12)
    assert got["max_contact_radius"] == pytest.approx(math.sqrt(R_eff * got["max_overlap"]))


# ---------------------------------------------------------------------------
# Damping / restitution
# ---------------------------------------------------------------------------

M, R, E, V0 = 1.3e-3, 2.5e-3, 1.0e9, 3.9   # arbitrary SI case; the results must not depend on it


def edem_c(xi, m=M, R_eff=R, E_eff=E):
    """EDEM-form coefficient c(delta) = 2 sqrt(5/6) xi sqrt(S_n m) with S_n = 2 E sqrt(R delta)."""
    return lambda d: 2 * math.sqrt(5 / 6) * xi * math.sqrt(2 * E_eff * math.sqrt(R_eff * d) * m)


@pytest.mark.parametrize("clipped", [False, True])
@pytest.mark.parametrize("xi", [0.003, 0.03, 0.1, 0.25, 0.5, 0.8, 0.95])
def test_restitution_closed_form_against_ode(xi, clipped):
    ref = integrate_impact(M, R, E, V0, edem_c(xi), clipped=clipped)["restitution"]
    got = an.restitution_from_damping_ratio(xi, clipped=clipped)
    assert got == pytest.approx(ref, rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("xi", [1.0, 1.5, 3.0, 10.0])
def test_clipped_overdamped_against_ode(xi):
    ref = integrate_impact(M, R, E, V0, edem_c(xi), clipped=True)["restitution"]
    assert an.restitution_from_damping_ratio(xi, clipped=True) == pytest.approx(ref, rel=1e-6)


def test_closed_form_special_values():
    assert an.restitution_from_damping_ratio(1.0) == pytest.approx(math.exp(-2), rel=1e-12)
    # xi = 3/sqrt(5): e = 5^(-3/2) exactly
    assert an.restitution_from_damping_ratio(3 / math.sqrt(5)) == pytest.approx(5 ** -1.5, rel=1e-12)
    # continuity across the series switch near xi = 1
    xs = 1.0 + np.linspace(-3e-4, 3e-4, 61)   # uniform, straddles both switch points
    e = an.restitution_from_damping_ratio(xs)
    assert np.all(np.diff(e) < 0)
    assert np.max(np.abs(np.diff(e, 2))) < 1e-9
    # large damping: e ~ 1/(4 xi^2)
    assert an.restitution_from_damping_ratio(1e4) * 4e8 == pytest.approx(1.0, rel=1e-6)
    assert an.restitution_from_damping_ratio(0.0) == 1.0
    assert an.restitution_from_damping_ratio(1.2, clipped=False) == 0.0


@pytest.mark.parametrize("clipped", [False, True])
def test_inverse_round_trip(clipped):
    e = np.concatenate([np.geomspace(1e-4, 0.01, 20), np.linspace(0.01, 1.0, 500)])
    if not clipped:
        e = e[e > 1e-3]
    xi = an.damping_ratio_for_restitution(e, clipped=clipped)
    assert np.all(np.diff(xi) <= 0)
    back = an.restitution_from_damping_ratio(xi, clipped=clipped)
    assert np.max(np.abs(back - e) / e) < 1e-12
    assert an.damping_ratio_for_restitution(1.0, clipped=clipped) == 0.0
    with pytest.raises(ValueError):
        an.damping_ratio_for_restitution(0.0)
    with pytest.raises(ValueError):
        an.damping_ratio_for_restitution(1.1)


@pytest.mark.parametrize("e_target", [0.05, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99])
def test_exact_clipped_mapping_reproduces_e_in_ode(e_target):
    beta = an.beta_from_restitution(e_target, clipped=True)
    assert beta <= 0
    ref = integrate_impact(M, R, E, V0, edem_c(-beta), clipped=True)["restitution"]
    assert ref == pytest.approx(e_target, rel=1e-7)
    # and the same in YADE's convention c = 2 betan sqrt(m kn), kn = 1.5 kno sqrt(delta)
    bn = an.yade_betan_exact(e_target)
    kno = 4 / 3 * E * math.sqrt(R)
    c = lambda d: 2 * bn * math.sqrt(M * 1.5 * kno * math.sqrt(d))
    assert integrate_impact(M, R, E, V0, c, clipped=True)["restitution"] == pytest.approx(e_target, rel=1e-7)


def test_edem_beta_unclipped_exact_and_clipped_biased():
    e = np.array([0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99])
    assert np.allclose(an.actual_restitution_edem(e, clipped=False), e, rtol=1e-13)
    clipped = an.actual_restitution_edem(e, clipped=True)
    assert np.all(clipped > e)
    assert clipped[5] == pytest.approx(0.550283, abs=2e-6)
    assert clipped[1] == pytest.approx(0.252729, abs=2e-6)
    # independent check of one clipped value
    xi = -an.edem_beta(0.3)
    ref = integrate_impact(M, R, E, V0, edem_c(xi), clipped=True)["restitution"]
    assert an.actual_restitution_edem(0.3, clipped=True) == pytest.approx(ref, rel=1e-7)
    assert an.edem_beta(0.5) == pytest.approx(math.log(0.5) / math.sqrt(math.log(0.5) ** 2 + math.pi ** 2))
    assert an.restitution_from_beta(an.edem_beta(0.4), clipped=False) == pytest.approx(0.4, rel=1e-13)


def test_yade_polynomial_and_its_actual_restitution():
    # values quoted from YADE 2023.02a
    for e, b in [(0.1, 1.1343), (0.3, 0.4536), (0.5, 0.2330), (0.7, 0.1117), (0.9, 0.0313)]:
        assert an.yade_betan(e) == pytest.approx(b, abs=6e-5)
    assert an.yade_betan(1.0) == 0.0
    kno = 4 / 3 * E * math.sqrt(R)
    for e in [0.1, 0.5, 0.9, 0.99]:
        bn = float(an.yade_betan(e))
        c = lambda d, bn=bn: 2 * bn * math.sqrt(M * 1.5 * kno * math.sqrt(d))
        ref = integrate_impact(M, R, E, V0, c, clipped=True)["restitution"]
        assert an.actual_restitution_yade(e) == pytest.approx(ref, rel=1e-7)
    e = np.linspace(0.05, 0.9, 86)
    assert np.max(np.abs(an.actual_restitution_yade(e) / e - 1)) < 2e-3
    assert an.actual_restitution_yade(0.99) == pytest.approx(0.97895, abs=1e-5)


@pytest.mark.parametrize("clipped", [False, True])
@pytest.mark.parametrize("e", [0.2, 0.6, 0.95])
def test_damped_hertz_impact_against_ode(e, clipped):
    got = an.damped_hertz_impact(M, R, E, V0, e=e, clipped=clipped)
    ref = integrate_impact(M, R, E, V0, edem_c(got["xi"]), clipped=clipped)
    assert got["restitution"] == pytest.approx(e, rel=1e-12)
    assert ref["restitution"] == pytest.approx(e, rel=1e-7)
    assert got["max_overlap"] == pytest.approx(ref["max_overlap"], rel=1e-6)
    assert got["contact_duration"] == pytest.approx(ref["contact_duration"], rel=1e-6)


def test_normal_damping_coefficient():
    xi, Sn = 0.3, 1e5
    assert an.normal_damping_coefficient(xi, M, Sn) == pytest.approx(2 * math.sqrt(5 / 6) * xi * math.sqrt(Sn * M))
    d = 1e-5
    assert an.normal_stiffness(d, R, E) == pytest.approx(1.5 * an.hertz_constant(R, E) * math.sqrt(d), rel=1e-14)
    assert an.tangential_stiffness(d, R, 1e9) == pytest.approx(8e9 * math.sqrt(R * d))


# ---------------------------------------------------------------------------
# Oblique rigid-body impact: compare with a time-resolved rigid-sphere simulation
# ---------------------------------------------------------------------------

def simulate_oblique(v_n, v_t, mu, e, Rs, omega0=0.0, k=0.4):
    """Sphere on a plane: Hertz normal with exact clipped damping, Coulomb friction with a
    regularised (rigid, no tangential compliance) slip law; returns v_t', omega'."""
    m, Ey = 1.0e-3, 1.0e9
    K = 4 / 3 * Ey * math.sqrt(Rs)
    xi = float(an.damping_ratio_for_restitution(e))
    I = k * m * Rs ** 2
    t_c = 3 * (m ** 2 / (Rs * Ey ** 2 * v_n)) ** 0.2
    eps = 1e-7 * max(abs(v_t), v_n)

    def rhs(t, z):
        x, vn, vt, w = z
        d = max(x, 0.0)
        Fn = max(K * d ** 1.5 + 2 * math.sqrt(5 / 6) * xi * math.sqrt(1.5 * K * math.sqrt(d) * m) * vn, 0.0)
        slip = vt - Rs * w
        Ft = -mu * Fn * math.tanh(slip / eps)
        return [vn, -Fn / m, Ft / m, -Ft * Rs / I]

    def ev(t, z):
        return z[0]
    ev.terminal, ev.direction = True, -1
    sol = solve_ivp(rhs, (1e-12, 10 * t_c), [v_n * 1e-12, v_n, v_t, omega0], method="LSODA",
                    rtol=1e-10, atol=[1e-18, 1e-12, 1e-12, 1e-9], events=ev)
    _, vn, vt, w = sol.y_events[0][0]
    return -vn, vt, w


@pytest.mark.parametrize("theta_deg", [10.0, 30.0, 45.0, 60.0, 80.0])
def test_oblique_impact_against_simulation(theta_deg):
    # Chung & Ooi test 4 parameters: |v| 3.9 m/s, mu 0.092, e 0.98, R 2.5 mm
    mu, e, Rs, V = 0.092, 0.98, 2.5e-3, 3.9
    th = math.radians(theta_deg)
    v_n, v_t = V * math.cos(th), V * math.sin(th)
    th_out = an.oblique_impact_rigid(v_n, v_t, mu, e, Rs)
    vn_s, vt_s, w_s = simulate_oblique(v_n, v_t, mu, e, Rs)
    assert th_out["v_n_out"] == pytest.approx(vn_s, rel=1e-5)
    assert th_out["v_t_out"] == pytest.approx(vt_s, rel=1e-4, abs=1e-6)
    assert th_out["omega_out"] == pytest.approx(w_s, rel=1e-4)
    tan_crit = 3.5 * mu * (1 + e)
    assert th_out["sliding"] == (math.tan(th) >= tan_crit)
    if th_out["sliding"]:
        assert th_out["e_t"] == pytest.approx(1 - mu * (1 + e) / math.tan(th), rel=1e-12)
        assert th_out["omega_out"] == pytest.approx(5 * mu * (1 + e) * v_n / (2 * Rs), rel=1e-12)
    else:
        assert th_out["e_t"] == pytest.approx(5 / 7, rel=1e-12)
        assert th_out["omega_out"] * Rs == pytest.approx(th_out["v_t_out"], rel=1e-12)


def test_oblique_threshold_continuity_and_spin():
    mu, e, Rs = 0.3, 0.5, 0.01
    tc = an.sliding_threshold_tan(mu, e)
    assert tc == pytest.approx(3.5 * mu * (1 + e))
    lo = an.oblique_impact_rigid(1.0, tc * (1 - 1e-9), mu, e, Rs)
    hi = an.oblique_impact_rigid(1.0, tc * (1 + 1e-9), mu, e, Rs)
    assert not lo["sliding"] and hi["sliding"]
    assert lo["e_t"] == pytest.approx(hi["e_t"], rel=1e-8)
    assert hi["normalized_incident"] == pytest.approx(3.5, rel=1e-8)
    # backspin: slip larger than v_t, simulated and predicted agree
    got = an.oblique_impact_rigid(1.0, 0.2, mu, e, Rs, omega0=-60.0)
    vn_s, vt_s, w_s = simulate_oblique(1.0, 0.2, mu, e, Rs, omega0=-60.0)
    assert got["v_t_out"] == pytest.approx(vt_s, rel=1e-4, abs=1e-6)
    assert got["omega_out"] == pytest.approx(w_s, rel=1e-4)


# ---------------------------------------------------------------------------
# Sphere on a plane / incline
# ---------------------------------------------------------------------------

def test_equilibrium_overlap():
    Rs, rho = 0.005, 2600.0
    m = an.sphere_mass(Rs, rho)
    Ee = an.effective_modulus(0.24e9, 0.3, 100e9, 0.3)
    for ang in [0.0, 0.3, 1.0]:
        d = an.equilibrium_overlap(m, Rs, Ee, angle=ang)
        assert an.hertz_normal_force(d, Rs, Ee) == pytest.approx(m * 9.81 * math.cos(ang), rel=1e-12)
    # resting sphere: a lightly damped drop from rest at zero overlap settles at that overlap
    K = an.hertz_constant(Rs, Ee)
    xi = 0.5

    def rhs(t, z):
        d = max(z[0], 0.0)
        F = K * d ** 1.5 + 2 * math.sqrt(5 / 6) * xi * math.sqrt(1.5 * K * math.sqrt(d) * m) * z[1]
        return [z[1], 9.81 - max(F, 0.0) / m]
    sol = solve_ivp(rhs, (0, 0.05), [0.0, 0.0], method="LSODA", rtol=1e-10, atol=1e-16)
    assert sol.y[0, -1] == pytest.approx(float(an.equilibrium_overlap(m, Rs, Ee)), rel=1e-5)


def test_sphere_on_incline():
    g = 9.81
    r = an.sphere_on_incline(1.0, 0.01, math.radians(20), mu=0.5)
    assert r["state"] == "rolling"
    assert r["acceleration"] == pytest.approx(5 / 7 * g * math.sin(math.radians(20)))
    # rolling without slip needs mu >= (2/7) tan(angle)
    ang = math.atan(3.5 * 0.2)
    assert an.sphere_on_incline(1.0, 0.01, ang * 0.999, mu=0.2)["state"] == "rolling"
    s = an.sphere_on_incline(1.0, 0.01, ang * 1.001, mu=0.2)
    assert s["state"] == "sliding"
    assert s["acceleration"] == pytest.approx(g * (math.sin(ang * 1.001) - 0.2 * math.cos(ang * 1.001)))
    # rolling resistance holds the sphere for tan(angle) <= mu_r
    assert an.sphere_on_incline(1.0, 0.01, math.atan(0.1), mu=0.5, mu_r=0.11)["state"] == "rest"
    rr = an.sphere_on_incline(1.0, 0.01, math.radians(20), mu=0.5, mu_r=0.1, E_eff=1e8)
    a = g * (math.sin(math.radians(20)) - 0.1 * math.cos(math.radians(20))) / 1.4
    assert rr["acceleration"] == pytest.approx(a)
    assert rr["overlap"] == pytest.approx(float(an.equilibrium_overlap(1.0, 0.01, 1e8, math.radians(20))))
