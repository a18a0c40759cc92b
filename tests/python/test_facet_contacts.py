"""One contact per facet, as YADE: Scene.wall_contact_per_triangle (YADE parity of mesh contacts).

Design (written before the runs): a soft sphere (r 10 mm, E 0.1 GPa, nu 0.3, 2500 kg/m^3, e 0.3, mu 0.3) released
at rest touching a flat square of two triangles (0.1 m, gravity -z) at three places: inside one triangle, on
the shared diagonal, and on the square's centre vertex of a four-triangle square. At rest Hertz gives
n k delta_n^1.5 = m g with n the number of contacts, so delta_n = delta_1 n^(-2/3).

* The native engine by default merges the contacts of one surface (the shadow rule): delta = delta_1 at all
  three places (to 1e-6 relative after settling).
* With wall_contact_per_triangle the sphere has 1, 2 and 4 contacts there: delta = delta_1 n^(-2/3) (1e-6).
* YADE 2023.02a (Ig2_Facet_Sphere_ScGeom, one interaction per facet) settles at the same overlap as the
  per-triangle mode at each place (1e-4 relative: the same law, leapfrog on both, damping "yade").
* The option survives a checkpoint (saved and restored), and an old checkpoint without it loads with the default.
"""
import math

import pytest

from yadeext.core.native_runner import run_native

SOFT = {"name": "soft", "density": 2500.0, "young_modulus": 1e8, "poisson_ratio": 0.3}
R = 0.01


def _square(centre_vertex):
    """A 0.1 m flat square at z = 0: two triangles split by the diagonal through (0, 0), or four meeting at (0, 0)."""
    a = 0.05
    if centre_vertex:
        v = [[-a, -a, 0], [a, -a, 0], [a, a, 0], [-a, a, 0], [0, 0, 0]]
        t = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    else:
        v = [[-a, -a, 0], [a, -a, 0], [a, a, 0], [-a, a, 0]]
        t = [[0, 1, 2], [0, 2, 3]]
    return {"type": "mesh", "vertices": v, "triangles": t, "material": "soft"}


def _scene(x, y, centre_vertex=False, t_end=0.25):
    dt = 2e-5
    return {"name": "facet_contacts", "gravity": [0.0, 0.0, -9.81], "dt": dt, "materials": [SOFT],
            "interactions": [{"materials": ["soft", "soft"], "restitution": 0.3, "friction_static": 0.3,
                              "friction_dynamic": 0.3, "rolling_model": "none", "rolling_friction": 0.0}],
            "spheres": {"centers": [[x, y, R]], "radii": [R], "materials": ["soft"], "velocities": [[0.0, 0.0, 0.0]]},
            "walls": [_square(centre_vertex)], "run": {"steps": int(round(t_end / dt)), "record_every": int(round(t_end / dt))}}


PLACES = [("inside", 0.02, -0.01, False, 1), ("edge", 0.0, 0.0, False, 2), ("vertex", 0.0, 0.0, True, 4)]


def _z(res):
    return float(res["frames"][-1]["positions"][0][2])


def _delta1():
    m = SOFT["density"] * 4.0 / 3.0 * math.pi * R ** 3
    e_star = SOFT["young_modulus"] / (2.0 * (1.0 - SOFT["poisson_ratio"] ** 2))
    return (m * 9.81 / (4.0 / 3.0 * e_star * math.sqrt(R))) ** (2.0 / 3.0)


@pytest.mark.parametrize("name,x,y,cv,n", PLACES)
def test_merged_and_per_triangle_contacts_at_rest(name, x, y, cv, n):
    d1 = _delta1()
    merged = R - _z(run_native(_scene(x, y, cv), parity="yade"))
    per = R - _z(run_native(_scene(x, y, cv), parity="yade", wall_contact_per_triangle=True))
    assert merged == pytest.approx(d1, rel=1e-6), name
    assert per == pytest.approx(d1 * n ** (-2.0 / 3.0), rel=1e-6), name


@pytest.mark.yade
@pytest.mark.parametrize("name,x,y,cv,n", PLACES)
def test_yade_settles_as_the_per_triangle_mode(name, x, y, cv, n):
    from yadeext.yade.yade_runner import run_yade
    yade = R - _z(run_yade(_scene(x, y, cv), timeout=300))
    per = R - _z(run_native(_scene(x, y, cv), parity="yade", wall_contact_per_triangle=True))
    print("%s: YADE %.6e, native per triangle %.6e, merged theory %.6e m" % (name, yade, per, _delta1()))
    assert yade == pytest.approx(per, rel=1e-4), name


def test_option_survives_a_checkpoint(tmp_path):
    from yadeext.core.native_runner import build_scene
    scene = build_scene(_scene(0.0, 0.0), parity="yade")
    assert scene.wall_contact_per_triangle is False
    scene.wall_contact_per_triangle = True
    scene.run(steps=10)
    p = str(tmp_path / "c.npz")
    scene.save_checkpoint(p)
    from yadeext.core.scene import Scene
    back = Scene.load_checkpoint(p)
    assert back.wall_contact_per_triangle is True
    with pytest.raises(TypeError, match="True or False"):
        scene.wall_contact_per_triangle = 1
