"""Reusable parity scenes (backend-neutral description dicts; no engine import).

  two_sphere_impact()     (a) two identical glass spheres, head-on, gravity 0
  sphere_plane_impact()   (b) Al-alloy sphere on an Al-alloy plane, normal impact, gravity 0
  sphere_on_incline()     (c) glass sphere started in contact (equilibrium overlap) on a
                              30 deg incline, mu = 0.3, with a down-slope velocity

plus elastic Hertz theory for the impacts (`hertz_impact_theory`), rigid-body theory for
the incline (`incline_theory`) and Thornton's damping ratio (`thornton_betan`, what
YADE's Ip2_FrictMat_FrictMat_MindlinPhys computes from en).

DMT adhesion (interaction block {"adhesion": {"model": "dmt", "surface_energy": gamma}},
gamma per surface, F_ad = 4 pi R* gamma as YADE's adhesionForce):

  dmt_two_sphere_approach()   two soft 1 mm spheres meeting head-on (optionally obliquely)
  dmt_sphere_wall_approach()  a soft 1 mm sphere meeting a plane
  dmt_pile()                  a cohesive heap: a random loose column collapsing onto a rough
                              floor (column_random, rough_floor), Bond number bond_number()

with the DMT landmarks (`dmt_theory`) and an angle-of-repose estimate of a settled heap
(`heap_angle`: equivalent-cone angle from the heap's moments, plus a free-surface fit).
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


# ------------------------------------------------------------------------------ DMT adhesion

# a soft, "cohesive" test material: the DMT pull-off force is a sizeable fraction of the
# contact forces at approach speeds of cm/s (for glass at these sizes it would be < 1%)
SOFT = {"name": "soft", "density": 2600.0, "young_modulus": 1e7, "poisson_ratio": 0.3}


def dmt_theory(radius_eff, e_eff, gamma, m_eff):
    """DMT landmarks for R*, E*, per-surface gamma, m*: F_ad = 4 pi R* gamma (YADE's
    adhesionForce, w = 2 gamma), the equilibrium overlap where Hertz = F_ad, the depth of the
    potential well U(d) = (8/15) E* sqrt(R*) d^2.5 - F_ad d there (U_min = -0.6 F_ad d_eq),
    the approach speed whose kinetic energy fills the well (v_well = sqrt(2 |U_min| / m*)),
    and the small-oscillation period in the well (k = 1.5 kno sqrt(d_eq))."""
    fad = 4.0 * math.pi * radius_eff * gamma
    kno = 4.0 / 3.0 * e_eff * math.sqrt(radius_eff)
    d_eq = (fad / kno) ** (2.0 / 3.0)
    u_min = -0.6 * fad * d_eq
    k_eq = 1.5 * kno * math.sqrt(d_eq)
    return {"F_ad": fad, "kno": kno, "delta_eq": d_eq, "U_min": u_min,
            "v_well": math.sqrt(2.0 * -u_min / m_eff),
            "period_eq": 2.0 * math.pi * math.sqrt(m_eff / k_eq),
            "R_eff": radius_eff, "E_eff": e_eff, "m_eff": m_eff, "gamma": gamma}


def _dmt_inter(a, b, e, mu, gamma):
    it = _inter(a, b, e, mu)
    it["adhesion"] = {"model": "dmt", "surface_energy": gamma}
    return it


def dmt_two_sphere_approach(radius=1e-3, v=0.01, v_t=0.0, gamma=0.5, restitution=0.5,
                            mu=0.3, material=None, gap=1e-6, periods=12.0,
                            steps_per_period=400, dt=None):
    """Two identical spheres approaching along x at +-v (relative 2v), optionally with a
    tangential (y) relative speed 2 v_t, DMT adhesion with per-surface gamma, gravity 0.

    Default (soft material, r = 1 mm, gamma = 0.5 J/m^2, relative 0.02 m/s): the approach
    energy is below the DMT well depth, so the pair is captured and oscillates in the well
    with decaying amplitude (the pull-off force F_ad = 3.1 mN against a peak of ~5 mN).
    dt = equilibrium period / steps_per_period; the run covers the gap and `periods`
    periods of the well."""
    mat = dict(material or SOFT)
    m = sphere_mass(radius, mat["density"])
    th = dmt_theory(radius / 2.0, effective_modulus(mat, mat), gamma, m / 2.0)
    if dt is None:
        dt = th["period_eq"] / steps_per_period
    t_total = gap / (2.0 * v) + periods * th["period_eq"]
    x0 = radius + gap / 2.0
    return {
        "name": "dmt_two_sphere_approach",
        "meta": {"dmt": th, "note": "head-on (plus tangential) approach, relative speed 2v"},
        "gravity": [0.0, 0.0, 0.0], "dt": dt,
        "materials": [mat],
        "interactions": [_dmt_inter(mat["name"], mat["name"], restitution, mu, gamma)],
        "spheres": {"centers": [[-x0, 0.0, 0.0], [x0, 0.0, 0.0]],
                    "radii": [radius, radius], "materials": [mat["name"]] * 2,
                    "velocities": [[v, v_t, 0.0], [-v, -v_t, 0.0]]},
        "walls": [],
        "run": {"steps": int(math.ceil(t_total / dt)), "record_every": 1},
    }


def dmt_sphere_wall_approach(radius=1e-3, v=0.01, gamma=0.5, restitution=0.5, mu=0.3,
                             material=None, gap=1e-6, periods=12.0, steps_per_period=400,
                             dt=None, half_size=0.01, gravity=0.0):
    """A sphere moving at v (along -z) onto the plane z = 0 of the same material, DMT
    adhesion with per-surface gamma.  The plane is fixed: R* = r (YADE's hertzian facet),
    m* = m, F_ad = 4 pi r gamma.  gravity (>= 0, along -z) is off by default."""
    mat = dict(material or SOFT)
    m = sphere_mass(radius, mat["density"])
    th = dmt_theory(radius, effective_modulus(mat, mat), gamma, m)
    if dt is None:
        dt = th["period_eq"] / steps_per_period
    t_total = gap / v + periods * th["period_eq"]
    return {
        "name": "dmt_sphere_wall_approach",
        "meta": {"dmt": th},
        "gravity": [0.0, 0.0, -gravity], "dt": dt,
        "materials": [mat],
        "interactions": [_dmt_inter(mat["name"], mat["name"], restitution, mu, gamma)],
        "spheres": {"centers": [[0.0, 0.0, radius + gap]], "radii": [radius],
                    "materials": [mat["name"]], "velocities": [[0.0, 0.0, -v]]},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                   "material": mat["name"], "half_size": half_size}],
        "run": {"steps": int(math.ceil(t_total / dt)), "record_every": 1},
    }


def column_packing(n, radius, polydispersity=0.1, column_radius=None, gap=0.1, seed=0,
                   z0=0.0):
    """n sphere centres and radii on a jittered simple-cubic lattice filling a vertical
    column (a cylinder about the z axis) from z0 upwards, no two spheres touching.

    Radii uniform in radius*(1 +- polydispersity); lattice spacing 2 r_max (1 + gap), each
    centre jittered by up to +-gap r_max/2 per axis (the spheres stay apart); lattice sites
    inside the cylinder of radius column_radius (default: sized for a column about as tall
    as it is wide).  Deterministic for a given seed (numpy default_rng)."""
    import numpy as np
    rng = np.random.default_rng(seed)
    rmax = radius * (1.0 + polydispersity)
    a = 2.0 * rmax * (1.0 + gap)
    if column_radius is None:
        # area pi Rc^2 / a^2 sites per layer; height ~ 2 Rc  ->  n ~ 2 pi Rc^3 / a^3
        column_radius = a * (n / (2.0 * math.pi)) ** (1.0 / 3.0)
    m = int(math.ceil(column_radius / a))
    sites = [(i * a, j * a) for i in range(-m, m + 1) for j in range(-m, m + 1)
             if (i * a) ** 2 + (j * a) ** 2 <= (column_radius - 0.5 * a) ** 2]
    if not sites:
        raise ValueError("column_radius too small for one lattice site")
    layers = int(math.ceil(n / len(sites)))
    pts = [(x, y, z0 + rmax * (1.0 + gap) + k * a) for k in range(layers) for (x, y) in sites][:n]
    c = np.array(pts) + rng.uniform(-0.5, 0.5, (n, 3)) * gap * rmax
    r = radius * (1.0 + rng.uniform(-polydispersity, polydispersity, n))
    return c, r, column_radius


def column_random(n, radius, polydispersity=0.1, column_radius=None, solid_fraction=0.25,
                  gap=0.02, seed=0, z0=0.0, max_tries=1000000):
    """n sphere centres and radii placed at random, without touching (surface gaps >= gap
    r_max), in a vertical cylinder of radius column_radius about the z axis from z0 up
    (random sequential addition, a disordered loose column of the given solid fraction).

    Radii uniform in radius*(1 +- polydispersity).  column_radius default: a column twice
    as tall as wide.  Deterministic for a given seed (numpy default_rng)."""
    import numpy as np
    rng = np.random.default_rng(seed)
    r = radius * (1.0 + rng.uniform(-polydispersity, polydispersity, n))
    vol = float(np.sum(4.0 / 3.0 * math.pi * r ** 3)) / solid_fraction
    if column_radius is None:
        column_radius = (vol / (4.0 * math.pi)) ** (1.0 / 3.0)   # height = 4 Rc
    height = vol / (math.pi * column_radius ** 2)
    rmax = float(r.max())
    c = np.empty((n, 3))
    k = tries = 0
    while k < n:
        tries += 1
        if tries > max_tries:
            raise RuntimeError("column_random: could not place %d spheres (placed %d); "
                               "lower solid_fraction" % (n, k))
        ri = r[k]
        rr = (column_radius - ri) * math.sqrt(rng.uniform())
        ph = rng.uniform(0.0, 2.0 * math.pi)
        p = np.array([rr * math.cos(ph), rr * math.sin(ph),
                      z0 + ri + gap * rmax + rng.uniform() * (height - 2.0 * ri)])
        if k:
            d = np.linalg.norm(c[:k] - p, axis=1) - r[:k] - ri
            if d.min() < gap * rmax:
                continue
        c[k] = p
        k += 1
    return c, r, column_radius


def bond_number(gamma, radius, density, g=9.81):
    """Granular Bond number of equal spheres with DMT adhesion: Bo = F_ad / (m g) with
    F_ad = 4 pi R* gamma, R* = r/2: Bo = 3 gamma / (2 rho g r^2)."""
    return 3.0 * gamma / (2.0 * density * g * radius ** 2)


def gamma_for_bond_number(bo, radius, density, g=9.81):
    return bo * 2.0 * density * g * radius ** 2 / 3.0


PILE_MATERIAL = {"name": "grain", "density": 2600.0, "young_modulus": 1e8,
                 "poisson_ratio": 0.3}


def rough_floor(radius, extent, z0=0.0, gap=0.02):
    """Centres of a hexagonal layer of touching-free spheres of radius `radius` (spacing
    2 radius (1 + gap)) resting on the plane z = z0, covering the disc |xy| <= extent."""
    import numpy as np
    a = 2.0 * radius * (1.0 + gap)
    m = int(math.ceil(extent / a)) + 1
    pts = []
    for j in range(-2 * m, 2 * m + 1):
        y = j * a * math.sqrt(3.0) / 2.0
        for i in range(-m - 1, m + 2):
            x = (i + 0.5 * (j % 2)) * a
            if x * x + y * y <= extent * extent:
                pts.append((x, y, z0 + radius))
    return np.array(pts)


def dmt_pile(n=500, radius=5e-3, bond=2.0, mu=0.3, restitution=0.3, polydispersity=0.1,
             seed=0, dt=2e-5, duration=0.5, record_every=None, material=None, g=9.81,
             floor_half_size=None, rough="auto", column_radius=None, block_rotation=True,
             packing="random"):
    """A cohesive heap: n spheres placed at random (column_random, solid fraction 0.25) in a
    free-standing column about twice as tall as wide, released from rest under gravity onto
    a floor; they fall, collapse and settle into a heap (at rest by t ~ 0.45 s for n = 500).

    DMT adhesion on every pair (sphere-sphere and sphere-floor) with the per-surface gamma
    that gives the Bond number `bond` = F_ad/(m g) for the mean radius (bond_number():
    Bo = 3 gamma/(2 rho g r^2)); mu = 0.3, restitution 0.3, E = 0.1 GPa (PILE_MATERIAL).
    Floor: the plane z = 0 (half_size floor_half_size) and, with rough (the default "auto"
    = 2.75 column radii, or a radius in m; None for none), a hexagonal layer of fixed
    spheres (blocked "xyzXYZ", radius = `radius`, not touching each other) on it out to that
    radius, which keeps the heap's foot from rolling and sliding away; the heap's spheres
    come first in the description (meta["n_mobile"] of them), the floor's after.
    block_rotation (default True) blocks the mobile spheres' rotations ("XYZ"): YADE's
    Mindlin law has no rolling resistance that the native engine reproduces, and freely
    rolling spheres spread into a mound 1-3 diameters high.  packing "lattice" uses
    column_packing instead of column_random.  Frames every record_every steps (default: 10
    frames)."""
    mat = dict(material or PILE_MATERIAL)
    z0 = 0.0 if rough is None else 2.0 * radius
    if packing not in ("random", "lattice"):
        raise ValueError("packing must be 'random' or 'lattice', got %r" % (packing,))
    if packing == "random":
        c, r, rc = column_random(n, radius, polydispersity, seed=seed, z0=z0,
                                 column_radius=column_radius)
    else:
        c, r, rc = column_packing(n, radius, polydispersity, seed=seed, z0=z0,
                                  column_radius=column_radius)
    blocked = ["XYZ" if block_rotation else ""] * n
    if rough is not None:  # a layer of fixed spheres glued to the floor, out to `rough`
        import numpy as np
        if rough == "auto":
            rough = 2.75 * rc
        cf = rough_floor(radius, rough)
        c = np.vstack([c, cf])
        r = np.concatenate([r, np.full(len(cf), radius)])
        blocked += ["xyzXYZ"] * len(cf)
    gamma = gamma_for_bond_number(bond, radius, mat["density"], g)
    steps = int(round(duration / dt))
    if record_every is None:
        record_every = max(1, steps // 10)
    if floor_half_size is None:
        floor_half_size = max(0.5, 20.0 * rc)
    return {
        "name": "dmt_pile",
        "meta": {"bond_number": bond, "gamma": gamma, "column_radius": rc, "n_mobile": n,
                 "column_height": float(c[:, 2].max() + r.max()), "seed": seed,
                 "dmt_pair": dmt_theory(radius / 2.0, effective_modulus(mat, mat), gamma,
                                        sphere_mass(radius, mat["density"]) / 2.0)},
        "gravity": [0.0, 0.0, -g], "dt": dt,
        "materials": [mat],
        "interactions": [_dmt_inter(mat["name"], mat["name"], restitution, mu, gamma)],
        "spheres": {"centers": c.tolist(), "radii": r.tolist(),
                    "materials": [mat["name"]] * len(r), "blocked_dofs": blocked},
        "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                   "material": mat["name"], "half_size": floor_half_size}],
        "run": {"steps": steps, "record_every": record_every},
    }


def heap_angle(centers, radii, base=0.0, sectors=8, bin_width=None, band=(0.2, 0.8),
               center=None):
    """Angle of repose [deg] of a heap standing on a floor at height `base`: two estimates.

    centers (N, 3), radii (N,): the heap's mobile spheres (those below `base`, fallen off
    the floor, are left out).  Axis: the vertical through the volume-weighted mean (x, y)
    of the spheres (or `center`).

    "cone" (the primary estimate, used by the parity tests): the angle of the solid cone
    that has the heap's first moments.  A solid cone of height H and base radius R_b on
    z = base has <z - base> = H/4 and <rho^2> = 3 R_b^2 / 10 (rho = distance from the
    axis), hence
        tan(theta) = H / R_b = 4 <z - base> / sqrt(10 <rho^2> / 3),
    the averages taken over the sphere centres weighted by volume (r^3).  It uses every
    sphere, so it is insensitive to the few spheres that make up the crest and the free
    surface; for a heap that is not a cone it is the equivalent-cone angle (a rounded crest
    or a long toe lower it).

    "surface" (a fit of the outer free surface, a diagnostic): the plane is cut into
    `sectors` azimuthal sectors and radial bins of width bin_width (default: the mean
    diameter); in each cell the surface height is the highest sphere top z + r - base; with
    H the largest cell height, the cells between band[0] H and band[1] H (the flank:
    neither the crest nor the toe) are pooled and h = a - tan(theta) rho is fitted by least
    squares (rho of the cell's top sphere).  With a few hundred spheres it rests on ~50
    cells and moves by several degrees between heaps that differ only microscopically.

    Returns a dict: angle_deg (= cone_deg), cone_deg, surface_deg, surface_sectors_deg
    (per-sector surface fits, NaN where a sector has fewer than 3 flank cells),
    surface_scatter_deg (their standard deviation), height (largest cell height above
    base), n_spheres (used), center."""
    import numpy as np
    x = np.asarray(centers, dtype=float)
    r = np.asarray(radii, dtype=float)
    keep = x[:, 2] > base
    x, r = x[keep], r[keep]
    w = r ** 3
    if bin_width is None:
        bin_width = 2.0 * float(r.mean())
    c = (x[:, :2] * w[:, None]).sum(axis=0) / w.sum() if center is None \
        else np.asarray(center, dtype=float)
    dx = x[:, 0] - c[0]
    dy = x[:, 1] - c[1]
    rho = np.hypot(dx, dy)
    zc = float(np.average(x[:, 2] - base, weights=w))
    r2 = float(np.average(rho ** 2, weights=w))
    cone = math.degrees(math.atan(4.0 * zc / math.sqrt(10.0 * r2 / 3.0)))

    top = x[:, 2] + r - base
    sec = np.floor((np.arctan2(dy, dx) + math.pi) / (2.0 * math.pi) * sectors).astype(int) % sectors
    rb = np.floor(rho / bin_width).astype(int)
    cells = {}
    for i in range(len(r)):
        k = (sec[i], rb[i])
        if k not in cells or top[i] > top[cells[k]]:
            cells[k] = i
    idx = np.array(list(cells.values()))
    keys = np.array(list(cells.keys()))
    h = top[idx]
    H = float(h.max())
    flank = (h >= band[0] * H) & (h <= band[1] * H)

    def fit(mask):
        if mask.sum() < 3:
            return float("nan")
        A = np.vstack([np.ones(mask.sum()), rho[idx][mask]]).T
        coef = np.linalg.lstsq(A, h[mask], rcond=None)[0]
        return math.degrees(math.atan(-coef[1]))
    per = np.array([fit(flank & (keys[:, 0] == s)) for s in range(sectors)])
    finite = per[np.isfinite(per)]
    return {"angle_deg": cone, "cone_deg": cone, "surface_deg": fit(flank),
            "surface_sectors_deg": per.tolist(),
            "surface_scatter_deg": float(finite.std()) if finite.size > 1 else float("nan"),
            "height": H, "n_spheres": int(len(r)), "center": c.tolist()}
