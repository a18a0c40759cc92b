"""Adhesion on YADE's integrator (yadeext.yade.adhesion_extension): JKR and the adhesive-distance
laws added to a YADE scene by a PyRunner that calls the project's C++ kernels every step.

(a) The kernel binding (`_yadeext.adhesive_normal_batch`) equals the analytic JKR force, the pull-off
    and break points of core/analytic.py (no YADE).
(b) JKR pull-off and break on YADE: two spheres (r = 1 mm, E = 10 MPa, per-surface gamma 0.25 J/m^2,
    restitution 1 so YADE adds no dashpot), one fixed, the other pressed to 0.4 delta_c and drawn
    away at 0.1 mm/s (1e-9 m a step, 0.04 % of delta_c). The total force on the moving sphere (YADE's
    Hertz from its interaction + the extension's force) is compared with theory: pull-off force
    F_c = 1.5 pi w R* and break overlap delta_c = -(3/4)(pi^2 w^2 R*/E*^2)^(1/3) within 0.5 % (the
    issue's bound), and the whole force-overlap curve within 0.5 % of F_c.
(c) Constant adhesive distance on YADE: the attraction f m_ref g acts across the gap up to d_a and
    stops beyond it, as the native kernel says.
(d) An adhesive particle-wall pair is refused before anything runs.
"""
import math

import numpy as np
import pytest

from parity_frames import needs_yade, require_yade
from yadeext import _yadeext, analytic
from yadeext.description import parity_scenes as ps
from yadeext.yade import yade_runner
from yadeext.yade.yade_runner import UnsupportedPhysicsError

TOL = 0.005      # the 0.5 %
R = 1e-3
MAT = dict(ps.SOFT)
GAMMA = 0.25     # per surface: w = 2 gamma = 0.5 J/m^2
W = 2 * GAMMA
R_EFF = R / 2
E_EFF = 1.0 / (2 * (1 - MAT["poisson_ratio"] ** 2) / MAT["young_modulus"])
DELTA_C = -analytic.jkr_break_overlap(W, R_EFF, E_EFF)   # > 0
F_C = analytic.jkr_pulloff_force(W, R_EFF)


def _jkr_params():
    p = _yadeext.AdhesionParams()
    p.model = "jkr"
    p.work_of_adhesion = W
    return p


def test_batch_kernel_equals_the_analytic_jkr_curve_and_its_break():
    d = np.linspace(0.9 * DELTA_C, -0.999 * DELTA_C, 41)
    res = _yadeext.adhesive_normal_batch(_jkr_params(), E_EFF, np.full(d.size, R_EFF), d,
                                         np.ones(d.size, dtype=np.int64), np.zeros(d.size), 9.81)
    want = np.array([analytic.jkr_force(x, W, R_EFF, E_EFF) for x in d])
    assert np.max(np.abs(res["force"] - want)) < 1e-9 * F_C
    assert np.all(res["attached"] == 1)
    # past the break: detached, no force, the loop energy released once
    past = _yadeext.adhesive_normal_batch(_jkr_params(), E_EFF, np.array([R_EFF]), np.array([-1.001 * DELTA_C]),
                                          np.array([1]), np.zeros(1), 9.81)
    assert past["force"][0] == 0.0 and past["attached"][0] == 0 and past["released"][0] > 0
    # approaching from a gap: nothing before contact
    gap = _yadeext.adhesive_normal_batch(_jkr_params(), E_EFF, np.array([R_EFF]), np.array([-0.5 * DELTA_C]),
                                         np.array([0]), np.zeros(1), 9.81)
    assert gap["force"][0] == 0.0 and gap["attached"][0] == 0
    assert _yadeext.adhesion_interaction_gap(_jkr_params(), R_EFF, E_EFF) == pytest.approx(DELTA_C, rel=1e-12)
    with pytest.raises(ValueError, match="one length"):
        _yadeext.adhesive_normal_batch(_jkr_params(), E_EFF, np.ones(2), np.ones(3), np.ones(2, dtype=np.int64),
                                       np.ones(2), 9.81)


def _pull_scene(adhesion, delta0, v=1e-4, dt=1e-5, travel=None):
    """Sphere 0 fixed at the origin, sphere 1 at overlap delta0 along +x, drawn away at v (both
    kinematic: blocked in every degree of freedom, sphere 1 with its velocity)."""
    travel = travel if travel is not None else delta0 + 1.3 * DELTA_C
    x1 = 2 * R - delta0
    return {"name": "adhesion_pull", "gravity": [0.0, 0.0, 0.0], "dt": dt, "materials": [MAT],
            "interactions": [{"materials": [MAT["name"], MAT["name"]], "restitution": 1.0, "friction_static": 0.3,
                              "adhesion": adhesion}],
            "spheres": {"centers": [[0.0, 0.0, 0.0], [x1, 0.0, 0.0]], "radii": [R, R],
                        "materials": [MAT["name"]] * 2, "velocities": [[0.0, 0.0, 0.0], [v, 0.0, 0.0]],
                        "blocked_dofs": ["xyzXYZ", "xyzXYZ"]},
            "walls": [], "run": {"steps": int(math.ceil(travel / (v * dt))), "record_every": 1}}


def _run_extended(desc):
    require_yade()
    return yade_runner.run_yade(desc, threads=1, timeout=600, adhesion_extension=True, record_extension_forces=True)


def _force_curve(out):
    """(overlap at the positions the force was computed from, total x force on sphere 1) per frame:
    YADE's own contact force plus the extension's (both from the previous frame's positions)."""
    fr = out["frames"]
    ov, f = [], []
    for prev, cur in zip(fr[:-1], fr[1:]):
        x0, x1 = np.array(prev["positions"][0]), np.array(prev["positions"][1])
        ov.append(2 * R - np.linalg.norm(x1 - x0))
        yade_f = sum(c["normal_force"][0] + c["shear_force"][0] for c in cur["contacts"])
        f.append(yade_f + cur["adhesion_extension_force"][1][0])
    return np.array(ov), np.array(f)


@needs_yade
@pytest.mark.yade
def test_jkr_pulloff_and_break_on_yade_match_theory():
    out = _run_extended(_pull_scene({"model": "jkr", "surface_energy": GAMMA}, 0.4 * DELTA_C))
    # the run went through the extension (not YADE alone: YADE has no JKR)
    ext = out["adhesion_extension"]
    assert ext is not None and ext["steps"] == out["steps"]
    ov, f = _force_curve(out)
    on = f != 0.0
    pulloff = -f.min()
    assert abs(pulloff - F_C) / F_C < TOL, (pulloff, F_C)
    last = int(np.flatnonzero(on)[-1])
    break_overlap = ov[last]
    assert abs(-break_overlap - DELTA_C) / DELTA_C < TOL, (break_overlap, DELTA_C)
    assert not on[last + 1:].any()     # detached for good
    # the whole curve: YADE's Hertz plus the extension's correction is the JKR force
    want = np.array([analytic.jkr_force(x, W, R_EFF, E_EFF) for x in ov[on]])
    assert np.max(np.abs(f[on] - want)) < TOL * F_C
    # one hysteresis loop released at the break
    assert ext["released_J"] == pytest.approx(analytic.jkr_loop_energy(W, R_EFF, E_EFF), rel=1e-6)


@needs_yade
@pytest.mark.yade
def test_constant_adhesive_distance_on_yade_acts_across_the_gap_only():
    d_a, frac = 20e-6, 0.5
    m = MAT["density"] * 4 / 3 * math.pi * R ** 3
    scene = _pull_scene({"model": "constant", "adhesive_distance": d_a, "force_fraction": frac},
                        2e-6, v=1e-3, dt=1e-5, travel=2e-6 + 1.5 * d_a)
    out = _run_extended(scene)
    ov, f = _force_curve(out)
    want = frac * m * 9.81          # zero-g scene: the kernel's nominal 9.81
    gap = (ov < 0) & (ov > -d_a)
    assert gap.sum() > 10
    assert np.allclose(f[gap], -want, rtol=1e-9)
    assert np.all(f[ov < -d_a - 1e-9] == 0.0)
    # in contact: Hertz minus the attraction
    touch = ov > 0
    hertz = 4 / 3 * E_EFF * np.sqrt(R_EFF) * ov[touch] ** 1.5
    assert np.allclose(f[touch], hertz - want, rtol=1e-6, atol=1e-12)


def test_adhesive_particle_wall_pair_is_refused_before_running():
    desc = ps.dmt_sphere_wall_approach()
    desc["interactions"][0]["adhesion"] = {"model": "jkr", "surface_energy": GAMMA}
    with pytest.raises(UnsupportedPhysicsError, match="sphere-sphere pairs only"):
        yade_runner.run_yade(desc, adhesion_extension=True)
    # and without the extension YADE refuses JKR as before
    with pytest.raises(UnsupportedPhysicsError, match="JKR"):
        yade_runner.run_yade(_pull_scene({"model": "jkr", "surface_energy": GAMMA}, 1e-7))


# ------------------------------------------------------------------------------ (e) adhesive heap
# A cohesive heap on YADE + the extension against the native engine (opt-in: -m long). The scene is
# parity_scenes.dmt_pile's column collapse (500 mobile spheres of r = 5 mm on a rough floor of fixed
# spheres) with JKR between the spheres (per-surface gamma for a Bond number of 2 by DMT's pull-off;
# JKR's is 3/4 of it) and a floor plane of its own material without adhesion (the extension handles
# sphere-sphere pairs; the heap sticks to the floor through the fixed spheres). Statistical bound of
# issue 14 item 3: the cone angle's mean over HEAP_SEEDS packings per engine, SE(diff) <= 0.75 deg,
# |diff| <= max(1.5 deg, 2 SE(diff)). The engines differ by construction where the extension says so
# (YADE's Coulomb load and dashpot): a miss is reported, not widened.
HEAP_SEEDS = 8
HEAP_SE_MAX = 0.75
HEAP_BOUND = 1.5


def jkr_pile(seed, n=500):
    desc = ps.dmt_pile(n=n, seed=seed, duration=0.5)
    mat = desc["materials"][0]
    floor = dict(mat, name="floor")
    gamma = desc["meta"]["gamma"]
    it = desc["interactions"][0]
    desc["materials"] = [mat, floor]
    desc["interactions"] = [dict(it, adhesion={"model": "jkr", "surface_energy": gamma}),
                            dict(it, materials=[mat["name"], "floor"], adhesion={"model": "none"})]
    desc["walls"][0]["material"] = "floor"
    return desc


def _cone(out, desc):
    n = desc["meta"]["n_mobile"]
    f = out["frames"][-1]
    r = np.array(desc["spheres"]["radii"])
    return ps.heap_angle(np.array(f["positions"])[:n], r[:n], base=2.0 * float(r[n:].mean()))["cone_deg"]


@needs_yade
@pytest.mark.yade
@pytest.mark.long
def test_jkr_heap_on_yade_extension_matches_the_native_engine():
    from yadeext.core.native_runner import run_native
    ang = {"yade": [], "native": []}
    cost = []
    for seed in range(HEAP_SEEDS):
        desc = jkr_pile(seed)
        y = yade_runner.run_yade(desc, threads=1, timeout=3000, adhesion_extension=True)
        ang["yade"].append(_cone(y, desc))
        cost.append(y["adhesion_extension"]["pass_time_per_step_s"])
        ang["native"].append(_cone(run_native(desc), desc))
    my, mn = np.mean(ang["yade"]), np.mean(ang["native"])
    se = math.sqrt(np.var(ang["yade"], ddof=1) / HEAP_SEEDS + np.var(ang["native"], ddof=1) / HEAP_SEEDS)
    print("\nJKR heap, %d seeds: YADE+extension %.2f deg (SD %.2f), native %.2f deg (SD %.2f); diff %+.2f, "
          "SE %.2f; extension %.2f ms/step" % (HEAP_SEEDS, my, np.std(ang["yade"], ddof=1), mn,
                                               np.std(ang["native"], ddof=1), mn - my, se, 1e3 * np.mean(cost)))
    assert se <= HEAP_SE_MAX, "under-powered: SE(diff) %.2f > %.2f deg" % (se, HEAP_SE_MAX)
    assert abs(mn - my) <= max(HEAP_BOUND, 2 * se), ang
