"""Continuous flow (yadeext.equipment.flow) and sphere removal (Scene.remove_spheres), issue 13 item 4.

Designed before the run: an inflow box 0.3 x 0.3 x 0.08 m at 0.5 m above a sink (z < 0), feeding
friable hematite's Table 3 distribution scaled by 0.35 (7-11.4 mm, 2600 kg/m3; soft E = 5 MPa for a
long time step) at 5 kg/s for 0.4 s with a downward 1 m/s start, through a mass-flow meter at
z = 0.25 m, into the sink; no walls, so spheres fall freely. Expected: the fed mass equals the due
2.0 kg to within one particle (bound 2 %, the issue's), half of it by half the time within 2 %, the
fed mass's size distribution equals the card's at every sieve within 0.02 passing (the issue's 2 %;
one batch of the feed's whole mass, ~1700 spheres, sampled by mass), the sink conserves mass exactly
(fed = in system + removed to round-off), the meter's forward mass equals what passed below it
(removed + in flight below the plane) exactly. (A first version of this bed, scale 0.2 and a 1 m
fall, ~11 000 spheres, ran > 14 min under load: shrunk for time before its result was seen.)
"""
import math

import numpy as np
import pytest

from yadeext.core.scene import Scene
from yadeext.equipment.flow import FeedComponent, Inflow, MassFlowMeter, Sink, run_flow
from yadeext.lab import psd as psd_mod
from yadeext.lab import materials as M

CARDS = __import__("os").path.join(__import__("os").path.dirname(__file__), "..", "..", "materials")
RATE, FEED_S, SCALE = 5.0, 0.4, 0.35


def _psd():
    card = M.load_material("hematite_friable", CARDS)
    return psd_mod.SizeDistribution([SCALE * d for d in card.psd["sizes_m"]], card.psd["passing_fraction"],
                                    name="hematite_friable x%g" % SCALE)


def _scene():
    s = Scene()
    s.add_material("ore", 2600.0, 5e6, 0.3)
    s.set_interaction("ore", "ore", restitution=0.3, friction_static=0.5)
    return s


def test_remove_spheres_keeps_the_others_their_histories_and_the_energy_books():
    s = _scene()
    x = np.array([[i % 6 * 0.011, (i // 6) % 6 * 0.011, 0.005 + (i // 36) * 0.011] for i in range(144)])
    s.add_plane((0, 0, 0), (0, 0, 1), "ore")
    s.add_spheres(x, 0.005, "ore")
    s.dt = s.rayleigh_time_step()
    s.run(duration=0.05)
    before = s.positions.copy()
    bal0 = s.energy()["balance_error"]
    new_of = s.remove_spheres(np.arange(108, 144))          # the top layer
    assert s.num_spheres == 108 and list(new_of[:108]) == list(range(108)) and np.all(new_of[108:] == -1)
    assert np.array_equal(s.positions, before[:108])
    s.run(duration=0.05)
    e = s.energy()
    # the removed spheres took their kinetic and potential energy along: the balance is not broken
    scale = e["initial_total"]
    assert abs(e["balance_error"] - bal0) < 1e-3 * scale
    with pytest.raises(ValueError, match="sphere ids"):
        s.remove_spheres([500])


@pytest.fixture(scope="module")
def fed():
    s = _scene()
    comp = FeedComponent("ore", _psd(), 2600.0)
    inflow = Inflow((-0.15, -0.15, 0.5), (0.15, 0.15, 0.58), RATE, [comp], velocity=(0, 0, -1.0),
                    t_stop_s=FEED_S, seed=3, batch_s=FEED_S)
    sink = Sink((-1, -1, -1.0), (1, 1, 0.0))
    meter = MassFlowMeter((0, 0, 0.25), (0, 0, -1), (0.5, 0, 0), (0, 0.5, 0))
    # dt from the smallest particle the feed can bring
    s.dt = 0.2 * _rayleigh(0.5 * _psd().d_min_m, 2600.0, 5e6, 0.3)
    log = run_flow(s, duration_s=0.65, chunk_s=0.005, inflows=[inflow], sinks=[sink], meters=[meter])
    return s, inflow, sink, meter, log


def _rayleigh(r, rho, E, nu):
    G = E / (2 * (1 + nu))
    return math.pi * r * math.sqrt(rho / G) / (0.1631 * nu + 0.8766)


def test_inflow_feeds_its_mass_rate(fed):
    s, inflow, sink, meter, log = fed
    due = RATE * FEED_S
    assert inflow.backlog_kg == 0.0
    assert abs(sum(inflow.fed_kg) - due) / due < 0.02
    # within one particle of the due mass
    assert abs(sum(inflow.fed_kg) - due) < 2600 * math.pi / 6 * _psd().d_max_m ** 3
    # the rate held over the feed: half the mass by half the time (within 2 %)
    t = np.array(log.t_s)
    fed_t = np.array(log.mass_fed_kg)
    k = int(np.argmin(np.abs(t - 0.5 * FEED_S)))      # the chunk end nearest half the feed time
    assert abs(fed_t[k] - RATE * t[k]) / (RATE * t[k]) < 0.02


def test_inflow_size_distribution_by_mass(fed):
    s, inflow, *_ = fed
    d = np.asarray(inflow.diameters_m[0])
    assert len(d) > 1000
    dist = _psd()
    got = psd_mod.passing_by_mass(d, dist.sizes_m)
    want = psd_mod.target_passing(dist, dist.sizes_m)
    assert np.max(np.abs(np.asarray(got) - np.asarray(want))) < 0.02, (got, want)


def test_sink_conserves_mass_exactly_and_the_meter_counts_what_passed(fed):
    s, inflow, sink, meter, log = fed
    fed_kg = sum(inflow.fed_kg)
    in_system = float(s.masses.sum()) if s.num_spheres else 0.0
    assert sink.removed_kg > 0.9 * fed_kg        # nearly everything fell through by 0.6 s
    assert in_system + sink.removed_kg == pytest.approx(fed_kg, rel=1e-12)
    assert len(sink.masses_kg) + s.num_spheres == sum(len(d) for d in inflow.diameters_m)
    below = float(s.masses[s.positions[:, 2] < 0.25].sum()) if s.num_spheres else 0.0
    assert meter.forward_kg == pytest.approx(sink.removed_kg + below, rel=1e-12)
    assert meter.backward_kg == 0.0
    assert log.mass_in_system_kg[-1] == pytest.approx(in_system, rel=1e-12)


def test_bad_flow_input_names_the_field():
    comp = FeedComponent("ore", _psd(), 2600.0)
    with pytest.raises(ValueError, match="mass_rate_kg_s"):
        Inflow((0, 0, 0), (1, 1, 1), -1.0, [comp])
    with pytest.raises(ValueError, match="mass_fraction"):
        Inflow((0, 0, 0), (1, 1, 1), 1.0, [FeedComponent("ore", _psd(), 2600.0, 0.5)])
    with pytest.raises(ValueError, match="hi > lo"):
        Sink((0, 0, 0), (0, 1, 1))
