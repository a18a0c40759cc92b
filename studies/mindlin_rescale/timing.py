"""The cost of tangential_model "mindlin_rescale" per step, apart from the heap's own scatter.

    nice .venv/bin/python studies/mindlin_rescale/timing.py [--spheres 2000] [--steps 400] [--repeats 4]

A heap of ~2000 spheres (r 4-6 mm, E 1e7 Pa, mu 0.5, rolling model C) poured into a box and settled for
0.3 s with the default model is checkpointed; then, alternating default / rescale (ABAB..., so that a
load change on a shared machine hits both alike), the checkpoint is loaded, the pair's tangential model
set, and `--steps` steps timed (1 thread, the vectorised pass). Writes timing.json: every timing, and
per model the median seconds per step and the ratio rescale / default of the medians.
"""
import argparse
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "yade-ext", "python"))

import yadeext as ye  # noqa: E402
from yadeext.core.geometry_primitives import open_box_mesh  # noqa: E402

PAIR = dict(restitution=0.3, friction_static=0.5, rolling_model="C", rolling_friction=0.1, rolling_damping=0.3)


def heap(n):
    s = ye.Scene(gravity=(0.0, 0.0, -9.81))
    g = s.add_material("g", density=2600.0, young_modulus=1e7, poisson_ratio=0.3)
    s.set_interaction(g, g, **PAIR)
    rng = np.random.default_rng(5)
    side = int(round(n ** (1.0 / 3.0))) + 1
    pitch = 0.0135
    X = np.array([[(i - side / 2) * pitch, (j - side / 2) * pitch, 0.007 + k * pitch]
                  for k in range(side) for j in range(side) for i in range(side)])[:n]
    X[:, :2] += rng.uniform(-5e-4, 5e-4, (len(X), 2))  # gaps >= 0.5 mm: no overlap at the start
    s.add_spheres(X, rng.uniform(0.004, 0.006, len(X)), g)
    half = 0.5 * side * pitch + 0.01
    s.add_mesh(*open_box_mesh((-half, -half, 0.0), (half, half, side * pitch + 0.02)), g)
    s.dt = s.rayleigh_time_step(0.2)
    s.max_overlap_fraction = 0.3  # the column lands hard (as the repose fills; a timing, not a physics check)
    s.threads = 1
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spheres", type=int, default=2000)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--out", default=HERE)
    a = ap.parse_args(argv)
    s = heap(a.spheres)
    s.run(duration=0.3)
    contacts = int(len(s.contacts()["i"]))
    with tempfile.TemporaryDirectory() as tmp:
        ck = os.path.join(tmp, "heap.npz")
        s.save_checkpoint(ck)
        times = {"mindlin": [], "mindlin_rescale": []}
        for _ in range(a.repeats):
            for model in times:
                t = ye.Scene.load_checkpoint(ck)
                t.set_interaction("g", "g", tangential_model=model, **PAIR)
                t.run(steps=20)  # warm: lists built, caches filled
                t0 = time.perf_counter()
                t.run(steps=a.steps)
                times[model].append((time.perf_counter() - t0) / a.steps)
    med = {m: statistics.median(v) for m, v in times.items()}
    out = {"spheres": a.spheres, "contacts_at_start": contacts, "steps_per_timing": a.steps, "repeats": a.repeats,
           "seconds_per_step": times, "median_seconds_per_step": med,
           "ratio_rescale_to_default": med["mindlin_rescale"] / med["mindlin"]}
    with open(os.path.join(a.out, "timing.json"), "w") as f:
        json.dump(out, f, indent=2)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
