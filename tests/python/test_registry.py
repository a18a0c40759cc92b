"""The model registry: one compile-time list per family in C++ (yadeext/registry.hpp), read by every
Python table; and the proof of docs/adding_a_contact_model.md: a module built with one more entry
(the test-only damping model "toy_linear") shows it in every table with no Python edit."""
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from yadeext import _yadeext, models
from yadeext.core import timestep
from yadeext.core.scene import Scene
from yadeext.description import scene_description as sd

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PKG = os.path.join(ROOT, "yade-ext", "python", "yadeext")
BUILD = os.path.join(ROOT, "build")


def test_the_families_are_the_compiled_lists():
    reg = _yadeext.model_registry()
    assert set(reg) == set(models.FAMILIES)
    for key, family in models.FAMILIES.items():
        assert family.names == tuple(e["name"] for e in reg[key])
        assert [family.value(n) for n in family.names] == [e["value"] for e in reg[key]]
    assert models.ROLLING.names == ("none", "A", "C", "yade")
    assert models.ADHESION.with_parameter("adhesive_distance") == ("constant", "linear")
    assert models.ROLLING.with_parameter("rolling_friction") == ("A", "C", "yade")


def test_python_tables_are_built_from_the_registry():
    assert sd.ROLLING_MODELS == models.ROLLING.names
    assert sd.ADHESION_BLOCK_MODELS == models.ADHESION.names
    s = Scene()
    for name in models.INTEGRATOR.names:
        s.integrator = name
        assert s.integrator == name
    with pytest.raises(ValueError, match="allowed"):
        s.integrator = "euler"


def test_every_parameter_is_a_named_field_of_the_pair_spec():
    spec = _yadeext.PairSpec()
    for family in (models.ROLLING, models.ADHESION, models.DAMPING):
        for m in family.models:
            for p in m.parameters:
                assert hasattr(spec, p) or hasattr(spec.adhesion, p), (family.key, m.name, p)


def test_pair_spec_fields_take_registry_names():
    spec = _yadeext.PairSpec()
    for family, obj, attr in ((models.ROLLING, spec, "rolling_model"), (models.DAMPING, spec, "damping_model"),
                              (models.ADHESION, spec.adhesion, "model"), (models.JKR_BREAK, spec.adhesion,
                                                                          "break_control")):
        for name in family.names:
            setattr(obj, attr, name)
            assert getattr(obj, attr) == name
        with pytest.raises(ValueError, match="registered"):
            setattr(obj, attr, "bogus")
    spec.adhesion.work_of_adhesion = 0.25
    assert spec.adhesion.work_of_adhesion == 0.25   # the adhesion is the spec's own, not a copy


def test_the_analytic_damping_ratios_are_the_engines_mappings():
    """timestep keeps the closed forms (bitwise as the committed runs); they are the engine's factor / 2."""
    for model in timestep._ANALYTIC_DAMPING_RATIO:
        assert model in models.DAMPING
        for e in (0.05, 0.1, 0.3, 0.5, 0.8, 0.99):
            assert timestep.damping_ratio(e, model) == pytest.approx(0.5 * models.damping_factor(model, e),
                                                                     rel=1e-9, abs=1e-12), (model, e)


# ------------------------------------------------------------------ the toy sub-model (test-only build)

TOY_CHECK = textwrap.dedent('''
    import numpy as np
    import yadeext as ye
    from yadeext import models
    from yadeext.core import native_runner, timestep
    from yadeext.description import parity_scenes
    from yadeext.lab import repose

    toy = models.DAMPING.model("toy_linear")          # the entry compiled in under YADEEXT_TOY_MODEL
    assert toy.value == 3 and toy.clips_attraction and toy.parameters == ("restitution",), toy
    assert "toy_linear" in models.DAMPING.names

    # Scene: accepted and named in the errors; its factor is the toy mapping 2 (1 - e)
    s = ye.Scene(gravity=(0, 0, 0))
    m = s.add_material("m", density=2600, young_modulus=1e8, poisson_ratio=0.3)
    s.set_interaction(m, m, restitution=0.4, friction_static=0.3, damping_model="toy_linear")
    assert abs(s.damping_factor(m, m) - 1.2) < 1e-15, s.damping_factor(m, m)
    try:
        s.set_interaction(m, m, restitution=0.4, friction_static=0.3, damping_model="bogus")
    except ValueError as e:
        assert "toy_linear" in str(e), e

    # it runs: two spheres meet head on and leave slower (the toy dashpot dissipates)
    desc = parity_scenes.two_sphere_impact()
    res = native_runner.run_native(desc, damping_model="toy_linear")
    v0 = np.linalg.norm(res["frames"][0]["velocities"][0])
    v1 = np.linalg.norm(res["frames"][-1]["velocities"][0])
    assert res["damping_model"] == "toy_linear" and 0 < v1 < v0, (v0, v1)

    # the time-step table and the test files know it with no edit there
    assert abs(timestep.damping_ratio(0.4, "toy_linear") - 0.6) < 1e-15
    t = repose.check_test({"test": {"name": "t", "kind": "cylinder_lift"},
                           "materials": {"particle": "hematite_friable", "wall": "steel", "parameter_set": "table5",
                                         "dynamic_column_as": "rolling_resistance"},
                           "interaction": {"particle_particle": {"rolling_model": "C"},
                                           "particle_wall": {"rolling_model": "C"}},
                           "run": {"native_damping_model": "toy_linear"}})
    assert t["run"]["native_damping_model"] == "toy_linear"
    print("toy model in every table")
''')


def _toy_module():
    """Build (if needed) the test-only module with the toy entry; its path."""
    if not os.path.isfile(os.path.join(BUILD, "CMakeCache.txt")):
        pytest.fail("no CMake build folder %s (run tools/setup.sh, which builds it)" % BUILD, pytrace=False)
    p = subprocess.run(["cmake", "--build", BUILD, "--target", "_yadeext_toy", "-j", "2"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    path = os.path.join(BUILD, "toy_model", "_yadeext.so")
    assert os.path.isfile(path)
    return path


def test_a_registry_entry_reaches_every_python_table(tmp_path):
    """docs/adding_a_contact_model.md, done once: a damping model added in contact/registry.hpp only
    (compiled in under YADEEXT_TOY_MODEL) is accepted by the Scene, the native runner, the time step
    and the test files -- the package copy it runs in has no Python edit."""
    toy = _toy_module()
    copy = tmp_path / "python"
    shutil.copytree(PKG, copy / "yadeext", ignore=shutil.ignore_patterns("__pycache__", "*.so", "*.tmp"))
    shutil.copy2(toy, copy / "yadeext" / "_yadeext.so")
    env = dict(os.environ, PYTHONPATH=str(copy), YADEEXT_MATERIALS_DIR=os.path.join(ROOT, "materials"),
               YADEEXT_GEOMETRY_DIR=os.path.join(ROOT, "geometry"))
    out = subprocess.run([sys.executable, "-c", TOY_CHECK], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-4000:]
    assert "toy model in every table" in out.stdout
    # and the installed module has no toy: the test-only entry stays in the test build
    assert "toy_linear" not in models.DAMPING.names
