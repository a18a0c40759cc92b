"""Chung & Ooi (2011), Granular Matter 13:643-656: DEM benchmark tests 1-8 run on the engine.

Inputs: ../shared/references.md section 5.  References: the closed forms in
yadeext.analytic (Hertz impact, restitution mappings, rigid-body oblique impact) and, for the
no-slip limit of the tangential law, an independent scipy integration of the same continuous
model (Hertz + incremental Mindlin spring).

Conventions used throughout
---------------------------
* "Rigid plane": the paper's tests 2-6 say *rigid* plane, so the plane is a wall material with
  the sphere's density and Poisson ratio and E_wall = 1e13 Pa (the largest modulus
  Scene.add_material accepts: 143x Al alloy, 26x Al2O3).  The Hertz references use the pair's
  exact E* (effective_modulus of sphere and wall); test 2 is also compared with the ideal rigid
  plane (E_wall = inf) and run with a wall of the sphere's own material.  For tests 3-8 the wall
  stiffness does not matter: the restitution is scale-free, and with equal Poisson ratios
  S_t/S_n = 4G*/E* = 2(1-nu)/(2-nu) whatever the wall's modulus.
* Plane normal +z; the sphere moves along +x; spin about y.  The contact-point slip is
  w = v_x - R w_y, which is what analytic.oblique_impact_rigid calls v_t - R omega0 (t = x,
  positive omega = forward rolling).  Two-sphere tests use the x axis as the line of centres
  and z as the tangential direction (slip of sphere 0: v_z - R w_y, again t = z, omega about y).
* One time step resolves 1/N of the analytic (damped) Hertz contact duration, N = 1000 unless
  stated: the runs are a few thousand steps each, and the whole file takes a few seconds.

Findings (see the test docstrings; numbers are in the report of the task that added this file)
* leapfrog and velocity_verlet give the same rebounds (to 1e-13): the Verlet variant also feeds the
  half-step velocity v(t+dt/2) into the damping force, so the restitution error is first order
  in dt for both (e = 0.1, EDEM form: -3.9 % at 100 steps per contact, -0.37 % at 1000).
* test_coulomb_bound_with_tangential_damping: before commit 1ef3768 the viscous tangential force
  was added on top of a spring force below mu F_n without a cap (as YADE's Mindlin law does), so
  |F_t| exceeded mu F_n early in a sliding impact: +19 % friction impulse at e = 0.5, converged
  in dt.  The total (spring + damping) is now capped at mu_s F_n; the test guards that.
"""

import functools
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import yadeext as ye
from yadeext import analytic as an

E_RIGID = 1.0e13  # Pa, "rigid" wall: the API's upper bound for young_modulus

# name: (E [Pa], nu, rho [kg/m^3]) -- references.md section 5
MAT = {
    "glass": (48e9, 0.20, 2800.0),
    "limestone": (20e9, 0.25, 2500.0),
    "al_alloy": (70e9, 0.33, 2700.0),
    "mg_alloy": (40e9, 0.35, 1800.0),
    "al2o3": (380e9, 0.23, 4000.0),
    "cast_iron": (100e9, 0.25, 7000.0),
    "steel": (208e9, 0.30, 7850.0),
    "polyethylene": (1e9, 0.40, 1400.0),
    "copper": (120e9, 0.35, 8900.0),
    "nylon": (2.5e9, 0.40, 1000.0),
}

N_STEPS = 1000  # time steps per contact duration


# ---------------------------------------------------------------------------------------------
# Scene helpers
# ---------------------------------------------------------------------------------------------

def _materials(scene, mat, wall, e, mu, damping, tangential_damping):
    """Sphere material 's' and wall material 'w' (rigid: E_RIGID; same: sphere's material)."""
    E, nu, rho = MAT[mat]
    s = scene.add_material("s", rho, E, nu)
    w = scene.add_material("w", rho, E_RIGID if wall == "rigid" else E, nu)
    for a, b in ((s, s), (s, w), (w, w)):
        scene.set_interaction(a, b, restitution=e, friction_static=mu, damping_model=damping,
                              tangential_damping=tangential_damping)
    return s, w


def _contact_duration(m_eff, R_eff, E_eff, v0, e, damping):
    """Analytic duration of the (damped) normal impact, used to choose dt."""
    if e >= 1.0:
        return float(an.hertz_impact(m_eff, R_eff, E_eff, v0)["contact_duration"])
    return float(an.damped_hertz_impact(m_eff, R_eff, E_eff, v0, e=e,
                                        clipped=(damping != "edem"))["contact_duration"])


def _run_through_contact(scene, n, record=None):
    """Run until the contact has ended (at most ~20 contact durations); `record(scene)` each step."""
    if record is None:
        scene.run(steps=int(1.1 * n))
        for _ in range(200):
            if len(scene.contacts()["overlap"]) == 0:
                break
            scene.run(steps=max(n // 10, 1))
        else:
            raise AssertionError("contact did not end within 20 contact durations")
        scene.run(steps=2)
        return
    started = False
    for _ in range(20 * n):
        scene.run(steps=1)
        record(scene)
        active = len(scene.contacts()["overlap"]) > 0
        started |= active
        if started and not active:
            scene.run(steps=1)
            record(scene)
            return
    raise AssertionError("contact did not end within 20 contact durations")


@functools.lru_cache(maxsize=None)
def sphere_plane(mat, R, v, omega=(0.0, 0.0, 0.0), e=1.0, mu=0.0, damping="exact",
                 tangential_damping=True, integrator="leapfrog", wall="rigid", n=N_STEPS):
    """Sphere hitting the plane z = 0 with velocity v (v[2] < 0). Returns the final state."""
    scene = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s, w = _materials(scene, mat, wall, e, mu, damping, tangential_damping)
    scene.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), w)
    E_eff = scene.effective_moduli(s, w)[0]
    vn = -v[2]
    scene.dt = _contact_duration(an.sphere_mass(R, MAT[mat][2]), R, E_eff, vn, e, damping) / n
    scene.integrator = integrator
    scene.add_spheres([[0.0, 0.0, R + 0.5 * vn * scene.dt]], [R], s, velocities=[list(v)],
                      angular_velocities=[list(omega)])
    _run_through_contact(scene, n)
    return scene.velocities[0].copy(), scene.angular_velocities[0].copy()


@functools.lru_cache(maxsize=None)
def sphere_pair(mat, R1, R2, v1, v2, w1, w2, e=1.0, mu=0.0, tangential_damping=True,
                fix_second=False, n=N_STEPS):
    """Sphere 0 at x < 0, sphere 1 at x > 0, approaching along x. Returns final v, w (2, 3)."""
    scene = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s, _ = _materials(scene, mat, "same", e, mu, "exact", tangential_damping)
    rho = MAT[mat][2]
    m1, m2 = an.sphere_mass(R1, rho), an.sphere_mass(R2, rho)
    m_eff = m1 if fix_second else m1 * m2 / (m1 + m2)
    vrel = v1[0] - v2[0]
    E_eff = scene.effective_moduli(s, s)[0]
    scene.dt = _contact_duration(m_eff, R1 * R2 / (R1 + R2), E_eff, vrel, e, "exact") / n
    gap = 0.5 * vrel * scene.dt
    scene.add_spheres([[-R1 - 0.5 * gap, 0.0, 0.0], [R2 + 0.5 * gap, 0.0, 0.0]], [R1, R2], s,
                      velocities=[list(v1), list(v2)], angular_velocities=[list(w1), list(w2)])
    if fix_second:
        scene.block_dofs([1], "xyzXYZ")
    _run_through_contact(scene, n)
    return scene.velocities.copy(), scene.angular_velocities.copy()


def _trace_impact(scene, gap_of, n):
    """Step one at a time through the contact; returns t, signed overlap, normal force arrays."""
    t, gap, fn = [], [], []

    def rec(sc):
        c = sc.contacts()
        t.append(sc.time)
        gap.append(gap_of(sc.positions))
        fn.append(float(c["normal_force"][0]) if len(c["overlap"]) else 0.0)

    rec(scene)
    _run_through_contact(scene, n, record=rec)
    return np.array(t), np.array(gap), np.array(fn)


def _duration_from_overlap(t, d):
    """Contact duration from the signed overlap history, zero crossings linearly interpolated."""
    idx = np.flatnonzero(d > 0.0)
    i0, i1 = idx[0], idx[-1]
    t_in = t[i0 - 1] + (t[i0] - t[i0 - 1]) * (-d[i0 - 1]) / (d[i0] - d[i0 - 1])
    t_out = t[i1] + (t[i1 + 1] - t[i1]) * d[i1] / (d[i1] - d[i1 + 1])
    return t_out - t_in


def _rel(a, b):
    return abs(a / b - 1.0)


# ---------------------------------------------------------------------------------------------
# Test 1: elastic normal impact of two identical spheres
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
@pytest.mark.parametrize("mat", ["glass", "limestone"])
def test1_two_identical_spheres_elastic(mat, integrator):
    """R = 10 mm at +-10 m/s, e = 1: peak force, max overlap, duration against Hertz.

    Tolerance 1 % (the issue's requirement).  Measured ~1e-6: at 1000 steps per contact the
    peak is sampled within (pi/1000)^2/2 ~ 5e-6 and the duration is interpolated between steps.
    The rebound speed must equal the incident one within 1e-6 (elastic, no damping).
    """
    E, nu, rho = MAT[mat]
    R, v = 0.010, 10.0
    scene = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s, _ = _materials(scene, mat, "same", 1.0, 0.0, "edem", True)
    m = an.sphere_mass(R, rho)
    E_eff = float(an.effective_modulus(E, nu, E, nu))
    assert _rel(scene.effective_moduli(s, s)[0], E_eff) < 1e-12
    ref = an.hertz_impact(m / 2, R / 2, E_eff, 2 * v)
    scene.dt = ref["contact_duration"] / N_STEPS
    scene.integrator = integrator
    g = 0.5 * 2 * v * scene.dt
    scene.add_spheres([[-R - g / 2, 0, 0], [R + g / 2, 0, 0]], [R, R], s,
                      velocities=[[v, 0, 0], [-v, 0, 0]])
    t, d, fn = _trace_impact(scene, lambda x: 2 * R - np.linalg.norm(x[1] - x[0]), N_STEPS)
    assert _rel(fn.max(), ref["peak_force"]) < 0.01
    assert _rel(d.max(), ref["max_overlap"]) < 0.01
    assert _rel(_duration_from_overlap(t, d), ref["contact_duration"]) < 0.01
    vel = scene.velocities
    assert abs(vel[0, 0] / -v - 1.0) < 1e-6 and abs(vel[1, 0] / v - 1.0) < 1e-6


# ---------------------------------------------------------------------------------------------
# Test 2: elastic normal impact of a sphere with a rigid plane
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("wall", ["rigid", "same"])
@pytest.mark.parametrize("mat", ["al_alloy", "mg_alloy"])
def test2_sphere_rigid_plane_elastic(mat, wall):
    """R = 0.1 m at 0.2 m/s, e = 1.  wall = 'rigid' is the paper's set-up (E_wall = 1e13 Pa);
    'same' is a wall of the sphere's own material (E* halves).

    Tolerances: 1 % against Hertz with the pair's E* (the issue's requirement; measured ~1e-6,
    see test 1).  For 'rigid', also 1 % against the ideal rigid plane E* = E/(1-nu^2), which
    differs from the 1e13 Pa wall by E/E_wall in E*, i.e. 0.4 E/E_wall = 0.28 % (Al) and 0.16 %
    (Mg) in force, overlap and duration (all scale as E*^(+-2/5)).
    """
    E, nu, rho = MAT[mat]
    R, v = 0.10, 0.2
    scene = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s, w = _materials(scene, mat, wall, 1.0, 0.0, "edem", True)
    scene.add_plane((0, 0, 0), (0, 0, 1), w)
    E_eff = float(an.effective_modulus(E, nu, E_RIGID if wall == "rigid" else E, nu))
    assert _rel(scene.effective_moduli(s, w)[0], E_eff) < 1e-12
    m = an.sphere_mass(R, rho)
    ref = an.hertz_impact(m, R, E_eff, v)
    scene.dt = ref["contact_duration"] / N_STEPS
    scene.add_spheres([[0, 0, R + 0.5 * v * scene.dt]], [R], s, velocities=[[0, 0, -v]])
    t, d, fn = _trace_impact(scene, lambda x: R - x[0, 2], N_STEPS)
    measured = dict(peak_force=fn.max(), max_overlap=d.max(), contact_duration=_duration_from_overlap(t, d))
    refs = [ref]
    if wall == "rigid":
        refs.append(an.hertz_impact(m, R, float(an.effective_modulus(E, nu)), v))
    for r in refs:
        for key, val in measured.items():
            assert _rel(val, r[key]) < 0.01, (key, val, r[key])
    assert abs(scene.velocities[0, 2] / v - 1.0) < 1e-6


# ---------------------------------------------------------------------------------------------
# Test 3: normal impact with different coefficients of restitution
# ---------------------------------------------------------------------------------------------

E_LIST = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95]


@pytest.mark.parametrize("e", E_LIST)
@pytest.mark.parametrize("integrator", ["leapfrog", "velocity_verlet"])
@pytest.mark.parametrize("damping", ["edem", "exact"])
@pytest.mark.parametrize("mat", ["al2o3", "cast_iron"])
def test3_restitution(mat, damping, integrator, e):
    """R = 2.5 mm at 3.9 m/s on the rigid plane, frictionless.  Rebound/incident = e within 1 %.

    'edem' (force may turn tensile) and 'exact' (clipped, closed-form factor) both rebound with
    exactly e in continuous time.  Tolerance 1 % (the issue's); the discrete error is first
    order in dt (damping sees the half-step velocity; both integrators do this and give the
    same numbers): at N = 1000 steps per contact it is at most -0.37 % (edem, e = 0.1).
    """
    vel, _ = sphere_plane(mat, 0.0025, (0.0, 0.0, -3.9), e=e, damping=damping, integrator=integrator)
    assert abs(vel[2] / 3.9 / e - 1.0) < 0.01


@pytest.mark.parametrize("e", E_LIST)
def test3_restitution_yade_polynomial(e):
    """The 'yade' model (Thornton 2013 polynomial, clipped) against its known actual restitution
    analytic.actual_restitution_yade (not against e: the polynomial is off by <= 0.2 % here).
    Tolerance 1 %, same discretisation budget as above (measured <= 0.2 %)."""
    vel, _ = sphere_plane("al2o3", 0.0025, (0.0, 0.0, -3.9), e=e, damping="yade")
    assert abs(vel[2] / 3.9 / float(an.actual_restitution_yade(e)) - 1.0) < 0.01


def test3_restitution_converges_with_dt():
    """The restitution error shrinks with dt: at least 5x from 100 to 1000 steps per contact
    (first order gives 10x), and it is within 1 % at 1000.  Worst case e = 0.1, EDEM form."""
    err = {n: abs(sphere_plane("al2o3", 0.0025, (0.0, 0.0, -3.9), e=0.1, damping="edem", n=n)[0][2]
                  / 3.9 / 0.1 - 1.0) for n in (100, 1000)}
    assert err[1000] < err[100] / 5 and err[1000] < 0.01


# ---------------------------------------------------------------------------------------------
# Test 4: oblique impact, constant speed 3.9 m/s, incident angle 5-85 deg (Kharaz et al. 2001)
# ---------------------------------------------------------------------------------------------

T4_MU, T4_E, T4_R, T4_V = 0.092, 0.98, 0.0025, 3.9
T4_ANGLES = list(range(5, 90, 5))


def _t4_sweep(mat, damping):
    rows = []
    for th in T4_ANGLES:
        t = math.radians(th)
        vt, vn = T4_V * math.sin(t), T4_V * math.cos(t)
        vel, om = sphere_plane(mat, T4_R, (vt, 0.0, -vn), e=T4_E, mu=T4_MU, damping=damping)
        ref = an.oblique_impact_rigid(vn, vt, T4_MU, T4_E, T4_R)
        rows.append(dict(theta=th, vt=vt, vn=vn, en=vel[2] / vn, et=vel[0] / vt, omega=om[1],
                         rebound=math.degrees(math.atan((vel[0] - T4_R * om[1]) / vel[2])), ref=ref))
    return rows


def _max_overlap_ratio(mat, R, vn, wall_E=E_RIGID):
    E, nu, rho = MAT[mat]
    return float(an.hertz_impact(an.sphere_mass(R, rho), R, float(an.effective_modulus(E, nu, wall_E, nu)),
                                 vn)["max_overlap"]) / R


@pytest.mark.parametrize("damping", ["exact", "edem"])
@pytest.mark.parametrize("mat", ["al2o3", "al_alloy"])
def test4_oblique_gross_sliding_vs_rigid_body(mat, damping):
    """Gross sliding, tan(theta) >= 3.5 mu (1+e) (theta >= 32.5 deg): e_t = 1 - mu(1+e)/tan(theta)
    and w' = 5 mu (1+e) v_n / (2R).  In this regime F_t = mu F_n throughout, so the theory holds
    for the model except for the torque arm R - delta (the contact point is at the plane).

    Tolerances:
    * tangential impulse (1 - e_t) within 0.5 % of mu (1+e) v_n (measured <= 0.013 %: the spring
      needs a moment to reach mu F_n, plus O(dt));
    * w' in [w_rigid (1 - delta_max/R) - 0.2 %, w_rigid + 0.2 %]: the lever R - delta lies in
      [R - delta_max, R] (delta_max/R = 0.3 % Al2O3, 0.6 % Al alloy; measured -0.04..-0.36 %);
    * e_n within 1 % of 0.98 (test 3's budget).
    """
    for r in _t4_sweep(mat, damping):
        assert abs(r["en"] / T4_E - 1.0) < 0.01
        if r["theta"] < 35:
            continue
        ref = r["ref"]
        assert ref["sliding"]
        assert abs((1.0 - r["et"]) / (1.0 - ref["e_t"]) - 1.0) < 0.005, r
        lo = ref["omega_out"] * (1.0 - _max_overlap_ratio(mat, T4_R, r["vn"])) * (1 - 0.002)
        assert lo <= r["omega"] <= ref["omega_out"] * (1 + 0.002), r


@pytest.mark.parametrize("mat", ["al2o3", "al_alloy"])
def test4_oblique_sticking_regime_trend(mat):
    """Below the sliding threshold the Mindlin spring departs from rigid-body theory (which has
    e_t = 5/7 and no rebound reversal); the published trend (Kharaz et al. 2001 experiment,
    Chung & Ooi Fig. for test 4; Maw et al. 1976) is asserted loosely:
    * e_t has a minimum well below 5/7 (0.5..0.69) at 10..30 deg, and e_t(5 deg) > 5/7;
    * the contact-point rebound angle turns negative (reversal) somewhere in 10..30 deg,
      by at most 15 deg (experiment: a few degrees);
    * w' peaks near the sliding threshold (25..35 deg), above the rigid-body value there;
    * in gross sliding e_t increases and w' decreases monotonically with theta.
    """
    rows = _t4_sweep(mat, "exact")
    th = np.array([r["theta"] for r in rows])
    et = np.array([r["et"] for r in rows])
    om = np.array([r["omega"] for r in rows])
    reb = np.array([r["rebound"] for r in rows])
    stick = (th >= 10) & (th <= 30)
    assert 0.5 < et[stick].min() < 0.69
    assert et[th == 5][0] > 5.0 / 7.0
    assert -15.0 < reb[stick].min() < 0.0
    k = int(np.argmax(om))
    assert 25 <= th[k] <= 35
    assert om[k] > rows[k]["ref"]["omega_out"]
    slide = th >= 35
    assert np.all(np.diff(et[slide]) > 0) and np.all(np.diff(om[slide]) < 0)


def test4_wall_material_does_not_matter():
    """Equal Poisson ratios make S_t/S_n and the restitution independent of the wall modulus, so
    a wall of the sphere's own material gives the same e_t and w' R/v_t (checked at 20 deg in
    the sticking and 50 deg in the sliding regime).  Tolerance 1e-3 absolute: only the lever
    R - delta changes (delta_max/R grows by 2^(2/5), +0.1 % at most)."""
    for th in (20, 50):
        t = math.radians(th)
        v = (T4_V * math.sin(t), 0.0, -T4_V * math.cos(t))
        a = sphere_plane("al2o3", T4_R, v, e=T4_E, mu=T4_MU, wall="rigid")
        b = sphere_plane("al2o3", T4_R, v, e=T4_E, mu=T4_MU, wall="same")
        assert abs(a[0][0] - b[0][0]) / v[0] < 1e-3
        assert abs(a[1][1] - b[1][1]) * T4_R / v[0] < 1e-3


# ---------------------------------------------------------------------------------------------
# Test 5: oblique impact, constant v_n = 5 m/s, v_t = 0.1..70 m/s, mu = 0.3, e = 1
# ---------------------------------------------------------------------------------------------

T5_MU, T5_VN = 0.3, 5.0
# R is not given; the normalised outputs are scale-free (delta/R does not depend on R).
T5_R = 0.01
T5_VT = [0.1, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 12.0, 15.0, 20.0, 30.0, 50.0, 70.0]


def _t5_sweep(mat):
    rows = []
    for vt in T5_VT:
        vel, om = sphere_plane(mat, T5_R, (vt, 0.0, -T5_VN), e=1.0, mu=T5_MU)
        rows.append(dict(psi=vt / (T5_MU * T5_VN),                               # incident, normalised
                         recoil=(vel[0] - T5_R * om[1]) / (T5_MU * vel[2]),      # contact-point recoil
                         spin=T5_R * om[1] / (T5_MU * T5_VN),                    # R w'/(mu v_n)
                         impulse=(vt - vel[0]) / (T5_MU * (T5_VN + vel[2])),     # J_t / (mu J_n)
                         en=vel[2] / T5_VN))
    return rows


@pytest.mark.parametrize("mat", ["steel", "polyethylene"])
def test5_oblique_constant_vn(mat):
    """Normalised incident psi = v_t/(mu v_n) from 0.067 to 47; sliding throughout for
    psi >= 3.5 (1+e) = 7 (rigid-body theory), where psi' = psi - 7, R w'/(mu v_n) = 5 and the
    tangential/normal impulse ratio saturates at mu.

    Tolerances (sliding regime psi >= 8):
    * J_t/(mu J_n) = 1 within 1e-3 (measured < 1e-4; e = 1 has no damping, and F_t = mu F_n);
    * R w'/(mu v_n) in [5 (1 - delta_max/R) - 1e-3, 5 + 1e-3] (lever R - delta; delta_max/R =
      0.64 % steel, 2.7 % polyethylene; measured 4.973 and 4.891);
    * psi' - (psi - 7) in [-1e-3, 5 delta_max/R + 1e-3]: the recoil is computed with R, so it
      carries the spin deficit (measured +0.027 steel, +0.109 polyethylene);
    * e_n = 1 within 1e-6 (elastic).
    Trend (Maw et al. 1976; Chung & Ooi test 5; Thornton et al. 2011) for psi < 7: the impulse
    ratio stays below 1; the normalised spin rises monotonically to its saturation value; the
    recoil turns negative with a minimum between -3 and -0.5 at psi in (2, 7).
    """
    rows = _t5_sweep(mat)
    dr = _max_overlap_ratio(mat, T5_R, T5_VN)
    psi = np.array([r["psi"] for r in rows])
    spin = np.array([r["spin"] for r in rows])
    rec = np.array([r["recoil"] for r in rows])
    imp = np.array([r["impulse"] for r in rows])
    assert np.all(np.abs(np.array([r["en"] for r in rows]) - 1.0) < 1e-6)
    slide = psi >= 8.0
    assert np.all(np.abs(imp[slide] - 1.0) < 1e-3)
    assert np.all((spin[slide] >= 5.0 * (1.0 - dr) - 1e-3) & (spin[slide] <= 5.0 + 1e-3))
    shift = rec[slide] - (psi[slide] - 7.0)
    assert np.all((shift >= -1e-3) & (shift <= 5.0 * dr + 1e-3))
    assert np.all(imp[psi < 6.0] < 1.0)
    assert np.all(np.diff(spin) >= -1e-9)
    assert np.ptp(spin[psi >= 7.5]) < 1e-3
    k = int(np.argmin(rec))
    assert 2.0 < psi[k] < 7.0 and -3.0 < rec[k] < -0.5


@pytest.mark.parametrize("mat", ["steel", "polyethylene"])
def test5_force_ratio_saturates_at_mu(mat):
    """At v_t = 70 m/s the contact slides at every step of the impact: |F_t|/F_n = mu exactly
    (tolerance 1e-9 relative: the cap is applied algebraically; e = 1, so no damping force)."""
    E, nu, rho = MAT[mat]
    scene = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s, w = _materials(scene, mat, "rigid", 1.0, T5_MU, "exact", True)
    scene.add_plane((0, 0, 0), (0, 0, 1), w)
    ref = an.hertz_impact(an.sphere_mass(T5_R, rho), T5_R, scene.effective_moduli(s, w)[0], T5_VN)
    scene.dt = ref["contact_duration"] / N_STEPS
    scene.add_spheres([[0, 0, T5_R + 0.5 * T5_VN * scene.dt]], [T5_R], s, velocities=[[70.0, 0, -T5_VN]])
    ratios, sliding = [], []

    def rec(sc):
        c = sc.contacts()
        if len(c["overlap"]) and c["normal_force"][0] > 0:
            f = c["force"][0]
            n = c["normal"][0]
            ratios.append(np.linalg.norm(f - np.dot(f, n) * n) / c["normal_force"][0])
            sliding.append(bool(c["sliding"][0]))

    _run_through_contact(scene, N_STEPS, record=rec)
    assert len(ratios) > 0.9 * N_STEPS
    assert all(sliding)
    assert np.max(np.abs(np.array(ratios) / T5_MU - 1.0)) < 1e-9


def _no_slip_reference(mat, R, vn, wall_E=E_RIGID):
    """mu -> inf limit of the model, integrated independently (DOP853): Hertz normal force,
    incremental Mindlin spring dF_t/dt = -8 G* sqrt(R delta) w, lever R - delta, I = 0.4 m R^2.
    Linear in v_t, so it returns the ratios e_t = v_t'/v_t and R w'/v_t."""
    E, nu, rho = MAT[mat]
    m = float(an.sphere_mass(R, rho))
    inertia = 0.4 * m * R * R
    E_eff = float(an.effective_modulus(E, nu, wall_E, nu))
    G_eff = float(an.effective_shear_modulus(an.shear_modulus(E, nu), nu, an.shear_modulus(wall_E, nu), nu))
    K = 4.0 / 3.0 * E_eff * math.sqrt(R)
    t_c = float(an.hertz_impact(m, R, E_eff, vn)["contact_duration"])
    vt0 = 1e-3 * vn

    def rhs(_, z):
        d, dd, ft, vt, om = z
        d = max(d, 0.0)
        lever = R - d
        return [dd, -K * d ** 1.5 / m, -8.0 * G_eff * math.sqrt(R * d) * (vt - lever * om), ft / m,
                -lever * ft / inertia]

    def end(t, z):
        return z[0] if t > 0.1 * t_c else 1.0
    end.terminal, end.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 2.0 * t_c), [0.0, vn, 0.0, vt0, 0.0], method="DOP853", rtol=1e-11,
                    atol=1e-20, events=end)
    assert sol.status == 1
    _, _, _, vt, om = sol.y[:, -1]
    return vt / vt0, R * om / vt0


@pytest.mark.parametrize("mat", ["steel", "polyethylene"])
def test5_no_slip_limit_against_ode(mat):
    """Analytic limit of test 5 for small v_t: with friction that never binds (mu = 100, the
    API's maximum) the impact is linear in v_t and must match an independent integration of
    the continuous model.  Tolerance 2e-3 of v_t (absolute on e_t and R w'/v_t): the residual
    tangential force must still slide off as F_n -> 0 in the last ~1e-3 of the contact, plus
    O(dt) at N = 2000 (measured differences <= 9e-4).  In this limit e_t = 0.984 (steel) and
    0.924 (polyethylene), far from the rigid-body 5/7: the tangential spring oscillates faster
    than the normal one and gives most of the tangential impulse back."""
    et_ref, spin_ref = _no_slip_reference(mat, T5_R, T5_VN)
    for vt in (0.05, 0.2):
        vel, om = sphere_plane(mat, T5_R, (vt, 0.0, -T5_VN), e=1.0, mu=100.0, n=2000)
        assert abs(vel[0] / vt - et_ref) < 2e-3
        assert abs(T5_R * om[1] / vt - spin_ref) < 2e-3


# ---------------------------------------------------------------------------------------------
# Test 6: sphere-plane, v_n = 0.2 m/s, no tangential velocity, initial spin 0.175..21 rad/s
# ---------------------------------------------------------------------------------------------

# R, e and mu are not in references.md for test 6; taken as in tests 7-8 (R = 0.1 m, e = 0.5,
# mu = 0.4), as do the Kratos and YADE implementations of this benchmark.
T6_R, T6_VN, T6_MU, T6_E = 0.1, 0.2, 0.4, 0.5
T6_OMEGA = [0.175, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 21.0]


def _t6(mat, tangential_damping):
    out = []
    for w in T6_OMEGA:
        vel, om = sphere_plane(mat, T6_R, (0.0, 0.0, -T6_VN), omega=(0.0, w, 0.0), e=T6_E, mu=T6_MU,
                               tangential_damping=tangential_damping)
        w0 = -T6_R * w
        ref = an.oblique_impact_rigid(T6_VN, 0.0, T6_MU, T6_E, T6_R, omega0=w)
        out.append(dict(omega0=w, chi=3.5 * T6_MU * (1 + T6_E) * T6_VN / abs(w0),
                        beta=-(vel[0] - T6_R * om[1]) / w0, vt=vel[0], omega=om[1], en=vel[2] / T6_VN,
                        ref=ref, ref_beta=-ref["slip_out"] / w0))
    return out


def _check_spin_sliding(rows, dr):
    """Gross sliding (chi <= 0.7): v_t' = mu (1+e) v_n, w' = w0 - 2.5 mu (1+e) v_n/R,
    beta = chi - 1 (rigid-body theory).  Tolerances, per point:
    * friction impulse J_t / J_t,rigid in [1 - 0.03 chi, 1 + 1e-3].  Coulomb caps it from above
      (1e-3: O(dt)).  From below, the spring needs time to build up to mu F_n, and with e = 0.5
      the damped normal force (~ delta^(1/4) at first) leads it; the lost impulse scales with
      the time to saturate, i.e. with 1/|w0| ~ chi (measured 2.0..2.4 % x chi without tangential
      damping, <= 1e-4 with it: the capped viscous term puts the force on the cap at once);
    * spin change: the same bracket times the lever factor [1 - delta_max/R, 1];
    * beta: the impulse deficit shifts beta by deficit x chi, so |beta - (chi - 1)| <=
      0.03 chi^2 + delta_max/R + 1e-3.
    """
    for r in rows:
        if r["chi"] > 0.7:
            continue
        ref, chi = r["ref"], r["chi"]
        assert ref["sliding"]
        ratio = r["vt"] / ref["v_t_out"]
        assert 1.0 - 0.03 * chi <= ratio <= 1.0 + 1e-3, r
        spin_ratio = (r["omega"] - r["omega0"]) / (ref["omega_out"] - r["omega0"])
        assert (1.0 - 0.03 * chi) * (1.0 - dr) <= spin_ratio <= 1.0 + 1e-3, r
        assert abs(r["beta"] - r["ref_beta"]) <= 0.03 * chi ** 2 + dr + 1e-3, r


@pytest.mark.parametrize("tangential_damping", [True, False])
@pytest.mark.parametrize("mat", ["al_alloy", "nylon"])
def test6_spinning_sphere_on_plane(mat, tangential_damping):
    """Gross-sliding regime against rigid-body theory (see _check_spin_sliding), with the default
    tangential damping and without it (pure Coulomb spring, the closest to the rigid-body model).
    Trends: in gross sliding the rebound spin grows with the initial spin (slope 1), and it is
    always below it (friction brakes the spin; the elastic recoil can reverse it); v_t' never
    exceeds the Coulomb value mu (1+e) v_n (+1e-3) and approaches it (within 3 %) once sliding;
    beta is monotone (-1 -> 0) in gross sliding and stays in [-0.1, 0.6] for chi >= 1.4 (rigid
    body: 0; the Mindlin spring reverses the contact point, beta > 0, Maw et al. 1976; the
    tangential damping shrinks the reversal); e_n = 0.5 within 1 %.
    """
    rows = _t6(mat, tangential_damping)
    _check_spin_sliding(rows, _max_overlap_ratio(mat, T6_R, T6_VN))
    om = np.array([r["omega"] for r in rows])
    vt = np.array([r["vt"] for r in rows])
    chi = np.array([r["chi"] for r in rows])
    beta = np.array([r["beta"] for r in rows])
    assert np.all(np.abs(np.array([r["en"] for r in rows]) / T6_E - 1.0) < 0.01)
    assert np.all(np.diff(om[chi <= 0.7]) > 0) and np.all(om < np.array(T6_OMEGA))
    vsat = T6_MU * (1 + T6_E) * T6_VN
    assert np.all(vt < vsat * 1.001) and np.all(np.abs(vt[chi <= 0.7] / vsat - 1.0) < 0.03)
    assert np.all(np.diff(beta[chi <= 0.7]) < 0)  # chi decreases along the list
    assert np.all((beta[chi >= 1.4] > -0.1) & (beta[chi >= 1.4] < 0.6))
    assert beta.max() > 0.0


@pytest.mark.parametrize("n", [250, 1000, 4000])
def test_coulomb_bound_with_tangential_damping(n):
    """Regression (fixed in 1ef3768): Al alloy sphere, R = 0.1 m, v_n = 0.2 m/s, spin 21 rad/s
    (test 6 at chi = 0.2: gross sliding), e = 0.5, mu = 0.4, default tangential damping, clipped
    ('exact') normal force.  Coulomb: tangential impulse <= mu x normal impulse.  Tolerance
    1e-3 either way: with spring + damping capped at mu F_n the force sits on the cap from the
    first contact step (measured 1.0000 at every n).  Before the fix: 1.192 / 1.189 / 1.195 at
    250 / 1000 / 4000 steps per contact -- a model effect, not dt.
    (The 'edem' form gives 1.034 here, by design: its normal force turns tensile before
    separation, and friction uses F_n+ while the normal impulse integrates F_n.)"""
    vel, _ = sphere_plane("al_alloy", T6_R, (0.0, 0.0, -T6_VN), omega=(0.0, 21.0, 0.0), e=T6_E,
                          mu=T6_MU, tangential_damping=True, n=n)
    assert abs(abs(vel[0]) / (T6_MU * (T6_VN + vel[2])) - 1.0) < 1e-3


# ---------------------------------------------------------------------------------------------
# Test 7: two identical spheres, +-v_n = 0.2 m/s, +-omega = 0.175..22 rad/s
# ---------------------------------------------------------------------------------------------

T7_R, T7_V, T7_MU, T7_E = 0.1, 0.2, 0.4, 0.5
T7_OMEGA = [0.175, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 8.0, 12.0, 16.0, 22.0]


@pytest.mark.parametrize("mat", ["al_alloy", "copper"])
def test7_two_spheres_counter_rotating(mat):
    """The paper's set-up: sphere 0 spins +omega, sphere 1 -omega (about the same axis), so their
    contact points move together: no slip, no tangential force.  Expected: omega' = omega and
    v_t' = 0 exactly (tolerance 1e-9 relative / 1e-9 of v_n: nothing but round-off can act),
    mirror symmetry of the two spheres, and e_n = 0.5 within 1 %."""
    for w in T7_OMEGA:
        vel, om = sphere_pair(mat, T7_R, T7_R, (T7_V, 0, 0), (-T7_V, 0, 0), (0, w, 0), (0, -w, 0),
                              e=T7_E, mu=T7_MU)
        assert abs(om[0, 1] / w - 1.0) < 1e-9 and abs(om[1, 1] / -w - 1.0) < 1e-9
        assert np.all(np.abs(vel[:, 1:]) < 1e-9 * T7_V)
        assert abs(-vel[0, 0] / T7_V / T7_E - 1.0) < 0.01 and abs(vel[0, 0] + vel[1, 0]) < 1e-12


@pytest.mark.parametrize("tangential_damping", [True, False])
@pytest.mark.parametrize("mat", ["al_alloy", "copper"])
def test7_two_spheres_co_rotating(mat, tangential_damping):
    """Variant with an analytic limit: both spheres spin +omega, so the contact slips at 2 R omega.
    Rigid-body theory for two identical spheres equals the sphere-plane one at v_n = v (each
    sphere's speed): gross sliding for R omega >= 3.5 mu (1+e) v (omega >= 4.2 rad/s), with
    v_t' = mu (1+e) v and omega' = omega - 2.5 mu (1+e) v / R.  Same tolerances as test 6, with
    and without tangential damping; the two spheres stay antisymmetric (v_t equal and opposite,
    omega' equal) within 1e-9."""
    results = []
    for w in T7_OMEGA:
        vel, om = sphere_pair(mat, T7_R, T7_R, (T7_V, 0, 0), (-T7_V, 0, 0), (0, w, 0), (0, w, 0),
                              e=T7_E, mu=T7_MU, tangential_damping=tangential_damping)
        assert abs(vel[0, 2] + vel[1, 2]) < 1e-9 * T7_V and abs(om[0, 1] - om[1, 1]) < 1e-9 * w
        ref = an.oblique_impact_rigid(T7_V, 0.0, T7_MU, T7_E, T7_R, omega0=w)
        results.append(dict(omega0=w, chi=3.5 * T7_MU * (1 + T7_E) * T7_V / (T7_R * w), vt=vel[0, 2],
                            omega=om[0, 1], beta=-(vel[0, 2] - T7_R * om[0, 1]) / (-T7_R * w), ref=ref,
                            ref_beta=-ref["slip_out"] / (-T7_R * w)))
    # lever for two spheres is R - delta/2: the two-sphere overlap at relative speed 2v
    E, nu, rho = MAT[mat]
    m = an.sphere_mass(T7_R, rho)
    dmax = float(an.hertz_impact(m / 2, T7_R / 2, float(an.effective_modulus(E, nu, E, nu)), 2 * T7_V)["max_overlap"])
    _check_spin_sliding(results, 0.5 * dmax / T7_R)
    om = np.array([r["omega"] for r in results])
    chi = np.array([r["chi"] for r in results])
    assert np.all(np.diff(om[chi <= 0.7]) > 0) and np.all(om < np.array(T7_OMEGA))


# ---------------------------------------------------------------------------------------------
# Test 8: spinning sphere (R1 = 0.1 m) against a much heavier one (R2 = 0.5 m, rho2 = 1000 rho1)
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("tangential_damping", [True, False])
@pytest.mark.parametrize("mat", ["al_alloy", "nylon"])
def test8_sphere_on_heavy_sphere(mat, tangential_damping):
    """rho2 = 1000 rho1 exceeds add_material's density bound (1e5), and with m2/m1 = 1.25e5 the
    paper's second sphere is a fixed body to 1e-5, so it is blocked (all six DOFs).  Same
    rigid-body limit as test 6 (the curvature changes R* and the stiffness, not the impulses):
    gross sliding for chi <= 1.  Tolerances as in test 6, the lever bracket using the pair's
    delta_max/2 (the engine's lever for sphere pairs is R1 - delta/2).  Trends: omega' < omega0
    and increasing in gross sliding, beta monotone in gross sliding, beta in [-0.1, 0.6] for chi >= 1.4."""
    R1, R2 = 0.1, 0.5
    results = []
    for w in T6_OMEGA:
        vel, om = sphere_pair(mat, R1, R2, (T6_VN, 0, 0), (0, 0, 0), (0, w, 0), (0, 0, 0),
                              e=T6_E, mu=T6_MU, tangential_damping=tangential_damping, fix_second=True)
        assert np.all(vel[1] == 0) and np.all(om[1] == 0)
        assert abs(-vel[0, 0] / T6_VN / T6_E - 1.0) < 0.01
        ref = an.oblique_impact_rigid(T6_VN, 0.0, T6_MU, T6_E, R1, omega0=w)
        w0 = -R1 * w
        results.append(dict(omega0=w, chi=3.5 * T6_MU * (1 + T6_E) * T6_VN / abs(w0), vt=vel[0, 2],
                            omega=om[0, 1], beta=-(vel[0, 2] - R1 * om[0, 1]) / w0, ref=ref,
                            ref_beta=-ref["slip_out"] / w0))
    E, nu, rho = MAT[mat]
    dmax = float(an.hertz_impact(an.sphere_mass(R1, rho), R1 * R2 / (R1 + R2),
                                 float(an.effective_modulus(E, nu, E, nu)), T6_VN)["max_overlap"])
    _check_spin_sliding(results, 0.5 * dmax / R1)
    om = np.array([r["omega"] for r in results])
    chi = np.array([r["chi"] for r in results])
    beta = np.array([r["beta"] for r in results])
    assert np.all(np.diff(om[chi <= 0.7]) > 0) and np.all(om < np.array(T6_OMEGA))
    assert np.all(np.diff(beta[chi <= 0.7]) < 0)
    assert np.all((beta[chi >= 1.4] > -0.1) & (beta[chi >= 1.4] < 0.6))
