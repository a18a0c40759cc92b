"""Engine-to-engine cross-check of the cylinder lift (issue 4, item 9).

Friable hematite with the Table 5 physics YADE has (studies/repose/
cylinder_lift_hematite_friable_crosscheck.toml: friction 0.99 / wall 0.56, restitution 0.3 / 0.1,
YADE's rolling moment law), the same initial cloud, dt and stage criteria on both engines; the
native engine in YADE parity mode. Granular flow is chaotic: the two heaps are different samples
of the same physics, so the criterion is statistical -- the angles agree within 1.5 deg or within
the larger of the two sector spreads, whichever is larger (the issue's bound).

* default suite: a reduced rig (5 d_max cylinder, ~250 spheres, lift 0.2 m/s), < 3 min;
* opt-in (YADEEXT_LONG=1 / -m long): the full test file (10 d_max, ~2000 spheres, 0.1 m/s); its
  figures are in docs/validation.md.
"""
import os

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


def _check(res):
    n, y = res["native"], res["yade"]
    assert n["particle_count"] == y["particle_count"]
    assert n["dt_s"] == y["dt_s"]
    for r in (n, y):
        assert r["angle_of_repose_deg"] is not None, r["measurement_error"]
    bound = max(ANGLE_BOUND_DEG, n["angle_spread_deg"], y["angle_spread_deg"])
    diff = abs(n["angle_of_repose_deg"] - y["angle_of_repose_deg"])
    msg = ("native %.2f +- %.2f deg, YADE %.2f +- %.2f deg: |diff| %.2f > %.2f"
           % (n["angle_of_repose_deg"], n["angle_spread_deg"], y["angle_of_repose_deg"],
              y["angle_spread_deg"], diff, bound))
    assert diff <= bound, msg
    # the poured fill is the same physics too: bulk densities within 3 % (a few spheres' worth of
    # the fill's top layer)
    assert n["bulk_density_kg_m3"] == pytest.approx(y["bulk_density_kg_m3"], rel=0.03)
    return diff, bound


@pytest.mark.yade
def test_cylinder_lift_reduced_native_vs_yade():
    _check(_run_both(REDUCED))


@pytest.mark.yade
@pytest.mark.long
def test_cylinder_lift_full_native_vs_yade():
    _check(_run_both({}))
