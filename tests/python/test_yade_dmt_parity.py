"""DMT adhesion: parity of the native engine (parity="yade") with YADE 2023.02a.

One scene description per case (the interaction carries {"adhesion": {"model": "dmt",
"surface_energy": gamma}}), run in YADE (yade_runner: Ip2_FrictMat_FrictMat_MindlinPhys(gamma),
Law2_ScGeom_MindlinPhys_Mindlin(includeAdhesion=True)) and natively (native_runner:
set_interaction(adhesion_model="dmt", surface_energy=gamma, surface_energy_convention=
"per_surface", damping_model="yade")), with the same dt.  Frames line up by step index (both
engines: leapfrog, frame k = x(t_k), v(t_k - dt/2), forces from x(t_{k-1})), as in
test_yade_parity.py; the contact windows must coincide before forces are compared.

(a) approaches (parity_scenes.dmt_sphere_wall_approach / dmt_two_sphere_approach): a soft
    1 mm sphere (E 10 MPa, gamma 0.5 J/m^2, so F_ad = 4 pi R* gamma is a sizeable part of the
    force) meets a plane or a second sphere; slowly -> captured in the DMT well (damped
    oscillation, tensile force down to -F_ad), fast -> rebound.  Criterion: RMS over the
    contact window of |F_yade - F_native| <= 1% of the peak |F_yade| (normal and shear).
(b) a cohesive heap (parity_scenes.dmt_pile): spheres generated at random in a free-standing
    column on a rough floor (a layer of fixed spheres on the plane z = 0), released, collapsed
    and settled (all speeds < 1e-5 m/s at the end); Bond number F_ad/(m g) = 2, mu = 0.3,
    rotations blocked (YADE's Mindlin has no rolling resistance that ours reproduces, and freely
    rolling spheres spread into a mound one to three diameters high with no measurable slope;
    blocking rotation is the limit of strong rolling resistance).  Both engines start from the
    same positions.  Compared: the final contact count and the angle of repose
    (parity_scenes.heap_angle "cone": the equivalent-cone angle tan(theta) = 4<z>/sqrt(10<rho^2>/3)
    from the heap's volume-weighted moments; the surface-fit angle is printed as a diagnostic --
    it moves by 5-9 degrees between runs that differ only microscopically, see below).

Known disagreements (C++, see the report in docs/validation.md):
  * Our tangential_and_rolling() (contact_law.hpp) caps elastic + viscous tangential force at
    mu N; YADE's Law2_ScGeom_MindlinPhys_Mindlin caps only the elastic part and adds the viscous
    part uncapped while sticking.  Under DMT the Coulomb load is small (~F_ad) and the cap acted
    often: oblique DMT approach 3-5% shear RMS, sliding onset 3 steps early; the heap ~3 degrees
    flatter than YADE's (1500 spheres: -3.32 / -3.07 deg for seeds 0 / 1).  The "yade" damping
    mapping now skips that cap (as YADE does): the oblique case agrees to 2e-4 (1e-8 with YADE's
    avoidGranularRatcheting=False: the rest is the shear-increment lever-arm convention), the heap
    to +0.30 / -0.50 deg.

Run: .venv/bin/python -m pytest -q tests/python/test_yade_dmt_parity.py --durations=5
     (+ YADEEXT_LONG=1 / -m long for the 1500-sphere heap, ~1.5-3.5 min).
YADE tests fail when YADE (Debian's yade-double Python module) is not installed (tools/setup.sh installs it); the
scene-description tests at the end need no YADE.
"""

import copy
import math
import threading

import numpy as np

from parity_frames import body_force, cached_run_yade, contact_frames, history, needs_yade, rel, rms_error  # noqa: F401  (shared helpers)
import pytest

from yadeext import parity_scenes as ps
from yadeext import scene_description as sd
from yadeext import yade_runner
from yadeext.core.native_runner import run_native


_cache = {}


def run_yade(desc, key, timeout=900):
    """run_yade once per key for the whole module (parity_frames.cached_run_yade)."""
    return cached_run_yade(_cache, desc, key, timeout)


def run_both(desc, key, timeout=900):
    """YADE (a subprocess, in a thread) and the native engine (here) at the same time."""
    box = {}

    def _y():
        try:
            box["y"] = run_yade(desc, key, timeout)
        except BaseException as e:  # re-raised below, in the test's thread
            box["e"] = e
    t = threading.Thread(target=_y)
    t.start()
    o = run_native(desc, parity="yade")
    t.join()
    if "e" in box:
        raise box["e"]
    return box["y"], o


# ------------------------------------------------------------------------------ helpers

def assert_aligned(y, o):
    """Same frames (step numbers, times) and the same contact window in both engines."""
    assert [f["step"] for f in y["frames"]] == [f["step"] for f in o["frames"]]
    ty = np.array([f["time"] for f in y["frames"]])
    to = np.array([f["time"] for f in o["frames"]])
    assert np.allclose(ty, to, rtol=1e-12, atol=1e-12 * y["dt"])
    ky, ko = contact_frames(y), contact_frames(o)
    assert ky and ko
    assert (ky[0], ky[-1]) == (ko[0], ko[-1]), "contact windows differ: %s vs %s" % (
        (ky[0], ky[-1]), (ko[0], ko[-1]))
    assert len(ky) == len(ko), "contact frames differ in number: %d vs %d" % (len(ky), len(ko))
    return ky[0], ky[-1]




def n_sliding(res):
    return sum(c["is_sliding"] for f in res["frames"] for c in f["contacts"])


# The brief's tolerances.  FORCE_RMS: both engines run the same DMT law (Hertz - F_ad, contact
# kept at uN = 0 and erased at uN < 0, viscous part capped at F_ad under net tension, Coulomb
# load F_ad + |Fn|), so head-on agreement is at round-off (measured 1e-16 two spheres, 2e-9
# sphere-plane, where YADE's hertzian facet gives R* = r only to ~1e-9).  A w-vs-gamma mix-up
# (F_ad x2) moves the captured-case force by ~100% of its peak, a missing viscous cap by ~50%
# of the rebound's tensile peak: both far above 1%.
FORCE_RMS = 0.01
REBOUND = 0.005        # relative, as test_yade_parity.py
PILE_CONTACTS = 0.05   # final contact count, relative (the brief's)
PILE_ANGLE = 2.0       # degrees, cone angle (the brief's)


# ------------------------------------------------------------------------------ (a) approaches

APPROACH = {
    # name: (description factory, compared sphere, approach speed, expected outcome)
    "wall_captured": (lambda: ps.dmt_sphere_wall_approach(v=0.01), 0, 0.01, "captured"),
    "wall_rebound": (lambda: ps.dmt_sphere_wall_approach(v=0.5), 0, 0.5, "rebound"),
    "two_sphere_captured": (lambda: ps.dmt_two_sphere_approach(v=0.01), 1, 0.01, "captured"),
    "two_sphere_rebound": (lambda: ps.dmt_two_sphere_approach(v=0.2), 1, 0.2, "rebound"),
}


@needs_yade
@pytest.mark.yade
@pytest.mark.parametrize("name", sorted(APPROACH))
def test_dmt_approach_parity(name):
    """Measured (RMS/peak normal force): wall 2.1e-9 (captured) / 2.4e-9 (rebound), two spheres
    1.1e-16 / 1.3e-16; shear < 1e-17 N in both engines (head-on); final velocities 7e-9 or less."""
    make, s, v0, outcome = APPROACH[name]
    desc = make()
    gamma = desc["interactions"][0]["adhesion"]["surface_energy"]
    th = desc["meta"]["dmt"]
    y = run_yade(desc, name)
    o = run_native(desc, parity="yade")
    assert o["dt"] == y["dt"] == desc["dt"]
    # YADE was really given DMT: gamma on the Ip2, includeAdhesion on the law, and every contact
    # carries adhesionForce = 4 pi R* gamma (R* = r/2 for two spheres, r for the hertzian facet)
    assert y["adhesion"] == {"gamma": gamma, "includeAdhesion": True}
    fad = 4.0 * math.pi * th["R_eff"] * gamma
    assert fad == pytest.approx(th["F_ad"], rel=1e-14)
    fads = [c["adhesion_force"] for f in y["frames"] for c in f["contacts"]]
    assert fads and np.allclose(fads, fad, rtol=1e-7, atol=0)  # facet: R* = r (1 - 1e-8)

    window = assert_aligned(y, o)
    last = len(y["frames"]) - 1
    # the ballistic approach coincides (same half-step convention)
    assert np.allclose(y["frames"][window[0] - 1]["positions"],
                       o["frames"][window[0] - 1]["positions"], rtol=1e-14, atol=1e-15)

    err_n, peak = rms_error(y, o, s, "normal_force", window)
    assert err_n < FORCE_RMS, "%s: normal force RMS error %.3g of peak %.4g N" % (name, err_n, peak)
    # head-on: no shear force in either engine
    shear_max = max(np.abs(history(r, s, "shear_force")).max() for r in (y, o))
    assert shear_max < 1e-9 * peak

    # the adhesion acts: the force on the sphere along the approach direction turns tensile,
    # down to about -F_ad (below it with the viscous pull of a rebound, at most -2 F_ad)
    d = np.array([0.0, 0.0, 1.0]) if "wall" in name else np.array([1.0, 0.0, 0.0])  # repulsion
    for r in (y, o):
        fd = history(r, s, "normal_force")[window[0]:window[1] + 1] @ d
        assert fd.min() < -0.9 * fad and fd.min() >= -2.0 * fad * (1 + 1e-12)
    vy = np.asarray(y["frames"][-1]["velocities"][s])
    vo = np.asarray(o["frames"][-1]["velocities"][s])
    if outcome == "captured":
        # stays in contact to the end, oscillating in the well about delta_eq
        assert window[1] == last
        for r in (y, o):
            dl = r["frames"][-1]["contacts"][0]["overlap"]
            assert 0.0 <= dl < 3.0 * th["delta_eq"]
        assert np.allclose(y["frames"][-1]["positions"][s], o["frames"][-1]["positions"][s],
                           rtol=0, atol=1e-6 * th["delta_eq"])
        err_v = float(np.linalg.norm(vo - vy) / v0)
    else:
        # separates (the contact is erased at uN < 0 in both) and flies off slower than it came
        assert window[1] < last
        err_v = rel(vo, vy)
        assert 0.0 < np.linalg.norm(vy) < v0
    assert err_v < REBOUND, "%s: final velocity %s vs YADE %s (%.3g)" % (name, vo, vy, err_v)
    print("\n%s: RMS/peak normal %.2e (peak %.3g N, F_ad %.3g N), max |shear| %.1e N, final "
          "velocity %.2e, contact frames %d-%d of %d"
          % (name, err_n, peak, fad, shear_max, err_v, window[0], window[1], last))


@needs_yade
@pytest.mark.yade
def test_dmt_oblique_approach_parity():
    """Two spheres, relative approach 0.02 m/s plus tangential 0.2 m/s: captured, the pair
    rolls and slides about each other under DMT (Coulomb load F_ad + |Fn|)."""
    desc = ps.dmt_two_sphere_approach(v=0.01, v_t=0.1)
    y = run_yade(desc, "oblique")
    o = run_native(desc, parity="yade")
    window = assert_aligned(y, o)
    err_n, _ = rms_error(y, o, 1, "normal_force", window)
    err_t, peak_t = rms_error(y, o, 1, "shear_force", window)
    nsy, nso = n_sliding(y), n_sliding(o)
    print("\noblique DMT: RMS/peak normal %.2e shear %.2e (peak %.3g N), sliding frames YADE %d "
          "ours %d" % (err_n, err_t, peak_t, nsy, nso))
    assert nsy > 10  # it does slide
    assert err_n < FORCE_RMS and err_t < FORCE_RMS, (err_n, err_t)
    assert abs(nsy - nso) <= 2, (nsy, nso)


# ------------------------------------------------------------------------------ (b) heap

def _settled_heap(res, desc):
    n = desc["meta"]["n_mobile"]
    f = res["frames"][-1]
    x = np.array(f["positions"])
    r = np.array(desc["spheres"]["radii"])
    base = 2.0 * float(r[n:].mean())  # top of the rough floor's fixed spheres
    a = ps.heap_angle(x[:n], r[:n], base=base)
    vmax = float(np.abs(np.array(f["velocities"])[:n]).max())
    return {"contacts": len(f["contacts"]), "cone": a["cone_deg"], "surface": a["surface_deg"],
            "height": a["height"], "n_heap": a["n_spheres"], "vmax": vmax}


def _pile_parity(desc, key):
    y, o = run_both(desc, key)
    assert len(y["frames"]) == len(o["frames"])
    assert [f["step"] for f in y["frames"]] == [f["step"] for f in o["frames"]]
    hy, ho = _settled_heap(y, desc), _settled_heap(o, desc)
    n = desc["meta"]["n_mobile"]
    print("\n%s: %d mobile + %d fixed spheres, Bo %.1f (gamma %.3f J/m^2), %d steps; contacts "
          "YADE %d ours %d (%+.2f%%); cone angle YADE %.2f ours %.2f (%+.2f deg); surface fit "
          "%.2f / %.2f deg; heap height %.4f / %.4f m; vmax %.1e / %.1e m/s; wall time YADE "
          "%.1f s ours %.1f s" % (
              key, n, len(desc["spheres"]["radii"]) - n, desc["meta"]["bond_number"],
              desc["meta"]["gamma"], desc["run"]["steps"], hy["contacts"], ho["contacts"],
              100.0 * (ho["contacts"] / hy["contacts"] - 1.0), hy["cone"], ho["cone"],
              ho["cone"] - hy["cone"], hy["surface"], ho["surface"], hy["height"], ho["height"],
              hy["vmax"], ho["vmax"], y["wall_time_s"], o["wall_time_s"]))
    # both heaps are settled (every speed below 1e-5 m/s) and (nearly) all spheres on the floor
    for h in (hy, ho):
        assert h["vmax"] < 1e-5
        assert h["n_heap"] >= 0.97 * n
    return hy, ho


# Reduced default version (200 mobile spheres, ~15-40 s).  Its bounds are 3 sigma of the
# measured YADE-vs-native scatter at this size: over seeds 0-5 (t = 0.5 s), the cap removed
# (the engine as it should be), |contacts difference| 0.3-4.5% (sigma ~3%) and |cone angle
# difference| 1.2-3.7 deg (sigma 2.5 deg); the heaps are small (5-6 diameters high) and their
# collapse is chaotic, so runs that differ at round-off end as different heaps.  The bounds
# still catch the gross errors: at this size a factor 2 in F_ad (w taken for gamma) moves the
# cone angle by -8 / +12 deg and the contact count by +11 / -5%, no adhesion by -12.5 deg and
# +28%.  Measured for seed 0 (the test, t = 0.65 s: YADE's heap has a small late avalanche at
# 0.45-0.55 s): contacts YADE 340, ours 334 (-1.8%), cone 39.03 / 38.71 deg (-0.32); without
# the tangential cap 332 (-2.4%), 42.75 deg (+3.72).  The cap's ~3 deg is below this bound: the
# long test is the one that sees it.
REDUCED_CONTACTS = 0.10
REDUCED_ANGLE = 7.5


@needs_yade
@pytest.mark.yade
def test_dmt_heap_parity_reduced():
    desc = ps.dmt_pile(n=200, rough=0.09, duration=0.65)
    hy, ho = _pile_parity(desc, "heap200")
    assert abs(ho["contacts"] / hy["contacts"] - 1.0) < REDUCED_CONTACTS, (hy, ho)
    assert abs(ho["cone"] - hy["cone"]) < REDUCED_ANGLE, (hy, ho)


@needs_yade
@pytest.mark.yade
@pytest.mark.long
def test_dmt_heap_parity():
    """1500 mobile spheres (+1057 fixed floor spheres), 30 000 steps; wall time YADE 85-200 s,
    ours 20-60 s (run at the same time).  The brief's bounds: contacts within 5%, angle of
    repose within 2 deg.  At 500 spheres the YADE-vs-native difference without the cap was
    -1.05 to -2.16 deg for seed 0 (depending only on the floor's extent, i.e. on round-off) and
    -0.30 / +0.14 / -0.25 for seeds 1-3: too close to 2 deg, hence 1500 (seeds 0 / 1: +0.30 /
    -0.50 deg, contacts -1.8 / +1.9%)."""
    desc = ps.dmt_pile(n=1500, duration=0.6)
    hy, ho = _pile_parity(desc, "heap1500")
    assert abs(ho["contacts"] / hy["contacts"] - 1.0) < PILE_CONTACTS, (hy, ho)
    assert abs(ho["cone"] - hy["cone"]) < PILE_ANGLE, (hy, ho)


# ------------------------------------------------------------------------------ no YADE needed

def _dmt_desc(gamma=0.5):
    return ps.dmt_two_sphere_approach(gamma=gamma)


def test_adhesion_block_validation():
    d = _dmt_desc()
    v = sd.validate(d)
    assert v["interactions"][0]["adhesion"] == {"model": "dmt", "surface_energy": 0.5}
    v = sd.validate(ps.two_sphere_impact())
    assert v["interactions"][0]["adhesion"] == {"model": "none"}
    bad = [({"model": "dmt"}, "surface_energy.*required"),
           ({"model": "dmt", "surface_energy": 0.0}, "surface_energy"),
           ({"model": "dmt", "surface_energy": -1.0}, "surface_energy"),
           ({"model": "dmt", "surface_energy": float("nan")}, "surface_energy"),
           ({"model": "dmt", "surface_energy": 1.0, "w": 2.0}, "unknown key"),
           ({"model": "none", "surface_energy": 1.0}, "unknown key"),
           ({"model": "constant", "surface_energy": 1.0}, "unknown key"),  # constant: d_a + fraction
           ({"model": "rocky", "surface_energy": 1.0}, "model.*must be one of"),
           ({"surface_energy": 1.0}, "model"),
           ("dmt", "must be a dict")]
    for blk, msg in bad:
        d = _dmt_desc()
        d["interactions"][0]["adhesion"] = blk
        with pytest.raises(ValueError, match=msg):
            sd.validate(d)
    d = _dmt_desc()
    d["interactions"][0]["adhesion_model"] = "dmt"
    with pytest.raises(ValueError, match="cannot be combined"):
        sd.validate(d)
    d = _dmt_desc()
    d["interactions"][0]["adhesion_model"] = "none"  # harmless alongside the block
    sd.validate(d)
    assert sd.validate(sd.loads(sd.dumps(_dmt_desc()))) == sd.validate(_dmt_desc())


def test_yade_runner_adhesion_support():
    """What the YADE runner maps (checked without running YADE)."""
    assert yade_runner.yade_dmt_gamma(sd.validate(_dmt_desc(0.7))) == 0.7
    assert yade_runner.yade_dmt_gamma(sd.validate(ps.two_sphere_impact())) == 0.0
    yade_runner.check_supported(sd.validate(_dmt_desc()))
    yade_runner.check_supported(sd.validate(ps.dmt_pile(n=20, rough=0.03)))
    # JKR in the block, and the flat keys: not in YADE's Mindlin
    d = _dmt_desc()
    d["interactions"][0]["adhesion"]["model"] = "jkr"
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="jkr"):
        yade_runner.check_supported(sd.validate(d))
    for k, val in (("adhesion_model", "dmt"), ("adhesion_model", "jkr"),
                   ("surface_energy", 0.5), ("adhesive_distance", 1e-3)):
        d = ps.two_sphere_impact()
        d["interactions"][0][k] = val
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="adhesion"):
            yade_runner.check_supported(sd.validate(d))
    # YADE's gamma is one scalar: DMT on some pairs only, or per-pair energies, cannot be built
    base = ps.dmt_sphere_wall_approach()
    d = copy.deepcopy(base)
    d["materials"].append(dict(d["materials"][0], name="wall"))
    d["walls"][0]["material"] = "wall"
    d["interactions"].append(dict(d["interactions"][0], materials=["soft", "wall"]))
    yade_runner.check_supported(sd.validate(d))  # the same block on both pairs: fine
    d2 = copy.deepcopy(d)
    d2["interactions"][1]["adhesion"] = {"model": "dmt", "surface_energy": 0.25}
    d3 = copy.deepcopy(d)
    del d3["interactions"][1]["adhesion"]
    for dd in (d2, d3):
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="one gamma"):
            yade_runner.check_supported(sd.validate(dd))
        with pytest.raises(yade_runner.UnsupportedPhysicsError, match="parity"):
            run_native(dd, parity="yade")
        run_native(dict(dd, run={"steps": 5, "record_every": 5}), parity=None)  # native: fine


def test_native_runner_adhesion_mapping():
    d = _dmt_desc()
    o = run_native(d, parity="yade")
    assert o["damping_model"] == o["adhesive_damping_model"] == "yade"
    # parity=None: the engine refuses "edem" with adhesion, so adhesive pairs default to "exact"
    o = run_native(d, parity=None)
    assert (o["damping_model"], o["adhesive_damping_model"]) == ("edem", "exact")
    with pytest.raises(ValueError, match="damping_model"):
        run_native(d, parity=None, damping_model="edem")
    # the block reaches the engine: captured in the well (tensile force ~ -F_ad) vs no adhesion
    fad = d["meta"]["dmt"]["F_ad"]
    fmin = history(o, 1, "normal_force")[:, 0].min()  # on sphere 1 (at +x): < 0 is a pull
    assert fmin == pytest.approx(-fad, rel=0.05)
    plain = copy.deepcopy(d)
    del plain["interactions"][0]["adhesion"]
    op = run_native(plain, parity="yade")
    assert contact_frames(op)[-1] < len(op["frames"]) - 1  # without DMT it bounces off
    # JKR in the block runs natively (not in parity mode: YADE has no JKR)
    dj = copy.deepcopy(d)
    dj["interactions"][0]["adhesion"]["model"] = "jkr"
    run_native(dict(dj, run={"steps": 50, "record_every": 50}), parity=None)
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="jkr"):
        run_native(dj, parity="yade")
    # flat keys are still refused by the native runner
    df = ps.two_sphere_impact()
    df["interactions"][0]["adhesion_model"] = "dmt"
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="adhesion"):
        run_native(df)
