"""Cylinder lift: an open steel tube (``segments`` flat panels) standing on a square base plate, lifted
vertically; the heap left on the plate is a cone around the tube axis, measured by sectors.

Parameters: geometry/cylinder_lift.toml (docs/repose_tests.md says why each default).
"""
from yadeext.lab import angle
from yadeext.lab.rigs.base import Rig, heights, mesh_wall, plane_wall, tube_mesh

__all__ = ["build", "measure"]


def build(p, wall_material):
    d, mat = p["d_max_m"], wall_material
    D = p["inner_diameter_dmax"] * d
    R = 0.5 * D
    H_fill, H_tube, catch_z = heights(p, D, "tube_height_ratio")
    half = p["base_half_size_ratio"] * D
    lift = H_tube + p["lift_clearance_dmax"] * d
    v_lift = p["lift_speed_m_s"]
    tv, tt = tube_mesh(R, 0.0, H_tube, p["segments"])
    walls = [plane_wall((0, 0, 0), (0, 0, 1), half, mat), mesh_wall(tv, tt, mat),
             plane_wall((0, 0, catch_z), (0, 0, 1), 6 * half, mat)]
    labels = ["base_plate", "cylinder", "catch_floor"]
    p.update(inner_diameter_m=D, fill_height_m=H_fill, tube_height_m=H_tube,
             base_half_size_m=half, lift_distance_m=lift, catch_floor_z_m=catch_z)
    return Rig("cylinder_lift", p, walls, labels,
               fill_region={"shape": "cylinder", "axis_xy": [0.0, 0.0], "radius": R, "z0": 0.0},
               fill_height_m=H_fill,
               # lifted until its bottom is lift_clearance above the fill's top (at most its height)
               act_stage={"name": "lift", "duration_s": lift / v_lift,
                          "translations": [{"wall": 1, "velocity": [0.0, 0.0, v_lift]}],
                          "clear_particles": {"wall_bottom_z_m": 0.0,
                                              "clearance_m": p["lift_clearance_dmax"] * d}},
               measure={"kind": "cone", "axis_xy": [0.0, 0.0], "base_z": 0.0, "r_max_m": half},
               bulk_region={"shape": "cylinder", "axis_xy": [0.0, 0.0], "radius": R,
                            "z0": 0.0, "z1": None},
               bounds=((-half, -half, catch_z), (half, half, lift + H_tube)))


def measure(rig, centres, radii, settings, d_mean_m):
    """The cone's angle by sectors around the tube axis."""
    ms = rig.measure
    res = angle.measure_cone(centres, radii, axis_xy=tuple(ms["axis_xy"]), base_z=ms["base_z"],
                             sectors=settings["sectors"], band=tuple(settings["band"]),
                             bin_width_m=settings["bin_width_dmean"] * d_mean_m, r_max_m=ms["r_max_m"],
                             height_band=tuple(settings["height_band"]), base_level_dmean=settings["base_level_dmean"])
    return res.to_dict(), [("", "", res)]
