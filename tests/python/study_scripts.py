"""Shared by the loop's and the studies' tests: load a study folder's script as a module, read its CSV,
and where a catalog entry ranked in a loop.json's screen."""
import csv
import importlib.util


def load_script(path, name):
    """The study script at ``path`` as a module (studies are folders of scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def read_rows(path):
    """A measurements CSV's rows as dicts (comment lines starting with # skipped)."""
    with open(path) as f:
        return [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]




def screen_rank(result, name, condition=None):
    """The best screen rank of catalog entry ``name`` (any form) in a loop result, for ``condition``
    (None: any); None when it was not screened."""
    ranks = [c["screen_rank"] for c in result["candidates"] if c["name"] == name
             and (condition is None or c["condition"] == condition) and c.get("screen_rank")]
    return min(ranks) if ranks else None


COMMON_SUMMARY_KEYS = ("particles", "simulated_s", "particle_steps_per_s", "mass_in_kg", "mass_out_kg",
                       "mass_flow_in_kg_s", "mass_flow_out_kg_s")


def run_study_on_yade(study_path, out, root, timeout=600):
    """`python -m yadeext study <study_path> --engine yade --out <out> --quiet` from the project root: returns
    (the finished process, summary.json) after checking exit 0, every common summary key and the engine."""
    import json
    import os
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=os.path.join(root, "yade-ext", "python"))
    r = subprocess.run([sys.executable, "-m", "yadeext", "study", str(study_path), "--engine", "yade", "--out", str(out),
                        "--quiet"], capture_output=True, text=True, env=env, cwd=root, timeout=timeout)
    assert r.returncode == 0, r.stderr
    with open(os.path.join(str(out), "summary.json")) as f:
        summary = json.load(f)
    for k in COMMON_SUMMARY_KEYS:
        assert k in summary, k
    assert summary["engine"] == "yade" and summary["nominal"]["engine"] == "yade"
    return r, summary
