"""The layered fill (issue 17 item 2): a cloud let go in layers, each moved down to just above the
spheres already free, so no sphere falls further than a layer's clearance plus its thickness.

The scene is three columns of 10 mm spheres far enough apart that no two touch: only the plate is
hit, so the impact speed and the Hertz overlap are known in closed form (an impact overlap over the
radius does not depend on the radius: delta/r = (15 m* v^2 / (16 E* sqrt(r)))^(2/5) / r, m* ~ r^3).
"""
import copy
import math

import numpy as np
import pytest

from yadeext import staged
from yadeext.core import analytic
from yadeext.lab import repose
from test_repose import MINIMAL

R = 0.01
HEIGHTS = (0.05, 0.30, 0.60)  # layer 0 (free from the start), 1, 2: centre heights [m]
INTERVAL_S = 0.15
CLEARANCE_M = 0.005


def _scene():
    xy = [(0.0, 0.0), (0.05, 0.0), (-0.05, 0.0), (0.0, 0.05), (0.0, -0.05)]
    centres = [[*xy[0], HEIGHTS[0]], [*xy[1], HEIGHTS[1]], [*xy[2], HEIGHTS[1]],
               [*xy[3], HEIGHTS[2]], [*xy[4], HEIGHTS[2]]]
    return {"gravity": [0, 0, -9.81], "dt": 2e-5,
            "materials": [{"name": "ore", "density": 2600.0, "young_modulus": 0.24e9, "poisson_ratio": 0.3},
                          {"name": "steel", "density": 7850.0, "young_modulus": 100e9, "poisson_ratio": 0.3}],
            "interactions": [{"materials": ["ore", "ore"], "restitution": 0.3,
                              "friction_static": 0.5, "friction_dynamic": 0.5},
                             {"materials": ["ore", "steel"], "restitution": 0.3,
                              "friction_static": 0.5, "friction_dynamic": 0.5}],
            "spheres": {"centers": centres, "radii": [R] * 5, "materials": ["ore"] * 5},
            "walls": [{"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1], "material": "steel",
                       "half_size": 0.2}],
            "run": {"steps": 1, "record_every": 1}}


def _spec(layered=True, guard=None):
    fill = {"name": "fill", "kinetic_energy_below_J": 1e-9, "max_duration_s": 1.2, "min_duration_s": 0.5,
            "check_every_s": 0.01}
    if layered:
        fill["release_layers"] = {"layers": [[1, 2], [3, 4]], "interval_s": INTERVAL_S, "clearance_m": CLEARANCE_M}
    if guard is not None:
        fill["max_overlap_fraction"] = guard
    return {"scene": _scene(), "snapshot_every_s": 0.01, "stages": [fill, {"name": "after", "duration_s": 0.05}]}


def _impact_overlap_fraction(v):
    """Closed-form Hertz impact overlap of a 10 mm ore sphere on the steel plate, over its radius."""
    m = analytic.sphere_mass(R, 2600.0)
    e_star = analytic.effective_modulus(0.24e9, 0.3, 100e9, 0.3)
    return analytic.hertz_impact(m, R, e_star, v)["max_overlap"] / R


def test_shift_moves_a_layer_down_to_the_clearance_and_never_up():
    assert staged.release_shift_m([0.02, 0.05], [0.31, 0.29], 0.005) == pytest.approx(0.055 - 0.29)
    assert staged.release_shift_m([0.40], [0.29], 0.005) == 0.0  # already low enough: not raised
    assert staged.release_shift_m([], [0.29], 0.005) == 0.0      # nothing free yet: not moved
    assert staged.release_chunks(0.15, 2e-5, None) == [7500]   # a whole number of steps ...
    assert staged.release_chunks(1e-9, 2e-5, None) == [1]      # ... and at least one
    assert staged.release_chunks(0.15, 2e-5, 0.04) == [2000, 2000, 2000, 1500]


def test_held_layers_stay_put_and_each_lands_from_its_clearance():
    res = staged.run_staged_native(_spec(), progress=False)
    snaps = res["snapshots"]
    x0 = np.asarray(snaps[0]["positions"])
    for s in snaps:
        x = np.asarray(s["positions"])
        if s["time_s"] < INTERVAL_S - 1e-9:  # layers 1 and 2 are held, bit for bit
            assert np.array_equal(x[1:], x0[1:])
        elif s["time_s"] < 2 * INTERVAL_S - 1e-9:
            assert np.array_equal(x[3:], x0[3:])
    # 10 ms after the first release, layer 1 has fallen freely from its clearance above layer 0's top
    at = {round(s["time_s"], 6): np.asarray(s["positions"]) for s in snaps}
    top0 = at[INTERVAL_S][0, 2] + R  # at the release (snapshot before the move; layer 0 still bounces a little)
    x = at[INTERVAL_S + 0.01]
    assert x[1, 2] == pytest.approx(top0 + CLEARANCE_M + R - 0.5 * 9.81 * 0.01 ** 2, abs=2e-5)
    assert res["stages"][0]["converged"] is True
    assert res["stages"][0]["t_end_s"] >= 0.5 - 1e-9
    final = np.asarray(res["final"]["positions"])
    assert np.allclose(final[:, 2], R, atol=1e-4)  # every sphere ends on the plate
    assert np.allclose(final[:, :2], x0[:, :2], atol=1e-9)  # straight down


def test_the_layers_keep_the_impact_overlap_that_a_pour_exceeds():
    # a pour from 0.6 m hits at 3.4 m/s (delta/r ~ 4.8 %); the layered fill's worst fall is
    # clearance + (layer 1's lift above layer 0: 0 here) ~ 0.025 m + the clearance, i.e. < 1 m/s (~1.5 %)
    v_pour = math.sqrt(2 * 9.81 * (HEIGHTS[2] - R))
    v_layer = math.sqrt(2 * 9.81 * (2 * R + CLEARANCE_M))
    guard = 0.03
    assert _impact_overlap_fraction(v_pour) > guard > _impact_overlap_fraction(v_layer)
    staged.run_staged_native(_spec(layered=True, guard=guard), progress=False)  # passes
    with pytest.raises(Exception, match="max_overlap_fraction"):
        staged.run_staged_native(_spec(layered=False, guard=guard), progress=False)


def test_a_stage_guard_holds_only_during_its_stage():
    spec = _spec(layered=True, guard=0.03)
    spec["max_overlap_fraction"] = 0.2
    res = staged.run_staged_native(spec, progress=False)
    assert res["stages"][1]["name"] == "after"


@pytest.mark.parametrize("mutate,match", [
    (lambda s: s["stages"][0]["release_layers"].pop("clearance_m"), "exactly the keys"),
    (lambda s: s["stages"][0]["release_layers"].update(layers=[[1, 2], [2, 3]]), "listed twice"),
    (lambda s: s["stages"][0]["release_layers"].update(layers=[[1, 9]]), r"in \[0, 5\)"),
    (lambda s: s["stages"][0]["release_layers"].update(layers=[]), "non-empty list"),
    (lambda s: s["stages"][0]["release_layers"].update(interval_s=-1.0), "interval_s"),
    (lambda s: s["stages"][0].update(max_duration_s=0.2, min_duration_s=0.1), "must hold the releases"),
    (lambda s: s["stages"][1].update(release_layers=s["stages"][0]["release_layers"]), "only on a kinetic-energy"),
    (lambda s: s["stages"][0].update(max_overlap_fraction=0.9), "max_overlap_fraction"),
])
def test_release_spec_errors_name_the_field(mutate, match):
    spec = _spec()
    mutate(spec)
    with pytest.raises(ValueError, match=match):
        staged.validate_staged(spec)


@pytest.mark.yade
def test_yade_releases_the_layers_as_the_native_engine_does():
    spec = _spec()
    nat = staged.run_staged_native(copy.deepcopy(spec), parity="yade", progress=False)
    yad = staged.run_staged_yade(spec, progress=False)
    assert [s["time_s"] for s in nat["snapshots"]] == pytest.approx([s["time_s"] for s in yad["snapshots"]], abs=1e-9)
    # the same release instants and shifts: every snapshot within 1 % of a radius (the bounces on the
    # plate differ by the engines' integrators only)
    worst = max(float(np.max(np.abs(np.asarray(a["positions"]) - np.asarray(b["positions"]))))
                for a, b in zip(nat["snapshots"], yad["snapshots"]))
    assert worst < 1e-4, worst


def test_fill_layers_partition_the_cloud_by_height():
    rng = np.random.default_rng(3)
    c = rng.uniform(0, 1, (200, 3))
    layers = repose.fill_layers(c, 0.0, 0.1)
    ids = [i for layer in layers for i in layer]
    assert len(ids) == len(set(ids))
    lowest = set(range(200)) - set(ids)
    assert lowest == set(np.flatnonzero(c[:, 2] < 0.1).tolist())
    tops = [c[layer, 2].max() for layer in layers]
    bottoms = [c[layer, 2].min() for layer in layers]
    assert all(t < b for t, b in zip(tops, bottoms[1:]))  # lowest first, no overlap in height
    assert all(layer == sorted(layer) for layer in layers)


# test_repose's minimal cylinder lift, filled in layers under a 0.05 fill guard
MINIMAL_LAYERS = MINIMAL.replace('name = "mini"', 'name = "mini_layers"') + \
    'fill = "layers"\nfill_max_overlap_fraction = 0.05\n'


def test_a_test_file_builds_the_layered_fill_from_its_cloud(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(MINIMAL_LAYERS)
    test = repose.load_test(str(p))
    spec, ctx = repose.build_test(test)
    fill = spec["stages"][0]
    rl = fill["release_layers"]
    d_max = ctx["d_max_m"]
    c = np.asarray(spec["scene"]["spheres"]["centers"])
    assert rl["clearance_m"] == pytest.approx(0.1 * d_max)
    assert rl["layers"] == repose.fill_layers(c, 0.0, 2.0 * d_max)
    assert ctx["fill_layers"] == len(rl["layers"]) + 1 >= 3
    fall = math.sqrt(2 * 2.1 * d_max / 9.81)
    assert rl["interval_s"] == pytest.approx(2 * fall)
    assert fill["min_duration_s"] == pytest.approx(len(rl["layers"]) * rl["interval_s"] + fall)
    assert fill["max_overlap_fraction"] == 0.05
    assert spec["max_overlap_fraction"] == 0.075  # the later stages keep the run's guard (its default)
    # the pour (the default) builds as before but for the fill's guard, 0.05 by default
    p.write_text(MINIMAL_LAYERS.replace('fill = "layers"\nfill_max_overlap_fraction = 0.05\n', ""))
    spec2, _ = repose.build_test(repose.load_test(str(p)))
    assert "release_layers" not in spec2["stages"][0] and spec2["stages"][0]["max_overlap_fraction"] == 0.05
    assert spec2["scene"]["spheres"] == spec["scene"]["spheres"]  # same cloud, same sample


def test_a_layered_fill_runs_under_a_five_percent_guard(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(MINIMAL_LAYERS)
    r = repose.run_test(str(p), progress=False, write_vtk=False)
    assert r["stages"][0]["name"] == "fill" and r["stages"][0]["converged"] is True
    assert r["parameters"]["run"]["fill"] == "layers"


@pytest.mark.parametrize("line,match", [
    ('fill = "drop"', "run.fill"), ("fill_layer_dmax = 0.1", "run.fill_layer_dmax"),
    ("fill_layer_clearance_dmax = -1", "run.fill_layer_clearance_dmax"),
    ("fill_layer_interval_s = 0", "run.fill_layer_interval_s"),
    ("fill_max_overlap_fraction = 0.9", "run.fill_max_overlap_fraction"),
])
def test_fill_settings_out_of_range_name_the_field(tmp_path, line, match):
    p = tmp_path / "t.toml"
    base = MINIMAL_LAYERS.replace("fill_max_overlap_fraction = 0.05\n", "")
    p.write_text(base.replace('fill = "layers"', line) if line.startswith("fill =")
                 else base.replace('fill = "layers"', 'fill = "layers"\n' + line))
    with pytest.raises(ValueError, match=match):
        repose.load_test(str(p))
