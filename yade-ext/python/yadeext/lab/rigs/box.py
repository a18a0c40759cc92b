"""Box: a box (back wall at x = 0, side walls, floor) whose front gate at x = length lifts; the floor
runs on past the gate by ``runout_m`` so the slumped material leaves the box; the slope left inside
is a wedge rising from the gate towards the back wall, measured in strips across the width.

Parameters: geometry/box.toml (docs/repose_tests.md says why each default).
"""
from yadeext.lab import angle
from yadeext.lab.rigs.base import Rig, heights, plane_wall, rectangle_wall

__all__ = ["build", "measure"]


def build(p, wall_material):
    d, mat = p["d_max_m"], wall_material
    L, W = p["length_dmax"] * d, p["width_dmax"] * d
    H_fill, H, catch_z = heights(p, L, "box_height_ratio")
    run = p["runout_ratio"] * L
    lift = H + p["gate_clearance_dmax"] * d
    v = p["gate_speed_m_s"]
    walls = [
        rectangle_wall((0.5 * (L + run), 0.5 * W, 0.0), (0.5 * (L + run), 0, 0), (0, 0.5 * W, 0), mat),  # floor
        rectangle_wall((0.0, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),                  # back wall
        rectangle_wall((0.5 * L, 0.0, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),                  # side y = 0
        rectangle_wall((0.5 * L, W, 0.5 * H), (0.5 * L, 0, 0), (0, 0, 0.5 * H), mat),                    # side y = W
        rectangle_wall((L, 0.5 * W, 0.5 * H), (0, 0.5 * W, 0), (0, 0, 0.5 * H), mat),                    # gate
        plane_wall((0.5 * (L + run), 0.5 * W, catch_z), (0, 0, 1), L + run + W, mat)]
    labels = ["floor", "back_wall", "side_wall_y0", "side_wall_y1", "gate", "catch_floor"]
    p.update(length_m=L, width_m=W, fill_height_m=H_fill, box_height_m=H, runout_m=run,
             gate_lift_m=lift, catch_floor_z_m=catch_z)
    return Rig("box", p, walls, labels,
               fill_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
               fill_height_m=H_fill,
               act_stage={"name": "open_gate", "duration_s": lift / v,
                          "translations": [{"wall": 4, "velocity": [0.0, 0.0, v]}],
                          "clear_particles": {"wall_bottom_z_m": 0.0,
                                              "clearance_m": p["gate_clearance_dmax"] * d}},
               measure={"kind": "wedge", "origin": [L, 0.0, 0.0], "direction": [-1.0, 0.0, 0.0],
                        "width_axis": [0.0, 1.0, 0.0], "base_z": 0.0, "x_range_m": [0.0, L],
                        "width_m": W},
               bulk_region={"shape": "box", "lo": [0.0, 0.0, 0.0], "hi": [L, W, None]},
               bounds=((0, 0, catch_z), (L + run, W, H + lift)))


def measure(rig, centres, radii, settings, d_mean_m):
    """The wedge left in the box, rising from the gate towards the back wall, by strips."""
    ms = rig.measure
    res = angle.measure_wedge(centres, radii, origin=ms["origin"], direction=ms["direction"],
                              width_axis=ms["width_axis"], base_z=ms["base_z"], band=tuple(settings["band"]),
                              bin_width_m=settings["bin_width_dmean"] * d_mean_m, strips=settings["strips"],
                              x_range_m=tuple(ms["x_range_m"]), rising=True,
                              width_range_m=(0.0, ms["width_m"]), height_band=tuple(settings["height_band"]), base_level_dmean=settings["base_level_dmean"])
    return res.to_dict(), [("", "", res)]
