"""Rolling model "yade" (YADE's Mindlin moment law) on the native engine, and its parity with YADE.

YADE 2023.02a: Ip2_FrictMat_FrictMat_MindlinPhys(krot=k_r, eta=eta) and
Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=True): M = rotate(M) - k_r (w2 - w1)_bend dt,
|M| <= eta Rmean |F_n| (applied where eta Rmean |F_n| > 0), Rmean = (refR1 + refR2)/2 (two
spheres: the mean radius; Ig2_Facet_Sphere_ScGeom(hertzian=True) gives the facet refR1 = 1e8 r),
-M on id1, +M on id2, no rolling damping, ktwist = 0.  Native: set_interaction(rolling_model=
"yade", rolling_friction=eta, rolling_stiffness=k_r) (docs/models.md).

(a) YADE parity, spin cases (run_yade vs run_native(parity="yade"), same dt, frames by step index
    as in test_yade_parity.py):
      * a sphere resting on a facet plane (gravity, mu 0.3) given a spin of 5 rad/s about x: it
        slides, rolls and rocks on its rolling spring; elastic (eta 0.1: the facet's cap
        eta 5e7 r |F_n| is out of reach) and plastic (eta 4e-9, cap 2.1e-4 N m, reached);
      * a sphere (r 8 mm, translations blocked) pressed (delta 0.1 mm) on a fixed sphere
        (r 12 mm), no friction, spin 10 rad/s: a pure rolling-spring oscillation; elastic
        (eta 0.1, |M| <= 0.33 cap) and plastic (eta 0.02, at the cap eta (r1 + r2)/2 F_n).
    Criterion (the brief's 1%): RMS over the frames of |w_yade - w_native| and of |M_yade -
    M_native| (the rolling moment on the sphere), each over the peak of YADE's.  Both engines
    run the same moment law on the same states, so without friction the histories agree at
    round-off (measured 4e-16 / 8e-16); with friction they differ at the level of the known
    shear-increment lever-arm convention (YADE's avoidGranularRatcheting uses r, ours r - delta;
    delta/r = 6e-4 here; measured w 2.4e-4 / 9e-5, M 5.6e-4 / 4.7e-4, elastic / plastic).  1% is
    20x above that, and far below what a modelling error gives: the cap with R* instead of
    R_mean halves the plastic moment (50%), a sign error or a missing rotation of the stored
    moment changes the oscillation entirely; the friction-free cases must also agree to 1e-6
    (a one-step lag of the spring gives ~1e-2 there).
(b) YADE parity, a small heap: 200 spheres (r 5 mm +- 10%) in a loose random column on a rough
    floor (a layer of fixed spheres), rotations free, mu 0.5, rolling "yade" eta 0.15
    (model C's mu_r 0.3 for equal spheres), k_r 3e-3 N m/rad, released and settled (0.7 s);
    final contact count and cone angle (parity_scenes.heap_angle) compared with the bounds of
    test_yade_dmt_parity's reduced heap (10%, 7.5 deg).
(c) Native only (no YADE): the same law against the analytic elastic / plastic spin-down of a
    sphere on a plane (and on a sphere), energy books, thread-count determinism, checkpoints,
    and the API / scene-description / runner validation.

Run: .venv/bin/python -m pytest -q tests/python/test_yade_rolling_parity.py --durations=5
YADE tests fail when YADE is not installed (tools/setup.sh installs it); (c) needs no YADE.
"""

import copy
import math
import threading

import numpy as np
import pytest

import yadeext as ye
from parity_frames import cached_run_yade, contact_frames, needs_yade
from yadeext import parity_scenes as ps
from yadeext import scene_description as sd
from yadeext import yade_runner
from yadeext.core.native_runner import run_native


FACET_REF = 1e8  # YADE's hertzian facet: refR1 = 1e8 r (measured, printed by YADE 2023.02a)

MAT = {"name": "grain", "density": 2600.0, "young_modulus": 1e8, "poisson_ratio": 0.3}


def _inter(mu, eta, kr, e=0.5):
    return {"materials": ["grain", "grain"], "restitution": e, "friction_static": mu,
            "friction_dynamic": mu, "rolling_model": "yade", "rolling_friction": eta,
            "rolling_stiffness": kr}


def _wall_e_star():
    nu, E = MAT["poisson_ratio"], MAT["young_modulus"]
    return 1.0 / (2.0 * (1.0 - nu * nu) / E)


def spin_on_facet(eta, kr=0.04, w0=5.0, mu=0.3, r=0.01, dt=1e-5, steps=5000, every=25):
    """A sphere at its equilibrium overlap on the plane z = 0 under gravity, spinning at w0 about x."""
    m = 4.0 / 3.0 * math.pi * r ** 3 * MAT["density"]
    delta = (m * 9.81 / (4.0 / 3.0 * _wall_e_star() * math.sqrt(r))) ** (2.0 / 3.0)
    return {"name": "rolling_spin_on_facet", "gravity": [0.0, 0.0, -9.81], "dt": dt,
            "materials": [MAT], "interactions": [_inter(mu, eta, kr)],
            "spheres": {"centers": [[0.0, 0.0, r - delta]], "radii": [r], "materials": ["grain"],
                        "angular_velocities": [[w0, 0.0, 0.0]]},
            "walls": [{"type": "plane", "point": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0],
                       "material": "grain", "half_size": 0.5}],
            "run": {"steps": steps, "record_every": every}}


def spin_on_sphere(eta, kr=0.2, w0=10.0, r0=0.012, r1=0.008, delta=1e-4, mu=0.0, dt=1e-5,
                   steps=2000, every=10):
    """Sphere 1 (translations blocked) pressed by delta on the fixed sphere 0, spinning at w0 about x;
    no gravity, so F_n is constant."""
    return {"name": "rolling_spin_on_sphere", "gravity": [0.0, 0.0, 0.0], "dt": dt,
            "materials": [MAT], "interactions": [_inter(mu, eta, kr)],
            "spheres": {"centers": [[0.0, 0.0, 0.0], [0.0, 0.0, r0 + r1 - delta]],
                        "radii": [r0, r1], "materials": ["grain", "grain"],
                        "angular_velocities": [[0.0, 0.0, 0.0], [w0, 0.0, 0.0]],
                        "blocked_dofs": ["xyzXYZ", "xyz"]},
            "run": {"steps": steps, "record_every": every}}


def rolling_pile(n=200, seed=0, eta=0.15, kr=3e-3, mu=0.5, duration=0.7):
    """parity_scenes.dmt_pile's loose random column on a rough floor, without adhesion, rotations
    free and rolling "yade" on every pair; a wider, lower column (radius 45 mm) and a wider rough
    floor (120 mm) than the DMT heap, so that the cohesionless heap stays on the rough floor."""
    d = ps.dmt_pile(n=n, seed=seed, rough=0.12, column_radius=0.045, duration=duration, dt=4e-5,
                    block_rotation=False)
    it = d["interactions"][0]
    d["interactions"] = [dict(_inter(mu, eta, kr, e=it["restitution"]), materials=it["materials"])]
    d["name"] = "rolling_pile"
    d["meta"].update(eta=eta, rolling_stiffness=kr, mu=mu)
    return d


# ------------------------------------------------------------------------------ helpers

_cache = {}


def run_yade(desc, key, timeout=600):
    """run_yade once per key for the whole module (parity_frames.cached_run_yade)."""
    return cached_run_yade(_cache, desc, key, timeout)


def moment_history(res, sphere):
    """Rolling moment acting on `sphere`, per frame (sum over its contacts)."""
    out = np.zeros((len(res["frames"]), 3))
    for k, f in enumerate(res["frames"]):
        for c in f["contacts"]:
            if c["body2"] == {"sphere": sphere}:
                out[k] += c["rolling_moment"]
            elif c["body1"] == {"sphere": sphere}:
                out[k] -= c["rolling_moment"]
    return out


def omega_history(res, sphere):
    return np.array([f["angular_velocities"][sphere] for f in res["frames"]])


def rms_over_peak(ref, other):
    peak = np.linalg.norm(ref, axis=1).max()
    return float(np.sqrt(np.mean(np.sum((ref - other) ** 2, axis=1))) / peak), float(peak)


def normal_force_on(res, sphere):
    return np.array([sum(np.linalg.norm(c["normal_force"]) for c in f["contacts"]
                         if {"sphere": sphere} in (c["body1"], c["body2"])) for f in res["frames"]])


# ------------------------------------------------------------------------------ (a) spin parity

FORCE_RMS = 0.01      # the brief's 1% (see the module docstring)
EXACT = 1e-6          # friction-free cases: the same arithmetic in both engines

SPIN = {
    # name: (description, sphere, R_mean of the contact, plastic?, friction-free?)
    "facet_elastic": (lambda: spin_on_facet(0.1), 0, 0.5 * (FACET_REF + 1.0) * 0.01, False, False),
    "facet_plastic": (lambda: spin_on_facet(4e-9), 0, 0.5 * (FACET_REF + 1.0) * 0.01, True, False),
    "sphere_elastic": (lambda: spin_on_sphere(0.1), 1, 0.5 * (0.012 + 0.008), False, True),
    "sphere_plastic": (lambda: spin_on_sphere(0.02), 1, 0.5 * (0.012 + 0.008), True, True),
}


@needs_yade
@pytest.mark.yade
@pytest.mark.parametrize("name", sorted(SPIN))
def test_spin_parity(name):
    make, s, r_mean, plastic, exact = SPIN[name]
    desc = make()
    it = desc["interactions"][0]
    eta, kr = it["rolling_friction"], it["rolling_stiffness"]
    y = run_yade(desc, name)
    o = run_native(desc, parity="yade")
    # YADE was given the moment law, and its plastic limit per unit load is eta Rmean with our R_mean
    assert y["rolling"] == {"includeMoment": True, "krot": kr, "ktwist": 0.0, "eta": eta}
    mbp = np.array([c["max_bend_pl"] for f in y["frames"] for c in f["contacts"]])
    assert mbp.size and np.allclose(mbp, eta * r_mean, rtol=1e-12, atol=0.0)
    assert [f["step"] for f in y["frames"]] == [f["step"] for f in o["frames"]]
    assert contact_frames(y) == contact_frames(o) == list(range(1, len(y["frames"])))

    wy, wo = omega_history(y, s), omega_history(o, s)
    my, mo = moment_history(y, s), moment_history(o, s)
    err_w, peak_w = rms_over_peak(wy, wo)
    err_m, peak_m = rms_over_peak(my, mo)
    cap = eta * r_mean * normal_force_on(y, s)[1:]
    ratio = np.linalg.norm(my[1:], axis=1) / cap
    print("\n%s: RMS/peak omega %.2e (peak %.3g rad/s), rolling moment %.2e (peak %.3g N m); "
          "max |M|/cap %.4f, frames at the cap %d of %d"
          % (name, err_w, peak_w, err_m, peak_m, ratio.max(), int((ratio > 0.999).sum()), ratio.size))
    assert err_w < FORCE_RMS and err_m < FORCE_RMS, (err_w, err_m)
    if exact:
        assert err_w < EXACT and err_m < EXACT, (err_w, err_m)
    # the case is what it claims to be, in both engines
    for m_hist, f_hist in ((my, normal_force_on(y, s)), (mo, normal_force_on(o, s))):
        rt = np.linalg.norm(m_hist[1:], axis=1) / (eta * r_mean * f_hist[1:])
        if plastic:
            assert (rt > 0.999).sum() >= 5 and rt.max() < 1.0 + 1e-9
        else:
            assert rt.max() < 0.5
    assert peak_m > 0.0 and np.abs(wy[:, 1:]).max() < 1e-9 * peak_w  # spin stays about x


# ------------------------------------------------------------------------------ (b) heap parity

# test_yade_dmt_parity's bounds for its reduced (200-sphere) heap: contacts within 10%, cone angle
# within 7.5 deg (3 sigma of the YADE-vs-native scatter of heaps whose collapse is chaotic).
REDUCED_CONTACTS = 0.10
REDUCED_ANGLE = 7.5


def _moment_ratios(frame, desc):
    """|M| / (eta R_mean |F_n|) of the frame's sphere-sphere contacts that carry a load (facet
    contacts left out: YADE's cap is out of reach there)."""
    eta = desc["interactions"][0]["rolling_friction"]
    r = np.array(desc["spheres"]["radii"])
    q = []
    for c in frame["contacts"]:
        fn = np.linalg.norm(c["normal_force"])
        if "sphere" not in c["body1"] or fn == 0.0:
            continue
        rm = 0.5 * (r[c["body1"]["sphere"]] + r[c["body2"]["sphere"]])
        q.append(np.linalg.norm(c["rolling_moment"]) / (eta * rm * fn))
    return np.array(q)


def _settled(res, desc):
    n = desc["meta"]["n_mobile"]
    r = np.array(desc["spheres"]["radii"])
    base = 2.0 * float(r[n:].mean())
    angles = [ps.heap_angle(np.array(f["positions"])[:n], r[:n], base=base) for f in res["frames"][-2:]]
    f = res["frames"][-1]
    ratios = [_moment_ratios(fr, desc) for fr in res["frames"]]
    return {"contacts": len(f["contacts"]), "cone": angles[-1]["cone_deg"],
            "cone_change": abs(angles[-1]["cone_deg"] - angles[0]["cone_deg"]),
            "surface": angles[-1]["surface_deg"], "n_heap": angles[-1]["n_spheres"],
            "vmax": float(np.linalg.norm(np.array(f["velocities"])[:n], axis=1).max()),
            "at_cap_flow": max(int((q > 0.999).sum()) for q in ratios),
            "median_ratio": float(np.median(ratios[-1]))}


@needs_yade
@pytest.mark.yade
def test_rolling_heap_parity():
    """Measured (seed 0, 0.7 s; YADE ~25-40 s, ours ~5-10 s, run at the same time): see the print and
    docs/validation.md.  Seed 0 (0.7 s and 1.0 s alike) / seeds 1, 2 (0.8 s): contacts -0.8 / +4.0 /
    +1.3%, cone angle -0.12 / -1.53 / -0.35 deg.  What the bounds can see (native, seed 0): no rolling resistance -4.4 deg,
    +11.6% contacts; eta x2 +3.1 deg, -7%; k_r x3 +2.0 deg, -2.7% -- only the first is caught, the
    spin cases above are the sharp test of the law.

    "Settled": the heap's shape has stopped changing (cone angle moved by < 0.1 deg over the last
    0.07 s) and every centre speed is below 1e-2 m/s.  Not the DMT heap's 1e-5 m/s: YADE's moment
    law has no rolling damping, and a sphere resting in the groove between two floor spheres keeps
    rolling back and forth on its rolling springs with no slip, so nothing damps it (seen in both
    engines, ~2e-3 m/s, amplitude v/Omega ~ 1e-5 m = 0.2% of r)."""
    desc = rolling_pile()
    box = {}

    def _y():
        try:
            box["y"] = run_yade(desc, "heap", timeout=600)
        except BaseException as e:  # re-raised in the test's thread
            box["e"] = e
    t = threading.Thread(target=_y)
    t.start()
    o = run_native(desc, parity="yade")
    t.join()
    if "e" in box:
        raise box["e"]
    y = box["y"]
    assert y["rolling"]["includeMoment"] and y["rolling"]["krot"] == desc["meta"]["rolling_stiffness"]
    assert [f["step"] for f in y["frames"]] == [f["step"] for f in o["frames"]]
    hy, ho = _settled(y, desc), _settled(o, desc)
    n = desc["meta"]["n_mobile"]
    print("\nrolling heap: %d mobile + %d fixed spheres, %d steps; contacts YADE %d ours %d (%+.2f%%); "
          "cone angle YADE %.2f ours %.2f (%+.2f deg); surface fit %.2f / %.2f deg; most moments at "
          "the cap in a frame %d / %d; final median |M|/cap %.3f / %.3f; vmax %.1e / %.1e m/s; wall "
          "time YADE %.1f s ours %.1f s" % (
              n, len(desc["spheres"]["radii"]) - n, desc["run"]["steps"], hy["contacts"],
              ho["contacts"], 100.0 * (ho["contacts"] / hy["contacts"] - 1.0), hy["cone"], ho["cone"],
              ho["cone"] - hy["cone"], hy["surface"], ho["surface"], hy["at_cap_flow"],
              ho["at_cap_flow"], hy["median_ratio"], ho["median_ratio"], hy["vmax"], ho["vmax"],
              y["wall_time_s"], o["wall_time_s"]))
    for h in (hy, ho):
        assert h["vmax"] < 1e-2 and h["cone_change"] < 0.1, h
        assert h["n_heap"] >= 0.97 * n
        # the law acts: plastic while the column collapses, elastic moments hold the settled heap
        assert h["at_cap_flow"] > 20 and h["median_ratio"] > 0.1, h
    assert abs(ho["contacts"] / hy["contacts"] - 1.0) < REDUCED_CONTACTS, (hy, ho)
    assert abs(ho["cone"] - hy["cone"]) < REDUCED_ANGLE, (hy, ho)


# ------------------------------------------------------------------------------ (c) native, analytic

R = 0.01
DELTA0 = 1e-4
KR = 0.2
W0 = 10.0
DT = 1e-5


def _spin_scene(eta, partner="plane", r_partner=0.012, threads=1):
    """A sphere of radius R, translations blocked, pressed by DELTA0 on a plane (or on a fixed sphere
    of radius r_partner), no friction, no gravity, spinning at W0 about x: only the rolling moment
    acts, F_n is constant."""
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s.add_material("m", MAT["density"], MAT["young_modulus"], MAT["poisson_ratio"])
    s.set_interaction("m", "m", restitution=0.5, friction_static=0.0, rolling_model="yade",
                      rolling_friction=eta, rolling_stiffness=KR, damping_model="yade")
    if partner == "plane":
        s.add_plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "m")
        s.add_spheres([[0.0, 0.0, R - DELTA0]], R, "m", angular_velocities=[[W0, 0.0, 0.0]])
        s.block_dofs([0], "xyz")
        i = 0
    else:
        s.add_spheres([[0.0, 0.0, 0.0], [0.0, 0.0, r_partner + R - DELTA0]], [r_partner, R], "m",
                      angular_velocities=[[0.0, 0.0, 0.0], [W0, 0.0, 0.0]])
        s.block_dofs([0], "xyzXYZ")
        s.block_dofs([1], "xyz")
        i = 1
    s.dt = DT
    s.threads = threads
    return s, i


def _record(s, i, steps):
    w, m, fn = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    for k in range(steps):
        s.run(steps=1)
        c = s.contacts()
        sel = np.nonzero((c["i"] == i) | (c["j"] == i))[0]
        assert sel.size == 1
        sign = 1.0 if c["i"][sel[0]] == i else -1.0  # the stored moment acts on i, its opposite on j
        w[k] = s.angular_velocities[i, 0]
        m[k] = sign * c["rolling_torque"][sel[0], 0]
        fn[k] = c["normal_force"][sel[0]]
    return w, m, fn


def _analytic(t_w, t_m, inertia, cap):
    """omega(t) and M(t) of the spin-down: elastic I w' = M, M' = -k_r w (Omega^2 = k_r/I) until
    |M| = cap, then M = -cap until w = 0, then elastic about the plastic offset.  The leapfrog
    spring starts at M = 0 one step before t = 0 (it integrates omega(-dt/2) = W0 in the first
    force evaluation), so time runs from -dt."""
    om = math.sqrt(KR / inertia)
    amp = KR * W0 / om

    def phase(t):
        tau = t + DT
        if cap >= amp:
            return W0 * math.cos(om * tau), -amp * math.sin(om * tau)
        t1 = math.asin(cap / amp) / om
        if tau <= t1:
            return W0 * math.cos(om * tau), -amp * math.sin(om * tau)
        w1 = W0 * math.cos(om * t1)
        t2 = t1 + w1 * inertia / cap
        if tau <= t2:
            return w1 - cap / inertia * (tau - t1), -cap
        return -cap / (inertia * om) * math.sin(om * (tau - t2)), -cap * math.cos(om * (tau - t2))
    return np.array([phase(t)[0] for t in t_w]), np.array([phase(t)[1] for t in t_m])


@pytest.mark.parametrize("partner, eta", [("plane", 1e-6), ("plane", 2.5e-10), ("sphere", 0.02)],
                         ids=["plane_elastic", "plane_plastic", "sphere_plastic"])
def test_spin_down_matches_analytic(partner, eta):
    """Tolerances: the scheme is second order (the spring at steps, omega at half steps), so the
    elastic history follows the analytic one to (Omega dt)^2 ~ 5e-5 (Omega = sqrt(k_r/I) = 677 rad/s,
    dt 1e-5): 1e-3 of the peak (W0 for omega, the smaller of the elastic amplitude and the cap for M)
    leaves 20x margin and is 7x below a one-step lag (Omega dt = 6.8e-3).  The cap is met within
    the step, which adds no first-order error (measured: omega 4e-5 / 6e-6 / 8e-6, M 4e-5 / 1.5e-5 /
    2.4e-5 for plane elastic / plane plastic / sphere plastic).
    The plateau itself must equal eta R_mean F_n to round-off: R_mean = (1e8 + 1) r / 2 for the plane
    (YADE's hertzian facet), (r1 + r2)/2 for two spheres (not R* = r1 r2/(r1 + r2)).
    Energy: the rolling dissipation must equal the analytic plastic loss W0^2 I/2 - cap^2/(2 k_r) to
    1e-4 (measured 1e-6 to 2e-6; booking (|M_trial|^2 - cap^2)/(2 k_r), as model C does, would be
    7e-3 high); balance_error is bounded by the half-step offset of the kinetic energy (mid-step
    omega), W0 max|M| dt / 2 (measured 0.1 to 0.05 of that bound)."""
    steps = 3000
    s, i = _spin_scene(eta, partner)
    w, m, fn = _record(s, i, steps)
    inertia = 0.4 * 4.0 / 3.0 * math.pi * R ** 3 * MAT["density"] * R ** 2
    r_mean = 0.5 * (FACET_REF + 1.0) * R if partner == "plane" else 0.5 * (0.012 + R)
    assert np.ptp(fn) == 0.0  # constant load
    cap = eta * r_mean * fn[0]
    t = DT * np.arange(1, steps + 1)
    wa, ma = _analytic(t - 0.5 * DT, t - DT, inertia, cap)
    amp = KR * W0 / math.sqrt(KR / inertia)
    ew = np.abs(w - wa).max() / W0
    em = np.abs(m - ma).max() / min(amp, cap)
    plastic = cap < amp
    tol_w = tol_m = 1e-3
    at_cap = np.abs(m) >= cap * (1 - 1e-12)
    print("\n%s eta %g: cap %.4g N m (elastic amplitude %.4g), max error omega %.2e of W0 (tol %.1e), "
          "M %.2e (tol %.1e), %d steps at the cap" % (partner, eta, cap, amp, ew, tol_w, em, tol_m,
                                                      at_cap.sum()))
    assert ew < tol_w and em < tol_m
    if plastic:
        assert at_cap.sum() > 100
        assert np.allclose(np.abs(m[at_cap]), cap, rtol=1e-12, atol=0.0)
        # omega falls linearly at cap / I while at the cap (analytic slope, 1e-9)
        k = np.nonzero(at_cap)[0]
        slope = np.diff(w[k[10:-10]]) / DT
        assert np.allclose(slope, -cap / inertia, rtol=1e-9)
    else:
        assert not at_cap.any()
    # energy books: spin energy = spin + spring + rolling dissipation
    en = s.energy()
    e0 = 0.5 * inertia * W0 ** 2
    assert abs(en["balance_error"]) < 0.5 * W0 * min(cap, amp) * DT, en
    if plastic:
        assert en["rolling_dissipated"] == pytest.approx(e0 - cap ** 2 / (2.0 * KR), rel=1e-4)
    else:
        assert en["rolling_dissipated"] == 0.0


def test_spin_threads_and_checkpoint_bitwise(tmp_path):
    """1 vs 2 threads, and a checkpoint restart, continue bitwise with rolling "yade" (the stored moment
    is part of the contact history) -- a small pile so that several contacts are at the cap."""
    def pile(threads):
        desc = rolling_pile(n=60, duration=0.02)
        from yadeext.core.native_runner import build_scene
        s = build_scene(desc, parity="yade", threads=threads)
        return s
    a, b = pile(1), pile(2)
    a.run(steps=300)
    b.run(steps=300)
    for k in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    ca, cb = a.contacts(), b.contacts()
    assert np.array_equal(ca["rolling_torque"], cb["rolling_torque"])
    assert np.abs(ca["rolling_torque"]).max() > 0.0
    path = str(tmp_path / "roll.npz")
    a.save_checkpoint(path)
    c = ye.Scene.load_checkpoint(path)
    a.run(steps=200)
    c.run(steps=200)
    for k in ("positions", "velocities", "angular_velocities"):
        assert np.array_equal(getattr(a, k), getattr(c, k)), k
    assert np.array_equal(a.contacts()["rolling_torque"], c.contacts()["rolling_torque"])


# ------------------------------------------------------------------------------ (c) API, formats

def _scene():
    s = ye.Scene(gravity=(0.0, 0.0, 0.0))
    s.add_material("m", 2600.0, 1e8, 0.3)
    return s


def test_set_interaction_validates_rolling_yade():
    s = _scene()
    s.set_interaction("m", "m", 0.5, 0.3, rolling_model="yade", rolling_friction=0.05, rolling_stiffness=1e-3)
    s.set_interaction("m", "m", 0.5, 0.3, rolling_model="yade", rolling_friction=0.0, rolling_stiffness=1e-3)
    bad = [(dict(rolling_model="yade", rolling_friction=0.05), "needs rolling_stiffness"),
           (dict(rolling_model="yade", rolling_friction=0.05, rolling_stiffness=0.0), "rolling_stiffness"),
           (dict(rolling_model="yade", rolling_friction=0.05, rolling_stiffness=-1.0), "rolling_stiffness"),
           (dict(rolling_model="yade", rolling_friction=0.05, rolling_stiffness=float("nan")), "rolling_stiffness"),
           (dict(rolling_model="yade", rolling_friction=0.05, rolling_stiffness=1e-3, rolling_damping=0.2),
            "no rolling damping"),
           (dict(rolling_model="yade", rolling_friction=-0.1, rolling_stiffness=1e-3), "rolling_friction"),
           (dict(rolling_model="C", rolling_friction=0.05, rolling_stiffness=1e-3), "belongs to rolling_model 'yade'"),
           (dict(rolling_model="none", rolling_stiffness=1e-3), "belongs to rolling_model 'yade'"),
           (dict(rolling_model="Yade", rolling_friction=0.05, rolling_stiffness=1e-3), "rolling_model")]
    for kw, msg in bad:
        with pytest.raises(ValueError, match=msg):
            s.set_interaction("m", "m", 0.5, 0.3, **kw)


def test_scene_description_rolling_yade():
    d = spin_on_sphere(0.05)
    v = sd.validate(d)
    assert v["interactions"][0]["rolling_model"] == "yade"
    assert v["interactions"][0]["rolling_stiffness"] == 0.2
    assert sd.validate(sd.loads(sd.dumps(d))) == v
    assert "rolling_stiffness" not in sd.validate(ps.two_sphere_impact())["interactions"][0]
    for ch, msg in (({"rolling_stiffness": 0.0}, "rolling_stiffness"),
                    ({"rolling_stiffness": -1.0}, "rolling_stiffness"),
                    ({"rolling_stiffness": "1"}, "rolling_stiffness"),
                    ({"rolling_model": "C"}, "belongs to rolling_model 'yade'"),
                    ({"rolling_friction": -0.1}, "rolling_friction")):
        dd = copy.deepcopy(d)
        dd["interactions"][0].update(ch)
        with pytest.raises(ValueError, match=msg):
            sd.validate(dd)
    dd = copy.deepcopy(d)
    del dd["interactions"][0]["rolling_stiffness"]
    with pytest.raises(ValueError, match="rolling_stiffness.*required"):
        sd.validate(dd)


def test_yade_runner_rolling_support():
    """What the YADE runner maps and refuses (checked without running YADE)."""
    v = sd.validate(spin_on_facet(0.1))
    assert yade_runner.yade_rolling(v) == {"krot": 0.04, "eta": 0.1}
    assert yade_runner.yade_rolling(sd.validate(ps.two_sphere_impact())) is None
    yade_runner.check_supported(v)
    for rm in ("A", "C"):
        d = ps.two_sphere_impact()
        d["interactions"][0].update(rolling_model=rm, rolling_friction=0.1)
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="rolling_model"):
            yade_runner.check_supported(sd.validate(d))
    # one krot/eta for all pairs: rolling "yade" on some pairs only, or per-pair values, is refused
    base = spin_on_facet(0.1)
    base["materials"].append(dict(MAT, name="wall"))
    base["walls"][0]["material"] = "wall"
    base["interactions"].append(dict(base["interactions"][0], materials=["grain", "wall"]))
    yade_runner.check_supported(sd.validate(base))  # the same law on both pairs: fine
    variants = []
    for ch in ({"rolling_stiffness": 0.08}, {"rolling_friction": 0.2}):
        d = copy.deepcopy(base)
        d["interactions"][1].update(ch)
        variants.append(d)
    d = copy.deepcopy(base)
    d["interactions"][1].update(rolling_model="none", rolling_friction=0.0)
    del d["interactions"][1]["rolling_stiffness"]
    variants.append(d)
    for dd in variants:
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="one krot and one eta"):
            yade_runner.check_supported(sd.validate(dd))
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="parity"):
            run_native(dd, parity="yade")
        run_native(dict(dd, run={"steps": 5, "record_every": 5}), parity=None)  # native: fine
    # a pair that cannot meet does not count (YADE never builds it)
    d = copy.deepcopy(spin_on_facet(0.1))
    d["materials"].append(dict(MAT, name="unused"))
    d["interactions"].append({"materials": ["unused", "unused"], "restitution": 0.5,
                              "friction_static": 0.3})
    assert yade_runner.yade_rolling(sd.validate(d)) == {"krot": 0.04, "eta": 0.1}


def test_native_runner_maps_rolling_yade():
    """The description's (k_r, eta) reach the engine: the first frames' moment is -k_r w dt per step,
    and the plateau of the plastic case is eta R_mean F_n, with and without parity."""
    d = spin_on_sphere(0.02, steps=400, every=1)
    for parity in ("yade", None):
        o = run_native(d, parity=parity)
        m = moment_history(o, 1)
        assert m[1, 0] == pytest.approx(-0.2 * 10.0 * 1e-5, rel=1e-12)
        fn = normal_force_on(o, 1)
        cap = 0.02 * 0.5 * (0.012 + 0.008) * fn[-1]
        assert np.abs(m[:, 0]).max() == pytest.approx(cap, rel=1e-12)
    # model C in the same description: no rolling_stiffness, a different moment
    dc = copy.deepcopy(d)
    dc["interactions"][0].update(rolling_model="C", rolling_friction=0.04)
    del dc["interactions"][0]["rolling_stiffness"]
    oc = run_native(dc, parity=None)
    assert moment_history(oc, 1)[1, 0] != pytest.approx(-0.2 * 10.0 * 1e-5, rel=1e-3)
