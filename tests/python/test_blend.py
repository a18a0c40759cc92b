"""Blends in the repose tests (lab.blend, lab.repose_pairs): the fill sampled by mass per component, each
sphere with its component's material, every pair's interaction from its card or the test file's explicit
entry, and the errors for a pair nobody gives (canga-steel, seed conflict 8). Fast: no run."""
import copy
import math
import os

import numpy as np
import pytest

from yadeext.description import scene_description as sd
from yadeext.lab import blend, repose
from yadeext.lab import materials as mat_mod
from yadeext.util import read_toml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TEST = os.path.join(ROOT, "studies", "blend_60_40_lift", "cylinder_lift_blend_table6.toml")
BLEND = os.path.join(ROOT, "materials", "blend_hematite40_canga60.toml")


def _raw(**rig):
    raw = read_toml(TEST, "test file")
    raw["_path"] = TEST
    raw["rig"] = dict(raw["rig"], **rig)
    return raw


@pytest.fixture(scope="module")
def small():
    """The study's test on the smallest tube the rig allows (4 d_max): a few hundred spheres."""
    t = repose.check_test(_raw(inner_diameter_dmax=4.0), TEST)
    return t, repose.build_test(t)


def test_large_blend_fill_has_the_mass_fractions_within_one_particle():
    card = mat_mod.load_material(BLEND)
    comps = blend.components(card)
    assert [(c.name, c.mass_fraction) for c in comps] == [("hematite_friable", 0.4), ("canga", 0.6)]
    fill = blend.sample_fill(comps, 2000.0, np.random.default_rng(3), fines="lump")
    rep = fill.report()
    assert rep["count"] > 40000
    share = rep["largest_particle_mass_share"]
    for c in rep["components"]:
        # the realised fraction within one (the largest) particle's share of the fill's mass
        assert abs(c["realised_mass_fraction"] - c["target_mass_fraction"]) <= share, c
        # each component from its own Table 4 curve: 20 mm lumps (the fines) up to 50 mm
        d = fill.diameters_m[fill.component == [x.name for x in comps].index(c["material"])]
        assert d.min() == pytest.approx(0.020) and d.max() <= 0.050 + 1e-12
    assert sum(c["count"] for c in rep["components"]) == rep["count"]
    # each sphere's density is its component's
    rho = {c.name: c.card.density_kg_m3 for c in comps}
    assert np.all(fill.densities_kg_m3 == np.array([rho[m] for m in fill.materials]))


def test_blend_fill_in_the_test_has_both_materials_in_their_fractions(small):
    t, (spec, ctx) = small
    sph = spec["scene"]["spheres"]
    mats = np.array(sph["materials"])
    assert set(mats) == {"hematite_friable", "canga"}
    radii = np.array(sph["radii"])
    rho = np.where(mats == "canga", 1720.0, 2600.0)
    m = rho * (4.0 / 3.0 * math.pi) * radii * radii * radii
    rep = ctx["blend"]
    for c in rep["components"]:
        frac = m[mats == c["material"]].sum() / m.sum()
        assert frac == pytest.approx(c["realised_mass_fraction"], rel=1e-12)
        assert c["count"] == int(np.sum(mats == c["material"]))
        assert abs(frac - c["target_mass_fraction"]) <= rep["largest_particle_mass_share"]
    assert ctx["masses"].sum() == pytest.approx(m.sum(), rel=1e-12)
    # the rig is sized by the blend's largest particle (50 mm)
    assert ctx["d_max_m"] == pytest.approx(0.050)
    assert ctx["rig"].parameters["inner_diameter_m"] == pytest.approx(0.200)


def test_every_pair_gets_its_own_interaction(small):
    t, (spec, ctx) = small
    desc = spec["scene"]
    got = {blend.pair_name(*it["materials"]): it for it in desc["interactions"]}
    assert sorted(got) == ["canga__canga", "canga__hematite_friable", "canga__steel",
                           "hematite_friable__hematite_friable", "hematite_friable__steel"]
    # Table 6 as printed, its column read as rolling resistance (mu_d = mu_s)
    table6 = {"hematite_friable__hematite_friable": (2.88, 2.55, 0.1), "canga__hematite_friable": (3.78, 2.88, 0.1),
              "canga__canga": (0.3, 0.3, 0.3), "hematite_friable__steel": (0.56, 0.46, 0.1),
              "canga__steel": (0.56, 0.46, 0.1)}
    for name, (mu_s, mu_r, e) in table6.items():
        it = got[name]
        assert (it["friction_static"], it["friction_dynamic"], it["rolling_friction"], it["restitution"]) == \
            (mu_s, mu_s, mu_r, e), name
        assert it["rolling_model"] == "C" and it["rolling_damping"] == 0.3
    # the explicit canga-steel entry carries its stated assumption, the others their card
    src = ctx["interaction_sources"]
    assert src["canga__steel"]["set_kind"] == "explicit"
    assert "conflict 8" in src["canga__steel"]["explicit_source"]
    assert src["canga__hematite_friable"]["card"].endswith("canga__hematite_friable.toml")


def _sliding_scene(desc):
    """Every pair of ``desc`` (its materials and interactions) as one sliding contact: a 10 mm sphere of
    the second material pushed 0.1 mm into a fixed 1 m sphere of the first (or into the steel plane)
    and moved along its surface at 0.05 m/s, rotations blocked: once it slides, |F_t| = mu |F_n|."""
    R, r, d, v = 1.0, 0.01, 1e-4, 0.05
    c, rad, mat, vel = [], [], [], []
    wall = "steel"
    for k, it in enumerate(desc["interactions"]):
        a, b = it["materials"]
        if wall in (a, b):
            c += [[3.0 * k, 0.0, -2.0 + r - d]]
            rad += [r]
            mat += [a if b == wall else b]
            vel += [[0.0, v, 0.0]]
        else:
            c += [[3.0 * k, 0.0, 0.0], [3.0 * k, 0.0, R + r - d]]
            rad += [R, r]
            mat += [a, b]
            vel += [[0.0, 0.0, 0.0], [0.0, v, 0.0]]
    return {"gravity": [0.0, 0.0, 0.0], "dt": 1e-5, "materials": desc["materials"],
            "interactions": desc["interactions"],
            "spheres": {"centers": c, "radii": rad, "materials": mat, "velocities": vel,
                        "blocked_dofs": ["xyzXYZ"] * len(rad)},
            "walls": [{"type": "plane", "point": [0.0, 0.0, -2.0], "normal": [0.0, 0.0, 1.0], "material": wall,
                       "half_size": 3.0 * len(desc["interactions"]) + 2.0}],
            "run": {"steps": 6000, "record_every": 6000}}


def _friction_read_back(out, scene):
    """{pair name: |F_t| / |F_n|} of the last frame's contacts (each sliding)."""
    mats = scene["spheres"]["materials"]
    got = {}
    for ct in out["frames"][-1]["contacts"]:
        names = [mats[b["sphere"]] if "sphere" in b else "steel" for b in (ct["body1"], ct["body2"])]
        assert ct["is_sliding"], names
        fn, ft = np.array(ct["normal_force"]), np.array(ct["shear_force"])
        got[blend.pair_name(*names)] = math.sqrt(float(np.sum(ft * ft)) / float(np.sum(fn * fn)))
    return got


def test_each_pair_slides_at_its_own_friction_on_the_native_engine(small):
    """The engine, not only the description: each pair's contact force read back while it slides."""
    from yadeext.core import native_runner
    t, (spec, ctx) = small
    scene = _sliding_scene(spec["scene"])
    got = _friction_read_back(native_runner.run_native(scene), scene)
    want = {blend.pair_name(*it["materials"]): it["friction_dynamic"] for it in spec["scene"]["interactions"]}
    assert got == pytest.approx(want, rel=1e-6)
    assert want["canga__hematite_friable"] == 3.78 and want["canga__canga"] == 0.3


def test_blend_on_yade_resolves_one_matchmaker_entry_per_pair(small):
    """YADE's MatchMakers give per-pair friction and restitution: a blend runs there as long as its
    physics is YADE's (mu_d = mu_s, rolling "none" or "yade"); Table 6's type-C rolling is refused."""
    from yadeext.yade import yade_runner
    t, (spec, ctx) = small
    with pytest.raises(yade_runner.UnsupportedPhysicsError, match="rolling"):
        yade_runner.yade_scene(spec["scene"])
    desc = copy.deepcopy(spec["scene"])
    for it in desc["interactions"]:
        it.update(rolling_model="none", rolling_friction=0.0)
        it.pop("rolling_damping", None)
    desc = sd.validate(desc)
    ys = yade_runner.yade_scene(desc)
    fa = {blend.pair_name(*p["materials"]): (p["friction_angle"], p["restitution"]) for p in ys["pairs"]}
    assert fa["canga__hematite_friable"] == (math.atan(3.78), 0.1)
    assert fa["canga__canga"] == (math.atan(0.3), 0.3)
    assert fa["canga__steel"] == (math.atan(0.56), 0.1)
    assert len(fa) == 5
    # and YADE runs it: each pair slides at its own friction
    scene = _sliding_scene(desc)
    got = _friction_read_back(yade_runner.run_yade(scene, timeout=120), scene)
    assert got == pytest.approx({blend.pair_name(*it["materials"]): it["friction_static"]
                                 for it in desc["interactions"]}, rel=1e-6)


def test_missing_canga_steel_names_the_file_and_the_field():
    raw = _raw()
    del raw["interaction"]["pairs"]
    with pytest.raises(repose.TestFileError, match=r"cylinder_lift_blend_table6.toml: field "
                                                   r"'interaction.pairs.canga__steel': is required: .*canga__steel.toml "
                                                   r"holds no values .*conflict 8"):
        repose.check_test(raw, TEST)


def test_explicit_pair_errors_name_the_field_and_the_allowed_values():
    raw = _raw()
    del raw["interaction"]["pairs"]["canga__steel"]["source"]
    with pytest.raises(repose.TestFileError, match=r"field 'interaction.pairs.canga__steel.source': is required"):
        repose.check_test(raw, TEST)
    raw = _raw()
    raw["interaction"]["pairs"]["canga__iron"] = {"restitution": 0.1, "friction_static": 0.5, "source": "x"}
    with pytest.raises(repose.TestFileError, match=r"field 'interaction.pairs.canga__iron': is not a pair of this "
                                                   r"test; allowed: 'canga__canga', .*'hematite_friable__steel'"):
        repose.check_test(raw, TEST)
    raw = _raw()
    raw["interaction"]["pairs"]["canga__steel"]["friction"] = 0.5
    with pytest.raises(repose.TestFileError, match=r"field 'interaction.pairs.canga__steel.friction': unknown key "
                                                   r"\(allowed: \['adhesion', 'friction_dynamic'"):
        repose.check_test(raw, TEST)
    raw = _raw()
    raw["interaction"]["pairs"]["canga__steel"]["restitution"] = 1.5
    with pytest.raises(repose.TestFileError, match=r"field 'interaction.pairs.canga__steel.restitution': must be"):
        repose.check_test(raw, TEST)


def test_explicit_entry_replaces_a_card_pair():
    raw = _raw()
    raw["interaction"]["pairs"]["canga__canga"] = {"restitution": 0.5, "friction_static": 0.7,
                                                   "friction_dynamic": 0.7, "rolling_friction": 0.2,
                                                   "source": "a test of the format"}
    t = repose.check_test(raw, TEST)
    it, src = t.interactions["canga__canga"]
    assert (it["restitution"], it["friction_static"], it["rolling_friction"], it["rolling_model"]) == (0.5, 0.7, 0.2, "C")
    assert src["set_kind"] == "explicit" and src["explicit_source"] == "a test of the format"


def test_a_calibration_study_refuses_a_blend_test_naming_the_field(tmp_path):
    from yadeext.calibration import study as cal_study
    raw = {"study": {"name": "blend", "data": "data.csv"}, "tests": {"cylinder_lift": {"file": TEST}}}
    with pytest.raises(cal_study.StudyFileError, match=r"field 'tests.cylinder_lift.file': .*names the blend "
                                                       r"'blend_hematite40_canga60': a blend is not calibrated yet"):
        cal_study.check_study(raw, str(tmp_path / "study.toml"))
