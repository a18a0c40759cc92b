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
