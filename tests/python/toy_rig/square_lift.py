"""Square lift (the toy rig of docs/adding_a_rig.md): a square tube of four flat walls on a base plate,
lifted vertically like the cylinder lift; the heap left on the plate is measured as a cone around the
tube's axis (the cylinder lift's measuring function). One file and one entry in yadeext.lab.rigs.RIGS
make it a rig: tests/python/test_toy_rig.py."""
from yadeext.lab.rigs import cylinder_lift
from yadeext.lab.rigs.base import Rig, heights, plane_wall, rectangle_wall

__all__ = ["build", "measure"]


def build(p, wall_material):
    """p: the checked parameters of square_lift.toml (multiples of d_max or ratios) and d_max_m."""
    d = p["d_max_m"]
    W = p["inner_width_dmax"] * d
    h = 0.5 * W
    H_fill, H, catch_z = heights(p, W, "tube_height_ratio")
    half = p["base_half_size_ratio"] * W
    lift = H + p["lift_clearance_dmax"] * d
    # the tube is one mesh wall of four rectangles, so the lift moves one wall
    sides = [rectangle_wall((x, y, 0.5 * H), u, (0, 0, 0.5 * H), wall_material)
             for x, y, u in ((-h, 0, (0, h, 0)), (h, 0, (0, h, 0)), (0, -h, (h, 0, 0)), (0, h, (h, 0, 0)))]
    tube = {"type": "mesh", "material": wall_material, "vertices": [], "triangles": []}
    for s in sides:
        off = len(tube["vertices"])
        tube["vertices"] += s["vertices"]
        tube["triangles"] += [[i + off for i in t] for t in s["triangles"]]
    walls = [plane_wall((0, 0, 0), (0, 0, 1), half, wall_material), tube,
             plane_wall((0, 0, catch_z), (0, 0, 1), 6 * half, wall_material)]
    p.update(inner_width_m=W, fill_height_m=H_fill, tube_height_m=H, base_half_size_m=half, lift_distance_m=lift,
             catch_floor_z_m=catch_z)
    return Rig("square_lift", p, walls, ["base_plate", "tube", "catch_floor"],
               fill_region={"shape": "box", "lo": [-h, -h, 0.0], "hi": [h, h, None]},
               fill_height_m=H_fill,
               act_stage={"name": "lift", "duration_s": lift / p["lift_speed_m_s"],
                          "translations": [{"wall": 1, "velocity": [0.0, 0.0, p["lift_speed_m_s"]]}],
                          "clear_particles": {"wall_bottom_z_m": 0.0, "clearance_m": p["lift_clearance_dmax"] * d}},
               measure={"axis_xy": [0.0, 0.0], "base_z": 0.0, "r_max_m": half},
               bulk_region={"shape": "box", "lo": [-h, -h, 0.0], "hi": [h, h, None]},
               bounds=((-half, -half, catch_z), (half, half, lift + H)))


# the heap left on the plate is a cone around the tube's axis, measured as the cylinder lift's
measure = cylinder_lift.measure
