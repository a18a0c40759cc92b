"""Shared by the tests of committed study data: load a study folder's script as a module, read its CSV."""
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


