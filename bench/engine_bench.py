"""Stepping-speed benchmark: yade-ext against YADE 2023.02a, and yade-ext's scaling with N.

Run it through the wrapper ``bench/engine`` (builds first, picks the right interpreter)::

    bench/engine [--steps 5000] [--warmup 200] [--threads 1,2] [--repeat 1] [--no-yade] [--quick]

(a) One settled packing of >= 5000 polydisperse spheres (r = 5 mm +-20 % uniform, E 0.24 GPa,
    nu 0.3, rho 2600, e 0.3, mu 0.5) in an open-top box, settled once by yade-ext and cached in
    bench/.cache/ (settled on 1 thread: 2-thread OpenMP collapses when another job holds a core).
    The same packing (positions and the small residual velocities, no spins, no
    contact history) is then stepped `--steps` steps after `--warmup` untimed steps, with the same
    dt, in yade-ext and in YADE (bench/yade_step.py, run under Debian's python3), for every thread
    count.  Only the stepping is timed.  Printed: particle-steps per second (Cundall number) of
    each engine and their ratio yade-ext / YADE, and the contact counts of both.
    Both engines get the same 10-triangle box (bench/yade_step.box_facets).  YADE gives a sphere
    lying on an edge shared by two facets (the floor's and the sides' diagonals) two contacts;
    yade-ext merges them into one.  So sphere-sphere counts should agree to a few %, while
    sphere-wall counts are compared against `yade_style_sphere_wall` (sphere-facet overlaps counted
    YADE's way from yade-ext's own final positions).
(b) yade-ext's cost per particle-step (ns) for N = 1e3, 1e4, 1e5 (and 1e6 when a quick estimate
    from the 1e5 run says memory and time allow), on packings made by tiling the settled packing
    laterally (N <= packing size: its lowest N spheres), with step counts that shrink with N.

(c) The vectorised contact pass (the default, `native_*`) against the scalar reference pass of the same
    build (`scalar_psps_1t`; Engine.vectorized = False) and, with --today DIR, against another build's
    engine (`today_psps_1t`: e.g. the engine before the vectorised pass, commit 93042a0, built in DIR), one
    thread: per repetition each case runs once in a fresh process (bench/step_time.py), one after the
    other, so the machine's load moves them alike; the best of the repetitions is kept and the paired
    ratios are reported too. vector_over_scalar_1t = native_psps_1t / scalar_psps_1t (both from (c)),
    speedup_2t = native_psps_2t / native_psps_1t (from (a)).
(d) Instructions (bench/engine_instructions.py, callgrind, load-independent; AVX2 target under valgrind):
    per step and per stage for both passes (and --today's build), pair_instructions_per_contact = the
    sphere-sphere pass's instructions / touching contacts. cycles_per_contact needs hardware counters
    (perf stat): null, with the reason, where they are not available (virtual machines often have none).

Load: before each timed section the machine's busy cores are sampled (/proc/stat over 1 s) and
the script waits (up to --max-wait s) until fewer than --wait-idle cores are busy with other work;
during each timed section it records the cores other processes used (`other_cores`).  The last
stdout line is one JSON object (native_psps_1t, yade_psps_1t, ratio_1t, ..._2t, scaling,
scalar_psps_1t, vector_over_scalar_1t, speedup_2t, pair_instructions_per_contact, cycles_per_contact, ...).
"""

import argparse
import gc
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CACHE = os.path.join(HERE, ".cache")
YADE_PYPATH = "/usr/lib/x86_64-linux-gnu/yade-double/py"
YADE_PYTHON = "/usr/bin/python3"
sys.path.insert(0, HERE)
from yade_step import box_facets  # noqa: E402  (pure Python; YADE is only imported inside its functions)

import yadeext as ye  # noqa: E402

# the physics of the brief (also bench/yade_step.py's defaults)
R_MEAN, R_FUZZ = 0.005, 0.2
YOUNG, POISSON, DENSITY, RESTITUTION, FRICTION, GRAVITY = 0.24e9, 0.3, 2600.0, 0.3, 0.5, 9.81
PACK_VERSION = 1  # bump when the packing recipe changes (invalidates the cache)


def say(msg):
    print(msg, flush=True)


# ---------------------------------------------------------------------------- machine load
def _cpu_jiffies():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]] + [0] * 8
    return sum(v[:8]), v[3] + v[4], v[7]  # total, idle + iowait, steal (time the hypervisor gave away)


class BusyMeter:
    """Cores busy over a window from /proc/stat (all processes, plus hypervisor steal, which counts as
    busy); the caller subtracts its own CPU time to get the cores that other work took."""

    def __init__(self):
        self.t0, self.idle0, self.steal0 = _cpu_jiffies()

    def _delta(self):
        t1, idle1, steal1 = _cpu_jiffies()
        total = t1 - self.t0
        ncpu = os.cpu_count() or 1
        if total <= 0:
            return 0.0, 0.0
        return ncpu * (total - (idle1 - self.idle0)) / total, ncpu * (steal1 - self.steal0) / total

    def busy_cores(self):
        return self._delta()[0]

    def steal_cores(self):
        return self._delta()[1]


def loadavg():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def wait_for_idle(a, label):
    """Sample busy cores for 1 s; wait while other work keeps >= a.wait_idle cores busy."""
    t_start = time.time()
    while True:
        m = BusyMeter()
        time.sleep(1.0)
        busy, steal = m._delta()
        la = loadavg()
        if busy < a.wait_idle or time.time() - t_start > a.max_wait:
            break
        say(f"[load] {label}: {busy:.2f} cores busy with other work (loadavg {la[0]:.2f}); waiting ...")
        time.sleep(4.0)
    state = {"busy_cores_before": round(busy, 2), "steal_cores_before": round(steal, 2), "loadavg_before": la,
             "waited_s": round(time.time() - t_start - 1.0, 1)}
    say(f"[load] {label}: before timing {busy:.2f} cores busy ({steal:.2f} stolen by the hypervisor), loadavg {la[0]:.2f} {la[1]:.2f} {la[2]:.2f}")
    return state


def code_version():
    """git HEAD, whether engine sources differ from it, and when the loaded native module was built."""
    def git(*args):
        try:
            return subprocess.run(["git", "-C", ROOT, *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                  text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    so = getattr(getattr(ye, "scene")._yadeext, "__file__", "")
    return {"git_head": git("rev-parse", "--short", "HEAD") or None,
            "engine_sources_modified": bool(git("status", "--porcelain", "--untracked-files=no", "--", "yade-ext", "CMakeLists.txt")),
            "module_built": time.strftime("%Y-%m-%dT%H:%M:%S", time.localtime(os.path.getmtime(so))) if so else None}


def rss_mb():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def mem_available_mb():
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


# ---------------------------------------------------------------------------- scenes
def box_mesh(lo, hi):
    """The 10 triangles of bench/yade_step.box_facets as a shared-vertex mesh."""
    verts, tris, index = [], [], {}
    for tri in box_facets(lo, hi):
        row = []
        for p in tri:
            key = tuple(float(x) for x in p)
            if key not in index:
                index[key] = len(verts)
                verts.append(key)
            row.append(index[key])
        tris.append(row)
    return np.array(verts, dtype=float), np.array(tris, dtype=np.int64)


def make_scene(centers, radii, lo, hi, velocities=None, threads=1, dt=None):
    s = ye.Scene(gravity=(0.0, 0.0, -GRAVITY))
    m = s.add_material("grain", density=DENSITY, young_modulus=YOUNG, poisson_ratio=POISSON)
    # damping_model="yade": Thornton's en -> beta_n as YADE's Ip2_FrictMat_FrictMat_MindlinPhys
    s.set_interaction(m, m, restitution=RESTITUTION, friction_static=FRICTION, friction_dynamic=FRICTION,
                      damping_model="yade")
    v, t = box_mesh(lo, hi)
    s.add_mesh(v, t, material=m)  # walls: same material, as in yade_step.py
    s.add_spheres(centers, radii, material=m, velocities=velocities)
    s.threads = threads
    if dt is not None:
        s.dt = dt
    return s


def contact_counts(scene):
    c = scene.contacts()
    j = np.asarray(c["j"])
    return int((j >= 0).sum()), int((j < 0).sum())


def _closest_on_triangle(p, a, b, c):
    """Closest points on triangle abc to the rows of p (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab, ac = b - a, c - a
    ap = p - a
    d1, d2 = ap @ ab, ap @ ac
    bp = p - b
    d3, d4 = bp @ ab, bp @ ac
    cp = p - c
    d5, d6 = cp @ ab, cp @ ac
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v = vb / den
        w = vc / den
        out = a + v[:, None] * ab + w[:, None] * ac  # interior
        # edges
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t = d1 / (d1 - d3)
        out[m] = a + t[m, None] * ab
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t = d2 / (d2 - d6)
        out[m] = a + t[m, None] * ac
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        out[m] = b + t[m, None] * (c - b)
    # vertices
    out[(d1 <= 0) & (d2 <= 0)] = a
    out[(d3 >= 0) & (d4 <= d3)] = b
    out[(d6 >= 0) & (d5 <= d6)] = c
    return out


def geometric_counts(centers, radii, lo, hi):
    """Overlapping sphere pairs, and sphere-facet overlaps counted per facet (YADE's way)."""
    from scipy.spatial import cKDTree
    tree = cKDTree(centers)
    pairs = tree.query_pairs(2.0 * radii.max(), output_type="ndarray")
    d = np.linalg.norm(centers[pairs[:, 0]] - centers[pairs[:, 1]], axis=1)
    ss = int((d < radii[pairs[:, 0]] + radii[pairs[:, 1]]).sum())
    sw = 0
    for tri in box_facets(lo, hi):
        a, b, c = (np.array(p, dtype=float) for p in tri)
        q = _closest_on_triangle(centers, a, b, c)
        sw += int((np.linalg.norm(centers - q, axis=1) < radii).sum())
    return ss, sw


# ---------------------------------------------------------------------------- the packing
def make_packing(n, seed, path, threads):
    """Loose jittered lattice in an open box, settled by yade-ext until the kinetic energy is low."""
    rng = np.random.default_rng(seed)
    rmax = R_MEAN * (1 + R_FUZZ)
    radii = rng.uniform(R_MEAN * (1 - R_FUZZ), rmax, n)
    side = 2 * R_MEAN * max(8.0, math.sqrt(n) / 3.5)
    a = 2 * rmax * 1.02
    margin = 1.02 * rmax
    nx = int((side - 2 * margin) // a) + 1
    layers = -(-n // (nx * nx))
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(nx), np.arange(layers), indexing="ij"), -1).reshape(-1, 3)
    g = g[np.lexsort((g[:, 0], g[:, 1], g[:, 2]))][:n]
    jit = 0.5 * (a - 2 * rmax)
    centers = margin + a * g + rng.uniform(-jit, jit, (n, 3))
    lo = np.zeros(3)
    hi = np.array([side, side, centers[:, 2].max() + margin])
    vel = rng.normal(0.0, 0.05, (n, 3))
    s = make_scene(centers, radii, lo, hi, velocities=vel, threads=threads)
    s.dt = s.rayleigh_time_step(0.25)
    m_mean = DENSITY * 4.0 / 3.0 * math.pi * R_MEAN ** 3
    ke_target = n * 0.5 * m_mean * 1e-3 ** 2  # rms speed ~1 mm/s
    say(f"[settle] {n} spheres in a {side:.3f} x {side:.3f} x {hi[2]:.3f} m open box, dt {s.dt:.3g} s, "
        f"{threads} thread(s); target kinetic energy {ke_target:.3g} J")
    t0 = time.perf_counter()
    last = t0
    settled = False
    while s.time < 4.0:
        s.run(duration=0.02)
        ke = s.energy()["kinetic"]
        now = time.perf_counter()
        if now - last > 3.0:
            last = now
            say(f"[settle] t = {s.time:.2f} s  KE = {ke:.3g} J  ({n * s.steps / (now - t0):.3g} particle-steps/s, "
                f"{now - t0:.0f} s)")
        if s.time > 0.3 and ke < ke_target:
            settled = True
            break
    x, v = s.positions, s.velocities
    inside = bool(((x >= lo).all(1) & (x[:, :2] <= hi[:2]).all(1)).all())
    ss, sw = contact_counts(s)
    info = {"n": n, "seed": seed, "settle_time_s": round(s.time, 4), "settle_dt": s.dt, "settled": settled,
            "kinetic_energy": s.energy()["kinetic"], "ke_target": ke_target, "wall_s": round(time.perf_counter() - t0, 1),
            "top_z": float((x[:, 2] + radii).max()), "all_inside": inside, "contacts_ss": ss, "contacts_sw": sw,
            "rms_speed": float(np.sqrt((v ** 2).sum(1).mean()))}
    os.makedirs(CACHE, exist_ok=True)
    tmp = path + ".tmp.npz"
    np.savez(tmp, centers=x, radii=radii, lo=lo, hi=hi, velocities=v, info=json.dumps(info))
    os.replace(tmp, path)
    say(f"[settle] done: {json.dumps(info)}")
    return info


def load_packing(n, seed, threads):
    path = os.path.join(CACHE, f"packing_n{n}_seed{seed}_v{PACK_VERSION}.npz")
    if not os.path.exists(path):
        make_packing(n, seed, path, threads)
    else:
        say(f"[packing] cached {os.path.relpath(path, ROOT)}")
    z = np.load(path)
    return path, {k: z[k] for k in ("centers", "radii", "lo", "hi", "velocities")}, json.loads(str(z["info"]))


def tiled(p, n_target):
    """n_target spheres: the packing tiled nx x ny laterally (walls around the whole), lowest n_target kept."""
    n0 = len(p["radii"])
    lo, hi = p["lo"], p["hi"]
    k = -(-n_target // n0)
    nx = int(math.ceil(math.sqrt(k)))
    ny = -(-k // nx)
    if k == 1:
        nx = ny = 1
    L = hi - lo
    shifts = [np.array([ix * L[0], iy * L[1], 0.0]) for iy in range(ny) for ix in range(nx)]
    c = np.concatenate([p["centers"] + sh for sh in shifts])
    r = np.tile(p["radii"], len(shifts))
    v = np.tile(p["velocities"], (len(shifts), 1))
    keep = np.argsort(c[:, 2], kind="stable")[:n_target]
    keep.sort()
    new_hi = lo + np.array([nx * L[0], ny * L[1], L[2]])
    return c[keep], r[keep], lo.copy(), new_hi, v[keep], (nx, ny)


# ---------------------------------------------------------------------------- timing
def time_native(c, r, lo, hi, v, threads, dt, steps, warmup, label, a, with_load=True):
    s = make_scene(c, r, lo, hi, velocities=v, threads=threads, dt=dt)
    t0 = time.perf_counter()
    s.run(steps=warmup)
    t_warm = time.perf_counter() - t0
    load = wait_for_idle(a, label) if with_load else {}
    meter = BusyMeter()
    cpu0 = time.process_time()
    t0 = time.perf_counter()
    s.run(steps=steps)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - cpu0
    busy, steal = meter._delta()
    load.update({"other_cores": round(max(0.0, busy - cpu / wall), 2), "own_cores": round(cpu / wall, 2),
                 "steal_cores": round(steal, 2),
                 "loadavg_after": loadavg()})
    n = len(r)
    psps = n * steps / wall
    ss, sw = contact_counts(s)
    out = {"psps": psps, "wall_s": wall, "warmup_wall_s": t_warm, "n": n, "steps": steps, "threads": threads,
           "contacts_ss": ss, "contacts_sw": sw, "neighbour_builds": int(s.neighbour_builds), "load": load}
    return s, out


def time_yade(path, threads, dt, steps, warmup, label, a):
    load = wait_for_idle(a, label)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), PYTHONPATH=YADE_PYPATH)
    cmd = [YADE_PYTHON, os.path.join(HERE, "yade_step.py"), path, "--dt", repr(dt), "--steps", str(steps),
           "--warmup", str(warmup), "--threads", str(threads)]
    meter = BusyMeter()
    ru0 = os.times()
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    ru1 = os.times()
    busy, steal = meter._delta()
    child_cpu = (ru1.children_user - ru0.children_user) + (ru1.children_system - ru0.children_system)
    if proc.returncode != 0:
        raise RuntimeError(f"YADE run failed (rc {proc.returncode}):\n{proc.stderr[-3000:]}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    res = json.loads(lines[-1])
    if res.get("threads") != threads:
        raise RuntimeError(f"YADE ran on {res.get('threads')} threads, asked for {threads}")
    load.update({"other_cores": round(max(0.0, busy - child_cpu / wall), 2),
                 "own_cores": round(child_cpu / wall, 2), "steal_cores": round(steal, 2), "loadavg_after": loadavg(),
                 "note": "cores averaged over the whole YADE process (import, build, warm-up, run)"})
    res["load"] = load
    return res


def best_of(a, label, fn):
    """Run fn(rep) -> (result, psps) a.repeat times; an attempt during which other work used more than
    a.wait_idle cores does not count (up to a.max_retries extra attempts).  Returns the fastest result,
    with `attempts` (psps and other_cores of each) and `loaded` (the fastest one was disturbed)."""
    tries, clean, best = [], 0, None
    while clean < a.repeat and len(tries) < a.repeat + a.max_retries:
        res, psps = fn(len(tries) + 1)
        other = res["load"]["other_cores"]
        tries.append({"psps": psps, "other_cores": other})
        if other <= a.wait_idle:
            clean += 1
        elif clean < a.repeat and len(tries) < a.repeat + a.max_retries:
            say(f"[load] {label}: other work used {other:.2f} cores during the run; repeating")
        if best is None or psps > best[1]:
            best = (res, psps)
    res = best[0]
    res["attempts"] = tries
    res["loaded"] = res["load"]["other_cores"] > a.wait_idle
    return res


# ---------------------------------------------------------------------------- (c), (d)
def step_time(a, path, threads, mode, pythonpath=None):
    """One timed run in a fresh process (bench/step_time.py); returns its JSON."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    cmd = [sys.executable, os.path.join(HERE, "step_time.py"), path, "--threads", str(threads), "--dt", repr(a.dt),
           "--steps", str(a.steps), "--warmup", str(a.warmup), "--mode", mode]
    meter = BusyMeter()
    ru0 = os.times()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    ru1 = os.times()
    if p.returncode != 0:
        raise RuntimeError(f"bench/step_time.py failed (rc {p.returncode}):\n{p.stderr[-3000:]}")
    res = json.loads([ln for ln in p.stdout.splitlines() if ln.strip()][-1])
    child = (ru1.children_user - ru0.children_user) + (ru1.children_system - ru0.children_system)
    res["other_cores"] = round(max(0.0, meter.busy_cores() - child / wall), 2)
    return res


def compare_passes(a, path, n):
    """(c): vectorised, scalar and (--today) another build's engine, 1 thread, interleaved repetitions."""
    today_pp = os.path.join(os.path.abspath(a.today), "yade-ext", "python") if a.today else None
    cases = [("vector", "vector", None), ("scalar", "scalar", None)] + ([("today", "default", today_pp)] if today_pp else [])
    runs = {c[0]: [] for c in cases}
    for rep in range(a.compare_repeat):
        wait_for_idle(a, f"compare #{rep + 1}")
        for label, mode, pp in cases:
            r = step_time(a, path, 1, mode, pp)
            runs[label].append(r)
            say(f"[compare #{rep + 1}] {label:6s}: {r['psps']:.4g} particle-steps/s ({1e9 / r['psps']:.0f} ns/particle-step, "
                f"CPU time {1e9 / r['cpu_psps']:.0f} ns); other work {r['other_cores']:.2f} cores")
    best = {k: max(v, key=lambda r: r["psps"]) for k, v in runs.items()}
    paired = [v["psps"] / s["psps"] for v, s in zip(runs["vector"], runs["scalar"])]
    out = {"vector_psps_1t": best["vector"]["psps"], "scalar_psps_1t": best["scalar"]["psps"],
           "today_psps_1t": best["today"]["psps"] if "today" in best else None,
           "paired_median_vector_over_scalar": float(np.median(paired)),
           "paired_vector_over_scalar": paired,
           "cpu_vector_over_scalar": best["vector"]["cpu_psps"] / best["scalar"]["cpu_psps"],
           "runs": runs, "repeat": a.compare_repeat, "today_tree": os.path.abspath(a.today) if a.today else None}
    if "today" in best:
        out["paired_vector_over_today"] = [v["psps"] / t["psps"] for v, t in zip(runs["vector"], runs["today"])]
    return out


def perf_cycles_available():
    """Whether perf can count user-space cycles here (reason when not)."""
    import shutil
    if shutil.which("perf") is None:
        return False, "perf not installed"
    p = subprocess.run(["perf", "stat", "-x,", "-e", "cycles:u", "true"], stdout=subprocess.PIPE,
                       stderr=subprocess.PIPE, text=True)
    if p.returncode != 0 or "not supported" in p.stderr or "<not" in p.stderr:
        return False, "perf stat: cycles:u not supported here (no hardware counters in this virtual machine)"
    return True, ""


def instruction_counts(a):
    """(d): callgrind instruction budget (bench/engine_instructions.py) and, where perf counts cycles, cycles."""
    import shutil
    out = {"pair_instructions_per_contact": None, "cycles_per_contact": None, "instructions": None}
    ok, why = perf_cycles_available()
    out["cycles_per_contact_note"] = None if ok else why
    on = a.callgrind == "on" or (a.callgrind == "auto" and not a.quick and shutil.which("valgrind"))
    if not on:
        out["instructions_note"] = "callgrind not run (--callgrind off, --quick, or valgrind missing)"
        return out
    import engine_instructions
    say("[instructions] callgrind (AVX2 target under valgrind) ...")
    argv = ["--n", str(a.n)] + (["--baseline", a.today] if a.today else [])
    res = engine_instructions.main(argv)
    out["instructions"] = res
    out["pair_instructions_per_contact"] = res["pair_instructions_per_contact"]
    if ok:  # whole-step cycles (perf stat over two run lengths, the difference per step) per touching contact
        cyc = []
        path = os.path.join(CACHE, f"packing_n{a.n}_seed{a.seed}_v{PACK_VERSION}.npz")
        for steps in (200, 400):
            cmd = ["perf", "stat", "-x,", "-e", "cycles:u", sys.executable, os.path.join(HERE, "step_time.py"), path,
                   "--threads", "1", "--dt", repr(a.dt), "--steps", str(steps), "--warmup", "20"]
            p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            row = [ln for ln in p.stderr.splitlines() if "cycles" in ln]
            cyc.append(float(row[-1].split(",")[0]) if row and row[-1].split(",")[0].replace(".", "").isdigit() else None)
        if None not in cyc:
            touching = res["touching_sphere_sphere"]
            out["cycles_per_contact"] = (cyc[1] - cyc[0]) / 200 / max(touching, 1)
            out["cycles_per_contact_note"] = "whole step (pairs, walls, gather, integration) per touching contact"
    return out


# ---------------------------------------------------------------------------- main
def parse(argv=None):
    ap = argparse.ArgumentParser(prog="bench/engine", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=None, help="timed steps in (a) (default 5000; --quick 200)")
    ap.add_argument("--warmup", type=int, default=None, help="untimed steps first (default 200; --quick 20)")
    ap.add_argument("--quick", action="store_true", help="smoke test: small packing, few steps, small N")
    ap.add_argument("--no-yade", action="store_true", help="skip YADE (yade_* and ratio_* are null)")
    ap.add_argument("--threads", default="1,2", help="thread counts, comma-separated (default 1,2)")
    ap.add_argument("--repeat", type=int, default=1, help="timed repetitions per case; the best is reported")
    ap.add_argument("--n", type=int, default=None, help="spheres in the settled packing (default 5000; --quick 600)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dt", type=float, default=1e-5, help="time step of the comparison [s] (default 1e-5)")
    ap.add_argument("--scaling", default=None,
                    help="N values for (b), comma-separated (default 1000,10000,100000 + 1000000 if it fits; "
                         "--quick 1000,4000); 'none' skips (b)")
    ap.add_argument("--scaling-threads", default="1,2", help="thread counts for (b) (default 1,2)")
    ap.add_argument("--scaling-work", type=float, default=None,
                    help="particle-steps per timed scaling run (default 2.5e7; --quick 1e6)")
    ap.add_argument("--max-scaling-s", type=float, default=240.0,
                    help="include N = 1e6 only if its estimated time is below this (default 240 s)")
    ap.add_argument("--wait-idle", type=float, default=None,
                    help="wait before timing while other work keeps this many cores busy (default 0.25; --quick 99)")
    ap.add_argument("--max-retries", type=int, default=None,
                    help="extra attempts per case when other work disturbed one (default 3; --quick 0)")
    ap.add_argument("--max-wait", type=float, default=120.0, help="longest wait for an idle machine per case [s]")
    ap.add_argument("--today", default=None,
                    help="tree of another build (its yade-ext/python first on PYTHONPATH) timed in (c) as today_psps_1t")
    ap.add_argument("--compare-repeat", type=int, default=None,
                    help="repetitions of (c) (default 3; --quick 1)")
    ap.add_argument("--callgrind", choices=("auto", "on", "off"), default="auto",
                    help="(d) instruction counts (auto: on when valgrind is installed, off with --quick)")
    a = ap.parse_args(argv)
    q = a.quick
    a.steps = a.steps if a.steps is not None else (200 if q else 5000)
    a.warmup = a.warmup if a.warmup is not None else (20 if q else 200)
    a.n = a.n if a.n is not None else (600 if q else 5000)
    a.scaling_work = a.scaling_work if a.scaling_work is not None else (1e6 if q else 2.5e7)
    a.wait_idle = a.wait_idle if a.wait_idle is not None else (99.0 if q else 0.25)
    a.max_retries = a.max_retries if a.max_retries is not None else (0 if q else 3)
    a.compare_repeat = a.compare_repeat if a.compare_repeat is not None else (1 if q else 3)
    a.thread_list = [int(x) for x in a.threads.split(",") if x.strip()]
    a.scaling_thread_list = [int(x) for x in a.scaling_threads.split(",") if x.strip()]
    if a.scaling is None:
        a.scaling_list, a.auto_million = ([1000, 4000], False) if q else ([1000, 10000, 100000], True)
    elif a.scaling.strip().lower() == "none":
        a.scaling_list, a.auto_million = [], False
    else:
        a.scaling_list, a.auto_million = [int(float(x)) for x in a.scaling.split(",") if x.strip()], False
    if a.steps < 1 or a.warmup < 0 or a.repeat < 1 or a.n < 10 or not a.dt > 0 or not a.thread_list \
            or min(a.thread_list + a.scaling_thread_list + [1]) < 1:
        ap.error("need steps >= 1, warmup >= 0, repeat >= 1, n >= 10, dt > 0, threads >= 1")
    return a


def main(argv=None):
    a = parse(argv)
    t_all = time.perf_counter()
    ncpu = os.cpu_count() or 1
    say(f"[bench] yade-ext {ye.__version__} vs YADE; {ncpu} CPUs, {mem_available_mb() / 1024:.1f} GiB available; "
        f"loadavg {' '.join(f'{x:.2f}' for x in loadavg())}")
    result = {"code": code_version(), "n": a.n, "steps": a.steps, "warmup": a.warmup, "dt": a.dt, "repeat": a.repeat, "quick": a.quick,
              "cpus": ncpu}

    # (a) ------------------------------------------------------------------------------------------------
    path, p, info = load_packing(a.n, a.seed, threads=1)
    result["packing"] = {"file": os.path.relpath(path, ROOT), **{k: info[k] for k in
                         ("n", "settled", "settle_time_s", "kinetic_energy", "rms_speed", "top_z")},
                         "box_lo": p["lo"].tolist(), "box_hi": p["hi"].tolist()}
    n = len(p["radii"])
    c, r, lo, hi, v = p["centers"], p["radii"], p["lo"], p["hi"], p["velocities"]
    rayleigh = make_scene(c, r, lo, hi).rayleigh_time()
    result["dt_over_rayleigh"] = a.dt / rayleigh
    say(f"[bench] (a) {n} spheres, dt {a.dt:g} s ({a.dt / rayleigh:.2f} Rayleigh times), {a.warmup} warm-up + "
        f"{a.steps} timed steps, threads {a.thread_list}, best of {a.repeat}")
    cases, contacts = {}, {}
    for th in a.thread_list:
        first = {}

        def run_native(rep, th=th, first=first):
            s, o = time_native(c, r, lo, hi, v, th, a.dt, a.steps, a.warmup, f"yade-ext {th}t #{rep}", a)
            say(f"[yade-ext] {th} thread(s) #{rep}: {o['wall_s']:.2f} s -> {o['psps']:.4g} particle-steps/s "
                f"({1e9 / o['psps']:.0f} ns/particle-step); contacts {o['contacts_ss']} sphere-sphere + "
                f"{o['contacts_sw']} sphere-wall; {o['neighbour_builds']} neighbour builds; "
                f"other work {o['load']['other_cores']:.2f} cores")
            if not first:
                first["ss"], first["sw"] = geometric_counts(s.positions, r, lo, hi)
            del s
            gc.collect()
            return o, o["psps"]
        best = best_of(a, f"yade-ext {th}t", run_native)
        if th == a.thread_list[0]:
            contacts["native_geometric_ss"] = first["ss"]
            contacts["yade_style_sphere_wall"] = first["sw"]
        cases[f"native_{th}t"] = best
        result[f"native_psps_{th}t"] = best["psps"]
        contacts[f"native_{th}t"] = {"sphere_sphere": best["contacts_ss"], "sphere_wall": best["contacts_sw"]}
    for th in a.thread_list:
        best = None
        if not a.no_yade:
            def run_yade(rep, th=th):
                o = time_yade(path, th, a.dt, a.steps, a.warmup, f"YADE {th}t #{rep}", a)
                say(f"[YADE] {th} thread(s) #{rep}: {o['wall_s']:.2f} s -> {o['yade_psps']:.4g} particle-steps/s "
                    f"({1e9 / o['yade_psps']:.0f} ns/particle-step); contacts {o['contacts_sphere_sphere']} "
                    f"sphere-sphere + {o['contacts_sphere_wall']} sphere-wall; "
                    f"other work {o['load']['other_cores']:.2f} cores")
                return o, o["yade_psps"]
            best = best_of(a, f"YADE {th}t", run_yade)
            cases[f"yade_{th}t"] = best
            contacts[f"yade_{th}t"] = {"sphere_sphere": best["contacts_sphere_sphere"],
                                       "sphere_wall": best["contacts_sphere_wall"]}
        result[f"yade_psps_{th}t"] = best["yade_psps"] if best else None
        result[f"ratio_{th}t"] = result[f"native_psps_{th}t"] / best["yade_psps"] if best else None
        if best:
            say(f"[ratio] {th} thread(s): yade-ext / YADE = {result[f'ratio_{th}t']:.2f}")
    th0 = a.thread_list[0]
    if not a.no_yade:
        nss, yss = contacts[f"native_{th0}t"]["sphere_sphere"], contacts[f"yade_{th0}t"]["sphere_sphere"]
        nsw, ysw = contacts[f"native_{th0}t"]["sphere_wall"], contacts[f"yade_{th0}t"]["sphere_wall"]
        contacts["sphere_sphere_rel_diff"] = (nss - yss) / max(yss, 1)
        contacts["total_rel_diff"] = (nss + nsw - yss - ysw) / max(yss + ysw, 1)
        contacts["sphere_wall_vs_yade_style_rel_diff"] = (contacts["yade_style_sphere_wall"] - ysw) / max(ysw, 1)
        say(f"[contacts] sphere-sphere: yade-ext {nss}, YADE {yss} ({100 * contacts['sphere_sphere_rel_diff']:+.1f} %); "
            f"sphere-wall: yade-ext {nsw} (edge contacts merged), YADE {ysw}, YADE-style count on yade-ext's "
            f"positions {contacts['yade_style_sphere_wall']}")
    result["contacts"] = contacts

    # (c) ------------------------------------------------------------------------------------------------
    compare = compare_passes(a, path, n)
    result.update({k: compare[k] for k in ("scalar_psps_1t", "today_psps_1t")})
    result["compare"] = compare
    if 1 in a.thread_list:
        # the vectorised pass's 1-thread figure from the interleaved runs (the same protocol as the scalar one)
        result["native_psps_1t_section_a"] = result.get("native_psps_1t")
        result["native_psps_1t"] = compare["vector_psps_1t"]
        if result.get("yade_psps_1t"):
            result["ratio_1t"] = result["native_psps_1t"] / result["yade_psps_1t"]
    result["vector_over_scalar_1t"] = compare["vector_psps_1t"] / compare["scalar_psps_1t"]
    result["vector_over_today_1t"] = (compare["vector_psps_1t"] / compare["today_psps_1t"]
                                      if compare["today_psps_1t"] else None)
    result["speedup_2t"] = (result["native_psps_2t"] / result["native_psps_1t"]
                            if result.get("native_psps_2t") and result.get("native_psps_1t") else None)
    say(f"[compare] vectorised / scalar pass (1 thread): {result['vector_over_scalar_1t']:.3f} (paired median "
        f"{compare['paired_median_vector_over_scalar']:.3f}); vectorised / today's engine: "
        + (f"{result['vector_over_today_1t']:.3f}" if result["vector_over_today_1t"] else "not measured")
        + (f"; 2-thread speed-up {result['speedup_2t']:.3f}" if result["speedup_2t"] else ""))

    # (d) ------------------------------------------------------------------------------------------------
    result.update(instruction_counts(a))

    # (b) ------------------------------------------------------------------------------------------------
    scaling = {th: {} for th in a.scaling_thread_list}
    detail = {}
    ns_list = list(a.scaling_list)
    if ns_list:
        say(f"[scaling] N = {ns_list}{' (+1e6 if it fits)' if a.auto_million else ''}, "
            f"~{a.scaling_work:.2g} particle-steps per run, threads {a.scaling_thread_list}")
    k = 0
    while k < len(ns_list):
        N = ns_list[k]
        k += 1
        cN, rN, loN, hiN, vN, tiles = tiled(p, N)
        steps = int(max(20, min(a.steps, round(a.scaling_work / N))))
        warm = int(max(10, min(a.warmup, steps // 5)))
        for th in a.scaling_thread_list:
            def run_scaling(rep, th=th, N=N, steps=steps, warm=warm):
                rss0 = rss_mb()
                s, o = time_native(cN, rN, loN, hiN, vN, th, a.dt, steps, warm, f"scaling N={N} {th}t #{rep}", a)
                rss1 = rss_mb()
                o["rss_mb"] = round(rss1 - rss0, 1)
                say(f"[scaling] N = {N:>8d}, {th} thread(s) #{rep}: {steps} steps in {o['wall_s']:.2f} s -> "
                    f"{1e9 / o['psps']:.0f} ns/particle-step ({o['psps']:.3g} particle-steps/s); tiles "
                    f"{tiles[0]}x{tiles[1]}; RSS +{rss1 - rss0:.0f} MB; other work {o['load']['other_cores']:.2f} cores")
                del s
                gc.collect()
                return o, o["psps"]
            o = best_of(a, f"scaling N={N} {th}t", run_scaling)
            scaling[th][str(N)] = 1e9 / o["psps"]
            detail[f"{N}_{th}t"] = {"steps": steps, "warmup": warm, "tiles": list(tiles), "wall_s": o["wall_s"],
                                    "warmup_wall_s": o["warmup_wall_s"], "rss_mb": o["rss_mb"],
                                    "contacts": o["contacts_ss"] + o["contacts_sw"],
                                    "neighbour_builds": o["neighbour_builds"], "attempts": o["attempts"],
                                    "load": o["load"]}
        if a.auto_million and N == 100000:
            # quick estimate for 1e6: memory and time scale ~linearly from the 1e5 runs
            mem_est = 10 * max(detail[f"{N}_{th}t"]["rss_mb"] for th in a.scaling_thread_list) + 200
            steps6 = int(max(20, min(a.steps, round(a.scaling_work / 1e6))))
            t_est = sum(10 * (detail[f"{N}_{th}t"]["warmup_wall_s"] + scaling[th][str(N)] * 1e-9 * N * steps6
                              + 2.0) for th in a.scaling_thread_list)
            avail = mem_available_mb()
            ok = mem_est < 0.5 * avail and t_est < a.max_scaling_s
            say(f"[scaling] N = 1e6 estimate: ~{mem_est:.0f} MB (available {avail:.0f} MB), ~{t_est:.0f} s for "
                f"{steps6} steps at {a.scaling_thread_list} threads -> {'run it' if ok else 'skip it'}")
            result["million_estimate"] = {"mem_mb": round(mem_est), "mem_available_mb": round(avail),
                                          "time_s": round(t_est), "run": ok}
            if ok:
                ns_list.append(1000000)
    result["scaling"] = scaling[a.scaling_thread_list[0]] if a.scaling_thread_list else {}
    result["scaling_threads"] = a.scaling_thread_list[0] if a.scaling_thread_list else None
    for th in a.scaling_thread_list[1:]:
        result[f"scaling_{th}t"] = scaling[th]
    result["scaling_detail"] = detail
    result["cases"] = cases
    result["loadavg_end"] = loadavg()
    result["total_wall_s"] = round(time.perf_counter() - t_all, 1)
    say(f"[bench] done in {result['total_wall_s']:.0f} s")
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
