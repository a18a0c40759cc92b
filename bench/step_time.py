"""One timed stepping run of the bench/engine packing, in a fresh process (used by bench/engine).

    python bench/step_time.py PACKING.npz --threads 1 --dt 1e-5 --steps 5000 --warmup 200 [--mode vector]

--mode: default (the engine's default pass), vector or scalar (Engine.vectorized; a build without that
switch, e.g. today's engine in another tree put first on PYTHONPATH, only runs "default"). --shuffle SEED
numbers the spheres in a random order (as a randomly filled rig has them); --sort re-orders them in Morton
order (Engine.spatial_sort) after the warm-up, and then every --sort-every steps if given. Only the
stepping is timed (wall clock and this process's CPU time). The last stdout line is one JSON object.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench/step_time.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("packing")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--dt", type=float, default=1e-5)
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--mode", choices=("default", "vector", "scalar"), default="default")
    ap.add_argument("--shuffle", type=int, default=None, help="random sphere order (seed)")
    ap.add_argument("--sort", action="store_true", help="Morton order after the warm-up (Engine.spatial_sort)")
    ap.add_argument("--sort-every", type=int, default=0, help="and again every this many timed steps")
    a = ap.parse_args(argv)
    import engine_bench as eb  # noqa: E402  (imports whichever yadeext is first on the path)
    z = np.load(a.packing)
    c, r, v = z["centers"], z["radii"], z["velocities"]
    if a.shuffle is not None:
        perm = np.random.default_rng(a.shuffle).permutation(len(r))
        c, r, v = c[perm], r[perm], v[perm]
    s = eb.make_scene(c, r, z["lo"], z["hi"], velocities=v, threads=a.threads, dt=a.dt)
    if a.mode != "default":
        if not hasattr(s._e, "vectorized"):
            sys.exit("this build has no Engine.vectorized switch (use --mode default)")
        s._e.vectorized = a.mode == "vector"
    s.run(steps=a.warmup)
    if a.sort:
        s._e.spatial_sort()
    c0, t0 = time.process_time(), time.perf_counter()
    if a.sort and a.sort_every > 0:
        done = 0
        while done < a.steps:
            k = min(a.sort_every, a.steps - done)
            s.run(steps=k)
            done += k
            if done < a.steps:
                s._e.spatial_sort()
    else:
        s.run(steps=a.steps)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = len(z["radii"])
    print(json.dumps({"psps": n * a.steps / wall, "cpu_psps": n * a.steps / cpu, "wall_s": wall, "cpu_s": cpu, "n": n,
                      "steps": a.steps, "threads": a.threads, "mode": a.mode, "shuffle": a.shuffle, "sort": a.sort,
                      "sort_every": a.sort_every, "neighbour_builds": int(s.neighbour_builds),
                      "module": getattr(getattr(eb.ye, "scene")._yadeext, "__file__", None)}), flush=True)


if __name__ == "__main__":
    main()
