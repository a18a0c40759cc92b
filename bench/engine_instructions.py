"""Instructions per step of the bench/engine heap by stage (valgrind --tool=callgrind), load-independent.

    .venv/bin/python bench/engine_instructions.py [--steps 20] [--warmup 200] [--n 5000] [--baseline DIR]

The settled packing of bench/engine is warmed up natively for --warmup steps and checkpointed; then the
checkpoint is stepped under callgrind twice, 20 and 20 + --steps steps, counting only inside Engine::step,
and the difference divided by --steps is the per-step count (the restored run's first neighbour build and
set-up cancel). Done for the vectorised pass (the default) and the scalar reference pass of this build, and,
with --baseline DIR (a tree whose yade-ext/python holds another build's module, e.g. today's engine at
commit 93042a0 built in /tmp/baseline), for that build too.

Stages (by function; the per-function exclusive counts of callgrind):
  pair        the sphere-sphere pass: narrow phase, law on the lanes, slot and energy bookkeeping
              (simd Narrow / law_pairs_kind / gap_pairs / LawPairs, Engine::vec_block, vec_scalar_group)
  walls       sphere-wall contacts (wall_slots, wall_state, wall_gap, vec_walls, the lane law soa_kind,
              vec_wall_energies, sphere_wall_contacts and the geometry helpers)
  gather      the per-sphere gather with kick, drift (simd Advance) and diagnostics, and the packed rows
              (force_pass_vec's sweep lambda and parallel region, kick_terms, drift_terms)
  rebuild     neighbour rebuilds and per-entry constants (amortised over the counted steps)
  other       the rest (serial end of a pass, wall poses, energy checks)
The scalar pass has the pair loop, the gather and the kick/drift fused in one function (force_pass_impl):
for it, "pair" is that function's own count and "gather" is 0; "walls" is the same set of functions.

pair_instructions_per_contact = pair / touching sphere-sphere contacts. valgrind emulates no AVX-512, so
the dispatch runs the AVX2 target under callgrind (the issue asks for that target). The last stdout line is
one JSON object.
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
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

RUN = """
import sys, yadeext as ye
s = ye.Scene.load_checkpoint(sys.argv[1])
if sys.argv[3] != 'default':
    s._e.vectorized = sys.argv[3] == 'vector'
s.run(steps=int(sys.argv[2]))
"""

STAGES = {
    "pair": (r"simd::N_\w+::(Narrow|law_pairs_kind|gap_pairs|LawPairs)\b", r"Engine::vec_block\(",
             r"Engine::vec_scalar_group\(", r"Engine::force_pass_impl<", r"Engine::near_gap_pair\(",
             r"far_forces|far_block|far_phase|far_row"),
    "walls": (r"Engine::wall_slots\(", r"Engine::wall_state\(", r"Engine::wall_gap\(", r"Engine::vec_walls\(",
              r"simd::N_\w+::(soa_kind|EvaluateSoa)\b", r"Engine::vec_wall_energies\(", r"Engine::vec_wall_(job|laws|outputs)\(",
              r"Engine::sphere_wall_contacts\(", r"closest_point_on_triangle", r"scalar_contact"),
    "gather": (r"Engine::force_pass_vec\(", r"simd::N_\w+::Advance\b", r"Engine::kick_terms\(", r"Engine::drift_terms\(",
               r"Engine::kick_drift\(", r"Engine::drift_and_diagnose\("),
    "rebuild": (r"Engine::(rebuild|build_pair_lists|build_wall_candidates|build_cells|replay_checkpoint_build|"
                r"refresh_pair_const|refresh_hot|refresh_wall_const)\(", r"__introsort_loop|__insertion_sort|sort_heap"),
}


def say(msg):
    print(msg, flush=True)


def callgrind(python, env, ck, steps, mode, workdir):
    out = os.path.join(workdir, f"cg_{mode}_{steps}.out")
    script = os.path.join(workdir, "run.py")
    with open(script, "w") as f:
        f.write(RUN)
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", "--toggle-collect=*Engine::step*",
           python, script, ck, str(steps), mode]
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError(p.stderr[-3000:])
    ann = subprocess.run(["callgrind_annotate", "--threshold=100", out], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True).stdout
    total, funcs = None, {}
    for line in ann.splitlines():
        m = re.match(r"\s*([\d,]+)\s+(\(\s*[\d.]+%\)\s+)?(.*)", line)
        if not m:
            continue
        v = int(m.group(1).replace(",", ""))
        name = m.group(3)
        if "PROGRAM TOTALS" in name:
            total = v
        elif ":" in name:
            name = re.sub(r"\s*\[/[^\]]*\]\s*$", "", name)
            funcs[name] = funcs.get(name, 0) + v
    if total is None:
        raise RuntimeError("no instruction total in callgrind output")
    return total, funcs


def stages_of(funcs):
    out = {k: 0 for k in STAGES}
    out["other"] = 0
    for name, v in funcs.items():
        for k, pats in STAGES.items():
            if any(re.search(p, name) for p in pats):
                out[k] += v
                break
        else:
            out["other"] += v
    return out


def measure(python, env, ck, steps, mode, tmp):
    t0, f0 = callgrind(python, env, ck, 20, mode, tmp)
    t1, f1 = callgrind(python, env, ck, 20 + steps, mode, tmp)
    s0, s1 = stages_of(f0), stages_of(f1)
    per = {k: (s1[k] - s0[k]) / steps for k in s1}
    return (t1 - t0) / steps, per


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench/engine_instructions.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20, help="counted steps beyond the first 20 (default 20)")
    ap.add_argument("--warmup", type=int, default=200, help="native steps before the checkpoint (default 200)")
    ap.add_argument("--n", type=int, default=5000, help="spheres in the packing (default 5000)")
    ap.add_argument("--baseline", default=None,
                    help="root of another build's tree (its yade-ext/python is put first on PYTHONPATH)")
    a = ap.parse_args(argv)
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None:
        sys.exit("bench/engine_instructions.py: valgrind not found (Debian package valgrind)")
    import numpy as np
    import engine_bench as eb
    path, p, info = eb.load_packing(a.n, 1, threads=1)
    s = eb.make_scene(p["centers"], p["radii"], p["lo"], p["hi"], velocities=p["velocities"], threads=1, dt=1e-5)
    s.run(steps=a.warmup)
    c = s.contacts()
    j, ov = np.asarray(c["j"]), np.asarray(c["overlap"])
    touching = int(((j >= 0) & (ov > 0)).sum())
    env = dict(os.environ, OMP_NUM_THREADS="1")
    res = {"n": a.n, "steps": a.steps, "warmup": a.warmup, "touching_sphere_sphere": touching,
           "wall_contacts": int((j < 0).sum()), "target_under_callgrind": "AVX2 (valgrind has no AVX-512)"}
    with tempfile.TemporaryDirectory() as tmp:
        ck = os.path.join(tmp, "ck.npz")
        s.save_checkpoint(ck)
        runs = [("vector", "vector", env), ("scalar", "scalar", env)]
        if a.baseline:
            benv = dict(env, PYTHONPATH=os.path.join(os.path.abspath(a.baseline), "yade-ext", "python"))
            runs.append(("baseline", "default", benv))
        for label, mode, e in runs:
            per_step, per = measure(sys.executable, e, ck, a.steps, mode, tmp)
            res[label] = {"instructions_per_step": per_step, "stages": per,
                          "pair_instructions_per_contact": per["pair"] / max(touching, 1),
                          "instructions_per_particle_step": per_step / a.n}
            say(f"[{label}] {per_step / 1e6:.2f} M instructions per step: " +
                ", ".join(f"{k} {v / 1e6:.2f} M" for k, v in per.items()) +
                f"; pair {per['pair'] / max(touching, 1):.0f} per touching contact")
    res["pair_instructions_per_contact"] = res["vector"]["pair_instructions_per_contact"]
    res["instructions_vector_over_scalar"] = res["scalar"]["instructions_per_step"] / res["vector"]["instructions_per_step"]
    print(json.dumps(res), flush=True)
    return res


if __name__ == "__main__":
    main()
