"""Memory locality: the bench/engine heap stepped with its spheres in different index orders (1 thread).

    .venv/bin/python bench/locality_bench.py [--n 5000] [--steps 2000] [--repeat 3] [--sort-every 500]

Cases (each run in a fresh process, bench/step_time.py, one after the other per repetition, so the machine's
load moves them alike):
  packed          the packing's own order (it was filled layer by layer: neighbours are close in index)
  shuffled        a random order (as a rig filled with randomly placed spheres has them)
  shuffled_sorted the random order re-ordered once in Morton order (Engine.spatial_sort) after the warm-up
  shuffled_periodic  and again every --sort-every steps (history carried along each time)
The spatial re-ordering is opt-in (it renumbers the spheres and changes the order of the per-sphere sums: a
sorted run differs from an unsorted one in the last bits); Scene does not use it. The last stdout line is one
JSON object.
"""

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import engine_bench as eb  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench/locality_bench.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sort-every", type=int, default=500)
    ap.add_argument("--dt", type=float, default=1e-5)
    ap.add_argument("--tile", type=int, default=None, help="spheres, tiled from the packing (as bench/engine's scaling)")
    a = ap.parse_args(argv)
    path, p, info = eb.load_packing(a.n, 1, threads=1)
    if a.tile:
        c, r, lo, hi, v, tiles = eb.tiled(p, a.tile)
        path = os.path.join(eb.CACHE, f"tiled_{a.tile}.npz")
        np.savez(path, centers=c, radii=r, lo=lo, hi=hi, velocities=v)
    cases = {"packed": [], "shuffled": ["--shuffle", "7"], "shuffled_sorted": ["--shuffle", "7", "--sort"],
             "shuffled_periodic": ["--shuffle", "7", "--sort", "--sort-every", str(a.sort_every)]}
    runs = {k: [] for k in cases}
    for rep in range(a.repeat):
        for k, extra in cases.items():
            cmd = [sys.executable, os.path.join(HERE, "step_time.py"), path, "--steps", str(a.steps), "--warmup",
                   str(a.warmup), "--dt", repr(a.dt)] + extra
            import subprocess
            out = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            if out.returncode != 0:
                raise RuntimeError(out.stderr[-2000:])
            r = json.loads(out.stdout.strip().splitlines()[-1])
            runs[k].append(r)
            eb.say(f"[locality #{rep + 1}] {k:18s}: {1e9 / r['psps']:.0f} ns/particle-step (CPU time "
                   f"{1e9 / r['cpu_psps']:.0f} ns), {r['neighbour_builds']} neighbour builds")
    best = {k: max(v, key=lambda r: r["psps"]) for k, v in runs.items()}
    ns = {k: 1e9 / b["psps"] for k, b in best.items()}
    res = {"ns_per_particle_step": ns, "n": a.tile or a.n, "steps": a.steps, "repeat": a.repeat,
           "sort_every": a.sort_every,
           "sorted_over_shuffled_speed": ns["shuffled"] / ns["shuffled_sorted"],
           "periodic_over_shuffled_speed": ns["shuffled"] / ns["shuffled_periodic"],
           "packed_over_shuffled_speed": ns["shuffled"] / ns["packed"],
           "paired_sorted_over_shuffled": [s["psps"] / u["psps"] for s, u in zip(runs["shuffled_sorted"], runs["shuffled"])],
           "runs": runs}
    eb.say(f"[locality] speed, Morton-sorted / shuffled: {res['sorted_over_shuffled_speed']:.3f} (periodic "
           f"{res['periodic_over_shuffled_speed']:.3f}); packed order / shuffled: {res['packed_over_shuffled_speed']:.3f}")
    print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
