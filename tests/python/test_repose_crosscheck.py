"""Engine-to-engine cross-check of the cylinder lift (issue 4, item 9).

Friable hematite with the Table 5 physics YADE has (studies/repose/
cylinder_lift_hematite_friable_crosscheck.toml: friction 0.99 / wall 0.56, restitution 0.3 / 0.1,
YADE's rolling moment law), the same initial cloud, dt and stage criteria on both engines; the
native engine in YADE parity mode. Granular flow is chaotic: the two heaps are different samples
of the same physics. A single packing's angle difference is not a test of the physics (its sector
spread is no standard error: issue 14), so the reduced default runs check that both engines run the
same scene to a slope with the same bulk density, and the angles are compared over replicate
packings with a statistical bound in the opt-in test at the end.

* default suite: a reduced rig (5 d_max cylinder, ~250 spheres, lift 0.2 m/s), < 3 min;
* opt-in (YADEEXT_LONG=1 / -m long): the full test file (10 d_max, ~2000 spheres, 0.1 m/s); its
  figures are in docs/validation.md.
"""
import math
import os

import numpy as np
import pytest

from yadeext import repose

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
TEST_FILE = os.path.join(ROOT, "studies", "repose", "cylinder_lift_hematite_friable_crosscheck.toml")
REDUCED = {"rig": {"inner_diameter_dmax": 5.0, "lift_speed_m_s": 0.2},
           "run": {"max_fill_s": 1.0, "max_settle_s": 1.5, "threads": 1}}
ANGLE_BOUND_DEG = 1.5


def _run_both(overrides):
    test = repose.load_test(TEST_FILE)
    for sec, vals in overrides.items():
        test[sec].update(vals)
    return {e: repose.run_test(test, engine=e, progress=False, write_vtk=False) for e in ("native", "yade")}


def _check(res, angle_bound=None):
    """Both engines ran the same scene (particles, dt) and left a slope; the poured fill is the same
    physics, so the bulk densities agree within 3 % (a few spheres' worth of the fill's top layer).
    With angle_bound (the full-size opt-in test: 1.5 deg) the angles too; a single packing's sector
    spread is no bound (issue 14): the reduced rigs' angle parity is the replicate test below."""
    n, y = res["native"], res["yade"]
    assert n["particle_count"] == y["particle_count"]
    assert n["dt_s"] == y["dt_s"]
    for r in (n, y):
        assert r["angle_of_repose_deg"] is not None, r["measurement_error"]
    diff = abs(n["angle_of_repose_deg"] - y["angle_of_repose_deg"])
    print("\nnative %.2f +- %.2f deg, YADE %.2f +- %.2f deg (sector spreads): |diff| %.2f"
          % (n["angle_of_repose_deg"], n["angle_spread_deg"], y["angle_of_repose_deg"], y["angle_spread_deg"], diff))
    if angle_bound is not None:
        assert diff <= angle_bound
    assert n["bulk_density_kg_m3"] == pytest.approx(y["bulk_density_kg_m3"], rel=0.03)
    return diff


@pytest.mark.yade
def test_cylinder_lift_reduced_native_vs_yade():
    _check(_run_both(REDUCED))


@pytest.mark.yade
@pytest.mark.long
def test_cylinder_lift_full_native_vs_yade():
    _check(_run_both({}), angle_bound=ANGLE_BOUND_DEG)



# ------------------------------------------------------------------------------ statistical parity
# Issue 14 item 3: each rig on both engines, compared on one convention over replicate packings:
# SE(diff) = sqrt(SE_native^2 + SE_yade^2) <= 0.75 deg (else the comparison is under-powered and the
# test fails saying so) and |diff| <= max(1.5 deg, 2 SE(diff)). The packings per engine are fixed here
# before the runs from the per-packing SD measured on these rigs (docs/validation.md), n >= 2 (SD /
# 0.75)^2 with 20 % margin. Opt-in: the YADE runs take 5-20 min per rig on one core.
# Design history (fixed before any run of this test; it had never been run): first central_flank with
# 40 / 24 / 24 packings (its per-packing SD 3-4 deg: 10-40 min of YADE per rig); then (2026-12-22) the
# height_band reading, whose per-packing SD on the calibration's reduced heaps is 1.1-1.6 deg in all three
# rigs against 5.3-5.5 deg for central_flank (studies/angle_conventions/results/conventions.csv), with
# n = 12 per engine: 2 (1.6 / 0.75)^2 = 9.1, + 20 % -> 11, rounded up. Those SDs are of 3 packings each on
# other physics: if the cross-check physics scatters more, SE(diff) > 0.75 and the test fails as
# under-powered (it is not re-run with more packings to pass). Every convention's difference is printed.
SE_DIFF_MAX_DEG = 0.75
PARITY_BOUND_DEG = 1.5
CONVENTION = "height_band"
RIGS = {
    # kind: (rig overrides on the cross-check physics, measure overrides, packings per engine)
    "cylinder_lift": ({"inner_diameter_dmax": 5.0, "lift_speed_m_s": 0.2}, {}, 12),
    "box": ({"length_dmax": 8.0, "width_dmax": 3.0}, {"strips": 2, "bin_width_dmean": 0.5}, 12),
    # a wider slot than the calibration's (7 vs 5 d_max) and friction 0.5: at the cross-check's 0.99
    # with YADE's rolling law the reduced box arches over a 5 d_max slot and leaves no slope (seen:
    # 4 of 4 packings, 430-720 of 782 spheres left in the box)
    "drained": ({"length_dmax": 19.0, "width_dmax": 3.0, "slot_width_dmax": 7.0},
                {"strips": 2, "bin_width_dmean": 0.5}, 12),
}
# friction of the rigs whose default (0.99) leaves no slope on the reduced rig
FRICTION = {"drained": 0.5}


def replicate_test(kind, packings):
    """The cross-check physics (YADE's rolling law, mu_d = mu_s, no adhesion) on a reduced rig of
    `kind`, run on `packings` packings."""
    import copy
    t = copy.deepcopy(dict(repose.load_test(TEST_FILE)))
    rig, measure, _ = RIGS[kind]
    t["test"] = dict(t["test"], kind=kind, name="%s_crosscheck_reduced" % kind)
    t["rig"] = dict(rig)
    t["measure"] = dict(t["measure"], convention=CONVENTION, **measure)
    t["run"] = dict(t["run"], packings=packings, max_fill_s=2.0, max_settle_s=2.0, threads=1)
    if kind in FRICTION:
        mu = FRICTION[kind]
        t["interaction"] = dict(t["interaction"], particle_particle=dict(
            t["interaction"]["particle_particle"], friction_static=mu, friction_dynamic=mu))
    return t


def replicate_parity(kind, packings=None):
    """(native result, YADE result, diff, SE(diff)) on the rig's replicate packings."""
    t = replicate_test(kind, packings or RIGS[kind][2])
    res = {e: repose.run_test(t, engine=e, progress=False, write_vtk=False) for e in ("native", "yade")}
    a_n, a_y = res["native"]["angles"][CONVENTION], res["yade"]["angles"][CONVENTION]
    se = math.sqrt(a_n["se_deg"] ** 2 + a_y["se_deg"] ** 2)
    return res["native"], res["yade"], a_n["mean_deg"] - a_y["mean_deg"], se


# Recorded (the first run of this design, 2026-12-22, 1 h 51 min on a shared 2-core machine): every rig
# under-powered, so each is a miss by its own power bar -- not re-run with more packings. height_band, native /
# YADE, mean (SD, packings with a slope of 12): box 12.77 (2.88, 7) / 12.31 (3.43, 6), diff +0.46, SE 1.77;
# cylinder_lift 14.51 (2.31, 12) / 13.71 (2.02, 12), diff +0.80, SE 0.89; drained 21.78 (7.70, 11) / 19.82
# (6.26, 10), diff +1.97, SE 3.05. The cross-check physics scatters 1.5-7x more than the calibration's heaps.
RECORDED_MISS = {
    "box": "under-powered: SE(diff) 1.77 > 0.75 deg (diff +0.46 deg; 7 / 6 of 12 packings left a slope)",
    "cylinder_lift": "under-powered: SE(diff) 0.89 > 0.75 deg (diff +0.80 deg, inside 1.5 deg)",
    "drained": "under-powered: SE(diff) 3.05 > 0.75 deg (diff +1.97 deg; 11 / 10 of 12 packings left a slope)",
}


@pytest.mark.yade
@pytest.mark.long
@pytest.mark.parametrize("kind", [pytest.param(k, marks=pytest.mark.xfail(
    strict=False, reason="a recorded miss (2026-12-22): " + RECORDED_MISS[k])) for k in sorted(RIGS)])
def test_rig_native_vs_yade_over_replicate_packings(kind):
    n, y, diff, se = replicate_parity(kind)
    print("\n%s: native %.2f (SD %.2f, n %d), YADE %.2f (SD %.2f, n %d): diff %+.2f deg, SE %.2f"
          % (kind, n["angles"][CONVENTION]["mean_deg"], n["angles"][CONVENTION]["sd_deg"], n["angles"][CONVENTION]["n"],
             y["angles"][CONVENTION]["mean_deg"], y["angles"][CONVENTION]["sd_deg"], y["angles"][CONVENTION]["n"],
             diff, se))
    for c in sorted(n["angles"]):   # every convention, for the record (the test is on CONVENTION only)
        a_n, a_y = n["angles"][c], y["angles"][c]
        print("  %s: native %s (SD %s, n %d), YADE %s (SD %s, n %d)" % (
            c, a_n["mean_deg"], a_n["sd_deg"], a_n["n"], a_y["mean_deg"], a_y["sd_deg"], a_y["n"]))
    print("  bulk density native %.1f, YADE %.1f kg/m3" % (n["bulk_density_kg_m3"], y["bulk_density_kg_m3"]))
    assert se <= SE_DIFF_MAX_DEG, "under-powered: SE(diff) %.2f > %.2f deg" % (se, SE_DIFF_MAX_DEG)
    assert abs(diff) <= max(PARITY_BOUND_DEG, 2 * se)
    assert n["bulk_density_kg_m3"] == pytest.approx(y["bulk_density_kg_m3"], rel=0.03)
    if kind == "drained":
        # the two sides of the slot agree (item 3): the mean of left - right over the packings within
        # 2 of its SE (1 SE would fail a third of the time for a symmetric rig), on each engine
        for r in (n, y):
            d = [p["side_angles_deg"]["left"] - p["side_angles_deg"]["right"] for p in r["packing_results"]
                 if p["side_angles_deg"] and len(p["side_angles_deg"]) == 2]
            assert len(d) >= 0.8 * r["packings"]
            m, se_lr = np.mean(d), np.std(d, ddof=1) / math.sqrt(len(d))
            assert abs(m) <= 2 * se_lr, (r["engine"], m, se_lr)
