"""Helpers every equipment kind shares (moved here from transfer_chute.py when the roller screen needed
them): an axis-aligned rectangle wall, the headless matplotlib figure handling and the reports' common
parts (a value's format, the inputs table, a YADE run's head and table)."""
import os

import numpy as np

__all__ = ["axis_rectangle", "pyplot", "save_figure", "fmt_value", "report_inputs", "yade_report_head"]


def axis_rectangle(lo, hi, axis):
    """An axis-aligned rectangle (two triangles) in the plane axis = lo[axis] (= hi[axis])."""
    a, b = [k for k in range(3) if k != axis]
    c = np.array(lo, float)
    corners = []
    for ua, ub in ((0, 0), (1, 0), (1, 1), (0, 1)):
        p = c.copy()
        p[a] = lo[a] if ua == 0 else hi[a]
        p[b] = lo[b] if ub == 0 else hi[b]
        corners.append(p)
    return np.array(corners), np.array([[0, 1, 2], [0, 2, 3]])


def pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def save_figure(fig, path):
    from yadeext.util import atomic_path
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=110)
    fig.clf()


def fmt_value(v):
    """A report cell: n/a for None, 4 significant digits for a float, else str."""
    return "n/a" if v is None else ("%.4g" % v if isinstance(v, float) else str(v))


def report_inputs(study, summary, kind_title, geometry_file, plant):
    """A native study report's head: title, description, how it was made, and the geometry table."""
    g = study["geometry"]
    lines = ["# %s — %s" % (study["name"], kind_title), ""]
    if study["description"]:
        lines += [study["description"], ""]
    lines += ["Made by `yadeext study %s`%s (engine: %s). Every number of the geometry is an assumption "
              "(%s: default, range, reason); %s's drawings are not public."
              % (os.path.relpath(study["path"]), " --quick" if study["quick"] else "", summary["engine"], geometry_file,
                 plant), "",
              "## Inputs", "", "| geometry parameter | value | overridden by the study |", "|---|---|---|"]
    for k, v in g.items():
        lines.append("| %s | %g | %s |" % (k, v, "yes" if k in study["geometry_overrides"] else ""))
    return lines


def yade_report_head(study, nominal, kind_title, geometry_file, what, keys):
    """A YADE run's report head: title, how it was made, what YADE's variant does (what), and the table of
    the nominal point's keys."""
    n = nominal
    lines = ["# %s — %s on YADE" % (study["name"], kind_title), "",
             "Made by `yadeext study %s --engine yade`%s: a real YADE %s scene (%d thread(s)). Every geometry "
             "number is an assumption (%s)." % (
                 os.path.relpath(study["path"]), " --quick" if study["quick"] else "", n.get("yade_version", "?"),
                 n.get("threads", 1), geometry_file), "", what, "", "| quantity | value |", "|---|---|"]
    lines += ["| %s | %s |" % (k, fmt_value(n.get(k))) for k in keys]
    return lines
