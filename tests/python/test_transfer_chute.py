"""The transfer-chute machinery (issue 13 items 2-4): CEMA discharge, the hood on the trajectory, the
blockage rule, and `yadeext study` end to end on a tiny study.

Designed before the runs:
* CEMA: V^2/(gR) >= 1 leaves at the top (alpha = 0), below it cos(alpha) = V^2/(gR) exactly.
* A sphere (r = 10 mm, at belt speed, no spin) carried at 3 m/s over a 0.3 m head pulley
  (V^2/(gR) = 2.96: the top-tangent regime) flies CEMA's parabola from (0, r) with (V, 0): its height
  within 0.1 r + 2 % of its drop of CEMA's over x = 0.05-0.5 m (drop ~0.14 m), on the study's pulley
  mesh (pulley_segments). First run, 60 panels: a miss, the sphere left 1.5-15 mm above the path (the
  turning polygon's corners kick it up); with the 240 panels now the default it is within 0.1 mm.
  Then the study's pulley became a still mesh whose surface turns (Scene.set_surface_rotation, no
  rebuilds from the rotation): designed with the same bound for 60 and 240 panels (no corners turn,
  so no kicks expected), the turning 240-panel mesh kept as the YADE variant's representation.
  The regime below 1
  (riding the pulley) is not tested: a lone sphere slips and rolls on the drum where CEMA's burden
  moves with the belt, so the two are different objects (said in docs/equipment.md).
* The hood's arc passes through the impact point on the trajectory, at impact_angle_deg to the stream
  there (geometry, exact to round-off).
* Blockage rule on constructed series (rule: after 1 s, 0.25 s window, 0.5 s run, outflow < 50 %):
  steady flow with a start-up fill and a 0.3 s surge (outflow halted) is not flagged; a jam (outflow
  stops at 2.0 s while the feed goes on) is flagged with onset within one window of 2.0 s.
* A vertical duct fed at 2 kg/s: open at the bottom it is not flagged (outflow ~ inflow after the
  transit); closed by a plate it is flagged (hold-up rises, outflow 0) by 1.2 s. (First design: 8-10 mm
  spheres, dt 2e-5 s, 2 s: the closed duct stopped on the overlap guard (5.7 % of a radius on 3 m/s
  impacts) and the pair took ~2 min: made coarser and softer for time, the rule's bar kept.)
* `yadeext study` on a 0.15 s chute: exit 0; summary.json has the issue's keys; the time series CSV, the
  VTK series, the PNG plots and report.md exist; exact mass balance (in = out + spilled + in system);
  a bad study file exits 2 naming the field; --engine yade exits 3.
"""
import copy
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from yadeext.core.scene import Scene
from yadeext.equipment import blockage, transfer_chute as tc
from yadeext.equipment.shared import axis_rectangle
from yadeext.equipment.flow import FeedComponent, Inflow, Sink, run_flow
from yadeext.equipment.trajectory import discharge, trajectory_z
from yadeext.lab import psd as psd_mod
from yadeext.lab.rigs.base import rectangle_wall

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
STUDY = os.path.join(ROOT, "studies", "equipment", "transfer_chute", "study.toml")
G = 9.81


def test_cema_discharge_regimes():
    top = discharge(3.5, 0.4, 0.03)
    assert top["release_angle_deg"] == 0.0 and top["x0_m"] == 0.0 and top["z0_m"] == pytest.approx(0.03)
    assert top["ratio"] == pytest.approx(3.5 ** 2 / (G * 0.43))
    low = discharge(1.2, 0.4, 0.02)
    assert math.cos(math.radians(low["release_angle_deg"])) == pytest.approx(1.2 ** 2 / (G * 0.42), rel=1e-12)
    # the release point is on the centre line's circle, the velocity along its tangent
    assert math.hypot(low["x0_m"], low["z0_m"] + 0.4) == pytest.approx(0.42, rel=1e-12)
    assert low["vx0_m_s"] * low["x0_m"] + low["vz0_m_s"] * (low["z0_m"] + 0.4) == pytest.approx(0.0, abs=1e-12)
    assert float(trajectory_z(top["x0_m"], top)) == pytest.approx(top["z0_m"])
    assert np.isnan(trajectory_z(-0.1, top))
    with pytest.raises(ValueError, match="belt_speed_m_s"):
        discharge(0.0, 0.4, 0.02)


@pytest.mark.parametrize("turning, segments", [(False, 60), (False, 240), (True, 240)])
def test_sphere_leaves_the_head_pulley_on_the_cema_trajectory(turning, segments):
    V, Rp, r = 3.0, 0.3, 0.01
    s = Scene()
    s.add_material("ore", 2600.0, 2e7, 0.3)
    s.add_material("belt", 1200.0, 2e7, 0.4)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=0.5)
    s.set_interaction("ore", "belt", restitution=0.3, friction_static=0.8)
    belt = s.add_mesh(*axis_rectangle((-0.8, -0.1, 0.0), (0.0, 0.1, 0.0), 2), "belt")
    s.set_surface_velocity(belt, (V, 0.0, 0.0))
    pulley = s.add_mesh(*tc.cylinder_strip((0.0, -Rp), Rp, 0.1, segments), "belt")
    if turning:
        s.set_rotation(pulley, (0.0, 0.0, -Rp), (0.0, 1.0, 0.0), V / Rp)
    else:
        s.set_surface_rotation(pulley, (0.0, 0.0, -Rp), (0.0, 1.0, 0.0), V / Rp)
    x0 = np.array([[-0.6, 0.0, r], [-0.45, 0.0, r], [-0.3, 0.0, r]])
    s.add_spheres(x0, r, "ore", velocities=np.tile([V, 0.0, 0.0], (3, 1)))
    s.dt = s.rayleigh_time_step(0.2)
    track = []
    s.run(duration=0.45, callback=lambda sc: track.append(sc.positions.copy()), callback_every_s=0.002)
    rel = discharge(V, Rp, r)
    assert rel["ratio"] > 1.0 and rel["release_angle_deg"] == 0.0
    pts = np.concatenate(track)
    fly = pts[(pts[:, 0] > 0.05) & (pts[:, 0] < 0.5)]
    assert len(fly) > 100
    z_c = trajectory_z(fly[:, 0], rel)
    drop = rel["z0_m"] - z_c
    dev = np.abs(fly[:, 2] - z_c)
    print("\nCEMA top-tangent regime (%s, %d panels): %d samples, max |dz| %.2e m (drop up to %.3f m)"
          % ("turning mesh" if turning else "surface rotation", segments, len(fly), dev.max(), drop.max()))
    assert np.all(dev <= 0.1 * r + 0.02 * drop)


def test_hood_meets_the_trajectory_at_the_impact_angle():
    p = tc.parameters({"impact_x_m": 0.6, "impact_angle_deg": 12.0, "hood_radius_m": 1.0})
    g = tc.build_geometry(p, 0.03, 0.05)
    xi, zi = g.points["impact"]
    cx, cz = g.points["hood_centre"]
    assert math.hypot(xi - cx, zi - cz) == pytest.approx(1.0, rel=1e-12)
    assert zi == pytest.approx(float(trajectory_z(xi, g.release)), rel=1e-12)
    # the hood's tangent at the impact point (perpendicular to the radius) vs the stream's direction
    t_hood = np.array([zi - cz, -(xi - cx)])
    t_hood /= np.linalg.norm(t_hood)
    phi = math.radians(g.points["stream_angle_at_impact_deg"])
    angle = math.degrees(math.acos(abs(t_hood @ np.array([math.cos(phi), math.sin(phi)]))))
    assert angle == pytest.approx(12.0, abs=1e-9)
    with pytest.raises(ValueError, match="impact_angle_deg"):
        tc.build_geometry(tc.parameters({"impact_x_m": 2.5, "impact_angle_deg": 60.0, "belt_speed_m_s": 1.0}), 0.03, 0.05)
    with pytest.raises(ValueError, match="geometry: field 'spoon_radius_m'"):
        tc.parameters({"spoon_radius_m": 0.01})
    with pytest.raises(ValueError, match="unknown field 'hood_radius'"):
        tc.parameters({"hood_radius": 1.0})


RULE = blockage.BlockageRule(detect_after_s=1.0, window_s=0.25, rising_for_s=0.5, outflow_fraction_max=0.5)


def _series(jam_at=None, surge=None, T=4.0, dt=0.01, rate=10.0, transit=0.6):
    t = np.arange(0.0, T + 1e-9, dt)
    rng = np.random.default_rng(3)
    m_in = rate * t
    out_rate = np.where(t > transit, rate * (1 + 0.1 * rng.standard_normal(len(t))), 0.0)
    if surge is not None:
        out_rate[(t > surge[0]) & (t < surge[1])] = 0.0
        out_rate[(t >= surge[1]) & (t < surge[1] + (surge[1] - surge[0]))] *= 2.0   # it catches up
    if jam_at is not None:
        out_rate[t >= jam_at] = 0.0
    m_out = np.concatenate([[0.0], np.cumsum(out_rate[1:] * dt)])
    m_out = np.minimum(m_out, m_in)
    return t, m_in, m_out, m_in - m_out


def test_blockage_rule_on_constructed_series():
    blocked, onset, _ = blockage.detect(*_series(surge=(2.0, 2.3)), RULE)
    assert not blocked and onset is None
    blocked, onset, _ = blockage.detect(*_series(jam_at=2.0), RULE)
    assert blocked and abs(onset - 2.0) <= RULE.window_s
    with pytest.raises(ValueError, match="blockage: field 'outflow_fraction_max'"):
        blockage.BlockageRule.from_table({"outflow_fraction_max": 1.5})
    with pytest.raises(ValueError, match="unknown field 'tau'"):
        blockage.BlockageRule.from_table({"tau": 1.0})


def _duct(closed):
    """A 0.1 x 0.1 m vertical duct 0.6 m tall fed 2 kg/s of 14-16 mm spheres at its top; open: a sink
    below it; closed: a plate at its bottom. Soft (E = 10 MPa, dt 1e-4 s = 0.16 of the Rayleigh time):
    the rule sees masses and rates, not contact detail."""
    s = Scene()
    s.add_material("ore", 2600.0, 1e7, 0.3)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=0.5)
    h = 0.05
    for c, u, w in (((-h, 0, 0.3), (0, h, 0), (0, 0, 0.3)), ((h, 0, 0.3), (0, h, 0), (0, 0, 0.3)),
                    ((0, -h, 0.3), (h, 0, 0), (0, 0, 0.3)), ((0, h, 0.3), (h, 0, 0), (0, 0, 0.3))):
        w_ = rectangle_wall(c, u, w, "ore")
        s.add_mesh(w_["vertices"], w_["triangles"], "ore")
    if closed:
        w_ = rectangle_wall((0, 0, 0.0), (h, 0, 0), (0, h, 0), "ore")
        s.add_mesh(w_["vertices"], w_["triangles"], "ore")
    psd = psd_mod.SizeDistribution([0.014, 0.016], [0.0, 1.0], name="14-16 mm")
    inflow = Inflow((-0.045, -0.045, 0.5), (0.045, 0.045, 0.58), 2.0,
                    [FeedComponent("ore", psd, 2600.0)], velocity=(0, 0, -1.0), seed=2, batch_s=0.25)
    sink = Sink((-1, -1, -2.0), (1, 1, -0.05))
    s.dt = 1e-4
    s.max_overlap_fraction = 0.2     # 3 m/s impacts on the plate of a soft material
    series = []

    def sample(t, log):
        x = s.positions
        inside = (x[:, 2] > -0.02) & (x[:, 2] < 0.6) if len(x) else np.zeros(0, bool)
        series.append((t, sum(inflow.fed_kg), sink.removed_kg, float(s.masses[inside].sum()) if len(x) else 0.0))
    run_flow(s, 1.5, 0.01, inflows=[inflow], sinks=[sink], progress=sample, initial_mass_kg=0.0)
    t, mi, mo, hold = (np.array(c) for c in zip(*series))
    return blockage.detect(t, mi, mo, hold, blockage.BlockageRule(detect_after_s=0.6, window_s=0.2, rising_for_s=0.4,
                                                                     outflow_fraction_max=0.5))


def test_blockage_flag_on_a_jammed_duct_and_not_on_free_flow():
    free, onset_free, _ = _duct(closed=False)
    jam, onset_jam, _ = _duct(closed=True)
    print("\nduct: free flow flagged %s; closed duct flagged %s from %s s" % (free, jam, onset_jam))
    assert not free
    assert jam and onset_jam <= 1.2


def _tiny_study(tmp_path, extra=""):
    with open(STUDY) as f:
        text = f.read()
    # the study file as shipped, cut to a 0.15 s nominal run without the sweep
    text = text.split("\n[sweep]")[0] + "\n"
    import re
    text = re.sub(r"(?m)^duration_s = .*$", "duration_s = 0.15", text)
    text = re.sub(r"(?m)^vtk_every_s = .*$", "vtk_every_s = 0.05", text)
    p = tmp_path / "study.toml"
    p.write_text(text + extra)
    return p


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=os.path.join(ROOT, "yade-ext", "python"))
    return subprocess.run([sys.executable, "-m", "yadeext", "study"] + [str(a) for a in args], capture_output=True,
                          text=True, env=env, cwd=str(ROOT))


def test_yadeext_study_writes_the_folder(tmp_path):
    p = _tiny_study(tmp_path)
    out = tmp_path / "out"
    r = _cli(p, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    for k in ("particles", "simulated_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg", "mass_flow_in_kg_s",
              "mass_flow_out_kg_s"):
        assert k in summary, k
    n = summary["nominal"]
    assert summary["particles"] > 50 and n["simulated_s"] == pytest.approx(0.15, abs=1e-3)
    assert abs(n["mass_balance_error_kg"]) < 1e-9 * max(1.0, n["mass_in_kg"])
    rate = n["feed"]["mass_rate_kg_s"]
    assert n["mass_in_kg"] == pytest.approx(rate * 0.15, rel=0.05)
    for f in ("nominal/timeseries.csv", "nominal/flows.png", "nominal/side_view.png", "nominal/liner_wear.png",
              "nominal/vtk/spheres.pvd", "nominal/vtk/walls.pvd", "report.md"):
        assert (out / f).is_file(), f
    assert "## Nominal run" in (out / "report.md").read_text()
    # bad input: one line naming the field, exit 2; YADE: exit 3
    bad = tmp_path / "bad.toml"
    import re
    bad.write_text(re.sub(r"(?m)^mass_rate_kg_s = .*$", "mass_rate_kg_s = -1.0", p.read_text()))
    r = _cli(bad, "--out", tmp_path / "bad")
    assert r.returncode == 2 and "feed.mass_rate_kg_s" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = _cli(p, "--out", tmp_path / "y", "--engine", "yade")
    assert r.returncode == 3 and "YADE cannot run this study's physics" in r.stderr, r.stderr


def test_study_file_errors_name_the_field(tmp_path):
    from yadeext.equipment import study as eq
    p = _tiny_study(tmp_path)
    base = p.read_text()
    cases = [("[redesign]\nchange = \"x\"\n", "redesign.expected"),
             ("[sweep]\ncomponent = \"iron\"\nfractions = [0.5]\n", "sweep.component"),
             ("[sweep]\ncomponent = \"canga\"\nfractions = [1.5]\n", "sweep.fractions[0]"),
             ("[oops]\n", "'oops'")]
    for extra, field in cases:
        p.write_text(base + extra)
        with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
            eq.load_study(p)
    p.write_text(base.replace("mass_fraction = 0.4", "mass_fraction = 0.5"))
    with pytest.raises(ValueError, match="sum to 1"):
        eq.load_study(p)


def test_a_failed_sweep_point_is_listed_not_counted(tmp_path):
    """A point whose run stopped on a physics guard is in the table and the report's list, not in the
    blocked shares or the design means."""
    from yadeext.equipment import study as eq
    from yadeext.util import write_rows_csv
    st = eq.load_study(_tiny_study(tmp_path, "[sweep]\ncomponent = \"canga\"\nfractions = [0.6]\n"
                                              "surface_energy_J_m2 = [0.0]\nrealisations = 2\n"))
    ok = {"point": {"design": "nominal", "fraction": 0.6, "surface_energy_J_m2": 0.0, "realisation": 1},
          "blocked": True, "blockage_onset_s": 1.6, "outflow_over_inflow": 0.4, "hold_up_kg": 50.0, "build_up_kg": 1.0,
          "exit_velocity_m_s": 2.0, "hold_up_mean_kg": 45.0, "liners": {}, "mass_out_kg": 10.0, "particles": 100,
          "wall_time_s": 1.0}
    bad = {"point": dict(ok["point"], realisation=2), "failed": "overlap of spheres 1 and 2 is 0.21 of the smaller radius"}
    table = tc.sweep_table([ok, bad])
    assert [r["failed"] for r in table] == ["", bad["failed"]]
    summ = tc.sweep_summary(st, table)
    assert summ["by_design"]["nominal"]["0.0"]["blocked_share"] == {"0.6": 1.0}
    assert summ["design_means"]["nominal"]["hold_up_mean_kg"] == 45.0
    assert summ["failed"][0]["realisation"] == 2
    write_rows_csv(str(tmp_path / "sweep.csv"), table)
    assert (tmp_path / "sweep.csv").read_text().count("\n") == 3
