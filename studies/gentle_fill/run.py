"""Gentle fill and the overlap guard (issue 17, item 2): the protocol is DESIGN.md, fixed before the runs.

    nice .venv/bin/python studies/gentle_fill/run.py overlaps [--full]   # peak overlap per stage, bracketed
    nice .venv/bin/python studies/gentle_fill/run.py angles              # the angle, pour vs layers
    nice .venv/bin/python studies/gentle_fill/run.py report              # report.md + angles.png from results/

Each case's runs are appended to results/<what>.jsonl as they finish (one JSON line a run, written and
flushed at once), so a killed study resumes: a line already there is not run again. Native engine,
1 thread a run.
"""
import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "yade-ext", "python"))
RESULTS = os.path.join(HERE, "results")
REPOSE = os.path.join(ROOT, "studies", "repose")

#: the guard levels a peak is bracketed on (fraction of the smaller radius)
LADDER = (0.01, 0.015, 0.02, 0.03, 0.05, 0.075, 0.10, 0.15, 0.20, 0.30)
FILLS = ("pour", "layers")
CONVENTIONS = ("central_flank", "height_band")
#: the main job's reduced rigs (studies/calibration/hematite_friable/study.toml's overrides)
REDUCED = {
    "cylinder_lift": ("cylinder_lift_hematite_friable.toml",
                      {"rig": {"inner_diameter_dmax": 6.0}, "run": {"max_fill_s": 3.0, "max_settle_s": 3.0}}),
    "drained": ("drained_hematite_friable.toml",
                {"materials": {"dynamic_column_as": "rolling_resistance"},
                 "interaction": {"particle_wall": {"rolling_friction": 0.46}},
                 "rig": {"length_dmax": 16.0, "width_dmax": 3.0}, "run": {"max_fill_s": 3.0, "max_settle_s": 3.0},
                 "measure": {"bin_width_dmean": 0.5, "strips": 2}}),
}
FULL = {"cylinder_lift": "cylinder_lift_hematite_friable.toml", "box": "box_hematite_friable.toml",
        "drained": "drained_hematite_friable.toml"}


def _test(rig, size, fill, seed, fill_guard, later_guard):
    from yadeext.calibration.study import _merge_overrides
    from yadeext.lab import repose
    from yadeext.util import read_toml
    if size == "reduced":
        name, ov = REDUCED[rig]
    else:
        name, ov = FULL[rig], {}
    path = os.path.join(REPOSE, name)
    run = {"threads": 1, "fill": fill, "fill_max_overlap_fraction": fill_guard, "max_overlap_fraction": later_guard}
    ov = _merge_overrides(ov, {"run": run, "particles": {"seed": seed}})
    return repose.check_test(_merge_overrides(read_toml(path, "test file", ValueError), ov), path)


def _one(rig, size, fill, seed, fill_guard, later_guard):
    """One run: its angles, or the guard's stop (stage and overlap from the engine's message)."""
    from yadeext.lab import repose
    t0 = time.perf_counter()
    row = {"rig": rig, "size": size, "fill": fill, "seed": seed, "fill_guard": fill_guard,
           "later_guard": later_guard}
    from yadeext.core.errors import PhysicsError
    try:
        r = repose.run_test(_test(rig, size, fill, seed, fill_guard, later_guard), progress=False)
    except PhysicsError as e:  # the guard's stop names the overlap, the step and the time
        msg = str(e)
        if "max_overlap_fraction" not in msg:
            raise  # any other stop is not a bracket's answer
        row.update(passed=False, error=msg[:400], wall_s=time.perf_counter() - t0)
        return row
    row.update(passed=True, wall_s=time.perf_counter() - t0, status=r["status"],
               particle_count=r["particle_count"], bulk_density_kg_m3=r["bulk_density_kg_m3"],
               stages=[{k: s[k] for k in ("name", "t_start_s", "t_end_s", "converged")} for s in r["stages"]],
               angles={c: r["angles"][c]["mean_deg"] for c in CONVENTIONS})
    return row


def _load(path):
    rows = []
    if os.path.exists(path):
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    return rows


def _append(path, row):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _cached_run(path, rows, rig, size, fill, seed, fill_guard, later_guard):
    for r in rows:
        if (r["rig"], r["size"], r["fill"], r["seed"], r["fill_guard"], r["later_guard"]) == \
                (rig, size, fill, seed, fill_guard, later_guard):
            return r
    r = _one(rig, size, fill, seed, fill_guard, later_guard)
    rows.append(r)
    _append(path, r)
    print("  %-13s %-7s %-6s seed %d fill guard %-5g later %-5g: %s (%.0f s)"
          % (rig, size, fill, seed, fill_guard, later_guard, "pass" if r["passed"] else "stop", r["wall_s"]),
          flush=True)
    return r


def bracket(path, rows, rig, size, fill, seed, stage):
    """(lower, upper]: the peak overlap of `stage` ("fill" or "later") on the ladder, by bisection.
    upper None: even 0.3 stops it; lower None: it passes the lowest level."""
    lo, hi = -1, len(LADDER) - 1   # indices: LADDER[hi] passes (checked), LADDER[lo] stops
    def run(i):
        g = LADDER[i]
        return _cached_run(path, rows, rig, size, fill, seed, g if stage == "fill" else 0.3,
                           0.3 if stage == "fill" else g)["passed"]
    if not run(hi):
        return {"lower": LADDER[hi], "upper": None}
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if run(mid):
            hi = mid
        else:
            lo = mid
    return {"lower": LADDER[lo] if lo >= 0 else None, "upper": LADDER[hi]}


def overlaps(full):
    path = os.path.join(RESULTS, "overlap_runs.jsonl")
    rows = _load(path)
    out = []
    cases = [(rig, "reduced", fill, seed, stage) for rig in REDUCED for fill in FILLS for seed in (1, 2, 3)
             for stage in ("fill", "later")]
    for k, (rig, size, fill, seed, stage) in enumerate(cases):
        print("[overlaps] case %d/%d: %s %s %s seed %d, %s stage" % (k + 1, len(cases), rig, size, fill, seed, stage),
              flush=True)
        b = bracket(path, rows, rig, size, fill, seed, stage)
        out.append({"rig": rig, "size": size, "fill": fill, "seed": seed, "stage": stage, **b})
    later = later_guard_rule(out)
    checks = []
    if full:
        # DESIGN.md, amendment: one run per full-size rig at the fill bar and the rule's later guard
        for rig in FULL:
            g = 0.3 if later is None else later
            print("[overlaps] full-size %s: fill guard 0.05, later stages %g" % (rig, g), flush=True)
            r = _cached_run(path, rows, rig, "full", "pour", 1, 0.05, g)
            checks.append({"rig": rig, "size": "full", "fill": "pour", "seed": 1, "fill_guard": 0.05,
                           "later_guard": g, "passed": r["passed"], "error": r.get("error")})
    _write_json(os.path.join(RESULTS, "overlaps.json"), {"ladder": LADDER, "brackets": out,
                                                         "later_guard_by_rule": later, "full_size_checks": checks})


def later_guard_rule(brackets):
    """DESIGN.md: the smallest ladder level >= 1.5 x the largest later-stage upper bracket, never above
    0.3; None if a later stage passed no level."""
    ups = [b["upper"] for b in brackets if b["stage"] == "later"]
    if not ups or any(u is None for u in ups):
        return None
    need = 1.5 * max(ups)
    return next((g for g in LADDER if g >= need - 1e-12), None)


def angles():
    path = os.path.join(RESULTS, "angle_runs.jsonl")
    # the overlap study's runs at guards 0.3 / 0.3 are these runs (same bits): taken, not re-run
    rows = _load(path) + _load(os.path.join(RESULTS, "overlap_runs.jsonl"))
    cases = [(rig, fill, seed) for seed in range(1, 7) for rig in REDUCED for fill in FILLS]
    for k, (rig, fill, seed) in enumerate(cases):
        print("[angles] run %d/%d" % (k + 1, len(cases)), flush=True)
        # today's guards (0.3 everywhere): the angle runs must not stop on a guard
        _cached_run(path, rows, rig, "reduced", fill, seed, 0.3, 0.3)


def _mean_se(xs):
    xs = [x for x in xs if x is not None]
    n = len(xs)
    if n == 0:
        return {"mean": None, "se": None, "sd": None, "n": 0}
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else None
    return {"mean": m, "sd": sd, "se": sd / math.sqrt(n) if sd is not None else None, "n": n}


def summarise_angles(rows):
    out = {}
    for rig in REDUCED:
        by = {f: {r["seed"]: r for r in rows if r["rig"] == rig and r["fill"] == f and r.get("passed")} for f in FILLS}
        seeds = sorted(set(by["pour"]) & set(by["layers"]))
        rig_out = {"seeds": seeds}
        for c in CONVENTIONS:
            per = {f: [by[f][s]["angles"][c] for s in seeds] for f in FILLS}
            diffs = [b - a for a, b in zip(per["pour"], per["layers"]) if a is not None and b is not None]
            rig_out[c] = {"pour": _mean_se(per["pour"]), "layers": _mean_se(per["layers"]),
                          "paired_layers_minus_pour": _mean_se(diffs), "per_seed": per}
        rig_out["bulk_density_kg_m3"] = {f: _mean_se([by[f][s]["bulk_density_kg_m3"] for s in seeds]) for f in FILLS}
        rig_out["fill_stage_s"] = {f: _mean_se([by[f][s]["stages"][0]["t_end_s"] for s in seeds]) for f in FILLS}
        rig_out["wall_s"] = {f: _mean_se([by[f][s]["wall_s"] for s in seeds]) for f in FILLS}
        out[rig] = rig_out
    return out


def _write_json(path, obj):
    from yadeext.util import write_json_atomic
    os.makedirs(os.path.dirname(path), exist_ok=True)
    write_json_atomic(path, obj)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("overlaps", "angles", "report"))
    ap.add_argument("--full", action="store_true", help="overlaps: also the full-size shipped rigs (pour, seed 1)")
    a = ap.parse_args(argv)
    if a.what == "overlaps":
        overlaps(a.full)
    elif a.what == "angles":
        angles()
        rows = [r for name in ("angle_runs.jsonl", "overlap_runs.jsonl") for r in _load(os.path.join(RESULTS, name))
                if r["size"] == "reduced" and r["fill_guard"] == 0.3 and r["later_guard"] == 0.3]
        _write_json(os.path.join(RESULTS, "angles.json"), summarise_angles(rows))
    else:
        from report import write_report  # studies/gentle_fill/report.py
        write_report(RESULTS)


if __name__ == "__main__":
    main()
