"""Run `yadeext loop` on the discovery beds and judge each against the bars DESIGN.md fixed before the data.

    .venv/bin/python studies/loop_discovery/run_beds.py [BED ...] [--out studies/loop_discovery/results]
        [--workers 2] [--cache DIR]

Each bed's loop folder (loop.json, report.md, plots; the calibrations' folders without their run
caches) goes to ``<out>/<bed>/``, its verdict to ``<out>/<bed>/bars.json`` and a line a bar to stdout:
``HIT`` or ``MISS``. A miss is reported as it is; no bed is redrawn (DESIGN.md). The bars are here
once: tests/python/test_loop_discovery.py asserts the same functions.
"""
import argparse
import os
import shutil
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "data")
STUDIES = {"cylinder": "study_cylinder.toml", "yade": "study_crosscheck.toml", "two_test": "study_two_test.toml"}
BED_STUDY = {"saturating_c1": "cylinder", "lot_rolling": "cylinder", "confounder": "cylinder", "yade_dmt": "yade",
             "control": "cylinder", "two_test": "two_test"}
MAX_CANDIDATES = 3          # the loop's default, and DESIGN.md's "top 3"
RMSE_FRACTION = 0.5         # "RMSE after <= 50 % of before"
COHESION = ("cohesion_constant", "cohesion_linear", "cohesion_jkr")


def screen_rank(r, names, condition):
    """Best screen rank of any of the catalog entries ``names`` (any form) for ``condition``."""
    ranks = [c["screen_rank"] for c in r["candidates"] if c["name"] in names and c["condition"] == condition
             and c.get("screen_rank")]
    return min(ranks) if ranks else None


def _flagged(r):
    return [f["condition"] for f in r["flagged_conditions"]]


def _rank_bar(r, names, condition):
    k = screen_rank(r, names, condition)
    return ("true entry %s ranks within the top %d of the screen on %s" % ("/".join(names), MAX_CANDIDATES, condition),
            k is not None and k <= MAX_CANDIDATES, "rank %s" % k)


def _rmse_bar(r):
    ok = r.get("added_effect") is not None and r["rmse_after"] <= RMSE_FRACTION * r["rmse_before"]
    return ("an effect accepted with RMSE after <= %g x before" % RMSE_FRACTION, ok,
            "RMSE %.3g -> %.3g" % (r["rmse_before"], r["rmse_after"]))


def _added_on(r, condition, entries=None):
    e = r.get("added_effect")
    ok = e is not None and e["condition"] == condition and (entries is None or e["entry"] in entries)
    return ("the first effect accepted is on %s%s" % (condition, " and is one of %s" % "/".join(entries) if entries else ""),
            ok, "added %s" % ("%s (%s form) on %s" % (e["entry"], e["form"], e["condition"]) if e else "nothing"))


def bars(bed, r):
    """[(bar, hit, what was measured)] for one bed's loop.json (DESIGN.md, section of the bed)."""
    out = []
    if bed == "saturating_c1":
        out.append(("flagged: c1 only (c2 not)", _flagged(r) == ["c1"], "flagged %s" % _flagged(r)))
        out += [_rank_bar(r, ("cohesion_constant",), "c1"), _added_on(r, "c1"), _rmse_bar(r)]
    elif bed == "lot_rolling":
        out.append(("flagged: lot", _flagged(r) == ["lot"], "flagged %s" % _flagged(r)))
        out.append(_rank_bar(r, ("rolling_resistance",), "lot"))
        e = r.get("added_effect")
        ok = e is not None and e["condition"] == "lot" and e["form"] == "levels" and (
            e["entry"] == "rolling_resistance" or any("cannot tell them apart" in m for m in r["messages"]))
        out.append(("a per-lot effect accepted (rolling resistance, or an alike entry named as such)", ok,
                    "added %s" % (e and "%s (%s)" % (e["entry"], e["form"]))))
        out.append(_rmse_bar(r))
    elif bed == "confounder":
        t = {x["condition"]: x for x in r["dependence_tests"]}
        out.append(("w flagged with a lower p than t_amb", t["w"]["flagged"] and t["w"]["p_value"] < t["t_amb"]["p_value"],
                    "p(w) %.3g, p(t_amb) %.3g" % (t["w"]["p_value"], t["t_amb"]["p_value"])))
        if t["t_amb"]["flagged"]:
            out.append(("both flagged: the report says they are associated",
                        any("associated" in m for m in r["messages"]), "; ".join(r["messages"])[:200]))
        out.append(_added_on(r, "w"))
        out.append(("no effect on t_amb", "t_amb" not in [e["condition"] for e in r["effects_added"]],
                    "effects on %s" % [e["condition"] for e in r["effects_added"]]))
        out.append(_rmse_bar(r))
    elif bed == "yade_dmt":
        out.append(("flagged: q", _flagged(r) == ["q"], "flagged %s" % _flagged(r)))
        out += [_rank_bar(r, COHESION, "q"), _added_on(r, "q", COHESION), _rmse_bar(r)]
    elif bed == "control":
        out.append(("nothing flagged", _flagged(r) == [], "flagged %s" % _flagged(r)))
        out.append(("nothing added", r["effects_added"] == [], "added %s" % [e["entry"] for e in r["effects_added"]]))
        out.append(("no misfit message (misfit < 3)", r["misfit_ratio_before"] < 3.0 and not any(
            "does not fit" in m for m in r["messages"]), "misfit %.2f" % r["misfit_ratio_before"]))
    elif bed == "two_test":
        out.append(("flagged: test", _flagged(r) == ["test"], "flagged %s" % _flagged(r)))
        out += [_rank_bar(r, ("cohesion_constant",), "test"), _added_on(r, "test", ("cohesion_constant",)),
                _rmse_bar(r)]
    else:
        raise ValueError("unknown bed %r (known: %s)" % (bed, sorted(BED_STUDY)))
    return out


def run_bed(bed, out_dir, cache_dir, n_workers=2):
    from yadeext import calibration, loop
    study = calibration.load_study(os.path.join(HERE, STUDIES[BED_STUDY[bed]]))
    folder = os.path.join(out_dir, bed)
    t0 = time.time()
    r = loop.run_loop(study, os.path.join(DATA, bed + ".csv"), folder, progress=True, cache_dir=cache_dir,
                      n_workers=n_workers)
    wall = time.time() - t0
    verdict = [{"bar": b, "hit": bool(ok), "measured": m} for b, ok, m in bars(bed, r)]
    from yadeext.util import write_json_atomic
    write_json_atomic(os.path.join(folder, "bars.json"), {"bed": bed, "wall_time_s": wall, "bars": verdict,
                                                          "all_hit": all(v["hit"] for v in verdict)}, indent=2)
    # the study folder keeps the results, not the run caches or surrogates (large, rebuilt from the cache)
    for root, dirs, files in os.walk(folder):
        for d in list(dirs):
            if d == "runs":
                shutil.rmtree(os.path.join(root, d))
                dirs.remove(d)
        for f in files:
            if f.endswith(".pkl"):
                os.remove(os.path.join(root, f))
    return r, verdict, wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("beds", nargs="*", default=sorted(BED_STUDY))
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    ap.add_argument("--cache", default=os.path.join(DATA, "runs"), help="run cache shared by every loop")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    for bed in a.beds:
        if not os.path.exists(os.path.join(DATA, bed + ".csv")):
            print("%s: no data yet (make_data.py data --only %s)" % (bed, bed), flush=True)
            continue
        _, verdict, wall = run_bed(bed, a.out, a.cache, a.workers)
        for v in verdict:
            print("%s %s: %s (%s)" % ("HIT " if v["hit"] else "MISS", bed, v["bar"], v["measured"]), flush=True)
        print("%s: %.0f min" % (bed, wall / 60.0), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
