"""Tests of yadeext.psd: sampling sphere diameters BY MASS from the seed's sieve tables (3 and 4).

Run:  .venv/bin/python -m pytest tests/python/test_psd.py
"""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest
from scipy.integrate import quad

HERE = os.path.dirname(os.path.abspath(__file__))
PYDIR = os.path.normpath(os.path.join(HERE, "..", "..", "yade-ext", "python"))
if PYDIR not in sys.path:
    sys.path.insert(0, PYDIR)

try:
    from yadeext import psd  # noqa: E402
except ImportError:  # the package __init__ needs the compiled engine; psd.py does not
    _spec = importlib.util.spec_from_file_location("yadeext_psd", os.path.join(PYDIR, "yadeext", "psd.py"))
    psd = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(psd)

SD = psd.SizeDistribution
RHO = {"hematite": 2600.0, "canga": 1720.0}  # Table 2 [kg/m^3]

# Seed tables as printed (top size first, mm and % passing)
DISTS = {
    "table3_hematite": (SD.from_percent_mm([32.5, 30, 27.5, 25, 22.5, 20], [100, 98, 84, 50, 16, 2],
                                           name="Table 3 hematite"), RHO["hematite"]),
    "table4_hematite": (SD.from_percent_mm([50, 40, 20], [100, 80, 5], name="Table 4 hematite"),
                        RHO["hematite"]),
    "table4_canga": (SD.from_percent_mm([50, 40, 20], [100, 72, 40], name="Table 4 Ore Canga"),
                     RHO["canga"]),
    "table4_thick_canga": (SD.from_percent_mm([50, 40, 20], [100, 78, 45], name="Table 4 Ore Thick Canga"),
                           RHO["canga"]),
}
TABLE4 = [k for k in DISTS if k.startswith("table4")]
TOL = 0.02  # passing fraction, absolute


def policy_kwargs(policy, dist):
    # extrapolate needs a stated floor; half the smallest sieve
    return {"min_diameter_m": 0.5 * dist.d_min_m} if policy == "extrapolate" else {}


def check_points(dist, policy):
    """Sieves plus the middle of every class (the middle is where the within-class shape shows)."""
    s = dist.sizes_m
    pts = list(s) + list(0.5 * (s[1:] + s[:-1]))
    if policy == "extrapolate":
        lo = 0.5 * dist.d_min_m
        pts += [math.sqrt(lo * dist.d_min_m), 0.75 * dist.d_min_m]
    return np.array(sorted(pts))


def hand_target(dist, policy, d):
    """Expected passing written out independently of psd._classes."""
    f0 = dist.fines_fraction
    if policy == "cutoff":
        return (dist.passing_at(np.maximum(d, dist.d_min_m)) - f0) / (1 - f0) * (d >= dist.d_min_m)
    if policy == "lump":  # lump sits at the smallest sieve and passes it
        return np.where(d >= dist.d_min_m, dist.passing_at(np.maximum(d, dist.d_min_m)), 0.0)
    lo = 0.5 * dist.d_min_m
    below = f0 * np.log(np.maximum(d, lo) / lo) / math.log(dist.d_min_m / lo)
    return np.where(d >= dist.d_min_m, dist.passing_at(np.maximum(d, dist.d_min_m)), below)


# ------------------------------------------------------------------------- curve reproduced
@pytest.mark.parametrize("mode", ["count", "mass"])
@pytest.mark.parametrize("policy", ["cutoff", "lump", "extrapolate"])
@pytest.mark.parametrize("key", list(DISTS))
def test_target_curve_reproduced(key, policy, mode):
    dist, rho = DISTS[key]
    kw = policy_kwargs(policy, dist)
    n_target = 2500
    if mode == "count":
        r = psd.sample_diameters(dist, count=n_target, density_kg_m3=rho, rng=np.random.default_rng(7),
                                 fines=policy, **kw)
        assert r.count == n_target
    else:
        m = n_target / psd.expected_count_per_kg(dist, density_kg_m3=rho, fines=policy, **kw)
        r = psd.sample_diameters(dist, total_mass_kg=m, density_kg_m3=rho, rng=np.random.default_rng(7),
                                 fines=policy, **kw)
        assert r.count >= 2000
        assert abs(r.total_mass_kg - m) / m < 0.01
    # reported mass is the spheres' mass
    assert r.total_mass_kg == pytest.approx(rho * math.pi / 6 * np.sum(r.diameters_m ** 3), rel=1e-12)
    pts = check_points(dist, policy)
    got = psd.passing_by_mass(r.diameters_m, pts)
    want = hand_target(dist, policy, pts)
    np.testing.assert_allclose(psd.target_passing(dist, pts, fines=policy, **kw), want, atol=1e-12)
    assert np.max(np.abs(got - want)) < TOL, (pts, got, want)
    # the report carries the same comparison at the sieves
    rep = r.report()
    np.testing.assert_allclose(rep["achieved_passing"], rep["target_passing"], atol=TOL)
    assert rep["count"] == r.count and rep["policy"] == policy
    assert r.d_max_m <= dist.d_max_m
    assert r.d_min_m >= (kw.get("min_diameter_m") or dist.d_min_m) * (1 - 1e-12)


# ------------------------------------------------------------------------- policies
def test_cutoff_removes_exactly_the_fines():
    for key, (dist, rho) in DISTS.items():
        r = psd.sample_diameters(dist, count=2000, density_kg_m3=rho, rng=np.random.default_rng(1))
        assert r.mass_fraction_removed == dist.fines_fraction
        assert r.n_fines == 0
        assert r.d_min_m >= dist.d_min_m
        assert psd.passing_by_mass(r.diameters_m, [dist.d_min_m])[0] == 0.0


def test_cutoff_with_floor_above_smallest_sieve():
    dist, rho = DISTS["table3_hematite"]
    floor = 0.02125  # middle of the 20-22.5 mm class: P = 0.02 + 0.14/2 = 0.09
    r = psd.sample_diameters(dist, count=3000, density_kg_m3=rho, rng=np.random.default_rng(2),
                             min_diameter_m=floor)
    assert r.mass_fraction_removed == pytest.approx(0.09, abs=1e-12)
    assert r.d_min_m >= floor
    got = psd.passing_by_mass(r.diameters_m, [0.0225, 0.025])
    np.testing.assert_allclose(got, [(0.16 - 0.09) / 0.91, (0.50 - 0.09) / 0.91], atol=TOL)


def test_lump_puts_the_fines_mass_into_fines_spheres():
    dist, rho = DISTS["table4_canga"]  # 40 % below 20 mm
    for d_f in (None, 0.012):
        r = psd.sample_diameters(dist, count=3000, density_kg_m3=rho, rng=np.random.default_rng(3),
                                 fines="lump", fines_diameter_m=d_f)
        d_f_used = dist.d_min_m if d_f is None else d_f
        is_lump = r.diameters_m == d_f_used
        assert r.n_fines == int(is_lump.sum()) > 0
        assert r.fines_diameter_m == d_f_used
        m_lump = rho * math.pi / 6 * d_f_used ** 3
        assert r.n_fines * m_lump / r.total_mass_kg == pytest.approx(0.40, abs=TOL)
        assert r.mass_fraction_removed == 0.0
    # by mass: count fixed by the fines mass and the lump sphere mass
    r = psd.sample_diameters(dist, total_mass_kg=50.0, density_kg_m3=rho, rng=np.random.default_rng(3),
                             fines="lump")
    assert r.n_fines == round(0.40 * 50.0 / (rho * math.pi / 6 * 0.02 ** 3))
    with pytest.raises(ValueError, match="fines_diameter_m"):  # fines pass the 20 mm sieve
        psd.sample_diameters(dist, count=10, density_kg_m3=rho, rng=np.random.default_rng(0),
                             fines="lump", fines_diameter_m=0.025)
    with pytest.raises(ValueError, match="min_diameter_m"):  # floor above the lump
        psd.sample_diameters(dist, count=10, density_kg_m3=rho, rng=np.random.default_rng(0),
                             fines="lump", fines_diameter_m=0.01, min_diameter_m=0.015)


def test_extrapolate_needs_a_lower_bound():
    dist, rho = DISTS["table4_thick_canga"]
    g = np.random.default_rng(0)
    with pytest.raises(ValueError, match="min_diameter_m"):
        psd.sample_diameters(dist, count=100, density_kg_m3=rho, rng=g, fines="extrapolate")
    with pytest.raises(ValueError, match="min_diameter_m"):  # must lie below the smallest sieve
        psd.sample_diameters(dist, count=100, density_kg_m3=rho, rng=g, fines="extrapolate",
                             min_diameter_m=0.02)
    r = psd.sample_diameters(dist, count=3000, density_kg_m3=rho, rng=g, fines="extrapolate",
                             min_diameter_m=0.004)
    assert r.d_min_m >= 0.004 and r.mass_fraction_removed == 0.0
    # linear in log d from 0 at 4 mm to 45 % at 20 mm
    d = np.array([0.006, 0.01, 0.02])
    want = 0.45 * np.log(d / 0.004) / math.log(5.0)
    np.testing.assert_allclose(psd.passing_by_mass(r.diameters_m, d), want, atol=TOL)


def test_fines_diameter_only_with_lump():
    dist, rho = DISTS["table3_hematite"]
    with pytest.raises(ValueError, match="fines_diameter_m"):
        psd.sample_diameters(dist, count=10, density_kg_m3=rho, rng=np.random.default_rng(0),
                             fines="cutoff", fines_diameter_m=0.01)


def test_policy_enum_and_string_agree():
    dist, rho = DISTS["table4_hematite"]
    a = psd.sample_diameters(dist, count=500, density_kg_m3=rho, rng=np.random.default_rng(5), fines="lump")
    b = psd.sample_diameters(dist, count=500, density_kg_m3=rho, rng=np.random.default_rng(5),
                             fines=psd.FinesPolicy.LUMP)
    np.testing.assert_array_equal(a.diameters_m, b.diameters_m)


# ------------------------------------------------------------------------- reproducibility
def test_reproducible_with_seed_and_different_with_another():
    dist, rho = DISTS["table3_hematite"]
    run = lambda seed: psd.sample_diameters(dist, count=2000, density_kg_m3=rho,  # noqa: E731
                                            rng=np.random.default_rng(seed)).diameters_m
    np.testing.assert_array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))
    d = run(11)
    assert not np.all(np.diff(d) >= 0)  # shuffled, not in class order


# ------------------------------------------------------------------------- the check has teeth
def _number_sampling(dist, n, rng):
    """WRONG on purpose: reads the cutoff-renormalised curve as a NUMBER distribution
    (uniform in d between sieves)."""
    p = (dist.passing_fraction - dist.fines_fraction) / (1 - dist.fines_fraction)
    return np.interp(rng.random(n), p, dist.sizes_m)


def _uniform_number_within_class(dist, n, rng):
    """WRONG on purpose: right mass per class, but uniform NUMBER density in d inside a class."""
    s, p = dist.sizes_m, (dist.passing_fraction - dist.fines_fraction) / (1 - dist.fines_fraction)
    w = np.diff(p)
    mean_d3 = (s[1:] ** 4 - s[:-1] ** 4) / (4 * (s[1:] - s[:-1]))  # E[d^3], d uniform
    counts = np.round(n * (w / mean_d3) / np.sum(w / mean_d3)).astype(int)
    return np.concatenate([rng.uniform(s[k], s[k + 1], c) for k, c in enumerate(counts)])


@pytest.mark.parametrize("key", TABLE4)
def test_number_sampling_fails_the_check(key):
    dist, rho = DISTS[key]
    rng = np.random.default_rng(9)
    good = psd.sample_diameters(dist, count=4000, density_kg_m3=rho, rng=rng).diameters_m
    s = dist.sizes_m
    want = (dist.passing_fraction - dist.fines_fraction) / (1 - dist.fines_fraction)
    assert np.max(np.abs(psd.passing_by_mass(good, s) - want)) < TOL
    wrong = _number_sampling(dist, 4000, rng)
    assert np.max(np.abs(psd.passing_by_mass(wrong, s) - want)) > 5 * TOL
    # within-class shape: mid-class passing (30 mm) catches uniform-in-d number draws
    mid = np.array([0.030, 0.045])
    want_mid = (dist.passing_at(mid) - dist.fines_fraction) / (1 - dist.fines_fraction)
    assert np.max(np.abs(psd.passing_by_mass(good, mid) - want_mid)) < TOL
    wrong2 = _uniform_number_within_class(dist, 4000, rng)
    assert np.max(np.abs(psd.passing_by_mass(wrong2, s) - want)) < TOL  # sieves alone can't tell
    assert np.max(np.abs(psd.passing_by_mass(wrong2, mid) - want_mid)) > TOL


# ------------------------------------------------------------------------- distribution object
def test_distribution_properties():
    t3 = DISTS["table3_hematite"][0]
    assert t3.d50_m == pytest.approx(0.025)
    assert (t3.d_min_m, t3.d_max_m, t3.fines_fraction) == (pytest.approx(0.020), pytest.approx(0.0325), 0.02)
    assert t3.passing_at(0.02125) == pytest.approx(0.09)
    assert t3.passing_at(0.04) == 1.0
    np.testing.assert_allclose(t3.passing_at([0.0225, 0.02625]), [0.16, 0.67])
    h4 = DISTS["table4_hematite"][0]
    assert h4.d50_m == pytest.approx(0.020 + 0.020 * 0.45 / 0.75)  # linear in d
    with pytest.raises(ValueError, match="d_m"):
        t3.passing_at(0.019)  # below the smallest sieve: unknown
    with pytest.raises(ValueError, match="fraction"):
        psd.SizeDistribution.from_percent_mm([50, 40, 20], [100, 60, 55]).size_at_passing(0.5)
    asc = SD.from_percent_mm([20, 40, 50], [5, 80, 100])
    np.testing.assert_array_equal(asc.sizes_m, h4.sizes_m)
    np.testing.assert_array_equal(asc.passing_fraction, h4.passing_fraction)


@pytest.mark.parametrize("sizes, passing, field", [
    ([0.02, 0.04, 0.03], [0.1, 0.5, 1.0], r"sizes_m\[2\]"),          # non-monotone size
    ([0.02, 0.03, 0.04], [0.1, 0.05, 1.0], r"passing_fraction\[1\]"),  # decreasing passing
    ([0.02, 0.03, 0.04], [0.1, 0.5, 1.2], r"passing_fraction\[2\]"),   # > 1
    ([0.02, 0.03, 0.04], [0.1, 0.5, 0.9], r"passing_fraction\[2\]"),   # last != 1
    ([-0.02, 0.03, 0.04], [0.1, 0.5, 1.0], r"sizes_m\[0\]"),           # negative size
    ([0.02, 0.03, 0.04], [-0.1, 0.5, 1.0], r"passing_fraction\[0\]"),  # negative passing
    ([0.02, float("nan")], [0.5, 1.0], r"sizes_m\[1\]"),
    ([0.02], [1.0], "sizes_m"),                                       # < 2 points
    ([0.02, 0.03], [1.0, 1.0], r"passing_fraction\[0\]"),              # no classes
    ([0.02, 0.03, 0.04], [0.1, 1.0], "lengths differ"),
])
def test_bad_curve_raises(sizes, passing, field):
    with pytest.raises(ValueError, match=field):
        SD(sizes, passing)


def test_bad_percent_table_names_printed_index():
    with pytest.raises(ValueError, match=r"passing_percent\[0\].*\[0, 100\]"):
        SD.from_percent_mm([50, 40, 20], [101, 80, 5])
    with pytest.raises(ValueError, match=r"passing_percent\[1\]"):  # printed order, descending
        SD.from_percent_mm([50, 40, 20], [100, 3, 5])
    with pytest.raises(ValueError, match=r"sizes_mm\[1\]"):
        SD.from_percent_mm([50, 0, 20], [100, 80, 5])


def test_bad_sampling_arguments_raise():
    dist, rho = DISTS["table3_hematite"]
    g = np.random.default_rng(0)
    cases = [
        (dict(count=10, total_mass_kg=1.0), "exactly one"),
        (dict(), "exactly one"),
        (dict(count=10, fines="smear"), "fines.*cutoff"),
        (dict(count=0), "count"),
        (dict(count=10.5), "count"),
        (dict(count=True), "count"),
        (dict(total_mass_kg=-1.0), "total_mass_kg"),
        (dict(total_mass_kg=1e-6), "total_mass_kg"),  # below half a particle everywhere
        (dict(count=10, density_kg_m3=0.0), "density_kg_m3"),
        (dict(count=10, rng=42), "rng"),
        (dict(count=10, min_diameter_m=-0.001), "min_diameter_m"),
        (dict(count=10, min_diameter_m=0.04), "min_diameter_m"),
    ]
    for extra, msg in cases:
        kw = dict(density_kg_m3=rho, rng=g)
        kw.update(extra)
        with pytest.raises(ValueError, match=msg):
            psd.sample_diameters(dist, **kw)
    with pytest.raises(ValueError, match="dist"):
        psd.sample_diameters([0.02, 0.03], count=10, density_kg_m3=rho, rng=g)


# ------------------------------------------------------------------------- helpers
def test_passing_by_mass_by_hand():
    d = np.array([0.002, 0.001, 0.002])  # masses 8 : 1 : 8
    np.testing.assert_allclose(psd.passing_by_mass(d, [0.0005, 0.001, 0.0015, 0.002, 0.003]),
                               [0.0, 1 / 17, 1 / 17, 1.0, 1.0])
    with pytest.raises(ValueError, match="diameters_m"):
        psd.passing_by_mass([0.001, -0.001], [0.001])
    with pytest.raises(ValueError, match="sieve_sizes_m"):
        psd.passing_by_mass([0.001], [0.0])


def test_expected_count_per_kg_against_quadrature():
    a, b, rho = 0.02, 0.04, 2600.0
    dist = SD([a, b], [0.0, 1.0])
    # mass uniform in d: 1 kg spread as dm = dd/(b-a); count = integral of dm / (rho pi d^3 / 6)
    want = quad(lambda d: 1.0 / (b - a) / (rho * math.pi / 6 * d ** 3), a, b)[0]
    assert psd.expected_count_per_kg(dist, density_kg_m3=rho) == pytest.approx(want, rel=1e-10)
    r = psd.sample_diameters(dist, total_mass_kg=100.0, density_kg_m3=rho, rng=np.random.default_rng(4))
    assert r.count / r.total_mass_kg == pytest.approx(want, rel=0.01)


def test_fill_mass_kg():
    v = math.pi * 0.1 ** 2 * 0.3  # cylinder r 0.1 m, h 0.3 m
    assert psd.fill_mass_kg(v, 0.6, 2600.0) == pytest.approx(v * 0.6 * 2600.0)
    for args, msg in [((0.0, 0.6, 2600), "volume_m3"), ((v, 1.0, 2600), "solid_fraction"),
                      ((v, 0.0, 2600), "solid_fraction"), ((v, 0.6, -1), "density_kg_m3")]:
        with pytest.raises(ValueError, match=msg):
            psd.fill_mass_kg(*args)
