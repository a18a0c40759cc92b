"""Demo main job: polydisperse spheres poured into an open steel box, settled, VTK written.

    python -m yadeext.demo --out out/demo [--spheres 2000] [--threads 2]

Reads top to bottom like a lab protocol: parameters, materials, box, fill, settle, output.
"""
import argparse
import json
import os
import sys
import time

import numpy as np

from yadeext.core import vtk
from yadeext.core.scene import Scene
from yadeext.core.geometry_primitives import open_box_mesh
from yadeext.util import atomic_path, write_json_atomic

# ---- parameters (SI) ----------------------------------------------------------------------------
PARTICLE = dict(name="hematite", density=2600.0, young_modulus=0.24e9, poisson_ratio=0.3)  # seed Table 2
WALL = dict(name="steel", density=7850.0, young_modulus=100e9, poisson_ratio=0.3)          # seed Table 2
# Illustrative, not calibrated: restitution 0.3 particle-particle and 0.1 particle-steel as seed Table 5
# (its conclusions say 0.1 for both -- conflict recorded in docs/seed_data.md); wall friction 0.56/0.46
# from Table 5 read as static/dynamic friction (the conclusions call 0.46 "rolling resistance").
# Particle friction and rolling resistance are placeholders until the calibration issue.
PP = dict(restitution=0.3, friction_static=0.5, friction_dynamic=0.5, rolling_model="C", rolling_friction=0.1,
          rolling_damping=0.3)
PW = dict(restitution=0.1, friction_static=0.56, friction_dynamic=0.46, rolling_model="C", rolling_friction=0.1,
          rolling_damping=0.3)
RADIUS_MEAN_M = 0.005
RADIUS_SPREAD = 0.2            # uniform +-20 %
BOX_SIZE_M = (0.12, 0.12, 0.25)
DT_SAFETY = 0.2
POUR_TIME_S = 0.4
SETTLE_KE_J = 1e-5
MAX_SETTLE_S = 0.6
FRAMES = 10


def write_side_view(scene, path):
    """PNG of the settled fill seen along y (circles to scale, coloured by height)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection
    pos, r = scene.positions, scene.radii
    fig, ax = plt.subplots(figsize=(5, 6), dpi=120)
    order = np.argsort(pos[:, 1])
    col = EllipseCollection(2 * r[order], 2 * r[order], 0, units="xy", offsets=pos[order][:, [0, 2]],
                            transOffset=ax.transData, cmap="viridis", edgecolors="k", linewidths=0.2)
    col.set_array(pos[order, 2])
    ax.add_collection(col)
    ax.set_xlim(0, BOX_SIZE_M[0])
    ax.set_ylim(0, max(float((pos[:, 2] + r).max()) * 1.1, 0.01))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title(f"{scene.num_spheres} spheres settled, t = {scene.time:.2f} s")
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp)
    plt.close(fig)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/demo", help="output folder (created)")
    ap.add_argument("--spheres", type=int, default=1000, help="number of spheres (>= 1)")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1, help="OpenMP threads (>= 1)")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args(argv)
    if a.spheres < 1:
        ap.error(f"--spheres must be >= 1, got {a.spheres}")
    if a.threads < 1:
        ap.error(f"--threads must be >= 1, got {a.threads}")
    os.makedirs(a.out, exist_ok=True)
    rng = np.random.default_rng(a.seed)

    scene = Scene(gravity=(0, 0, -9.81))
    ore = scene.add_material(**PARTICLE)
    steel = scene.add_material(**WALL)
    scene.set_interaction(ore, ore, **PP)
    scene.set_interaction(ore, steel, **PW)
    lx, ly, lz = BOX_SIZE_M
    v, t = open_box_mesh((0, 0, 0), (lx, ly, lz))
    scene.add_mesh(v, t, steel)

    # fill: a loose random cloud above the floor (cubic lattice, jittered), falls under gravity
    rmax = RADIUS_MEAN_M * (1 + RADIUS_SPREAD)
    pitch = 2.05 * rmax
    nx, ny = int((lx - 2 * rmax) // pitch), int((ly - 2 * rmax) // pitch)
    nz = int(np.ceil(a.spheres / (nx * ny)))
    ix, iy, iz = np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij")
    centers = np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1)[: a.spheres] * pitch + rmax * 1.05
    centers += rng.uniform(-0.02, 0.02, centers.shape) * rmax
    radii = RADIUS_MEAN_M * rng.uniform(1 - RADIUS_SPREAD, 1 + RADIUS_SPREAD, a.spheres)
    scene.add_spheres(centers, radii, ore, velocities=rng.normal(0, 0.05, centers.shape))
    scene.dt = scene.rayleigh_time_step(DT_SAFETY)
    scene.threads = a.threads
    print(f"[demo] {scene.num_spheres} spheres, dt = {scene.dt:.3e} s, threads {scene.threads}", flush=True)

    frame = [0]

    def write_frame(s):
        vtk.write_step(s, a.out, frame[0])
        frame[0] += 1

    write_frame(scene)
    t0 = time.perf_counter()
    scene.run(duration=POUR_TIME_S, progress=True, callback=write_frame, callback_every_s=POUR_TIME_S / FRAMES)
    settled = scene.run_until_kinetic_energy(SETTLE_KE_J, MAX_SETTLE_S, progress=True)
    write_frame(scene)
    wall_s = time.perf_counter() - t0
    pos = scene.positions
    result = dict(spheres=scene.num_spheres, simulated_time_s=scene.time, steps=scene.steps, wall_time_s=wall_s,
                  particle_steps_per_s=scene.num_spheres * scene.steps / wall_s, settled=bool(settled),
                  fill_height_m=float((pos[:, 2] + scene.radii).max()), energy=scene.energy(),
                  neighbour_builds=scene.neighbour_builds, vtk_series=os.path.join(a.out, "spheres.pvd"))
    result["plot_png"] = write_side_view(scene, os.path.join(a.out, "side_view.png"))
    write_json_atomic(os.path.join(a.out, "result.json"), result, strict=False, indent=2)
    print(json.dumps({k: v for k, v in result.items() if k != "energy"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
