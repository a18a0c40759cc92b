"""The roller screen (issue 16): screening figures, shaft torque accounting, a jammed gap, bad input, and
`yadeext study` end to end on a tiny study. Designed before the runs; bounds from what is asked, not from
the scatter:

* partition curve of a synthetic stream: per class k identical spheres, a known count sent to the
  overflow: the partition number is that share (round-off, 1e-12), the recovery and misplaced shares are
  the hand-computed ones, an ideal screen gives 0 / 1 and recovery 1; d50 by linear interpolation exact;
* torque accounting on one shaft (hub and two discs, torque-limited drive, the spheres dropped on it in a box
  around it, model-C rolling resistance): the drive's load torque and wall_torque equal minus the sum over the shaft's
  contacts of (p - c) x F + M_r (contacts(): point, force on the sphere, rolling torque), 1e-9 of the
  largest term; the rolling couples are a visible part (> 1e-3 of the torque), so a torque without them
  fails; and analytically: a sphere held in x, y and rotation on the top panel of a turning hub carries
  mu_d m g, so the shaft's resisting torque is mu_d m g R (1 %; the panel tilts by 0.1 deg over the run);
* a jammed gap: a sphere 1.2 x the gap wedged in the nip of two counter-rotating rolls; squeezing it through
  needs ~23 N m per roll (Hertz at the nip, ~230 N tangential at R = 0.1 m): a 5 N m drive (under a
  quarter) locks -- a stall event, locked at the end, the sphere still above the gap -- and a 500 N m drive
  (over 20x) passes it, no event;
* bad input: a value out of range, a non-integer count, a geometry its arrangement cannot have, and a
  broken parameter file give one-line errors naming the file, the field and the allowed range; the CLI
  exits 2;
* `yadeext study` on a 0.12 s screen: exit 0, the summary's keys, the per-shaft outputs, the CSV and the
  PNGs; the mass balance exact (1e-9 kg).
"""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from yadeext.core.scene import Scene
from yadeext.equipment import roller_screen as rs

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
STUDY = os.path.join(ROOT, "studies", "equipment", "roller_screen", "study.toml")


# ------------------------------------------------------------------------------------ screening figures

def test_partition_curve_of_a_synthetic_stream_is_exact():
    dc = 0.032
    sizes = np.array([0.55, 0.65, 0.75, 0.85, 0.95, 1.05, 1.15, 1.25, 1.4, 1.75, 2.5]) * dc
    share = [0.0, 0.0, 0.1, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0, 1.0, 1.0]       # to the overflow, by count = by mass
    n = 50
    du, mu, do, mo = [], [], [], []
    for d, f in zip(sizes, share):
        m = 3000.0 * np.pi / 6.0 * d * d * d
        k = int(round(f * n))
        do += [d] * k
        mo += [m] * k
        du += [d] * (n - k)
        mu += [m] * (n - k)
    rows = rs.partition_curve(du, mu, do, mo, rs.size_edges(dc, 0.08))
    got = [r["partition_to_overflow"] for r in rows if r["partition_to_overflow"] is not None]
    assert len(got) == len(sizes)
    assert np.max(np.abs(np.array(got) - np.array(share))) < 1e-12
    # by hand: fines are the first five sizes
    mass = {d: 3000.0 * np.pi / 6.0 * d * d * d for d in sizes}
    fu = sum(mass[d] * (n - round(f * n)) for d, f in zip(sizes[:5], share[:5]))
    fo = sum(mass[d] * round(f * n) for d, f in zip(sizes[:5], share[:5]))
    co = sum(mass[d] * round(f * n) for d, f in zip(sizes[5:], share[5:]))
    cu = sum(mass[d] * (n - round(f * n)) for d, f in zip(sizes[5:], share[5:]))
    fig = rs.screening_figures(du, mu, do, mo, dc)
    assert fig["undersize_recovery"] == pytest.approx(fu / (fu + fo), rel=1e-12)
    assert fig["misplaced_fines_in_overflow"] == pytest.approx(fo / (fo + co), rel=1e-12)
    assert fig["misplaced_coarse_in_undersize"] == pytest.approx(cu / (fu + cu), rel=1e-12)
    # d50: between the classes at 0.95 dc (0.4) and 1.05 dc (0.6): exactly 1.0 dc
    assert rs.d50_of_partition(rows) == pytest.approx(dc, rel=1e-12)
    # an ideal screen
    fine = sizes < dc
    rows = rs.partition_curve(sizes[fine], np.ones(fine.sum()), sizes[~fine], np.ones((~fine).sum()),
                              rs.size_edges(dc, 0.08))
    assert [r["partition_to_overflow"] for r in rows if r["partition_to_overflow"] is not None] == \
        [0.0] * int(fine.sum()) + [1.0] * int((~fine).sum())
    fig = rs.screening_figures(sizes[fine], np.ones(fine.sum()), sizes[~fine], np.ones((~fine).sum()), dc)
    assert (fig["undersize_recovery"], fig["misplaced_fines_in_overflow"], fig["misplaced_coarse_in_undersize"]) \
        == (1.0, 0.0, 0.0)


def test_the_design_comparison_applies_the_pre_registered_2_se_rule():
    def rows(design, torques):
        return [dict({k: None for k in rs._TABLE_KEYS}, design=design, realisation=i + 1, failed="",
                     torque_p99_max_N_m=v, bearing_load_p99_max_N=2.0 * v, locking_events_per_t=0.0,
                     undersize_recovery=0.9) for i, v in enumerate(torques)]
    study = {"sweep": {"realisations": 3}}
    c = rs.sweep_summary(study, rows("nominal", [10.0, 11.0, 12.0]) + rows("redesign", [5.0, 5.5, 6.0]))
    t = c["redesign_vs_nominal"]["torque_p99_max_N_m"]
    # means 11 and 5.5, SEs 1/sqrt(3) and 0.5/sqrt(3): the difference -5.5, its SE sqrt(1.25/3) = 0.6455
    assert t["difference"] == pytest.approx(-5.5) and t["difference_se"] == pytest.approx(np.sqrt(1.25 / 3.0))
    assert t["verdict_2se"] == "lower" and t["relative_change"] == pytest.approx(-0.5)
    assert c["redesign_vs_nominal"]["locking_events_per_t"]["verdict_2se"] == "no difference"   # 0 vs 0
    c = rs.sweep_summary(study, rows("nominal", [10.0, 11.0, 12.0]) + rows("redesign", [10.0, 10.5, 11.0]))
    assert c["redesign_vs_nominal"]["torque_p99_max_N_m"]["verdict_2se"] == "no difference"   # -0.5 vs 2 x 0.65


def test_cut_size_is_the_gap_in_both_arrangements():
    for inter in (1, 0):
        p = rs.parameters({"interleaved": inter})
        g = rs.build_geometry(p, 0.08)
        S, pitch, off = rs.spacing(p)
        D, dh, t, gap = p["disc_diameter_m"], p["hub_diameter_m"], p["disc_thickness_m"], p["gap_m"]
        assert g.cut_size_m == gap
        if inter:    # neighbouring discs' faces gap apart, a tip gap from the next hub
            assert off - t == pytest.approx(gap) and S - 0.5 * D - 0.5 * dh == pytest.approx(gap)
        else:        # a shaft's discs gap apart, facing tips gap apart
            assert pitch - t == pytest.approx(gap) and S - D == pytest.approx(gap)
        # the rim's panels: inscribed circle = the disc (a panel's centre at the radius, none inside it)
        v = g.shafts[0]["vertices"]
        r = np.sqrt(v[:, 0] * v[:, 0] + v[:, 2] * v[:, 2])
        assert r.max() == pytest.approx(0.5 * D / np.cos(np.pi / p["disc_segments"]), rel=1e-12)


# ------------------------------------------------------------------------------------ torque accounting

def _material(s, name="ore", E=1e8):
    s.add_material(name, density=3000.0, young_modulus=E, poisson_ratio=0.25)


def test_shaft_torque_is_the_sum_of_its_contact_moments():
    s = Scene(gravity=(0.0, 0.0, -9.81))
    _material(s)
    s.add_material("steel", density=7850.0, young_modulus=2e11, poisson_ratio=0.3)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=0.5, friction_dynamic=0.4,
                      rolling_model="C", rolling_friction=0.3, rolling_damping=0.3)
    s.set_interaction("ore", "steel", restitution=0.3, friction_static=0.56, friction_dynamic=0.46,
                      rolling_model="C", rolling_friction=0.3, rolling_damping=0.3)
    parts = [rs.disc_mesh((0.0, 0.0), -0.02, 0.22, 0.06, 24), rs.disc_mesh((0.0, 0.0), 0.04, 0.06, 0.125, 24),
             rs.disc_mesh((0.0, 0.0), 0.14, 0.16, 0.125, 24)]
    v, t = rs._join(parts)
    w = s.add_mesh(v, t, "steel")
    c = (0.0, 0.0, 0.0)
    s.set_drive(w, c, (0.0, 1.0, 0.0), 0.5, 200.0, 6.0, initial_speed_rad_s=6.0)
    for pt, nrm in (((-0.16, 0, 0), (1, 0, 0)), ((0.16, 0, 0), (-1, 0, 0)), ((0, -0.02, 0), (0, 1, 0)),
                    ((0, 0.22, 0), (0, -1, 0)), ((0, 0, -0.14), (0, 0, 1))):      # a box around the shaft
        s.add_plane(pt, nrm, "steel")
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.13, 0.13, 60), rng.uniform(0.005, 0.195, 60), rng.uniform(0.16, 0.6, 60)])
    keep = [0]
    for k in range(1, 60):
        if all(np.sqrt(((x[k] - x[j]) * (x[k] - x[j])).sum()) > 0.05 for j in keep):
            keep.append(k)
    s.add_spheres(x[keep], np.full(len(keep), 0.022), "ore")
    s.dt = 2e-5
    s.max_overlap_fraction = 0.3       # the shaft throws the soft spheres against the box
    s.run(duration=0.25)
    T = np.asarray(s.wall_torque(w), float)
    C = s.contacts()
    j = np.asarray(C["j"])
    k = j == -1 - w
    assert k.sum() >= 3, "no spheres on the shaft"
    p = np.asarray(C["wall_point"])[k] - np.array(c)
    F = np.asarray(C["force"])[k]
    Mr = np.asarray(C["rolling_torque"])[k]
    moment = -(np.cross(p, F) + Mr).sum(axis=0)
    scale = np.abs(np.cross(p, F)).sum()
    print("\nshaft: %d contacts, torque %s, contacts' sum %s, rolling couples %s" % (k.sum(), T, moment, -Mr.sum(axis=0)))
    assert np.max(np.abs(T - moment)) < 1e-9 * scale
    assert abs(s.drive_state(w)["load_torque"] - T[1]) < 1e-12 * scale
    assert np.abs(Mr.sum(axis=0)[1]) > 1e-3 * abs(T[1])      # the couples matter: leaving them out fails


def test_held_sphere_on_a_turning_hub_loads_it_with_mu_m_g_R():
    s = Scene(gravity=(0.0, 0.0, -9.81))
    _material(s)
    s.add_material("steel", density=7850.0, young_modulus=2e11, poisson_ratio=0.3)
    mu_d = 0.4
    s.set_interaction("ore", "steel", restitution=0.3, friction_static=0.5, friction_dynamic=mu_d)
    R, r = 0.1, 0.02
    v, t = rs.disc_mesh((0.0, 0.0), -0.1, 0.1, R, 24)      # a panel centred on the top, at z = R
    w = s.add_mesh(v, t, "steel")
    s.add_spheres([[0.0, 0.0, R + r - 1e-5]], [r], "ore")
    s.block_dofs([0], "xyXYZ")
    s.dt = 1e-5
    s.run(duration=0.05)                                    # settle at rest (the hub still)
    omega = 0.02                                            # 0.1 deg of tilt over the 0.1 s
    s.set_rotation(w, (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), omega, t_start=s.time)
    tq = []
    for _ in range(50):
        s.run(duration=0.002)
        tq.append(-float(np.asarray(s.wall_torque(w))[1]))
    m = float(s.masses[0])
    want = mu_d * m * 9.81 * R
    got = float(np.mean(tq[25:]))
    print("\nheld sphere: resisting torque %.6g N m, mu_d m g R = %.6g N m (%+.3f %%)" % (got, want, 100 * (got / want - 1)))
    assert got == pytest.approx(want, rel=0.01)


# ------------------------------------------------------------------------------------ a jammed gap

def _nip(stall_torque):
    s = Scene(gravity=(0.0, 0.0, -9.81))
    _material(s)
    s.add_material("steel", density=7850.0, young_modulus=2e11, poisson_ratio=0.3)
    s.set_interaction("ore", "steel", restitution=0.3, friction_static=0.56, friction_dynamic=0.46)
    R, gap = 0.1, 0.03
    d = 1.2 * gap
    S = 2 * R + gap
    walls = []
    for xc, ax in ((0.0, (0.0, 1.0, 0.0)), (S, (0.0, -1.0, 0.0))):   # both turn into the nip from above
        v, t = rs.disc_mesh((xc, 0.0), -0.05, 0.05, R, 48)
        w = s.add_mesh(v, t, "steel")
        s.set_drive(w, (xc, 0.0, 0.0), ax, 0.005, stall_torque, np.pi, initial_speed_rad_s=np.pi)
        walls.append(w)
    z0 = np.sqrt((R + 0.5 * d) * (R + 0.5 * d) - (0.5 * S) * (0.5 * S))
    s.add_spheres([[0.5 * S, 0.0, z0 + 1e-4]], [0.5 * d], "ore")
    s.dt = 5e-6
    s.max_overlap_fraction = 0.45
    s.run(duration=0.3)
    return s, walls, gap


@pytest.mark.parametrize("stall_torque, locks", [(5.0, True), (500.0, False)])
def test_a_jammed_gap_locks_a_weak_drive_and_not_a_strong_one(stall_torque, locks):
    s, walls, gap = _nip(stall_torque)
    ev = [e for e in s.drive_events() if e["kind"] == "stall"]
    z = float(s.positions[0][2]) if s.num_spheres else float("nan")
    print("\nnip, stall torque %g N m: %d stall events, locked %s, sphere at z = %.4f m"
          % (stall_torque, len(ev), [s.drive_state(w)["stalled"] for w in walls], z))
    if locks:
        assert len(ev) >= 1 and any(s.drive_state(w)["stalled"] for w in walls)
        assert z > 0.0                                       # still in the nip above the gap
    else:
        assert ev == [] and not any(s.drive_state(w)["stalled"] for w in walls)
        assert z < 0.0                                       # squeezed through


# ------------------------------------------------------------------------------------ bad input

def test_bad_geometry_input_names_file_field_and_range(tmp_path, monkeypatch):
    from yadeext.equipment import study as eq
    text = open(STUDY).read()
    cases = [("gap_m = 0.5", "gap_m", "[0.005, 0.2]"), ("n_shafts = 2.5", "n_shafts", "[2, 20]"),
             ("disc_diameter_m = 0.15", "disc_diameter_m", "hub_diameter_m + 2 gap_m"),
             ("rpm = -3", "rpm", "[1, 300]"), ("wheels = 3", "wheels", "allowed")]
    for line, field, allowed in cases:
        p = tmp_path / "s.toml"
        p.write_text(text.replace("[geometry]\n", "[geometry]\n%s\n" % line, 1))
        with pytest.raises(eq.StudyError) as e:
            eq.load_study(p)
        msg = str(e.value)
        assert str(p) in msg and field in msg and allowed in msg and "\n" not in msg, msg
    # the parameter file itself: a range the wrong way round names the file and the entry
    bad = tmp_path / "roller_screen.toml"
    bad.write_text(open(rs.PARAMETER_FILE).read().replace("range = [0.005, 0.2]", "range = [0.2, 0.005]"))
    monkeypatch.setattr(rs, "PARAMETER_FILE", str(bad))
    with pytest.raises(ValueError) as e:
        rs.parameters()
    assert str(bad) in str(e.value) and "parameters.gap_m.range" in str(e.value) and "lo < hi" in str(e.value)


# ------------------------------------------------------------------------------------ end to end

def _cli(*args):
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "yade-ext", "python"), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "yadeext", "study"] + [str(a) for a in args], capture_output=True,
                          text=True, env=env, cwd=str(ROOT))


def test_yadeext_study_on_a_tiny_screen(tmp_path):
    text = open(STUDY).read().split("\n[sweep]")[0] + "\n"
    text = re.sub(r"(?m)^duration_s = .*$", "duration_s = 0.12", text)
    text = re.sub(r"(?m)^vtk_every_s = .*$", "vtk_every_s = 0.06", text)
    text = text.replace("[geometry]\n", "[geometry]\nn_shafts = 3\nslice_width_slots = 4\n", 1)
    p = tmp_path / "study.toml"
    p.write_text(text)
    out = tmp_path / "out"
    r = _cli(p, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    sm = json.loads((out / "summary.json").read_text())
    n = sm["nominal"]
    for k in list(rs.OUTPUT_KEYS) + ["particles", "mass_in_kg", "mass_flow_in_kg_s"]:
        assert k in n, k
    assert len(n["shafts"]) == 3 and all("torque_p99_N_m" in d and "bearing_load_p99_N" in d
                                         and "locking_events" in d for d in n["shafts"])
    assert n["particles"] > 10 and abs(n["mass_balance_error_kg"]) < 1e-9
    assert n["mass_in_kg"] == pytest.approx(n["feed"]["mass_rate_kg_s"] * 0.12, rel=0.05)
    for f in ("nominal/timeseries.csv", "nominal/flows.png", "nominal/partition.png", "nominal/shaft_torques.png",
              "nominal/side_view.png", "report.md"):
        assert (out / f).is_file(), f
    # the report rebuilt from the stored points (nothing run): the same nominal figures
    from yadeext.equipment import study as eq
    again = eq.rebuild_report(eq.load_study(p), str(out))
    assert again["nominal"] == n and again["rebuilt_from_stored_points"]
    head = (out / "nominal" / "timeseries.csv").read_text().splitlines()[0]
    assert "torque_shaft_2_N_m" in head and "bearing_load_shaft_0_N" in head
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("n_shafts = 3", "n_shafts = 30"))
    r = _cli(bad, "--out", tmp_path / "bad")
    assert r.returncode == 2 and "n_shafts" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    bad.write_text(text.replace("slice_width_slots = 4", "slice_width_slots = 2"))   # no room for an 80 mm lump
    r = _cli(bad, "--out", tmp_path / "bad")
    assert r.returncode == 2 and str(bad) in r.stderr and "slice_width_slots" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
