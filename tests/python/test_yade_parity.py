"""Parity of the native engine (parity mode) with YADE 2023.02a on the parity_scenes cases.

Each scene description is run twice with the same dt: in YADE (yade_runner.run_yade, a
subprocess under Debian's python3) and natively (native_runner.run_native(parity="yade")).

Time bases: both engines use the same leapfrog (forces from x(t), v(t-dt/2); v += a dt;
x += v dt) and record frame k after k steps with x(t_k), v(t_k - dt/2) and the contact
forces computed from x(t_{k-1}).  The frames are therefore compared index by index; the
tests first assert that the step numbers and times agree and that the first and last
contact frames coincide, so no shift or interpolation enters the force comparison.

Force-history error: RMS over the frames where either engine has a contact of
|F_yade(k) - F_native(k)| (the summed contact force vector on the sphere), divided by the
peak |F_yade|.  Measured values (dt as in parity_scenes) are noted at each test.

Run: .venv/bin/python -m pytest -q tests/python/test_yade_parity.py --durations=5
Fails when YADE (Debian's yade-double Python module) is not installed: tools/setup.sh installs it.
"""

import math

import numpy as np

from parity_frames import body_force, cached_run_yade, contact_frames, history, rel, rms_error  # noqa: F401  (shared helpers)
import pytest

from yadeext import _yadeext
from yadeext import parity_scenes as ps
from yadeext import yade_runner
from yadeext.core.native_runner import run_native

pytestmark = pytest.mark.yade

_cache = {}


def run_yade(desc, key):
    """run_yade once per key for the whole module; fails when YADE is missing (parity_frames)."""
    return cached_run_yade(_cache, desc, key, 300)


# ------------------------------------------------------------------------------ helpers

def assert_aligned(y, o):
    """Same frames (step numbers, times) and the same contact window in both engines."""
    assert len(y["frames"]) == len(o["frames"])
    sy = [f["step"] for f in y["frames"]]
    so = [f["step"] for f in o["frames"]]
    assert sy == so
    ty = np.array([f["time"] for f in y["frames"]])
    to = np.array([f["time"] for f in o["frames"]])
    # both accumulate t += dt in double precision
    assert np.allclose(ty, to, rtol=1e-12, atol=1e-12 * y["dt"])
    ky, ko = contact_frames(y), contact_frames(o)
    assert ky and ko
    assert (ky[0], ky[-1]) == (ko[0], ko[-1]), "contact windows differ: %s vs %s" % (
        (ky[0], ky[-1]), (ko[0], ko[-1]))
    return ky[0], ky[-1]




# Tolerances (the brief's), and what each can and cannot catch:
# * FORCE_RMS, 1% of the peak force: both engines run the same Hertz-Mindlin law, Thornton
#   damping, clipping and leapfrog, so agreement is at round-off (measured 1e-16 to 2e-9;
#   3.8e-4 for the shear force of the oblique impact).  A wrong wall radius (YADE's default
#   2r/3 instead of r) changes the peak force by ~8%, a wrong damping mass (m/2 against a
#   wall) the whole unloading branch -- both far above 1%.  A one-step force lag would only
#   give 0.77% RMS (two-sphere case), below 1%: that is why assert_aligned() separately
#   requires identical first/last contact frames and identical ballistic positions.
# * REBOUND, 0.5% of |v|: catches a wrong damping factor or damping mass (e.g. m/2 for m
#   moves e = 0.5 by ~20%), but NOT a change of damping map: the maps' realised e differ by
#   only 0.1-0.2% (test_damping_models_differ_from_yade) -- their force histories differ.
# * SLIDING, 1% of the sliding friction mu m g cos and of a_slide = g(sin - mu cos): on
#   the incline a 1% error in the friction force is an error of 0.003 in mu; a wrong
#   Coulomb test (static vs dynamic, damping included or not in Fn) or a wrong tangential
#   stiffness at the slip-stick transition shows up at this level or above.
FORCE_RMS = 0.01
REBOUND = 0.005
SLIDING = 0.01


# ------------------------------------------------------------------------------ impacts

IMPACTS = {
    # name: (description factory, sphere whose force and rebound are compared, approach speed)
    "two_sphere_impact": (ps.two_sphere_impact, 1, 1.0),
    "sphere_plane_impact": (ps.sphere_plane_impact, 0, 0.2),
}


@pytest.mark.parametrize("name", sorted(IMPACTS))
def test_impact_parity(name):
    make, s, v0 = IMPACTS[name]
    desc = make()
    y = run_yade(desc, name)
    o = run_native(desc, parity="yade")
    assert o["dt"] == y["dt"] == desc["dt"]
    window = assert_aligned(y, o)
    assert window[1] < len(y["frames"]) - 1, "contact not over by the end of the run"

    # the initial state and the ballistic approach coincide (same half-step convention)
    assert np.allclose(y["frames"][0]["positions"], o["frames"][0]["positions"], rtol=0, atol=0)
    assert np.allclose(y["frames"][window[0] - 1]["positions"],
                       o["frames"][window[0] - 1]["positions"], rtol=1e-14, atol=1e-15)

    # normal force history; measured: two spheres 9e-17 (bitwise equal trajectories),
    # sphere-plane 1.8e-9 (YADE's hertzian facet gives R* = r only up to ~1e-9)
    err_n, peak = rms_error(y, o, s, "normal_force", window)
    assert err_n < FORCE_RMS, "%s: normal force RMS error %.3g of peak %.4g N" % (name, err_n, peak)
    # head-on, frictionless in effect: no shear force in either engine
    assert np.abs(history(y, s, "shear_force")).max() < 1e-9 * peak
    assert np.abs(history(o, s, "shear_force")).max() < 1e-9 * peak

    # rebound velocity (last frame, ~half a contact time after separation);
    # measured: two spheres 2e-16, sphere-plane 1.2e-11
    vy = y["frames"][-1]["velocities"][s]
    vo = o["frames"][-1]["velocities"][s]
    err_v = rel(vo, vy)
    assert err_v < REBOUND, "%s: rebound velocity %s vs YADE %s (%.3g)" % (name, vo, vy, err_v)
    # sanity: both rebound with about the requested e = 0.5 (dt error ~ -0.05%)
    e_y = np.linalg.norm(vy) / v0
    assert abs(e_y - 0.5) < 0.005
    print("\n%s: normal-force RMS/peak %.2e (peak %.1f N), rebound rel. error %.2e, e_YADE %.5f"
          % (name, err_n, peak, err_v, e_y))


def test_oblique_impact_parity():
    """Oblique two-sphere impact (tangential relative speed 0.6 m/s, mu 0.3: stick, then
    slip): exercises the tangential spring, whose history we project into the tangent plane
    while YADE rotates it, and the rotational velocity terms.

    Measured: RMS/peak normal 1.8e-8, shear 3.8e-4; rebound velocity 3e-5, spin 1.9e-4.
    The shear error scales with delta_max/r (3.3e-4, 1.1e-4, 3.5e-5 RMS over all frames at
    delta_max/r = 3.3e-3, 1.1e-3, 3.6e-4 for v = 1, 0.25, 0.0625 m/s), as a lever-arm
    convention would (probable cause, not proven: YADE's ScGeom relative velocity with
    avoidGranularRatcheting uses the radius r, ours r - delta/2, centre to contact point);
    the history rotation-vs-projection difference would scale with the normal's rotation
    instead."""
    desc = ps.two_sphere_impact(mu=0.3)
    desc["spheres"]["velocities"] = [[1.0, 0.3, 0.0], [-1.0, -0.3, 0.0]]
    y = run_yade(desc, "oblique")
    o = run_native(desc, parity="yade")
    window = assert_aligned(y, o)
    err_n, _ = rms_error(y, o, 1, "normal_force", window)
    err_t, peak_t = rms_error(y, o, 1, "shear_force", window)
    assert peak_t > 10.0  # the shear force is substantial (~70 N vs ~500 N normal)
    assert err_n < FORCE_RMS and err_t < FORCE_RMS, (err_n, err_t)
    fy, fo = y["frames"][-1], o["frames"][-1]
    err_v = rel(fo["velocities"][1], fy["velocities"][1])
    err_w = rel(fo["angular_velocities"][1], fy["angular_velocities"][1])
    assert err_v < REBOUND and err_w < REBOUND, (err_v, err_w)
    # both engines see the same stick -> slip history
    nsy = sum(c["is_sliding"] for f in y["frames"] for c in f["contacts"])
    nso = sum(c["is_sliding"] for f in o["frames"] for c in f["contacts"])
    assert abs(nsy - nso) <= 2, (nsy, nso)
    print("\noblique: RMS/peak normal %.2e shear %.2e, rebound %.2e, spin %.2e"
          % (err_n, err_t, err_v, err_w))


# ------------------------------------------------------------------------------ incline

@pytest.mark.parametrize("blocked", [True, False], ids=["pure_sliding", "slide_then_roll"])
def test_incline_parity(blocked):
    """Sphere on a 30 deg incline, mu 0.3, 0.05 s, frames every 100 steps.

    blocked=True: rotations blocked, slides throughout; friction mu*m*g*cos,
    a = g(sin - mu cos).  blocked=False: slides until t ~ 0.025 s, then rolls
    (friction 2/7 m g sin, a = 5/7 g sin).  Friction force = |shear force| on the sphere,
    acceleration = change of the down-slope (mid-step) velocity between frames / 100 dt.
    Measured (pure sliding / slide-then-roll): RMS/peak normal 1.8e-10 / 1.8e-10, friction
    1.8e-10 / 4.7e-5; max per-frame friction error 2.4e-9 / 7.9e-4 of mu m g cos (the
    latter at frame 250, the first sticking frame), max acceleration error 2.8e-9 / 2.4e-3
    of a_slide (interval 249-250, ditto); in the rolling phase the friction force agrees to
    7e-6; sliding-phase means agree to < 1e-6."""
    desc = ps.sphere_on_incline(block_rotation=blocked)
    meta = desc["meta"]
    th = meta["theory"]
    y = run_yade(desc, "incline_%s" % blocked)
    o = run_native(desc, parity="yade")
    window = assert_aligned(y, o)
    m = ps.sphere_mass(desc["spheres"]["radii"][0], desc["materials"][0]["density"])
    g = -desc["gravity"][2]
    dt_rec = desc["dt"] * desc["run"]["record_every"]
    d = np.asarray(meta["downslope"])

    err_n, fn_peak = rms_error(y, o, 0, "normal_force", window)
    err_t, ft_peak = rms_error(y, o, 0, "shear_force", window)
    assert err_n < FORCE_RMS and err_t < FORCE_RMS, (err_n, err_t)

    a, b = window
    fric = {k: np.linalg.norm(history(r, 0, "shear_force"), axis=1)[a:b + 1]
            for k, r in (("y", y), ("o", o))}
    slide = {k: np.array([any(c["is_sliding"] for c in f["contacts"])
                          for f in r["frames"]])[a:b + 1] for k, r in (("y", y), ("o", o))}
    vd = {k: np.array([np.dot(f["velocities"][0], d) for f in r["frames"]])
          for k, r in (("y", y), ("o", o))}
    # acc[k][i]: mean acceleration between frames a+i and a+i+1 (fric[k][i], fric[k][i+1])
    acc = {k: np.diff(v)[a:b] / dt_rec for k, v in vd.items()}

    # frame by frame (the brief's 1%): friction force relative to the sliding friction,
    # acceleration relative to the sliding acceleration
    f_slide = th["friction_force_over_mg"] * m * g
    ef = np.abs(fric["o"] - fric["y"]).max() / f_slide
    ea = np.abs(acc["o"] - acc["y"]).max() / abs(th["a_slide"])
    assert ef < SLIDING, "friction force differs by %.3g of mu m g cos" % ef
    assert ea < SLIDING, "acceleration differs by %.3g of a_slide" % ea

    # the sliding phase, as a whole: same frames sliding, same mean friction and acceleration
    assert np.array_equal(slide["y"][1:], slide["o"][1:]) or \
        np.count_nonzero(slide["y"] != slide["o"]) <= 1
    sl = slide["y"] & slide["o"]
    sl[0] = False  # first frame: the tangential spring is still loading
    assert sl.sum() >= 10
    fy_m, fo_m = fric["y"][sl].mean(), fric["o"][sl].mean()
    sl_acc = sl[:-1] & sl[1:]  # intervals that slide at both ends
    ay_m, ao_m = acc["y"][sl_acc].mean(), acc["o"][sl_acc].mean()
    assert abs(fo_m / fy_m - 1) < SLIDING and abs(ao_m / ay_m - 1) < SLIDING
    # sanity against rigid-body theory (not a parity criterion): both engines, 1%
    assert abs(fy_m / f_slide - 1) < 0.01 and abs(ay_m / th["a_slide"] - 1) < 0.01
    if not blocked:
        roll = ~slide["y"] & ~slide["o"]
        roll[: int(np.argmax(~slide["y"][1:])) + 5] = False  # skip the slip-stick transition
        assert roll.sum() >= 10 and th["rolls"]
        f_roll = th["friction_force_over_mg_rolling"] * m * g
        for k in ("y", "o"):
            assert abs(fric[k][roll].mean() / f_roll - 1) < 0.01
            assert abs(acc[k][roll[:-1] & roll[1:]].mean() / th["a_roll"] - 1) < 0.01
        assert abs(fric["o"][roll].mean() / fric["y"][roll].mean() - 1) < SLIDING
    print("\nincline blocked=%s: RMS/peak normal %.2e friction %.2e; max frame error friction "
          "%.2e acceleration %.2e; sliding means F %.6g/%.6g N a %.6g/%.6g m/s^2 (YADE/ours)"
          % (blocked, err_n, err_t, ef, ea, fy_m, fo_m, ay_m, ao_m))


# ------------------------------------------------------------------------------ non-parity

@pytest.mark.parametrize("e", [0.2, 0.95])
def test_damping_models_differ_from_yade(e):
    """Without parity, damping_model "edem" or "exact" rebound with the requested e, while
    YADE's Thornton polynomial realises a slightly different e.  Documented sizes (closed
    form, clipped Hertz impact): YADE's e is +0.125% off at e = 0.2, -0.20% at e = 0.95,
    <0.08% elsewhere in 0.05-0.9.  Measured here (two spheres, 600 steps per contact, so all
    models carry the same ~-0.1% dt error):
      e = 0.20: YADE 0.19983; edem -0.095%, exact -0.125% vs YADE; peak force edem -16.6%
                (its unclipped beta form damps less and turns tensile), exact +0.06%
      e = 0.95: YADE 0.94807; edem +0.203%, exact +0.202% vs YADE; peak +0.15% / +0.12%.
    Sanity checks only: the measured YADE-vs-exact difference matches the closed form to
    0.05 points, and all restitutions agree with YADE within 0.5%."""
    desc = ps.two_sphere_impact(restitution=e)
    y = run_yade(desc, "damping_%g" % e)
    v0 = 1.0
    e_y = y["frames"][-1]["velocities"][1][0] / v0
    res = {}
    for dm in ("edem", "exact"):
        o = run_native(desc, parity=None, damping_model=dm)
        assert o["damping_model"] == dm
        res[dm] = o["frames"][-1]["velocities"][1][0] / v0
    # closed-form restitution of YADE's damping with the clipped force (the same integral
    # our "exact" model inverts exactly)
    e_theory_yade = _yadeext.hertz_restitution_clipped(_yadeext.yade_damping_factor(e))
    predicted = e / e_theory_yade - 1          # exact vs YADE, dt error cancels
    measured = res["exact"] / e_y - 1
    assert abs(measured - predicted) < 5e-4, (measured, predicted)
    for dm, ev in res.items():
        assert abs(ev / e_y - 1) < 0.005, (dm, ev, e_y)
    print("\ne=%.2f: e_YADE %.5f, edem %+.3f%%, exact %+.3f%% (closed form %+.3f%%)"
          % (e, e_y, 100 * (res["edem"] / e_y - 1), 100 * measured, 100 * predicted))


def test_parity_mode_rejects_what_yade_cannot_run():
    desc = ps.two_sphere_impact()
    desc["interactions"][0]["rolling_model"] = "A"
    desc["interactions"][0]["rolling_friction"] = 0.1
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="rolling_model"):
        run_native(desc, parity="yade")
    with pytest.raises(ValueError, match="damping_model"):
        run_native(ps.two_sphere_impact(), parity="yade", damping_model="edem")
    desc = ps.two_sphere_impact()
    desc["interactions"][0]["adhesion_model"] = "jkr"
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="adhesion"):
        run_native(desc, parity=None)
    desc = ps.two_sphere_impact()
    desc["spheres"]["colour"] = [1, 2]
    with pytest.raises(ValueError, match="unknown key"):
        run_native(desc)
