"""YADE side of the stepping-speed benchmark.

Run under Debian's interpreter with YADE's module path::

    PYTHONPATH=/usr/lib/x86_64-linux-gnu/yade-double/py /usr/bin/python3 \
        bench/yade_step.py packing.npz --dt 1e-5 [--steps 5000] [--warmup 200] [--threads N]

    # make a test packing (loose cloud settled by YADE in the same box):
    PYTHONPATH=... /usr/bin/python3 bench/yade_step.py --make-test-packing packing.npz \
        [--n 2000] [--seed 1] [--settle-time 0.6] [--dt 1e-5] [--threads N]

The .npz holds centers (N,3), radii (N,), lo (3,), hi (3,) (also accepted: box_lo,
box_hi, or box (2,3)); optional velocities (N,3).  lo/hi give an open-top box of 10
facets (floor and four sides, each face split along a diagonal).

Physics: FrictMat E 0.24 GPa, nu 0.3, rho 2600, restitution 0.3, mu 0.5 for spheres and
walls (changeable by flags); Hertz-Mindlin (Ip2_FrictMat_FrictMat_MindlinPhys en=es=e,
Law2_ScGeom_MindlinPhys_Mindlin), Ig2_Facet_Sphere_ScGeom(hertzian=True), gravity -9.81 z,
NewtonIntegrator(damping=0), InsertionSortCollider with YADE's default verletDist.

Timed: only O.run(steps) + O.wait() after the warm-up steps.  Prints particle-steps per
second and, as the last line, one JSON object
{"yade_psps", "threads", "n", "steps", "contacts", ...}.
"""

import argparse
import json
import math
import os
import sys
import time

YADE_PYPATH = "/usr/lib/x86_64-linux-gnu/yade-double/py"


def parse(argv=None):
    ap = argparse.ArgumentParser(description="YADE stepping benchmark")
    ap.add_argument("packing", nargs="?", help=".npz packing to step")
    ap.add_argument("--make-test-packing", metavar="OUT.npz",
                    help="generate a settled test packing and write it to OUT.npz")
    ap.add_argument("--dt", type=float, default=1e-5, help="time step [s] (default 1e-5)")
    ap.add_argument("--steps", type=int, default=5000, help="timed steps (default 5000)")
    ap.add_argument("--warmup", type=int, default=200, help="untimed steps first (default 200)")
    ap.add_argument("--threads", "-j", type=int, default=1, help="OpenMP threads")
    ap.add_argument("--young", type=float, default=0.24e9)
    ap.add_argument("--poisson", type=float, default=0.3)
    ap.add_argument("--density", type=float, default=2600.0)
    ap.add_argument("--restitution", type=float, default=0.3)
    ap.add_argument("--friction", type=float, default=0.5)
    ap.add_argument("--gravity", type=float, default=9.81)
    # test packing generator
    ap.add_argument("--n", type=int, default=2000, help="test packing: number of spheres")
    ap.add_argument("--r-mean", type=float, default=0.005, help="test packing: mean radius")
    ap.add_argument("--r-fuzz", type=float, default=0.2, help="test packing: relative spread")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--settle-time", type=float, default=0.6,
                    help="test packing: simulated settling time [s]")
    a = ap.parse_args(argv)
    if not a.make_test_packing and not a.packing:
        ap.error("give a packing .npz or --make-test-packing OUT.npz")
    if a.threads < 1 or a.steps < 1 or a.warmup < 0 or not a.dt > 0:
        ap.error("need threads >= 1, steps >= 1, warmup >= 0, dt > 0")
    return a


def box_facets(lo, hi):
    """10 triangles of an open-top box (floor z=lo[2], sides up to hi[2])."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    quads = [
        [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)],  # floor
        [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)],  # -x
        [(x1, y0, z0), (x1, y0, z1), (x1, y1, z1), (x1, y1, z0)],  # +x
        [(x0, y0, z0), (x0, y0, z1), (x1, y0, z1), (x1, y0, z0)],  # -y
        [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)],  # +y
    ]
    tris = []
    for q in quads:
        tris += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    return tris


def build(a, centers, radii, lo, hi, velocities=None):
    from yade import O, utils, FrictMat, ForceResetter, InsertionSortCollider, \
        Bo1_Sphere_Aabb, Bo1_Facet_Aabb, InteractionLoop, Ig2_Sphere_Sphere_ScGeom, \
        Ig2_Facet_Sphere_ScGeom, Ip2_FrictMat_FrictMat_MindlinPhys, \
        Law2_ScGeom_MindlinPhys_Mindlin, NewtonIntegrator, Vector3
    O.reset()
    mat = O.materials.append(FrictMat(young=a.young, poisson=a.poisson, density=a.density,
                                      frictionAngle=math.atan(a.friction)))
    for t in box_facets(lo, hi):
        O.bodies.append(utils.facet(t, material=mat, fixed=True))
    bodies = [utils.sphere(tuple(map(float, c)), float(r), material=mat)
              for c, r in zip(centers, radii)]
    ids = O.bodies.append(bodies)
    if velocities is not None:
        for i, v in zip(ids, velocities):
            O.bodies[i].state.vel = Vector3(*map(float, v))
    O.engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
        InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom(hertzian=True)],
            [Ip2_FrictMat_FrictMat_MindlinPhys(en=a.restitution, es=a.restitution)],
            [Law2_ScGeom_MindlinPhys_Mindlin()]),
        NewtonIntegrator(damping=0.0, gravity=Vector3(0, 0, -a.gravity)),
    ]
    O.dt = a.dt
    return ids


def count_contacts():
    from yade import O, Sphere
    ss = sw = 0
    for I in O.interactions:
        if not I.isReal:
            continue
        if isinstance(O.bodies[I.id1].shape, Sphere) and isinstance(O.bodies[I.id2].shape, Sphere):
            ss += 1
        else:
            sw += 1
    return ss, sw


def load_packing(path):
    import numpy as np
    z = np.load(path)
    centers = np.asarray(z["centers"], dtype=float)
    radii = np.asarray(z["radii"], dtype=float)
    if "lo" in z and "hi" in z:
        lo, hi = z["lo"], z["hi"]
    elif "box_lo" in z and "box_hi" in z:
        lo, hi = z["box_lo"], z["box_hi"]
    elif "box" in z:
        lo, hi = z["box"][0], z["box"][1]
    else:
        raise ValueError("%s: needs lo/hi (or box_lo/box_hi, or box (2,3))" % path)
    lo, hi = [float(x) for x in lo], [float(x) for x in hi]
    if centers.ndim != 2 or centers.shape[1] != 3 or radii.shape != (centers.shape[0],):
        raise ValueError("%s: centers must be (N,3) and radii (N,)" % path)
    vel = np.asarray(z["velocities"], dtype=float) if "velocities" in z else None
    return centers, radii, lo, hi, vel


def make_test_packing(a):
    import numpy as np
    from yade import O, pack, Vector3
    # box: square floor ~24 mean diameters wide for n=2000 (bed ~ 25 diameters deep),
    # cloud at ~25 % solid fraction filling the box height
    n, r = a.n, a.r_mean
    side = 2 * r * max(8.0, math.sqrt(n) / 3.7)
    vol = n * 4.0 / 3.0 * math.pi * r ** 3 * (1 + a.r_fuzz ** 2)
    height = max(20 * r, vol / (0.25 * side * side))
    lo = [0.0, 0.0, 0.0]
    hi = [side, side, height]
    sp = pack.SpherePack()
    got = sp.makeCloud(Vector3(lo[0] + 1.05 * r * (1 + a.r_fuzz), lo[1] + 1.05 * r * (1 + a.r_fuzz),
                               lo[2] + 1.05 * r * (1 + a.r_fuzz)),
                       Vector3(hi[0] - 1.05 * r * (1 + a.r_fuzz), hi[1] - 1.05 * r * (1 + a.r_fuzz),
                               hi[2] - 1.05 * r * (1 + a.r_fuzz)),
                       rMean=r, rRelFuzz=a.r_fuzz, num=n, seed=a.seed)
    if got != n:
        raise RuntimeError("makeCloud placed %d of %d spheres; enlarge the box" % (got, n))
    centers = np.array([list(c) for c, _ in sp])
    radii = np.array([rr for _, rr in sp])
    ids = build(a, centers, radii, lo, hi)
    nsteps = int(round(a.settle_time / a.dt))
    t0 = time.time()
    O.run(nsteps, True)
    wall = time.time() - t0
    c = np.array([list(O.bodies[i].state.pos) for i in ids])
    v = np.array([list(O.bodies[i].state.vel) for i in ids])
    inside = (c >= np.array(lo)).all(axis=1) & (c[:, :2] <= np.array(hi[:2])).all(axis=1)
    ss, sw = count_contacts()
    np.savez(a.make_test_packing, centers=c, radii=radii, lo=np.array(lo), hi=np.array(hi))
    info = {"made": a.make_test_packing, "n": n, "box_lo": lo, "box_hi": hi,
            "settle_steps": nsteps, "settle_wall_s": round(wall, 2),
            "max_speed": float(np.sqrt((v ** 2).sum(1)).max()),
            "mean_speed": float(np.sqrt((v ** 2).sum(1)).mean()),
            "top_z": float((c[:, 2] + radii).max()), "centres_inside_box": bool(inside.all()),
            "contacts_ss": ss, "contacts_sw": sw}
    print(json.dumps(info))


def bench(a):
    from yade import O
    centers, radii, lo, hi, vel = load_packing(a.packing)
    build(a, centers, radii, lo, hi, vel)
    n = len(radii)
    if a.warmup:
        O.run(a.warmup, True)
    t0 = time.perf_counter()
    O.run(a.steps, True)
    wall = time.perf_counter() - t0
    ss, sw = count_contacts()
    psps = n * a.steps / wall
    print("YADE: %d spheres, %d steps in %.3f s on %d thread(s): %.4g particle-steps/s"
          % (n, a.steps, wall, O.numThreads, psps))
    print(json.dumps({"yade_psps": psps, "threads": int(O.numThreads), "n": n,
                      "steps": a.steps, "contacts": ss + sw, "contacts_sphere_sphere": ss,
                      "contacts_sphere_wall": sw, "wall_s": wall, "dt": a.dt,
                      "warmup": a.warmup}))


def main(argv=None):
    a = parse(argv)
    os.environ["OMP_NUM_THREADS"] = str(a.threads)  # before yade/libgomp is loaded
    if YADE_PYPATH not in sys.path:
        sys.path.append(YADE_PYPATH)
    if a.make_test_packing:
        make_test_packing(a)
    else:
        bench(a)


if __name__ == "__main__":
    main()
