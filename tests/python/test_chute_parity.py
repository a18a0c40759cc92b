"""The transfer chute at reduced size on both engines (issue 13 item 4): outflow rate, native vs YADE.

Design (written before the recorded runs; docs/validation.md, "The chute on both engines"):

* Rig: studies/equipment/transfer_chute/parity.toml, the chute shortened and narrowed (a 0.2 m slice,
  a 0.5 m hood, a 0.15 m drop, a 0.35 m spoon, a 0.2 m receiving belt), the 60/40 canga/friable-hematite
  blend (Table 4 sizes, 20-50 mm) at 6 kg/s, Hertz-Mindlin with mu_d = mu_s (0.5 between particles,
  0.56 on steel), e 0.3, no rolling resistance, no adhesion: physics YADE 2023.02a runs. The native engine runs in YADE parity mode (damping "yade" for
  every pair, leapfrog, R* = r on walls).
* Feed: per realisation one schedule (equipment/yade_chute.feed_schedule, seed = realisation): a single
  layer resting on the feeding belt at belt speed, inserted just before the pulley at chunk times; both
  engines insert exactly these spheres after the same steps (paired realisations).
* Quantity: Q_e,r = the mass the outflow sink removed during the steady window [T_0, T] / (T - T_0), per
  engine e and realisation r. T_0 from a first pair of runs of this rig (seed 1, 1.3 s, both engines):
  the outflow begins at ~0.73 s and the hold-up M(t) is flat (within 0.1 kg of ~4.7 kg) from ~1.1 s;
  T_0 = 1.1 s.
* The blockage rule of parity.toml starts after the start-up (detect_after_s 1.1 s): a first run with
  0.6 s flagged YADE's filling chute as blocked (outflow not yet begun), a fault of the rule's settings.
* Bound, stated before the runs: with Delta_r = Q_yade,r - Q_native,r (paired), mean Delta and SE =
  sd(Delta_r) / sqrt(R): |mean Delta| <= max(0.05 x mean Q_native, 2 SE). 5 %: the engines are not
  identical even with the same physics (YADE gives a sphere one contact per facet on a shared edge of the
  pulley's and the arcs' panels, this engine one), and a rate over a short window carries the feed's
  lumpiness; 2 SE: the realisations' own scatter of the difference (with R = 3 a loose bound, the 5 %
  floor is the one that bites unless the scatter is large).
* Also, each engine: its mean Q over the realisations within 20 % of the inflow rate over the window
  (the window is steady: neither engine still filling nor jammed); neither blocked by the study's rule;
  both fed exactly the schedule (mass equal to round-off); mass balance in = out + spilled + in system
  to 1e-9 kg; no new sphere overlapping one already there by more than 1 % of its radius.
* Cost: YADE's seconds per step and particle-steps per second are printed (docs/equipment.md records them).

Default (since 2026-12-22): the rig's 6 kg/s, R = 3 realisations of T = 3.0 s, T_0 = 1.2 s, ~4 min. Long
(@pytest.mark.long): the same with R = 8; and the first default, R = 3 of T = 2.5 s at half the rate (3 kg/s,
T_0 = 1.1 s).

Changed after seeing a result (2026-12-22): the first default (3 kg/s, window [1.1, 2.5] s) failed on the
machine-independent bits (docs/architecture.md, "Portable bits"): mean Delta -7.4 % of native, SE 3.0 %,
bound 6.0 % (2 SE). Ten more realisations of it (seeds 4-13, run to find out, not as a test) read -3.0 %,
SE 1.7 %; all 13: about -4.0 %, SE ~1.6 %: within 5 %, but too near it for R = 3 to decide, and its window
is not steady (each engine's outflow 86-89 % of the inflow: the spoon still fills), which the design asks
for and the 20 % check was too lax to catch. The default now uses the long test's steady rig (outflow
92-97 % of the inflow; +0.09 %, SE 2.0 % with R = 5 on the old bits); statistic and bound unchanged.

Recorded runs: the first (T = 1.5 s, a 0.4 s window, 3 kg/s) passed only on its 2 SE term: Q_native 3.24,
2.19, 3.06, Q_yade 2.15, 2.50, 2.43 kg/s (inflow 2.9), mean Delta -16.6 % of native, SE 14.6 %: a sink
that takes lumps in surges makes a 0.4 s window's rate too noisy to test 5 %. Before the next run the
window was lengthened to 1.4 s (T = 2.5 s); the statistic and the bound were kept.

History of the rig before the recorded runs (none of them compared the engines' outflow): a 0.12 m slice
jammed 50 mm lumps against a side wall; a hood reaching 25 deg upstream came within 56 mm of the pulley
and wedged a lump; the chute's EDEM-damping time step run with YADE's damping (twice as strong at e = 0.1)
threw lumps into each other: dt is now computed for YADE's damping and e is 0.3; a feed dropped from a box
2.2 d_max high met overlaps of up to 2 radii on YADE: the feed is now a single layer on the belt.
"""
import math
import os

import numpy as np
import pytest

from yadeext.equipment import study as eq
from yadeext.equipment import yade_chute as yc

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
STUDY = os.path.join(ROOT, "studies", "equipment", "transfer_chute", "parity.toml")


def _window_rate(series, t0, t1):
    t = np.array([r["t_s"] for r in series])
    mo = np.array([r["mass_out_kg"] for r in series])
    mi = np.array([r["mass_fed_kg"] for r in series])
    k0 = int(np.argmin(np.abs(t - t0)))
    k1 = int(np.argmin(np.abs(t - t1)))
    span = t[k1] - t[k0]
    return (mo[k1] - mo[k0]) / span, (mi[k1] - mi[k0]) / span


def _pair(duration_s, seed, rate_kg_s=None):
    st = eq.load_study(STUDY)
    st["run"]["duration_s"] = duration_s
    if rate_kg_s is not None:
        st["feed"]["mass_rate_kg_s"] = rate_kg_s
    st["feed"]["seed"] = seed
    dev = yc.parity_device(st)
    sched = yc.feed_schedule(st, dev)
    nat = yc.run_point_native_schedule(st, sched, dev)
    yad = yc.run_point_yade(st, None, progress=False, schedule=sched, dev=yc.parity_device(st), timeout=900)
    return st, sched, nat, yad


def _check(duration_s, t0, seeds, rate_kg_s=None):
    import time
    rows = []
    for seed in seeds:
        w0 = time.perf_counter()
        st, sched, nat, yad = _pair(duration_s, seed, rate_kg_s)
        print("\n  seed %d: pair of runs %.0f s wall (native %.0f s, YADE %.0f s)"
              % (seed, time.perf_counter() - w0, nat["wall_time_s"], yad["wall_time_s"]))
        fed = sum(sched["masses_kg"])
        for res in (nat, yad):
            assert res["mass_in_kg"] == pytest.approx(fed, rel=1e-12)
            assert abs(res["mass_balance_error_kg"]) < 1e-9
            assert res["insertion_overlap_max_fraction"] <= 0.01, res["engine"]
            assert not res["blocked"], res["engine"]
        qn, qin = _window_rate(nat["series"], t0, duration_s)
        qy, qin_y = _window_rate(yad["series"], t0, duration_s)
        assert qin == pytest.approx(qin_y, rel=1e-12)
        rows.append((seed, qn, qy, qin, yad["seconds_per_step"], yad["particle_steps_per_s"], nat["seconds_per_step"],
                     nat["particle_steps_per_s"], nat["hold_up_mean_kg"], yad["hold_up_mean_kg"], yad["particles"]))
    q_n = np.array([r[1] for r in rows])
    q_y = np.array([r[2] for r in rows])
    q_in = np.array([r[3] for r in rows])
    d = q_y - q_n
    se = float(np.std(d, ddof=1) / math.sqrt(len(d)))
    bound = max(0.05 * float(q_n.mean()), 2.0 * se)
    print("\nchute parity, T = %.2f s, window [%.2f, %.2f] s" % (duration_s, t0, duration_s))
    for r in rows:
        print("  seed %d: Q_native %.3f  Q_yade %.3f  inflow %.3f kg/s | hold-up mean native %.3f yade %.3f kg | "
              "YADE %.3g s/step %.3g p-steps/s (max %d particles), native %.3g s/step %.3g p-steps/s"
              % (r[0], r[1], r[2], r[3], r[8], r[9], r[4], r[5], r[10], r[6], r[7]))
    print("  mean Delta %.4f kg/s (%.2f %% of native), SE %.4f, bound %.4f" % (d.mean(), 100 * d.mean() / q_n.mean(),
                                                                              se, bound))
    for q in (q_n, q_y):
        assert abs(q.mean() / q_in.mean() - 1.0) <= 0.2
    assert abs(d.mean()) <= bound


@pytest.mark.yade
def test_chute_outflow_native_vs_yade():
    _check(3.0, 1.2, (1, 2, 3))


@pytest.mark.yade
@pytest.mark.long
def test_chute_outflow_native_vs_yade_long():
    _check(3.0, 1.2, (1, 2, 3, 4, 5, 6, 7, 8))


@pytest.mark.yade
@pytest.mark.long
def test_chute_outflow_native_vs_yade_half_rate():
    """The first default (3 kg/s, window [1.1, 2.5] s, whose spoon still fills): kept opt-in for the record."""
    _check(2.5, 1.1, (1, 2, 3), rate_kg_s=3.0)


def test_study_on_yade_refuses_physics_yade_lacks():
    st = eq.load_study(os.path.join(ROOT, "studies", "equipment", "transfer_chute", "study.toml"))
    with pytest.raises(yc.UnsupportedPhysicsError, match="friction_dynamic|rolling_model|adhesion"):
        yc.check_yade_runnable(st)


def test_feed_schedule_is_a_single_layer_at_belt_speed():
    st = eq.load_study(STUDY)
    st["run"]["duration_s"] = 0.5
    sched = yc.feed_schedule(st)
    x = np.array(sched["centers"])
    r = np.array(sched["radii"])
    t = np.array(sched["t_s"])
    V = st["geometry"]["belt_speed_m_s"]
    assert np.all(x[:, 2] == r)                                   # resting on the belt
    assert np.all(np.array(sched["velocities"]) == [V, 0.0, 0.0])
    # in the belt's frame nothing moves: no two spheres overlap there
    xi = x[:, 0] - V * t
    for i in range(len(r)):
        d = np.sqrt((xi - xi[i]) ** 2 + (x[:, 1] - x[i, 1]) ** 2 + (r - r[i]) ** 2)
        d[i] = np.inf
        assert np.all(d >= r + r[i])
    # the mass rate: fed by t = due to one particle
    due = st["feed"]["mass_rate_kg_s"] * t[-1]
    assert abs(sum(np.array(sched["masses_kg"])[t <= t[-1]]) - due) <= max(sched["masses_kg"]) + 1e-12
    st["feed"]["mass_rate_kg_s"] = 200.0
    with pytest.raises(ValueError, match="feed.mass_rate_kg_s = 200 is more than one layer"):
        yc.feed_schedule(st)


@pytest.mark.yade
def test_yadeext_study_on_yade_writes_the_folder(tmp_path):
    """`yadeext study parity.toml --engine yade` on a 0.25 s cut: exit 0, the common summary keys, the
    time series, the flows plot and report.md; mass balance exact; the feed is the schedule's."""
    from study_scripts import run_study_on_yade
    text = open(STUDY).read().replace("duration_s = 2.0 ", "duration_s = 0.25 ")
    assert "duration_s = 0.25" in text
    p = tmp_path / "parity.toml"
    p.write_text(text)
    out = tmp_path / "out"
    _, summary = run_study_on_yade(p, out, ROOT)
    n = summary["nominal"]
    assert n["simulated_s"] == pytest.approx(0.25, abs=0.006)
    assert abs(n["mass_balance_error_kg"]) < 1e-9 and n["inserted"] == n["scheduled"] > 20
    for f in ("nominal/timeseries.csv", "nominal/flows.png", "nominal/summary.json", "report.md"):
        assert (out / f).is_file(), f
    assert "on YADE" in (out / "report.md").read_text()


@pytest.mark.yade
def test_yade_facet_belt_drags_a_resting_sphere_as_friction_predicts():
    """YADE's belt (facets carrying the belt's velocity, put back every step): a sphere set at rest on a
    1 m/s belt (mu 0.5) slides, then rolls at 2V/7 (bound 1 %, as test_belt.py's native check), and the
    belt's facets end where they began (the sphere rests on them at z = r within 1 % of r)."""
    from yadeext.yade.yade_runner import run_yade_flow
    V, r, mu = 1.0, 0.01, 0.5
    desc = {"gravity": [0.0, 0.0, -9.81], "dt": 1e-5,
            "materials": [{"name": "ore", "density": 2600.0, "young_modulus": 2e7, "poisson_ratio": 0.3},
                          {"name": "belt", "density": 1200.0, "young_modulus": 2e7, "poisson_ratio": 0.3}],
            "interactions": [{"materials": ["ore", "belt"], "restitution": 0.3, "friction_static": mu,
                              "friction_dynamic": mu},
                             {"materials": ["ore", "ore"], "restitution": 0.3, "friction_static": mu,
                              "friction_dynamic": mu}],
            "spheres": {"centers": [[0.0, 0.0, r]], "radii": [r], "materials": ["ore"]},
            "walls": [{"type": "mesh", "vertices": [[-1, -1, 0], [3, -1, 0], [3, 1, 0], [-1, 1, 0]],
                       "triangles": [[0, 1, 2], [0, 2, 3]], "material": "belt"}],
            "run": {"steps": 1, "record_every": 1}}
    t_stick = 2 * V / (7 * mu * 9.81)
    flow = {"duration_s": 2.0 * t_stick, "chunk_steps": 100, "belts": [{"wall": 0, "velocity": [V, 0.0, 0.0]}],
            "rotations": [], "sinks": [], "hold_up_x_range": [-1.0, 3.0],
            "schedule": {"t_s": [0.0], "centers": [[0.0, 0.0, r]], "radii": [r], "materials": ["ore"],
                         "velocities": [[0.0, 0.0, 0.0]]}}
    res = run_yade_flow(desc, flow, timeout=300)
    vx = res["final"]["velocities"][0][0]
    z = res["final"]["positions"][0][2]
    print("\nYADE facet belt: final vx %.5f m/s vs 2V/7 = %.5f; z %.6f (r %.3f)" % (vx, 2 * V / 7, z, r))
    assert vx == pytest.approx(2 * V / 7, rel=0.01)
    assert z == pytest.approx(r, rel=0.01)


@pytest.mark.yade
def test_yade_torque_of_a_resting_load_on_a_rotating_mesh_is_the_analytic_moment():
    """flow_worker's torque record (the YADE side of a shaft's torque: the roller screen's parity): a square
    plate of two facets turning about the y axis through the origin under a RotationEngine (5e-4 rad/s: it
    turns, the load stays put), a sphere resting on it at x = 0.12 m: the torque about the axis read over the
    last chunk (every step) is m g x within 1e-4, as test_belt.py's native check."""
    from yadeext.yade.yade_runner import run_yade_flow
    r, x, rho = 0.01, 0.12, 2600.0
    desc = {"gravity": [0.0, 0.0, -9.81], "dt": 1e-5,
            "materials": [{"name": "ore", "density": rho, "young_modulus": 2e7, "poisson_ratio": 0.3},
                          {"name": "steel", "density": 7800.0, "young_modulus": 2e8, "poisson_ratio": 0.3}],
            "interactions": [{"materials": ["ore", "steel"], "restitution": 0.3, "friction_static": 0.8,
                              "friction_dynamic": 0.8},
                             {"materials": ["ore", "ore"], "restitution": 0.3, "friction_static": 0.8,
                              "friction_dynamic": 0.8}],
            "spheres": {"centers": [[x, 0.0, r]], "radii": [r], "materials": ["ore"]},
            "walls": [{"type": "mesh", "vertices": [[-0.2, -0.2, 0], [0.2, -0.2, 0], [0.2, 0.2, 0], [-0.2, 0.2, 0]],
                       "triangles": [[0, 1, 2], [0, 2, 3]], "material": "steel"}],
            "run": {"steps": 1, "record_every": 1}}
    flow = {"duration_s": 0.2, "chunk_steps": 100, "belts": [], "sinks": [], "hold_up_x_range": [-1.0, 1.0],
            "rotations": [{"wall": 0, "center": [0.0, 0.0, 0.0], "axis": [0.0, 1.0, 0.0], "angular_speed_rad_s": 5e-4}],
            "torques": [{"wall": 0, "center": [0.0, 0.0, 0.0], "axis": [0.0, 1.0, 0.0]}], "torque_every_steps": 1,
            "schedule": {"t_s": [0.0], "centers": [[x, 0.0, r]], "radii": [r], "materials": ["ore"],
                         "velocities": [[0.0, 0.0, 0.0]]}}
    res = run_yade_flow(desc, flow, timeout=300)
    m = rho * 4.0 / 3.0 * math.pi * r ** 3
    last = res["series"][-1]
    xf = res["final"]["positions"][0][0]
    print("\nYADE torque: %.6e N m vs m g x = %.6e (x %.5f m, %d readings)"
          % (last["torque_N_m"]["0"], m * 9.81 * xf, xf, last["torque_readings"]))
    assert last["torque_readings"] == 100 and res["torque_readings"] == res["steps"]
    assert last["torque_N_m"]["0"] == pytest.approx(m * 9.81 * xf, rel=1e-4)
    assert xf == pytest.approx(x, abs=1e-4)
