"""Instruction counts per step of the bench/adhesion cases (valgrind --tool=callgrind), load-independent.

    .venv/bin/python bench/adhesion_instructions.py [--steps 40] [--warmup 200] [--cases plain,jkr,distance]

Wall time on a shared machine moves with the other jobs; instructions do not. For each case of
bench/adhesion (the same scenes: bench/adhesion_bench.make_scene, 5000-sphere settled packing, 1 thread)
the scene is warmed up natively for --warmup steps and checkpointed; then the checkpoint is stepped under
callgrind twice, 20 steps and 20 + --steps steps, counting only inside Engine::step, and the difference
divided by --steps is the per-step count (the restored run's first neighbour build and set-up cancel).
Prints instructions per step, the ratio to plain, and the pair counts; the last stdout line is one JSON
object. Needs valgrind (Debian package `valgrind`). Takes ~1-2 min per case. Instruction ratios are not
wall-time ratios: the far-pair loop is dense arithmetic (IPC above the contact loop's), neighbour-list
rebuilds outside the counted window are not included (bench/adhesion reports how many happen).
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import adhesion_bench as ab  # noqa: E402

RUN = """
import sys, yadeext as ye
s = ye.Scene.load_checkpoint(sys.argv[1])
s.run(steps=int(sys.argv[2]))
"""


def callgrind_steps(python, env, ck, steps, workdir):
    out = os.path.join(workdir, "cg.out")
    script = os.path.join(workdir, "run.py")
    with open(script, "w") as f:
        f.write(RUN)
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--toggle-collect=*Engine::step*",
           python, script, ck, str(steps)]
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-2000:])
    with open(out) as f:
        for line in f:
            m = re.match(r"(summary|totals):\s+(\d+)", line)
            if m:
                return int(m.group(2))
    raise RuntimeError("no instruction total in callgrind output")


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench/adhesion_instructions.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=40, help="counted steps beyond the first 20 (default 40)")
    ap.add_argument("--warmup", type=int, default=200, help="native steps before the checkpoint (default 200)")
    ap.add_argument("--cases", default="plain,jkr,distance", help="comma-separated subset of plain,jkr,distance")
    ap.add_argument("--n", type=int, default=5000, help="spheres in the packing (default 5000)")
    a = ap.parse_args(argv)
    if shutil.which("valgrind") is None:
        sys.exit("bench/adhesion_instructions.py: valgrind not found (apt-get install valgrind)")
    cases = [c for c in a.cases.split(",") if c]
    b = ab.parse(["--n", str(a.n)])
    _, pk = ab.load_packing(a.n, 1)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for c in cases:
            s, m = ab.make_scene(pk, c, b, threads=1)
            s.run(steps=a.warmup)
            ck = os.path.join(tmp, f"ck_{c}.npz")
            s.save_checkpoint(ck)
            pairs = ab.pair_counts(s, m)
            n0 = callgrind_steps(sys.executable, env, ck, 20, tmp)
            n1 = callgrind_steps(sys.executable, env, ck, 20 + a.steps, tmp)
            per_step = (n1 - n0) / a.steps
            res[c] = {"instructions_per_step": per_step, "instructions_per_particle_step": per_step / s.num_spheres,
                      **pairs}
            ab.say(f"[{c}] {per_step / 1e6:.2f} M instructions per step ({per_step / s.num_spheres:.0f} per "
                   f"particle-step); neighbour list {pairs['neighbour_pairs']}, interacting {pairs['interacting_ss']} "
                   f"+ {pairs['interacting_sw']}, touching {pairs['touching_ss']} + {pairs['touching_sw']}")
    if "plain" in res:
        for c in res:
            res[c]["ratio_to_plain"] = res[c]["instructions_per_step"] / res["plain"]["instructions_per_step"]
        ab.say("[ratio] instructions per step / plain: " +
               ", ".join(f"{c} {res[c]['ratio_to_plain']:.3f}" for c in res if c != "plain"))
    print(json.dumps({"cases": res, "steps": a.steps, "warmup": a.warmup, "n": a.n}), flush=True)


if __name__ == "__main__":
    main()
