"""Print the split of split_torque.py's JSON files (one or more seeds): per shaft and engine the window mean,
its parts by facet class (normal / tangential), the angle profile, inside-solid and overlap parts, and the
distribution of the readings (median, 10 % trimmed mean, the top and bottom 1 % readings' share of the mean)."""
import json, sys
import numpy as np

for path in sys.argv[1:]:
    d = json.load(open(path))
    print("== %s (seed %d, per-triangle %s)" % (path, d["seed"], d["per_triangle"]))
    for k in range(3):
        for eng in ("native", "yade"):
            if eng not in d:
                continue
            s = d[eng]["shafts"][k]
            tot = np.array(s["total"])
            c = np.array(s["by_class_theta_nt"])           # class x theta x nt
            n = len(tot)
            srt = np.sort(tot)
            m1 = max(1, n // 100)
            trim = srt[n // 10: n - n // 10].mean()
            print(" shaft %d %-6s mean %.3f (window %.3f) median %.3f trim10 %.3f top1%% %+.3f bot1%% %+.3f sd %.2f | "
                  "hub n/t %+.3f/%+.3f rim %+.3f/%+.3f face %+.3f/%+.3f | contacts/reading %s |Fn| %s | inside %s (%.3f/reading) | by overlap %s"
                  % (k, eng, tot.mean(), d[eng]["window"]["torque_mean_N_m"][k], np.median(tot), trim,
                     srt[-m1:].sum() / n, srt[:m1].sum() / n, tot.std(),
                     *c[0].sum(axis=0), *c[1].sum(axis=0), *c[2].sum(axis=0),
                     ["%.2f" % v for v in s["contacts_per_reading"]], ["%.1f" % v for v in s["normal_force_per_reading"]],
                     ["%.3f" % v for v in s["inside_nt"]], s["inside_contacts_per_reading"],
                     ["%.3f" % v for v in s["by_overlap"]]))
            print("    theta profile (30 deg bins from -180, all classes, n+t):", " ".join("%+.3f" % v for v in c.sum(axis=(0, 2))))
