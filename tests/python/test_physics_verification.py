"""Physics verification of the native engine against closed-form mechanics.

Each test states its tolerance and why.  Run with

    .venv/bin/python -m pytest -q tests/python/test_physics_verification.py --durations=10

1. energy conservation of an elastic, frictionless gas (1000 spheres, 1e5 velocity-Verlet steps);
2. static/dynamic Coulomb friction of a sphere (rotation blocked) on a tilted plane;
3. rolling resistance, model A and model C, below/above the tilt threshold;
4. energy books (balance_error) of a damped frictional pile that settles, and of single impacts;
5. a normal impact with rolling resistance on creates no spin.

Scale of all single-sphere cases: R = 5 mm, rho = 2500 kg/m^3, E = 1e8 Pa, nu = 0.3 (dt = 0.2 x the
Rayleigh time = 2.74e-5 s, static overlap ~1.8 um = 3.7e-4 R).  Tilting is done by rotating
gravity in the x-z plane over a 0.1 s ramp (a tilting table): a sudden tilt would load the tangential
spring like a step and overshoot it by up to 2x, which would make a sphere slip 0.5 deg below the
threshold for reasons that have nothing to do with the friction law.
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
from yadeext.core.geometry_primitives import closed_box_mesh, open_box_mesh  # noqa: E402

G = 9.81
R_BALL = 5e-3
RHO = 2500.0
E_MOD = 1e8
NU = 0.3
K_SPHERE = 0.4  # I / (m R^2), solid sphere


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def _ball_constants():
    m = float(an.sphere_mass(R_BALL, RHO))
    e_star = float(an.effective_modulus(E_MOD, NU, E_MOD, NU))
    g_mod = float(an.shear_modulus(E_MOD, NU))
    g_star = float(an.effective_shear_modulus(g_mod, NU, g_mod, NU))
    return m, e_star, g_star


def _tangential_deflection(theta):
    """Elastic tangential deflection u = F_t / k_t of a sphere resting on the incline:
    F_t = m g sin(theta), k_t = 8 G* sqrt(R delta) (Mindlin), delta the static Hertz overlap."""
    m, e_star, g_star = _ball_constants()
    delta = float(an.equilibrium_overlap(m, R_BALL, e_star, theta, G))
    k_t = float(an.tangential_stiffness(delta, R_BALL, g_star))
    return m * G * math.sin(theta) / k_t, delta


def _incline_run(theta, mu_s, mu_d=None, rolling_model="none", mu_r=0.0, eta_r=0.0, block_rotation=False,
                 hold=0.5, samples=50):
    """One sphere on the plane z = 0, gravity tilted to `theta` over a 0.1 s ramp, then held for `hold` s.
    Returns the positions/velocities along the slope (x) sampled during the hold."""
    m, e_star, _ = _ball_constants()
    s = ye.Scene(gravity=(0.0, 0.0, -G))
    ball = s.add_material("ball", density=RHO, young_modulus=E_MOD, poisson_ratio=NU)
    table = s.add_material("table", density=RHO, young_modulus=E_MOD, poisson_ratio=NU)
    s.set_interaction(ball, table, restitution=0.5, friction_static=mu_s, friction_dynamic=mu_d,
                      rolling_model=rolling_model, rolling_friction=mu_r, rolling_damping=eta_r)
    s.set_interaction(ball, ball, restitution=0.5, friction_static=mu_s)
    d0 = float(an.equilibrium_overlap(m, R_BALL, e_star, 0.0, G))
    ids = s.add_spheres([[0.0, 0.0, R_BALL - d0]], R_BALL, material=ball)
    s.add_plane((0, 0, 0), (0, 0, 1), table)
    if block_rotation:
        s.block_dofs(ids, "XYZ")
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.2)
    s.run(duration=0.02)                      # settle the normal contact on the level plane
    x_pre = float(s.positions[0, 0])
    n_ramp = 50
    for k in range(1, n_ramp + 1):
        a = theta * k / n_ramp
        s.gravity = (G * math.sin(a), 0.0, -G * math.cos(a))
        s.run(duration=0.1 / n_ramp)
    x0, t0 = float(s.positions[0, 0]), s.time
    ts, xs, vs = [], [], []
    for _ in range(samples):
        s.run(duration=hold / samples)
        ts.append(s.time - t0)
        xs.append(float(s.positions[0, 0]) - x0)
        vs.append(float(s.velocities[0, 0]))
    return dict(scene=s, x_pre=x_pre, x0=x0, t=np.array(ts), x=np.array(xs), v=np.array(vs))


def _fit_acceleration(run, t_from=0.2):
    sel = run["t"] > t_from
    return float(np.polyfit(run["t"][sel], run["v"][sel], 1)[0])


def _rolling_acceleration(theta, mu_r, delta, lever_in_resistance):
    """Centre acceleration of a sphere rolling without slip down the incline against a rolling
    torque at its limit, with the engine's lever arms.  The contact point sits at L = R - delta from
    the centre (lever of the friction force, and of the no-slip condition a = alpha L):
        m a = m g sin - F_t,   I alpha = F_t L - M_r,   M_r = mu_r F_n l_r,  F_n = m g cos
    => a = g (sin - mu_r (l_r/L) cos) / (1 + k R^2/L^2).
    Model A uses l_r = L (its lever is centre-to-contact), model C l_r = R* = R (limit mu_r R* F_n).
    For delta -> 0 this is analytic.sphere_on_incline's g (sin - mu_r cos)/(1 + k)."""
    L = R_BALL - delta
    l_r = L if lever_in_resistance == "contact" else R_BALL
    return G * (math.sin(theta) - mu_r * (l_r / L) * math.cos(theta)) / (1.0 + K_SPHERE * R_BALL ** 2 / L ** 2)


# ---------------------------------------------------------------------------
# 1. energy conservation of an elastic, frictionless gas
# ---------------------------------------------------------------------------

def test_elastic_frictionless_gas_conserves_energy():
    # 1000 spheres (R = 1 mm, E = 1e8 Pa) at 5 % solid fraction in a closed box mesh, no gravity,
    # Gaussian velocities (0.1 m/s per component), e = 1 (no damping), mu_s = 0 (no tangential force).
    # 1e5 velocity-Verlet steps of 0.2 x the Rayleigh time (0.55 s, ~20 steps per impact at the rms
    # approach speed, thousands of sphere-sphere and sphere-wall impacts; the final velocities are
    # decorrelated from the initial ones, correlation -0.04).
    # Tolerance 0.1 % (from the issue) on max_t |KE + U_el - E0| / E0, sampled 100 times.  Observed:
    # 9.2e-5 (seed 1; seeds 2, 3: 4.9e-5, 9.9e-5), a 10x margin.  The error is the integrator's at the Hertz
    # contact onset (F ~ delta^1.5 is not smooth at delta = 0): with dt = 0.3 x T_R it grows to 3-7e-4.  Run time 11-18 s on one core, so it stays in the default suite (no 'long' marker).
    n, r, rho = 1000, 1e-3, 2500.0
    rng = np.random.default_rng(1)
    box = (n * 4.0 / 3.0 * math.pi * r ** 3 / 0.05) ** (1.0 / 3.0)
    per_side = int(math.ceil(n ** (1.0 / 3.0)))
    pitch = box / per_side
    g1 = (np.arange(per_side) + 0.5) * pitch
    x = np.array(np.meshgrid(g1, g1, g1, indexing="ij")).reshape(3, -1).T[:n]
    x += rng.uniform(-1.0, 1.0, x.shape) * (0.5 * pitch - 1.01 * r)   # no initial overlaps, none with walls
    v = rng.normal(0.0, 0.1, (n, 3))
    v -= v.mean(axis=0)

    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    gas = s.add_material("gas", density=rho, young_modulus=1e8, poisson_ratio=0.3)
    s.set_interaction(gas, gas, restitution=1.0, friction_static=0.0)
    s.add_spheres(x, r, material=gas, velocities=v)
    s.add_mesh(*closed_box_mesh((0.0, 0.0, 0.0), (box, box, box)), material=gas)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.2)
    s.skin = 0.5 * r                           # fewer neighbour rebuilds; does not change the physics

    masses = s.masses
    e0 = 0.5 * float(np.sum(masses[:, None] * v ** 2))   # no contact at t = 0: U_el = 0
    worst = 0.0
    for _ in range(100):
        s.run(steps=1000)
        en = s.energy()
        worst = max(worst, abs(en["kinetic"] + en["elastic"] - e0) / e0)
    assert s.steps == 100_000
    # the gas really collided: final velocities are decorrelated from the initial ones
    vf = s.velocities
    corr = float(np.sum(vf * v) / math.sqrt(np.sum(vf ** 2) * np.sum(v ** 2)))
    assert corr < 0.5, f"velocity autocorrelation {corr:.3f}: too few collisions for a meaningful test"
    assert worst < 1e-3, f"max relative drift of KE + elastic energy = {worst:.3e} (bound 1e-3)"


# ---------------------------------------------------------------------------
# 2. static and dynamic friction on an incline (rotation blocked)
# ---------------------------------------------------------------------------

MU_S, MU_D = 0.5, 0.4


def test_static_friction_holds_just_below_atan_mu_s():
    # theta = atan(mu_s) - 0.5 deg: the tangential load m g sin is 2.1 % below mu_s m g cos -> must stick.
    # Tolerance: during the 0.5 s hold the load does not change, so the sphere may not move by more than
    # 5 % of its whole elastic tangential deflection u = F_t/k_t (0.68 um here); any slip would be larger.
    # Observed: 1.4e-9 m (0.2 % of u).  Over the ramp the total displacement is elastic: <= 1.5 u
    # (incremental Mindlin spring with a slowly changing overlap, not exactly F_t/k_t; observed 0.98 u).
    theta = math.atan(MU_S) - math.radians(0.5)
    run = _incline_run(theta, MU_S, MU_D, block_rotation=True)
    u_el, _ = _tangential_deflection(theta)
    hold = float(np.abs(run["x"]).max())
    assert hold < 0.05 * u_el, f"slipped {hold:.3e} m during the hold (bound {0.05 * u_el:.3e} m)"
    total = abs(run["x0"] + run["x"][-1] - run["x_pre"])
    assert total < 1.5 * u_el, f"displacement since the tilt {total:.3e} m exceeds 1.5 x elastic {u_el:.3e} m"
    assert not run["scene"].contacts()["sliding"].any()


def test_sliding_starts_just_above_atan_mu_s_with_dynamic_acceleration():
    # theta = atan(mu_s) + 0.5 deg: must slide; once sliding the limit is mu_d < mu_s, so the centre
    # accelerates with a = g (sin - mu_d cos) (= 0.969 m/s^2 here, 0.12 m in the hold).
    # Tolerance 1 % on a (from the issue), fitted to v(t) for t in (0.2, 0.5] s. Observed: ~1e-13
    # (constant forces: the integrator is exact for a uniformly accelerated body).
    theta = math.atan(MU_S) + math.radians(0.5)
    run = _incline_run(theta, MU_S, MU_D, block_rotation=True)
    a_th = G * (math.sin(theta) - MU_D * math.cos(theta))
    a = _fit_acceleration(run)
    assert run["x"][-1] > 0.4 * a_th * 0.5 ** 2, f"did not slide: {run['x'][-1]:.3e} m"
    assert run["scene"].contacts()["sliding"].all()
    assert abs(a / a_th - 1.0) < 0.01, f"a = {a:.6f}, g(sin - mu_d cos) = {a_th:.6f} m/s^2"


# ---------------------------------------------------------------------------
# 3. rolling resistance (rotation free, high sliding friction)
# ---------------------------------------------------------------------------
# A sphere at rest on the incline needs F_t = m g sin (centre) and F_t L <= M_r,max (rotation).
# Model A: M_r,max = mu_r F_n L (L = R - delta, its lever)      -> threshold tan(theta) = mu_r exactly
#          (= analytic.sphere_on_incline's "rest if tan <= mu_r").
# Model C: M_r,max = mu_r R* F_n (R* = R for a plane)           -> tan(theta) = mu_r R/(R - delta),
#          3.7e-4 relative above mu_r: far inside the +-0.5 deg (+-8.8 %) bracket used here.
# mu_s = mu_d = 1 keeps every case in rolling without slip (needed f = m g (k sin + mu_r cos)/(1+k) << mu N).

MU_R = 0.1
MU_ROLL_SLIDE = 1.0


def test_rolling_model_A_rests_below_threshold():
    # theta = atan(mu_r) - 0.5 deg.  A resting sphere has no rolling elasticity in model A, so as in the
    # friction test it may not move by more than 5 % of the tangential spring's elastic deflection during
    # the 0.5 s hold, and its speed must have died out (< 1e-7 m/s, i.e. < u_el per second).
    # Observed: the current engine creeps at a constant 2.5 g sin(theta) dt = 6.1e-5 m/s (3.0e-5 m in the
    # hold = 226 u_el; halves with dt, same with leapfrog).  A private build whose model-A cap also counts
    # the contact's own friction torque of the step rests: 2.2e-10 m (0.16 % of u_el), 4e-19 m/s.
    theta = math.atan(MU_R) - math.radians(0.5)
    run = _incline_run(theta, MU_ROLL_SLIDE, MU_ROLL_SLIDE, rolling_model="A", mu_r=MU_R)
    u_el, _ = _tangential_deflection(theta)
    hold = float(np.abs(run["x"]).max())
    v_end = abs(run["v"][-1])
    assert hold < 0.05 * u_el and v_end < 1e-7, (
        f"model A below threshold: moved {hold:.3e} m in 0.5 s (bound {0.05 * u_el:.3e} m), "
        f"final speed {v_end:.3e} m/s (bound 1e-7); a creep of 2.5 g sin(theta) dt = "
        f"{2.5 * G * math.sin(theta) * run['scene'].dt:.3e} m/s means the anti-overshoot cap ignores the "
        f"friction torque of the same step")


def test_rolling_model_A_rolls_above_threshold():
    # theta = atan(mu_r) + 0.5 deg: rolls with a = g (sin - mu_r cos)/(1 + k R^2/L^2) (0.0614 m/s^2).
    # Tolerance 1 %: the net drive sin - mu_r cos is only 8 % of sin here, so 1 % of a is 0.08 % of the
    # torques -- tight enough to see a wrong lever arm (delta/R ~ 4e-4 changes a by 0.4 % for model C).
    # Observed: 1e-12 against this lever-exact value.
    theta = math.atan(MU_R) + math.radians(0.5)
    run = _incline_run(theta, MU_ROLL_SLIDE, MU_ROLL_SLIDE, rolling_model="A", mu_r=MU_R)
    _, delta = _tangential_deflection(theta)
    a_th = _rolling_acceleration(theta, MU_R, delta, "contact")
    ref = an.sphere_on_incline(_ball_constants()[0], R_BALL, theta, MU_ROLL_SLIDE, mu_r=MU_R)
    assert ref["state"] == "rolling"
    a = _fit_acceleration(run)
    assert abs(a / a_th - 1.0) < 0.01, f"a = {a:.6f}, analytic {a_th:.6f} m/s^2 (rigid: {ref['acceleration']:.6f})"
    # rolling, not sliding: contact-point slip speed << centre speed
    s = run["scene"]
    slip = s.velocities[0, 0] - s.angular_velocities[0, 1] * (R_BALL - delta)
    assert abs(slip) < 1e-4 * abs(s.velocities[0, 0])


def test_rolling_model_C_creeps_a_bounded_distance_below_threshold():
    # theta = atan(mu_r) - 0.5 deg, eta_r = 0.3.  Model C's spring k_r = 2.25 (F_n/delta) mu_r^2 R^2 turns
    # the sphere by phi = M/k_r, M = F_t L: the centre creeps x_C = phi L + u_el
    # ~ tan(theta) delta / (2.25 mu_r^2) + u_el (6.8e-6 m here) and then stops.
    # Tolerances: total creep <= 1.5 x_C (incremental spring built while delta changes slightly during the
    # ramp; observed 0.999 x_C); during the hold it must have stopped: moves < 5 % of x_C
    # (observed 1.9 %, the tail of the damped rolling oscillation) and final speed < 1e-7 m/s (observed 1e-17).
    theta = math.atan(MU_R) - math.radians(0.5)
    run = _incline_run(theta, MU_ROLL_SLIDE, MU_ROLL_SLIDE, rolling_model="C", mu_r=MU_R, eta_r=0.3)
    u_el, delta = _tangential_deflection(theta)
    L = R_BALL - delta
    x_c = math.tan(theta) * delta * L ** 2 / (2.25 * MU_R ** 2 * R_BALL ** 2) + u_el
    total = abs(run["x0"] + run["x"][-1] - run["x_pre"])
    hold = float(np.abs(run["x"]).max())
    assert total < 1.5 * x_c, f"crept {total:.3e} m, elastic estimate {x_c:.3e} m"
    assert hold < 0.05 * x_c, f"still creeping: {hold:.3e} m during the hold"
    assert abs(run["v"][-1]) < 1e-7


def test_rolling_model_C_rolls_above_threshold():
    # theta = atan(mu_r) + 0.5 deg: at its plastic limit model C gives M = mu_r R F_n, so
    # a = g (sin - mu_r (R/L) cos)/(1 + k R^2/L^2) (0.4 % below the rigid-body value, see the helper).
    # Tolerance 1 % as for model A.  Observed: 2e-12 against the lever-exact value (the rigid-body
    # formula of analytic.sphere_on_incline would be off by -0.43 %, still inside 1 %).
    theta = math.atan(MU_R) + math.radians(0.5)
    run = _incline_run(theta, MU_ROLL_SLIDE, MU_ROLL_SLIDE, rolling_model="C", mu_r=MU_R, eta_r=0.3)
    _, delta = _tangential_deflection(theta)
    a_th = _rolling_acceleration(theta, MU_R, delta, "radius")
    a = _fit_acceleration(run)
    assert abs(a / a_th - 1.0) < 0.01, f"a = {a:.6f}, analytic {a_th:.6f} m/s^2"


# ---------------------------------------------------------------------------
# 4. dissipation books of a settling pile
# ---------------------------------------------------------------------------

def _settle_pile(rolling_model):
    n, r = 300, 2e-3
    rng = np.random.default_rng(3)
    nx = 6
    pitch = 2.5 * r
    k = np.arange(n)
    x = np.c_[(k % nx + 0.5) * pitch, (k // nx % nx + 0.5) * pitch, (k // (nx * nx) + 0.5) * pitch + r]
    x[:, :2] += rng.uniform(-0.2, 0.2, (n, 2)) * r
    radii = r * rng.uniform(0.9, 1.1, n)
    s = ye.Scene(gravity=(0.0, 0.0, -G))
    mat = s.add_material("grain", density=2500.0, young_modulus=5e7, poisson_ratio=0.3)
    s.set_interaction(mat, mat, restitution=0.5, friction_static=0.5, friction_dynamic=0.4,
                      rolling_model=rolling_model, rolling_friction=0.0 if rolling_model == "none" else 0.05,
                      rolling_damping=0.3 if rolling_model == "C" else 0.0)
    s.add_spheres(x, radii, material=mat, velocities=rng.normal(0.0, 0.05, (n, 3)))
    w = nx * pitch
    s.add_mesh(*open_box_mesh((0.0, 0.0, 0.0), (w, w, 20 * w)), material=mat)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.2)
    s.skin = 0.3 * r
    s.run(duration=0.3)
    return s.energy()


@pytest.mark.parametrize("rolling_model", ["none", "A", "C"])
def test_settling_pile_energy_books_close(rolling_model):
    # 300 polydisperse spheres (e = 0.5, mu_s = 0.5, mu_d = 0.4, rolling none/A/C) dropped into an open box
    # settle in 0.3 s; the walls do not move and nothing is blocked, so initial KE + PE must equal
    # KE + PE + U_el + damping + friction + rolling dissipation.
    # Tolerance: |balance_error| <= 2 % of the dissipated energy.  Observed (engine built 10:57, with the
    # midpoint friction booking): -0.09 % (none), +0.28 % (A), +0.39 % (C) at dt = 0.2 T_R; -0.6 .. -1.1 % at
    # 0.1 T_R.  The residual is the sum of two known, opposite book-keeping errors (see the single-impact
    # tests below): damping booked with the half-step velocity (+3.5 % of a normal impact's loss at 0.2 T_R,
    # first order in dt) and the tangential spring energy |F_t|^2/(2 S_t(delta)) changing with the overlap
    # without booked work (about -3 % of the friction loss of a sliding impact, not vanishing with dt).
    # 2 % is 5x the observed value at this dt and still catches a wrong booking by far: the former
    # (|F_trial|^2 - |F_cap|^2)/(2 S_t) friction booking gave 13 - 17 % here.
    en = _settle_pile(rolling_model)
    diss = en["damping_dissipated"] + en["friction_dissipated"] + en["rolling_dissipated"]
    assert en["kinetic"] < 1e-3 * diss, "the pile did not settle"
    assert en["wall_work"] == 0.0 and en["constraint_work"] == 0.0
    ratio = en["balance_error"] / diss
    assert abs(ratio) < 0.02, (
        f"balance_error = {en['balance_error']:.3e} J = {ratio:.2%} of the dissipated {diss:.3e} J "
        f"(damping {en['damping_dissipated']:.3e}, friction {en['friction_dissipated']:.3e}, "
        f"rolling {en['rolling_dissipated']:.3e})")


def test_frictionless_impact_books_no_friction_dissipation():
    # Minimal form of the books check: one sphere hits a plane obliquely (v = (1, 0, -0.2) m/s) with
    # mu_s = 0 and e = 1.  No tangential force can act, so friction_dissipated must stay 0 and the balance
    # error is the integrator's ~2e-5 of KE.  (The former (|F_trial|^2 - |F_cap|^2)/(2 S_t) booking
    # recorded 0.41 KE0 of friction loss here, halving with dt; fixed in friction.hpp at 10:56.)
    # Tolerance: friction_dissipated <= 1e-9 x KE0 (round-off), |balance_error| <= 1e-3 x KE0.
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    mat = s.add_material("g", density=2500.0, young_modulus=1e8, poisson_ratio=0.3)
    s.set_interaction(mat, mat, restitution=1.0, friction_static=0.0)
    s.add_spheres([[0.0, 0.0, 1.001e-3]], 1e-3, material=mat, velocities=[[1.0, 0.0, -0.2]])
    s.add_plane((0, 0, 0), (0, 0, 1), mat)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.2)
    ke0 = 0.5 * s.masses[0] * (1.0 + 0.04)
    s.run(duration=2e-3)
    en = s.energy()
    assert abs(s.velocities[0, 2] - 0.2) < 1e-3 and abs(s.velocities[0, 0] - 1.0) < 1e-12  # it bounced, no drag
    assert en["friction_dissipated"] <= 1e-9 * ke0, (
        f"friction_dissipated = {en['friction_dissipated'] / ke0:.3e} KE0 with mu = 0 "
        f"(KE after/before = {en['kinetic'] / ke0:.6f})")
    assert abs(en["balance_error"]) <= 1e-3 * ke0


def _damped_normal_impact_books(safety):
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    mat = s.add_material("g", density=2500.0, young_modulus=5e7, poisson_ratio=0.3)
    s.set_interaction(mat, mat, restitution=0.5, friction_static=0.5)
    r, v0 = 2e-3, 0.3
    s.add_spheres([[0.0, 0.0, 1.0001 * r]], r, material=mat, velocities=[[0.0, 0.0, -v0]])
    s.add_plane((0, 0, 0), (0, 0, 1), mat)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(safety)
    s.run(duration=2e-3)
    en = s.energy()
    loss = 0.5 * s.masses[0] * v0 ** 2 - en["kinetic"]
    assert s.contacts()["i"].size == 0
    return en["damping_dissipated"] / loss - 1.0


def test_damping_books_of_a_normal_impact_converge():
    # Frictionless-in-effect normal impact (e = 0.5, v_t = 0): all the lost kinetic energy is viscous, so
    # damping_dissipated must equal KE_in - KE_out.  The engine books F_damp . v dt with the half-step
    # velocity the force was computed from, a first-order error: observed +3.5 % at dt = 0.2 T_R,
    # +1.6 % at 0.1 T_R (+0.77 % at 0.05 T_R).  Tolerances: <= 5 % at 0.2 T_R, and halving dt must at least
    # shrink the error by 0.6x (first order gives 0.5x; a second-order booking would pass with 0.25x).
    err_02 = _damped_normal_impact_books(0.2)
    err_01 = _damped_normal_impact_books(0.1)
    assert abs(err_02) < 0.05, f"damping booked {err_02:+.2%} off the true loss at dt = 0.2 T_R"
    assert abs(err_01) < 0.6 * abs(err_02) or abs(err_01) < 1e-3, (
        f"damping booking does not converge: {err_02:+.3%} (0.2 T_R) -> {err_01:+.3%} (0.1 T_R)")


# ---------------------------------------------------------------------------
# 5. normal impacts with rolling resistance: no spurious spin
# ---------------------------------------------------------------------------

def _impact_scene(rolling_model, gravity=(0.0, 0.0, 0.0)):
    s = ye.Scene(gravity=gravity)
    mat = s.add_material("g", density=RHO, young_modulus=E_MOD, poisson_ratio=NU)
    s.set_interaction(mat, mat, restitution=0.5, friction_static=0.5, rolling_model=rolling_model,
                      rolling_friction=0.0 if rolling_model == "none" else MU_R,
                      rolling_damping=0.3 if rolling_model == "C" else 0.0, damping_model="exact")
    return s, mat


def _normal_impact_on_tilted_plane(rolling_model):
    # a generic normal direction so that round-off reaches all three components
    n = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    v0 = 0.5
    s, mat = _impact_scene(rolling_model)
    s.add_spheres([(R_BALL * 1.002) * n], R_BALL, material=mat, velocities=[-v0 * n])
    s.add_plane((0, 0, 0), n, mat)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.1)
    spin = 0.0
    for _ in range(400):                  # ~5.5 ms: approach, ~0.5 ms contact, rebound
        s.run(steps=1)
        spin = max(spin, float(np.abs(s.angular_velocities).max()))
    return s, n, v0, spin


@pytest.mark.parametrize("rolling_model", ["A", "C"])
def test_normal_impact_with_rolling_keeps_no_spin(rolling_model):
    # Normal impact of a sphere (v0 = 0.5 m/s) on a tilted plane, e = 0.5 ("exact" damping), mu_s = 0.5,
    # rolling resistance on.  The relative rolling velocity is 0 throughout, so the rolling torque must be 0.
    # Tolerances: spin |w| R <= 1e-9 v0 (round-off only; observed |w| ~ 1e-14 rad/s); tangential velocity
    # <= 1e-9 v0; the outgoing velocity equals the run without rolling resistance to 1e-12 relative
    # (the model must be inert, not just small), and the restitution is within 1.5 % of 0.5
    # (discretisation at ~35 steps per contact; observed 0.57 % here, 0.2 - 0.6 % over dt and impact phase).
    s, n, v0, spin = _normal_impact_on_tilted_plane(rolling_model)
    ref, _, _, spin_ref = _normal_impact_on_tilted_plane("none")
    assert s.contacts()["i"].size == 0, "still in contact: run longer"
    v = s.velocities[0]
    vn = float(v @ n)
    assert spin * R_BALL <= 1e-9 * v0, f"spurious spin {spin:.3e} rad/s"
    assert np.linalg.norm(v - vn * n) <= 1e-9 * v0
    assert np.allclose(v, ref.velocities[0], rtol=1e-12, atol=1e-15)
    assert abs(vn / v0 - 0.5) < 0.015 * 0.5, f"restitution {vn / v0:.5f}"


@pytest.mark.parametrize("rolling_model", ["A", "C"])
def test_bouncing_sphere_and_head_on_pair_keep_no_spin(rolling_model):
    # (a) a sphere dropped from 2 R onto a level floor bounces under gravity until it rests (0.3 s);
    # (b) two spheres collide head-on along a generic direction (no gravity).  Impacts are normal, so the
    # rolling models and friction must not spin anything up.  Tolerance: |w| R <= 1e-9 x the impact speed
    # (round-off only; observed exactly 0 on the floor, 6e-15 rad/s for the pair).
    s, mat = _impact_scene(rolling_model, gravity=(0.0, 0.0, -G))
    s.add_spheres([[0.0, 0.0, 3.0 * R_BALL]], R_BALL, material=mat)
    s.add_plane((0, 0, 0), (0, 0, 1), mat)
    s.integrator = "velocity_verlet"
    s.dt = s.rayleigh_time_step(0.2)
    v_impact = math.sqrt(2.0 * G * 2.0 * R_BALL)
    spin = 0.0
    for _ in range(60):
        s.run(duration=0.005)
        spin = max(spin, float(np.abs(s.angular_velocities).max()))
    assert spin * R_BALL <= 1e-9 * v_impact, f"floor bounces: spurious spin {spin:.3e} rad/s"
    assert abs(s.velocities[0, 2]) < 1e-3 * v_impact, "the sphere did not come to rest"

    d = np.array([3.0, -1.0, 2.0]) / math.sqrt(14.0)
    p, mat2 = _impact_scene(rolling_model)
    v0 = 0.5
    p.add_spheres([-1.001 * R_BALL * d, 1.001 * R_BALL * d], R_BALL, material=mat2,
                  velocities=[0.5 * v0 * d, -0.5 * v0 * d])
    p.integrator = "velocity_verlet"
    p.dt = p.rayleigh_time_step(0.1)
    spin = 0.0
    for _ in range(300):
        p.run(steps=1)
        spin = max(spin, float(np.abs(p.angular_velocities).max()))
    vrel = float((p.velocities[1] - p.velocities[0]) @ d)
    assert vrel > 0.0 and p.contacts()["i"].size == 0, "pair did not separate"
    assert spin * R_BALL <= 1e-9 * v0, f"head-on pair: spurious spin {spin:.3e} rad/s"
