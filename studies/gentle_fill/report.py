"""report.md and angles.png of the gentle-fill study from results/overlaps.json and results/angles.json
(studies/gentle_fill/run.py report)."""
import json
import os


def _fmt_bracket(b):
    lo = "0" if b["lower"] is None else "%g" % b["lower"]
    hi = "> 0.3" if b["upper"] is None else "%g" % b["upper"]
    return "(%s, %s]" % (lo, hi) if b["upper"] is not None else hi


def _ms(d, unit="°"):
    if d["mean"] is None:
        return "—"
    return "%.2f%s" % (d["mean"], unit) if d["se"] is None else "%.2f ± %.2f%s" % (d["mean"], d["se"], unit)


def overlap_table(ov):
    lines = ["| rig | size | fill | seed | fill stage peak | later stages' peak |", "|---|---|---|---|---|---|"]
    cases = {}
    for b in ov["brackets"]:
        cases.setdefault((b["rig"], b["size"], b["fill"], b["seed"]), {})[b["stage"]] = b
    for (rig, size, fill, seed), st in cases.items():
        lines.append("| %s | %s | %s | %d | %s | %s |" % (rig, size, fill, seed,
                     _fmt_bracket(st["fill"]) if "fill" in st else "not run",
                     _fmt_bracket(st["later"]) if "later" in st else "not run"))
    return "\n".join(lines)


def angle_table(an):
    lines = ["| rig | reading | pour (mean ± SE) | layers | paired layers − pour | resolved (|mean| ≥ 2 SE) |",
             "|---|---|---|---|---|---|"]
    for rig, r in an.items():
        for c in ("central_flank", "height_band"):
            d = r[c]["paired_layers_minus_pour"]
            res = "—" if d["se"] is None else ("yes" if abs(d["mean"]) >= 2 * d["se"] else "no")
            lines.append("| %s | %s | %s (n %d) | %s (n %d) | %s (n %d) | %s |" % (
                rig, c, _ms(r[c]["pour"]), r[c]["pour"]["n"], _ms(r[c]["layers"]), r[c]["layers"]["n"],
                _ms(d), d["n"], res))
    lines.append("")
    lines.append("| rig | bulk density pour | layers | fill stage [s] pour | layers | wall time [s] pour | layers |")
    lines.append("|---|---|---|---|---|---|---|")
    for rig, r in an.items():
        lines.append("| %s | %s | %s | %s | %s | %s | %s |" % (
            rig, _ms(r["bulk_density_kg_m3"]["pour"], " kg/m³"), _ms(r["bulk_density_kg_m3"]["layers"], " kg/m³"),
            _ms(r["fill_stage_s"]["pour"], ""), _ms(r["fill_stage_s"]["layers"], ""),
            _ms(r["wall_s"]["pour"], ""), _ms(r["wall_s"]["layers"], "")))
    return "\n".join(lines)


def plot_angles(an, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(an) * 2, figsize=(4 * len(an) * 2, 3.6))
    k = 0
    for rig, r in an.items():
        for c in ("central_flank", "height_band"):
            ax = axes[k]
            k += 1
            per = r[c]["per_seed"]
            for a, b in zip(per["pour"], per["layers"]):
                if a is not None and b is not None:
                    ax.plot([0, 1], [a, b], "-o", color="0.5", ms=4)
            for x, f in enumerate(("pour", "layers")):
                m = r[c][f]
                if m["mean"] is not None and m["se"] is not None:
                    ax.errorbar([x + 0.08], [m["mean"]], yerr=[2 * m["se"]], fmt="s", color="C%d" % x, capsize=4)
            ax.set_xticks([0, 1], ["pour", "layers"])
            ax.set_xlim(-0.3, 1.3)
            ax.set_title("%s, %s" % (rig, c), fontsize=9)
            ax.set_ylabel("angle of repose [deg]")
    fig.suptitle("Reduced rigs, one line per packing seed; squares: mean ± 2 SE", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(results):
    ov = json.load(open(os.path.join(results, "overlaps.json")))
    an = json.load(open(os.path.join(results, "angles.json")))
    here = os.path.dirname(results)
    plot_angles(an, os.path.join(here, "angles.png"))
    text = open(os.path.join(here, "report_head.md")).read() if os.path.exists(os.path.join(here, "report_head.md")) else ""
    text += "\n## Peak transient overlap (fraction of the smaller radius), bracketed on the ladder %s\n\n" % (
        ", ".join("%g" % g for g in ov["ladder"]))
    text += overlap_table(ov)
    text += ("\n\nThe later stages' guard by DESIGN.md's rule (the smallest ladder level >= 1.5 x the largest "
             "upper bracket): **%s**.\n\n" % ov.get("later_guard_by_rule"))
    checks = ov.get("full_size_checks") or []
    if checks:
        text += "Full-size shipped rigs (DESIGN.md, amendment: one run each, pour, seed 1):\n\n"
        text += "| rig | fill guard | later guard | result |\n|---|---|---|---|\n"
        for c in checks:
            text += "| %s | %g | %g | %s |\n" % (c["rig"], c["fill_guard"], c["later_guard"],
                                                  "passed (fill peak <= %g, later <= %g)" % (c["fill_guard"], c["later_guard"])
                                                  if c["passed"] else "stopped: " + (c["error"] or "")[:160])
    text += "\n## The angle, pour vs layers (reduced rigs)\n\n" + angle_table(an)
    text += "\n\n![angles](angles.png)\n"
    with open(os.path.join(here, "report.md"), "w") as f:
        f.write(text)
