"""Cost of adhesion: the settled packing of bench/engine stepped with and without adhesion.

Run it through the wrapper ``bench/adhesion`` (builds first, picks the right interpreter)::

    bench/adhesion [--steps 3000] [--warmup 200] [--threads 1] [--repeat 3] [--profile auto|on|off] [--quick]

The settled packing of bench/engine (bench/.cache/packing_n5000_seed1_v1.npz: 5000 spheres,
r = 5 mm +-20 %, E 0.24 GPa, nu 0.3, rho 2600, e 0.3, mu 0.5, in the 10-triangle open-top box; made
by bench/engine_bench.load_packing if missing) is stepped `--steps` steps after `--warmup` untimed
steps, at the same dt (1e-5 s), three ways, all with damping_model="exact" (the same damping path):

  plain     Hertz-Mindlin, no adhesion;
  jkr       JKR with the work of adhesion w of a Bond number ~1 (1.5 pi w R* = weight of a mean
            sphere, R* = R/2; w is printed);
  distance  Rocky-style constant adhesion acting up to a 10 mm gap (1 d, d = 2 R_mean = 10 mm), F_a = 0.5 x the
            smaller weight; also at 0.3 d (3 mm) and 0.04 d (0.4 mm), the seed's 8 mm and 1 mm on 20-32 mm
            lumps scaled to this packing (cases distance_0.3d, distance_0.04d; --distances).

Only the stepping is timed. All scenes of a repetition are built and warmed up, then stepped in a
round robin of `--chunk` steps each, so a change of the machine's load hits all cases alike; wall
and CPU time are summed per case. `--repeat` repetitions, the best (wall clock) of each case is
kept. Printed: particle-steps per second, the sphere-sphere neighbour-list length (counted with the
engine's reach r_i + r_j + skin + max gap at the final positions), the interacting pairs (touching,
or pulling across a gap) and the touching contacts, and the cost ratios psps_plain / psps_case
(also per repetition, and from CPU time). The issue's target is a ratio <= 1.5.

--profile (default on, off with --quick) adds two variants: distance_zero_force (constant model with
fraction 0: every pair within d_a evaluated, no force, so the packing moves as the plain one: the cost of
the pairs across the gap) and, for comparison, plain_wide_skin (plain Hertz with the skin widened by d_a:
the same neighbour-list length through the contact loop, which is what the adhesive-distance path paid
before the engine's far list). bench/adhesion_instructions.py gives the same cases in instructions per
step (callgrind), which the machine's load does not move.

Load: `uptime` is printed first; before each repetition the busy cores are sampled (/proc/stat over
1 s) and it waits (up to --max-wait s) while other work keeps --wait-idle cores busy; the cores other
processes used during the timed steps are recorded. The last stdout line is one JSON object.
"""

import argparse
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
PACK_VERSION = 1  # as bench/engine_bench.py

import yadeext as ye  # noqa: E402

# the physics of bench/engine_bench.py
R_MEAN = 0.005
YOUNG, POISSON, DENSITY, RESTITUTION, FRICTION, GRAVITY = 0.24e9, 0.3, 2600.0, 0.3, 0.5, 9.81
CASES = ("plain", "jkr", "distance")


def say(msg):
    print(msg, flush=True)


# ---------------------------------------------------------------------------- load
def loadavg():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def _cpu_jiffies():
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]] + [0] * 8
    return sum(v[:8]), v[3] + v[4]


class BusyMeter:
    """Cores busy over a window (all processes) from /proc/stat."""

    def __init__(self):
        self.t0, self.idle0 = _cpu_jiffies()

    def busy_cores(self):
        t1, idle1 = _cpu_jiffies()
        total = t1 - self.t0
        return (os.cpu_count() or 1) * (total - (idle1 - self.idle0)) / total if total > 0 else 0.0


def uptime():
    try:
        return subprocess.run(["uptime"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "load average: " + " ".join(f"{x:.2f}" for x in loadavg())


# ---------------------------------------------------------------------------- packing and scenes
# the same 10-triangle box as bench/engine and bench/yade_step.py (one definition, in engine_bench)
from engine_bench import box_mesh  # noqa: E402


def load_packing(n, seed):
    path = os.path.join(CACHE, f"packing_n{n}_seed{seed}_v{PACK_VERSION}.npz")
    if os.path.exists(path):
        say(f"[packing] cached {os.path.relpath(path, ROOT)}")
    else:
        say(f"[packing] {os.path.relpath(path, ROOT)} missing: settling it with bench/engine_bench.load_packing")
        sys.path.insert(0, HERE)
        import engine_bench  # noqa: E402  (only needed to make a missing packing)
        path = engine_bench.load_packing(n, seed, threads=1)[0]
    z = np.load(path)
    return path, {k: z[k] for k in ("centers", "radii", "lo", "hi", "velocities")}


def mean_weight():
    return DENSITY * 4.0 / 3.0 * math.pi * R_MEAN ** 3 * GRAVITY


def jkr_work_for_bond(bond):
    """w [J/m^2] with 1.5 pi w R* = bond x weight of a mean sphere, R* = R_mean / 2 (equal spheres)."""
    return bond * mean_weight() / (1.5 * math.pi * 0.5 * R_MEAN)


def make_scene(p, case, a, threads, skin_extra=0.0, fraction=None, distance=None):
    s = ye.Scene(gravity=(0.0, 0.0, -GRAVITY))
    m = s.add_material("grain", density=DENSITY, young_modulus=YOUNG, poisson_ratio=POISSON)
    kw = dict(restitution=RESTITUTION, friction_static=FRICTION, friction_dynamic=FRICTION, damping_model="exact")
    if case == "jkr":
        kw.update(adhesion_model="jkr", work_of_adhesion=a.work_of_adhesion)
    elif case == "distance":
        kw.update(adhesion_model="constant", adhesive_distance=a.adhesive_distance if distance is None else distance,
                  adhesive_force_fraction=a.fraction if fraction is None else fraction)
    s.set_interaction(m, m, **kw)
    v, t = box_mesh(p["lo"], p["hi"])
    s.add_mesh(v, t, material=m)  # walls: same material (and adhesion), as in bench/engine
    s.add_spheres(p["centers"], p["radii"], material=m, velocities=p["velocities"])
    s.threads = threads
    s.dt = a.dt
    if skin_extra:
        s.skin = 0.25 * float(np.min(p["radii"])) + skin_extra  # the engine's default skin, widened
    return s, m


def pair_counts(s, m):
    """Neighbour-list length (engine's reach at the final positions), interacting and touching pairs."""
    from scipy.spatial import cKDTree
    x, r = s.positions, s.radii
    gap = s.interaction_gap(m, m, float(r.max()))  # the engine's global max gap (uses r_max)
    reach_max = 2.0 * r.max() + s.skin + gap
    pairs = cKDTree(x).query_pairs(reach_max, output_type="ndarray")
    d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
    nl = int((d < r[pairs[:, 0]] + r[pairs[:, 1]] + s.skin + gap).sum())
    c = s.contacts()
    j, ov = np.asarray(c["j"]), np.asarray(c["overlap"])
    ss, sw = j >= 0, j < 0
    return {"neighbour_pairs": nl, "interacting_ss": int(ss.sum()), "interacting_sw": int(sw.sum()),
            "touching_ss": int((ss & (ov > 0)).sum()), "touching_sw": int((sw & (ov > 0)).sum()),
            "skin": float(s.skin), "max_gap": float(gap)}


def time_set(p, variants, a, label):
    """Step the scenes of `variants` ({name: make_scene kwargs}) interleaved in chunks of a.chunk steps
    (a round robin, so a change of the machine's load hits all alike) for a.steps timed steps each, after
    a.warmup untimed steps. Returns {name: result}; wall and CPU time are summed over the chunks."""
    scenes, out = {}, {}
    for name, kw in variants.items():
        s, m = make_scene(p, a=a, threads=a.threads, **kw)
        t0 = time.perf_counter()
        s.run(steps=a.warmup)
        scenes[name] = (s, m)
        out[name] = {"wall_s": 0.0, "cpu_s": 0.0, "warmup_wall_s": time.perf_counter() - t0,
                     "builds0": s.neighbour_builds}
    la0 = loadavg()
    meter = BusyMeter()
    cpu_all0, t_all0 = time.process_time(), time.perf_counter()
    done = 0
    while done < a.steps:
        k = min(a.chunk, a.steps - done)
        for name, (s, _) in scenes.items():
            c0, t0 = time.process_time(), time.perf_counter()
            s.run(steps=k)
            out[name]["wall_s"] += time.perf_counter() - t0
            out[name]["cpu_s"] += time.process_time() - c0
        done += k
    wall_all, cpu_all = time.perf_counter() - t_all0, time.process_time() - cpu_all0
    other = round(max(0.0, meter.busy_cores() - cpu_all / wall_all), 2)
    for name, (s, m) in scenes.items():
        o = out[name]
        n = s.num_spheres
        o.update({"psps": n * a.steps / o["wall_s"], "cpu_psps": n * a.steps / o["cpu_s"], "n": n,
                  "steps": a.steps, "threads": a.threads,
                  "neighbour_builds": int(s.neighbour_builds - o.pop("builds0")),
                  "other_cores": other, "loadavg_before": la0})
        o.update(pair_counts(s, m))
        say(f"[{name} #{label}] {o['wall_s']:.2f} s -> {o['psps']:.4g} particle-steps/s ({1e9 / o['psps']:.0f} "
            f"ns/particle-step; CPU time {1e9 / o['cpu_psps']:.0f} ns); neighbour list {o['neighbour_pairs']} pairs, "
            f"interacting {o['interacting_ss']} sphere-sphere + {o['interacting_sw']} sphere-wall (touching "
            f"{o['touching_ss']} + {o['touching_sw']}); {o['neighbour_builds']} neighbour builds")
    say(f"[load] #{label}: other work used {other:.2f} cores during the timed steps (loadavg before "
        f"{la0[0]:.2f}, after {loadavg()[0]:.2f})")
    del scenes
    return out


def wait_for_idle(a, label):
    """Sample the busy cores for 1 s; wait (up to a.max_wait s) while other work keeps >= a.wait_idle busy."""
    t0 = time.time()
    while True:
        m = BusyMeter()
        time.sleep(1.0)
        busy = m.busy_cores()
        if busy < a.wait_idle or time.time() - t0 > a.max_wait:
            break
        say(f"[load] {label}: {busy:.2f} cores busy with other work (loadavg {loadavg()[0]:.2f}); waiting ...")
        time.sleep(4.0)
    say(f"[load] {label}: {busy:.2f} cores busy before timing, loadavg {' '.join(f'{x:.2f}' for x in loadavg())}")
    return {"busy_cores_before": round(busy, 2), "waited_s": round(time.time() - t0 - 1.0, 1)}


def best_of(runs):
    """The fastest run (wall clock), with every run's psps, CPU-time psps and other-work cores."""
    best = dict(max(runs, key=lambda o: o["psps"]))
    best["best_cpu_psps"] = max(o["cpu_psps"] for o in runs)
    best["attempts_psps"] = [o["psps"] for o in runs]
    best["attempts_cpu_psps"] = [o["cpu_psps"] for o in runs]
    best["attempts_other_cores"] = [o["other_cores"] for o in runs]
    return best


# ---------------------------------------------------------------------------- main
def parse(argv=None):
    ap = argparse.ArgumentParser(prog="bench/adhesion", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=None, help="timed steps per run (default 3000; --quick 100)")
    ap.add_argument("--warmup", type=int, default=None, help="untimed steps first (default 200; --quick 20)")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads (default 1)")
    ap.add_argument("--repeat", type=int, default=None, help="timed runs per case, best kept (default 3; --quick 1)")
    ap.add_argument("--chunk", type=int, default=250, help="steps per case before switching to the next (default 250)")
    ap.add_argument("--quick", action="store_true", help="smoke test: 600-sphere packing, few steps, one repeat")
    ap.add_argument("--n", type=int, default=None, help="spheres in the packing (default 5000; --quick 600)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--dt", type=float, default=1e-5, help="time step [s] (default 1e-5, as bench/engine)")
    ap.add_argument("--bond", type=float, default=1.0,
                    help="JKR Bond number: 1.5 pi w R* / weight of a mean sphere (default 1)")
    ap.add_argument("--adhesive-distance", type=float, default=0.01, help="constant model's reach [m] (default 0.01)")
    ap.add_argument("--fraction", type=float, default=0.5, help="constant model's force fraction (default 0.5)")
    ap.add_argument("--distances", default="0.04,0.3",
                    help="further adhesive distances as fractions of the mean diameter d = 10 mm (default 0.04,0.3; "
                         "'none': only --adhesive-distance)")
    ap.add_argument("--target", type=float, default=1.5, help="cost-ratio target (default 1.5)")
    ap.add_argument("--profile", choices=("auto", "on", "off"), default="auto",
                    help="also time the variants that split the adhesive distance's cost (auto: on unless --quick)")
    ap.add_argument("--wait-idle", type=float, default=None,
                    help="before each repetition, wait while other work keeps this many cores busy (default 1.5; "
                         "--quick: no wait)")
    ap.add_argument("--max-wait", type=float, default=30.0, help="longest wait per repetition [s] (default 30)")
    a = ap.parse_args(argv)
    q = a.quick
    a.steps = a.steps if a.steps is not None else (100 if q else 3000)
    a.warmup = a.warmup if a.warmup is not None else (20 if q else 200)
    a.repeat = a.repeat if a.repeat is not None else (1 if q else 3)
    a.n = a.n if a.n is not None else (600 if q else 5000)
    a.wait_idle = a.wait_idle if a.wait_idle is not None else (99.0 if q else 1.5)
    a.profile = a.profile == "on" or (a.profile == "auto" and not q)
    if a.steps < 1 or a.warmup < 0 or a.repeat < 1 or a.threads < 1 or a.n < 10 or not a.dt > 0 or a.chunk < 1:
        ap.error("need steps >= 1, warmup >= 0, repeat >= 1, threads >= 1, n >= 10, dt > 0, chunk >= 1")
    a.work_of_adhesion = jkr_work_for_bond(a.bond)
    return a


def main(argv=None):
    a = parse(argv)
    t_all = time.perf_counter()
    up = uptime()
    la_start = loadavg()
    say(f"[bench] yade-ext {ye.__version__} adhesion cost; {os.cpu_count()} CPUs; uptime: {up}")
    path, p = load_packing(a.n, a.seed)
    n = len(p["radii"])
    W = mean_weight()
    w = a.work_of_adhesion
    Rs = 0.5 * R_MEAN
    Es = YOUNG / (2.0 * (1.0 - POISSON ** 2))
    jkr_gap = 0.75 * (math.pi ** 2 * w ** 2 * Rs / Es ** 2) ** (1.0 / 3.0)
    variants = {"plain": dict(case="plain"), "jkr": dict(case="jkr"), "distance": dict(case="distance")}
    fractions = [] if a.distances.strip().lower() == "none" else [float(x) for x in a.distances.split(",") if x.strip()]
    for f in fractions:
        variants[f"distance_{f:g}d"] = dict(case="distance", distance=f * 2.0 * R_MEAN)
    if a.profile:
        variants["plain_wide_skin"] = dict(case="plain", skin_extra=a.adhesive_distance)
        variants["distance_zero_force"] = dict(case="distance", fraction=0.0)
    say(f"[bench] {n} spheres, dt {a.dt:g} s, {a.warmup} warm-up + {a.steps} timed steps, {a.threads} thread(s), "
        f"cases interleaved in chunks of {a.chunk} steps, best of {a.repeat}; damping_model 'exact' in all cases")
    say(f"[jkr] work of adhesion w = {w:.4g} J/m^2 (Bond number {a.bond:g}: 1.5 pi w R* = {1.5 * math.pi * w * Rs:.4g} N"
        f" = {a.bond:g} x mean weight {W:.4g} N, R* = {Rs:g} m); neck breaks at a gap {jkr_gap * 1e6:.2f} um")
    say(f"[distance] constant adhesion: adhesive distance {a.adhesive_distance * 1e3:g} mm, force "
        f"{a.fraction:g} x the smaller weight (~{a.fraction * W:.4g} N per pair)")
    if a.profile:
        say("[profile] also timed: plain_wide_skin (plain Hertz, skin widened by d_a: the distance case's list "
            "length, only touching pairs evaluated) and distance_zero_force (constant model, fraction 0: every pair "
            "within d_a evaluated, no force, the packing moves as the plain one)")

    runs = {k: [] for k in variants}
    rounds = []
    for rep in range(1, a.repeat + 1):
        rounds.append(wait_for_idle(a, f"repetition {rep}"))
        res = time_set(p, variants, a, str(rep))
        rounds[-1]["other_cores"] = res["plain"]["other_cores"]
        rounds[-1]["ratios"] = {k: res["plain"]["psps"] / res[k]["psps"] for k in variants if k != "plain"}
        rounds[-1]["cpu_ratios"] = {k: res["plain"]["cpu_psps"] / res[k]["cpu_psps"] for k in variants if k != "plain"}
        say(f"[ratio] #{rep} (same load for all): jkr {rounds[-1]['ratios']['jkr']:.3f}, distance "
            f"{rounds[-1]['ratios']['distance']:.3f} (CPU time: {rounds[-1]['cpu_ratios']['jkr']:.3f}, "
            f"{rounds[-1]['cpu_ratios']['distance']:.3f})")
        for k in variants:
            runs[k].append(res[k])
    best = {k: best_of(r) for k, r in runs.items()}
    psps = {k: best[k]["psps"] for k in variants}
    ratio = {k: psps["plain"] / psps[k] for k in variants}
    cpu_ratio = {k: best["plain"]["best_cpu_psps"] / best[k]["best_cpu_psps"] for k in variants}
    met = {"jkr": ratio["jkr"] <= a.target, "distance": ratio["distance"] <= a.target}
    for k in CASES:
        b = best[k]
        say(f"[best] {k:8s}: {b['psps']:.4g} particle-steps/s ({1e9 / b['psps']:.0f} ns/particle-step); neighbour "
            f"list {b['neighbour_pairs']} pairs, interacting {b['interacting_ss']} + {b['interacting_sw']}, touching "
            f"{b['touching_ss']} + {b['touching_sw']}; {b['neighbour_builds']} neighbour builds")
    say(f"[ratio] JKR cost ratio {ratio['jkr']:.3f} (CPU time {cpu_ratio['jkr']:.3f}; target <= {a.target:g}: "
        f"{'met' if met['jkr'] else 'NOT met'})")
    say(f"[ratio] adhesive-distance cost ratio {ratio['distance']:.3f} (CPU time {cpu_ratio['distance']:.3f}; target <= "
        f"{a.target:g}: {'met' if met['distance'] else 'NOT met'}); neighbour list "
        f"x{best['distance']['neighbour_pairs'] / max(best['plain']['neighbour_pairs'], 1):.2f}, interacting pairs "
        f"x{best['distance']['interacting_ss'] / max(best['plain']['interacting_ss'], 1):.2f}")

    profile = None
    if a.profile:
        ns = {k: 1e9 / psps[k] for k in variants}
        # the engine keeps pairs across the gap out of the contact loop (far list, gap path): what they cost is
        # distance_zero_force - plain; plain_wide_skin is what the same list length would cost the contact loop
        parts = {"pairs_across_the_gap": ns["distance_zero_force"] - ns["plain"],
                 "adhesive_force_and_changed_dynamics": ns["distance"] - ns["distance_zero_force"]}
        wide = ns["plain_wide_skin"] - ns["plain"]
        extra_list = best["plain_wide_skin"]["neighbour_pairs"] - best["plain"]["neighbour_pairs"]
        extra_eval = best["distance"]["interacting_ss"] - best["plain"]["interacting_ss"]
        touching_jkr = best["jkr"]["touching_ss"] + best["jkr"]["touching_sw"]
        profile = {k: {"psps": psps[k], "cost_ratio": ratio[k], "cpu_cost_ratio": cpu_ratio[k],
                       "neighbour_pairs": best[k]["neighbour_pairs"], "interacting_ss": best[k]["interacting_ss"],
                       "neighbour_builds": best[k]["neighbour_builds"]} for k in ("plain_wide_skin", "distance_zero_force")}
        profile.update({
            "distance_extra_ns_per_particle_step": ns["distance"] - ns["plain"],
            "distance_extra_split_ns_per_particle_step": parts,
            "plain_wide_skin_extra_ns_per_particle_step": wide,
            "plain_wide_skin_ns_per_extra_list_entry": wide * n / max(extra_list, 1),
            "ns_per_pair_across_the_gap": parts["pairs_across_the_gap"] * n / max(extra_eval, 1),
            "jkr_extra_ns_per_particle_step": ns["jkr"] - ns["plain"],
            "jkr_extra_ns_per_touching_contact": (ns["jkr"] - ns["plain"]) * n / max(touching_jkr, 1)})
        for k in ("plain_wide_skin", "distance_zero_force"):
            b = profile[k]
            say(f"[profile] {k}: {b['psps']:.4g} particle-steps/s, cost ratio {b['cost_ratio']:.3f} (CPU time "
                f"{b['cpu_cost_ratio']:.3f}), neighbour list {b['neighbour_pairs']}, {b['neighbour_builds']} builds")
        say(f"[profile] adhesive distance: +{profile['distance_extra_ns_per_particle_step']:.0f} ns/particle-step over "
            f"plain = pairs across the gap (far list, gap path; fraction 0) {parts['pairs_across_the_gap']:+.0f} "
            f"({profile['ns_per_pair_across_the_gap']:.1f} ns per pair and step) + adhesive force / changed dynamics "
            f"(more neighbour builds) {parts['adhesive_force_and_changed_dynamics']:+.0f}; for comparison, the contact "
            f"loop with the same list length (plain_wide_skin) +{wide:.0f} "
            f"({profile['plain_wide_skin_ns_per_extra_list_entry']:.1f} ns per extra entry)")
        say(f"[profile] JKR: +{profile['jkr_extra_ns_per_particle_step']:.0f} ns/particle-step over plain with the "
            f"same list (break gap {jkr_gap * 1e6:.2f} um), ~{profile['jkr_extra_ns_per_touching_contact']:.0f} ns per "
            f"touching contact and step: the JKR normal law (warm-started Halley solve of a(delta) per contact)")

    la_end = loadavg()
    distance_ratios = {"1d": ratio["distance"]}
    for f in fractions:
        distance_ratios[f"{f:g}d"] = ratio[f"distance_{f:g}d"]
    for k, v in distance_ratios.items():
        say(f"[ratio] adhesive distance {k}: cost ratio {v:.3f} (target <= {a.target:g}: {'met' if v <= a.target else 'NOT met'})")
    result = {
        "jkr_cost_ratio": ratio["jkr"], "adhesive_distance_cost_ratio": ratio["distance"],
        "adhesive_distance_cost_ratios": distance_ratios,
        "adhesive_distance_psps_by_distance": {k: psps[f"distance_{k}"] if k != "1d" else psps["distance"] for k in distance_ratios},
        "all_targets_met": ratio["jkr"] <= a.target and all(v <= a.target for v in distance_ratios.values()),
        "jkr_cost_ratio_cpu": cpu_ratio["jkr"], "adhesive_distance_cost_ratio_cpu": cpu_ratio["distance"],
        "target": a.target, "jkr_target_met": met["jkr"], "adhesive_distance_target_met": met["distance"],
        "plain_psps": psps["plain"], "jkr_psps": psps["jkr"], "adhesive_distance_psps": psps["distance"],
        "neighbour_pairs": {k: best[k]["neighbour_pairs"] for k in CASES},
        "interacting_pairs": {k: best[k]["interacting_ss"] + best[k]["interacting_sw"] for k in CASES},
        "touching_contacts": {k: best[k]["touching_ss"] + best[k]["touching_sw"] for k in CASES},
        "pairs": {k: {x: best[k][x] for x in ("neighbour_pairs", "interacting_ss", "interacting_sw", "touching_ss",
                                              "touching_sw", "neighbour_builds", "skin", "max_gap")} for k in CASES},
        "work_of_adhesion": w, "bond_number": a.bond, "jkr_break_gap_m": jkr_gap,
        "adhesive_distance": a.adhesive_distance, "adhesive_force_fraction": a.fraction,
        "n": n, "steps": a.steps, "warmup": a.warmup, "chunk": a.chunk, "threads": a.threads, "repeat": a.repeat,
        "dt": a.dt, "quick": a.quick, "packing": os.path.relpath(path, ROOT), "cpus": os.cpu_count(),
        "load": {"uptime_start": up, "loadavg_start": la_start, "loadavg_end": la_end, "repetitions": rounds},
        "attempts_psps": {k: best[k]["attempts_psps"] for k in variants},
        "attempts_cpu_psps": {k: best[k]["attempts_cpu_psps"] for k in variants},
        "profile": profile, "total_wall_s": round(time.perf_counter() - t_all, 1),
    }
    say(f"[bench] done in {result['total_wall_s']:.0f} s; loadavg {' '.join(f'{x:.2f}' for x in la_end)}")
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
