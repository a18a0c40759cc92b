"""Reusable parity scenes (backend-neutral description dicts; no engine import).

  two_sphere_impact()     (a) two identical glass spheres, head-on, gravity 0
  sphere_plane_impact()   (b) Al-alloy sphere on an Al-alloy plane, normal impact, gravity 0
  sphere_on_incline()     (c) glass sphere started in contact (equilibrium overlap) on a
                              30 deg incline, mu = 0.3, with a down-slope velocity

plus elastic Hertz theory for the impacts (`hertz_impact_theory`), rigid-body theory for
the incline (`incline_theory`) and Thornton's damping ratio (`thornton_betan`, what
YADE's Ip2_FrictMat_FrictMat_MindlinPhys computes from en).
"""

import math

GLASS = {"name": "glass", "density": 2800.0, "young_modulus": 48e9, "poisson_ratio": 0.2}
AL_ALLOY = {"name": "al_alloy", "density": 2700.0, "young_modulus": 70e9,
            "poisson_ratio": 0.33}


def _inter(a, b, e, mu):
    return {"materials": [a, b], "restitution": e, "friction_static": mu,
            "friction_dynamic": mu, "rolling_model": "none", "rolling_friction": 0.0}


def sphere_mass(radius, density):
    return density * 4.0 / 3.0 * math.pi * radius ** 3


def effective_modulus(m1, m2):
    """E* = 1/((1-nu1^2)/E1 + (1-nu2^2)/E2)."""
    return 1.0 / ((1 - m1["poisson_ratio"] ** 2) / m1["young_modulus"]
                  + (1 - m2["poisson_ratio"] ** 2) / m2["young_modulus"])


def hertz_impact_theory(m_eff, r_eff, e_eff, v0):
    """Elastic Hertz normal impact: delta_max, F_max, contact duration.

    delta_max = (15 m* v0^2 / (16 E* sqrt(R*)))^(2/5); F_max = 4/3 E* sqrt(R*) delta_max^1.5;
    t_c = 2.9432 delta_max / v0 (Johnson 1985, eq. 11.24)."""
    d = (15.0 * m_eff * v0 ** 2 / (16.0 * e_eff * math.sqrt(r_eff))) ** 0.4
    f = 4.0 / 3.0 * e_eff * math.sqrt(r_eff) * d ** 1.5
    return {"delta_max": d, "F_max": f, "t_contact": 2.9432 * d / v0,
            "m_eff": m_eff, "R_eff": r_eff, "E_eff": e_eff, "v0": v0}


_TH = (-6.918798, -16.41105, 146.8049, -796.4559, 2928.711, -7206.864, 11494.29,
       -11342.18, 6276.757, -1489.915)


def thornton_betan(e):
    """YADE's damping ratio from restitution (Thornton et al. 2013, eqs. B6/B7)."""
    if e == 1.0:
        return 0.0
    alpha = e * sum(h * e ** k for k, h in enumerate(_TH))
    return math.sqrt(1.0 / (1.0 - (1.0 + e) ** 2 * math.exp(alpha)) - 1.0)


def two_sphere_impact(radius=0.010, v=1.0, restitution=0.5, mu=0.3, material=None,
                      dt=None, gap=1e-6, steps_per_contact=600, after=0.5):
    """(a) two identical spheres approaching head-on along x at +-v (relative 2v).

    dt defaults to t_contact/steps_per_contact (Hertz); the run covers the gap, the
    contact and `after`*t_contact more."""
    mat = dict(material or GLASS)
    m = sphere_mass(radius, mat["density"])
    th = hertz_impact_theory(m / 2.0, radius / 2.0, effective_modulus(mat, mat), 2.0 * v)
    if dt is None:
        dt = th["t_contact"] / steps_per_contact
    t_total = gap / (2.0 * v) + th["t_contact"] * (1.0 + after)
    x0 = radius + gap / 2.0
    return {
        "name": "two_sphere_impact",
        "meta": {"theory": th, "note": "head-on impact, relative speed 2v"},
        "gravity": [0.0, 0.0, 0.0], "dt": dt,
        "materials": [mat],
        "interactions": [_inter(mat["name"], mat["name"], restitution, mu)],
        "spheres": {"centers": [[-x0, 0.0, 0.0], [x0, 0.0, 0.0]],
                    "radii": [radius, radius], "materials": [mat["name"]] * 2,
                    "velocities": [[v, 0.0, 0.0], [-v, 0.0, 0.0]]},
        "walls": [],
        "run": {"steps": int(math.ceil(t_total / dt)), "record_every": 1},
    }


def sphere_plane_impact(radius=0.10, v=0.2, restitution=0.5, mu=0.3, material=None,
                        plane_material=None, dt=None, gap=1e-6, steps_per_contact=500,
                        after=0.5, half_size=0.5):
    """(b) sphere falling (no gravity) at v onto the plane z=0 (normal +z).

    The plane is the same material as the sphere unless plane_material is given; it
    is fixed, so m* = m and R* = R (YADE with Ig2_Facet_Sphere_ScGeom(hertzian=True))."""
    mat = dict(material or AL_ALLOY)
    pmat = dict(plane_material or mat)
    if pmat["name"] == mat["name"] and pmat != mat:
        raise ValueError("plane_material has the sphere material's name but other values")
    mats = [mat] if pmat["name"] == mat["name"] else [mat, pmat]
    m = sphere_mass(radius, mat["density"])
    th = hertz_impact_theory(m, radius, effective_modulus(mat, pmat), v)
    if dt is None:
        dt = th["t_contact"] / steps_per_contact
    t_total = gap / v + th["t_contact"] * (1.0 + after)
    return {
        "name": "sphere_plane_impact",
        "meta": {"theory": th},
        "gravity": [0.0, 0.0, 0.0], "dt": dt,
        "materials": mats,
        "interactions": [_inter(mat["name"], pmat["name"], restitution, mu)],
        "spheres": {"centers": [[0.0, 0.0, radius + gap]], "radii": [radius],
                    "materials": [mat["name"]], "velocities": [[0.0, 0.0, -v]]},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                   "material": pmat["name"], "half_size": half_size}],
        "run": {"steps": int(math.ceil(t_total / dt)), "record_every": 1},
    }


def incline_geometry(tilt_deg):
    """Unit normal n and down-slope direction d of a plane tilted about y."""
    t = math.radians(tilt_deg)
    return [math.sin(t), 0.0, math.cos(t)], [math.cos(t), 0.0, -math.sin(t)]


def sphere_on_incline(radius=0.010, tilt_deg=30.0, mu=0.3, v_t=0.1, restitution=0.5,
                      g=9.81, material=None, dt=1e-6, duration=0.05, record_every=100,
                      block_rotation=False, half_size=0.1):
    """(c) sphere on a plane through the origin tilted by tilt_deg about y.

    Started in contact at the Hertz equilibrium overlap delta = (m g cos(tilt)/kno)^(2/3)
    (kno = 4/3 E* sqrt(R), R* = R for a wall), with velocity v_t down the slope and no
    spin.  With free rotation the sphere first slides, then rolls once the slip
    vanishes (mu > 2/7 tan(tilt)); block_rotation=True blocks 'XYZ' (pure sliding)."""
    mat = dict(material or GLASS)
    n, d = incline_geometry(tilt_deg)
    m = sphere_mass(radius, mat["density"])
    kno = 4.0 / 3.0 * effective_modulus(mat, mat) * math.sqrt(radius)
    fn = m * g * math.cos(math.radians(tilt_deg))
    delta = (fn / kno) ** (2.0 / 3.0)
    c = [(radius - delta) * n[i] for i in range(3)]
    return {
        "name": "sphere_on_incline",
        "meta": {"theory": incline_theory(tilt_deg, mu, v_t, radius, g, block_rotation),
                 "delta_eq": delta, "normal": n, "downslope": d},
        "gravity": [0.0, 0.0, -g], "dt": dt,
        "materials": [mat],
        "interactions": [_inter(mat["name"], mat["name"], restitution, mu)],
        "spheres": {"centers": [c], "radii": [radius], "materials": [mat["name"]],
                    "velocities": [[v_t * d[i] for i in range(3)]],
                    "blocked_dofs": ["XYZ" if block_rotation else ""]},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": n,
                   "material": mat["name"], "half_size": half_size}],
        "run": {"steps": int(round(duration / dt)), "record_every": record_every},
    }


def incline_theory(tilt_deg, mu, v_t, radius, g=9.81, block_rotation=False):
    """Rigid-body theory for a solid sphere launched down an incline with speed v_t, no spin.

    Sliding phase: a_slide = g (sin - mu cos), spin-up alpha = 5 mu g cos / (2 R);
    slip v - omega R decays at g sin - 3.5 mu g cos; afterwards (if mu >= 2/7 tan)
    rolling with a_roll = 5/7 g sin.  With blocked rotation: sliding for ever."""
    t = math.radians(tilt_deg)
    a_slide = g * (math.sin(t) - mu * math.cos(t))
    out = {"a_slide": a_slide, "a_roll": 5.0 / 7.0 * g * math.sin(t),
           "alpha_slide": 5.0 * mu * g * math.cos(t) / (2.0 * radius),
           "friction_force_over_mg": mu * math.cos(t), "rolls": False}
    slip_rate = g * math.sin(t) - 3.5 * mu * g * math.cos(t)
    if not block_rotation and slip_rate < 0:
        ts = v_t / -slip_rate
        out.update({"rolls": True, "t_slip_end": ts, "v_slip_end": v_t + a_slide * ts,
                    "friction_force_over_mg_rolling": 2.0 / 7.0 * math.sin(t)})
    return out


def all_scenes():
    return {"two_sphere_impact": two_sphere_impact(),
            "sphere_plane_impact": sphere_plane_impact(),
            "sphere_on_incline": sphere_on_incline(),
            "sphere_on_incline_blocked": sphere_on_incline(block_rotation=True)}
