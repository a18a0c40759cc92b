"""The roller screen at reduced size on both engines with imposed shaft speeds (issue 16 item 5):
throughput and mean shaft torque, native vs YADE.

Design (written before the recorded runs; docs/validation.md, "The roller screen on both engines"):

* Rig: studies/equipment/roller_screen/parity.toml: three shafts of the interleaved screen (D 0.25 m, hub
  0.12 m, t 0.02 m, 60 rpm, 10 deg deck) in a 0.21 m slice between frictionless planes, the 60/40
  canga/friable-hematite blend (Table 4 sizes, 20-50 mm) at 8 kg/s, Hertz-Mindlin with mu_d = mu_s (0.5
  between particles, 0.56 on steel), e 0.3, no rolling, no adhesion: physics YADE 2023.02a runs; the native
  engine in YADE parity mode (damping "yade", leapfrog, R* = r on walls). The gap is 0.05 m = the largest
  lump: with imposed speeds nothing stalls, so a lump nipped between a disc's tip and the next hub is
  squeezed without limit (a first try at the study's 0.032 m gap stopped on the overlap guard at 0.76 s);
  with no lump above the gap none can be nipped, so nearly all of the feed passes (the check is of the
  engines, not of the cut).
* Feed: per realisation one schedule (equipment/yade_screen.feed_schedule, seed = realisation), replayed on
  both engines after the same steps (paired realisations).
* Quantities over the window [T0, T] = [1.5, 3.0] s (a first native run of seed 1 at this rate: the mass
  in the system is flat, 2.4-2.8 kg, from ~0.8 s): Q = the mass both sinks removed / (T - T0) per engine and
  realisation; M = the sum over the three shafts of the mean resisting torque (native: the time integral of
  every step, Scene.wall_impulse; YADE: the torque read every 10 steps by the flow worker, its mean).
* Bounds, stated before the runs: with paired differences Delta_r (YADE - native), mean and SE =
  sd / sqrt(R): |mean Delta_Q| <= max(0.05 x mean Q_native, 2 SE) (as the chute's parity check);
  |mean Delta_M| <= max(0.10 x mean M_native, 2 SE): 10 % because the engines' one known difference (YADE
  gives a sphere one contact per facet it touches on a shared edge of the discs' and hub's 24-gon panels,
  this engine one) acts directly on the contact forces the torque sums, while the throughput feels it only
  through the trajectories. Each engine: fed exactly the schedule, mass balance to 1e-9 kg, no new sphere
  overlapping an old one by more than 1 % of its radius, outflow within 10 % of the feed over the window.
* Cost: YADE's seconds per step and particle-steps per second are printed (docs/equipment.md records them).

Default: R = 3 realisations of T = 3.0 s. Long (@pytest.mark.long): R = 8.

Recorded (2026-12-22): default R = 3, outflow -1.0 % (SE 1.9 %) pass, torque +98 % (SE 77 %) inside only by
2 SE; long R = 8, outflow -0.1 % (SE 0.9 %) pass, torque +64.8 % (SE 32 %) outside 2 SE: a miss, kept as an
xfail with the numbers (the bound is not changed).
"""
import math
import os

import numpy as np
import pytest

from yadeext.equipment import study as eq
from yadeext.equipment import yade_screen as ys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
STUDY = os.path.join(ROOT, "studies", "equipment", "roller_screen", "parity.toml")
T0_S, T_S = 1.5, 3.0


def _pair(seed, per_triangle=False, max_overlap_fraction=None):
    st = eq.load_study(STUDY)
    st["run"]["duration_s"] = T_S
    st["feed"]["seed"] = seed
    if max_overlap_fraction is not None:
        st["run"]["max_overlap_fraction"] = max_overlap_fraction
    dev = ys.parity_device(st)
    dev.scene.wall_contact_per_triangle = per_triangle
    sched = ys.feed_schedule(st, dev)
    nat = ys.run_point_native(st, sched, dev)
    yad = ys.run_point_yade(st, sched, ys.parity_device(st), timeout=3600)
    return sched, nat, yad


def _pair_job(args):
    # one realisation in a worker process (the redesigned long test runs two at a time)
    return _pair(*args)


def _check(seeds, per_triangle=False, max_overlap_fraction=None, workers=1):
    rows = []
    jobs = [(seed, per_triangle, max_overlap_fraction) for seed in seeds]
    if workers > 1:
        import concurrent.futures
        import multiprocessing
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            pairs = list(ex.map(_pair_job, jobs))
    else:
        pairs = [_pair(*j) for j in jobs]
    for seed, (sched, nat, yad) in zip(seeds, pairs):
        fed = sum(sched["masses_kg"])
        figs = []
        for res in (nat, yad):
            assert res["mass_in_kg"] == pytest.approx(fed, rel=1e-12), res["engine"]
            assert abs(res["mass_balance_error_kg"]) < 1e-9, res["engine"]
            assert res["insertion_overlap_max_fraction"] <= 0.01, res["engine"]
            f = ys.window_figures(res["series"], T0_S, T_S, 3)
            assert abs(f["outflow_kg_s"] / f["feed_kg_s"] - 1.0) <= 0.10, (res["engine"], f)
            figs.append(f)
        assert figs[0]["feed_kg_s"] == pytest.approx(figs[1]["feed_kg_s"], rel=1e-12)
        rows.append((seed, figs[0], figs[1], nat, yad))
    q_n = np.array([r[1]["outflow_kg_s"] for r in rows])
    q_y = np.array([r[2]["outflow_kg_s"] for r in rows])
    m_n = np.array([r[1]["torque_total_mean_N_m"] for r in rows])
    m_y = np.array([r[2]["torque_total_mean_N_m"] for r in rows])
    print("\nroller screen parity, T = %.1f s, window [%.1f, %.1f] s" % (T_S, T0_S, T_S))
    for seed, fn, fy, nat, yad in rows:
        print("  seed %d: Q native %.3f yade %.3f (feed %.3f) kg/s; undersize native %.3f yade %.3f; torque per shaft "
              "native %s yade %s N m | YADE %.3g s/step %.3g p-steps/s, native %.3g s/step %.3g p-steps/s (max %d)"
              % (seed, fn["outflow_kg_s"], fy["outflow_kg_s"], fn["feed_kg_s"], fn["undersize_kg_s"],
                 fy["undersize_kg_s"], ["%.3f" % v for v in fn["torque_mean_N_m"]],
                 ["%.3f" % v for v in fy["torque_mean_N_m"]], yad["seconds_per_step"], yad["particle_steps_per_s"],
                 nat["seconds_per_step"], nat["particle_steps_per_s"], yad["particles"]))
    out = {}
    for name, a, b, rel in (("outflow", q_n, q_y, 0.05), ("torque", m_n, m_y, 0.10)):
        d = b - a
        se = float(np.std(d, ddof=1) / math.sqrt(len(d)))
        bound = max(rel * abs(float(a.mean())), 2.0 * se)
        print("  %s: native %.4f yade %.4f, mean Delta %.4f (%.1f %% of native), SE %.4f, bound %.4f"
              % (name, a.mean(), b.mean(), d.mean(), 100 * d.mean() / a.mean(), se, bound))
        out[name] = (float(d.mean()), bound)
    for name, (dm, bound) in out.items():
        assert abs(dm) <= bound, name


@pytest.mark.yade
def test_screen_throughput_and_torque_native_vs_yade():
    _check((1, 2, 3))


@pytest.mark.yade
@pytest.mark.long
@pytest.mark.xfail(strict=False, reason="a recorded miss (2026-12-22): outflow -0.1 % (SE 0.9 %) passes, but the mean shaft "
                   "torque reads YADE +64.8 % of native (0.708 vs 0.430 N m, SE 0.139 N m): |mean Delta| 0.2783 > the "
                   "pre-registered bound 0.2773 (2 SE); cause not found (docs/validation.md)")
def test_screen_throughput_and_torque_native_vs_yade_long():
    _check((1, 2, 3, 4, 5, 6, 7, 8))


# After the miss above: a redesign, written and committed 2026-12-22 before any of its runs (the miss stays
# recorded). The diagnosis (studies/equipment/roller_screen/torque_diag/README.md): a realisation's mean torque
# is dominated by rare 30-45 ms jams of a lump between shaft 0's disc tips and shaft 1, which both engines
# produce, with the same torques from the same state (test_screen_replay.py); 8 realisations cannot resolve a
# mean that heavy-tailed (native alone over 25 seeds: SD 0.22 on a mean of 0.50 N m). Redesign:
# * fresh feed seeds 101-116 (none run before), R = 16: with the paired SD ~0.30 N m seen over seeds 1-17,
#   SE ~0.075 N m, 2 SE ~0.15 N m (~30 % of native); a true gap of +13 % passes with ~85 % probability;
# * the native side with one contact per triangle (Scene.wall_contact_per_triangle): YADE's own facet-contact
#   model, so the engines are compared on the same physics (the native default merges a sphere's contacts
#   across panel edges, a documented model difference worth ~10 % of the torque);
# * the native overlap guard at 0.9 of a radius (YADE has none; 2 of 25 native realisations stopped on the
#   study's 0.35 in a jam under the imposed speed);
# * the same statistic and bounds as above (paired Delta; max(5 % / 10 % of native, 2 SE)).
# Recorded (its first run, 2026-12-22): stopped in the first pair of realisations on the native guard (0.994 of a
# radius at t = 1.431 s): the rig nips lumps under imposed speeds beyond any guard; a miss, not re-run.
LONG_REDESIGN_SEEDS = tuple(range(101, 117))


@pytest.mark.yade
@pytest.mark.long
@pytest.mark.xfail(strict=False, reason="a recorded miss (2026-12-22, its first run): the first realisations (seeds 101/102, "
                   "two at a time) stopped on the native overlap guard: sphere 87 overlapped wall 1 (shaft 1) by 0.994 of its radius at "
                   "t = 1.431 s (limit 0.9), a lump nipped without limit under the imposed shaft speed; no torque compared")
def test_screen_torque_native_per_triangle_vs_yade_sixteen_fresh_realisations():
    _check(LONG_REDESIGN_SEEDS, per_triangle=True, max_overlap_fraction=0.9, workers=2)


def test_schedule_is_clear_in_free_flight_and_at_the_rate():
    """The feed schedule (no engine): every sphere inside the inflow box, none overlapping another when the
    later one is inserted (positions of the earlier ones in free flight), the fed mass within one particle
    per component of rate x time at every chunk, and each component's mass share within 5 % of its fraction."""
    st = eq.load_study(STUDY)
    st["run"]["duration_s"] = 1.0
    dev = ys.parity_device(st)
    s = ys.feed_schedule(st, dev)
    t, x, r = np.asarray(s["t_s"]), np.asarray(s["centers"]), np.asarray(s["radii"])
    lo, hi = (np.asarray(b) for b in dev.geo.inflow_box)
    assert np.all((x - r[:, None] >= lo - 1e-12) & (x + r[:, None] <= hi + 1e-12))
    v, g = np.asarray(dev.geo.inflow_velocity), np.asarray(dev.scene.gravity)
    for k in np.unique(t):
        now = t == k
        old = t <= k
        tau = (k - t[old])[:, None]
        p = x[old] + v * tau + 0.5 * g * tau * tau
        for i in np.flatnonzero(now):
            d = np.sqrt(((p - x[i]) ** 2).sum(axis=1))
            j = np.flatnonzero(old)
            others = j != i
            assert np.all(d[others] >= r[j][others] + r[i] - 1e-12)
    m = np.asarray(s["masses_kg"])
    mmax = float(m.max())
    for k in np.unique(t):
        assert abs(m[t <= k].sum() - s["mass_rate_kg_s"] * k) <= 2 * mmax + 1e-12
    mats = np.asarray(s["materials"])
    for c in st["feed"]["components"]:
        share = m[mats == c["material"]].sum() / m.sum()
        assert abs(share - c["mass_fraction"]) <= 0.05 * c["mass_fraction"]


def test_screen_study_on_yade_refuses_physics_yade_lacks():
    """The roller screen's own study (rolling model C, mu_d != mu_s, torque-limited drives) cannot run on YADE:
    refused before anything runs, naming what YADE lacks; a design sweep on YADE is refused naming [sweep]."""
    from yadeext.description.yade_profile import UnsupportedPhysicsError
    st = eq.load_study(os.path.join(ROOT, "studies", "equipment", "roller_screen", "study.toml"))
    with pytest.raises(UnsupportedPhysicsError, match="YADE cannot run this study's physics"):
        ys.parity_device(eq.point_of(st))
    with pytest.raises(UnsupportedPhysicsError, match=r"\[sweep\]"):
        eq.run_study(st, "/nonexistent/never-made", engine="yade", progress=False)


@pytest.mark.yade
def test_yadeext_study_on_yade_writes_the_folder(tmp_path):
    """`yadeext study parity.toml --engine yade` on a 0.3 s cut: exit 0, the common summary keys, the screening
    figures and per-shaft mean torques, the time series, the plots and report.md; fed exactly the schedule, mass
    balance to 1e-9 kg."""
    from study_scripts import run_study_on_yade
    text = open(STUDY).read()
    assert "duration_s = 3.0\n" in text
    p = tmp_path / "parity.toml"
    p.write_text(text.replace("duration_s = 3.0\n", "duration_s = 0.3\n"))
    out = tmp_path / "out"
    r, summary = run_study_on_yade(p, out, ROOT)
    assert "YADE, imposed speeds" in r.stdout
    n = summary["nominal"]
    assert n["simulated_s"] == pytest.approx(0.3, abs=0.006)
    assert abs(n["mass_balance_error_kg"]) < 1e-9 and n["inserted"] == n["scheduled"] > 20
    assert len(n["shafts"]) == 3 and all(math.isfinite(d["torque_mean_N_m"]) for d in n["shafts"])
    for k in ("undersize_recovery", "misplaced_coarse_in_undersize", "partition_curve", "mass_flow_undersize_kg_s"):
        assert k in n, k
    for f in ("nominal/timeseries.csv", "nominal/flows.png", "nominal/partition.png", "nominal/summary.json",
              "report.md"):
        assert (out / f).is_file(), f
    assert "roller screen on YADE" in (out / "report.md").read_text()
