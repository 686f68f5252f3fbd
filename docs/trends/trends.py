#!/usr/bin/env python3
"""Draught trends over an operating grid from `twin predict ... --seeds N --format json` outputs.

Usage: trends.py RESULT.json ... > table.md
Each file is one (soil, shovel, crop, frequency, speed) point. Prints mean ± SD over the seeds
per point, then the speed effect at each frequency and the frequency effect at each speed
(change of the mean draught in %, with Welch's t), so a reader sees whether draught rises with
speed and falls with frequency and how well the seeds resolve it.
"""
import json
import math
import sys


def stats(xs):
    n = len(xs)
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else float("nan")
    return m, sd, n


def effect(a, b):
    """Change from a to b: percent of a's mean, and Welch's t."""
    d = b[0] - a[0]
    se = math.sqrt(a[1] ** 2 / a[2] + b[1] ** 2 / b[2])
    return 100.0 * d / a[0], d / se if se > 0 else float("nan")


def main(paths):
    groups = {}
    for p in paths:
        with open(p) as f:
            r = json.load(f)
        crop = any(run.get("plants", 0) > 0 for run in r["runs"])
        key = (r["soil"], r["shovel"], "with crop" if crop else "no crop")
        draught = stats([run["draught_n"] for run in r["runs"]])
        power = stats([run["drawbar_kw"] for run in r["runs"]])
        groups.setdefault(key, {})[(r["frequency_hz"], r["speed_kmh"])] = (draught, power)
    for (soil, shovel, crop), pts in sorted(groups.items()):
        print("### %s, %s shovel, %s" % (soil, shovel, crop))
        print()
        print("| f (Hz) | v (km/h) | seeds | draught (N) | drawbar power (kW) |")
        print("|---|---|---|---|---|")
        for (f, v), (d, pw) in sorted(pts.items()):
            print("| %g | %g | %d | %.0f ± %.0f | %.2f ± %.2f |" % (f, v, d[2], d[0], d[1], pw[0], pw[1]))
        print()
        fs = sorted({f for f, _ in pts})
        vs = sorted({v for _, v in pts})
        rows = []
        for f in fs:
            for v0, v1 in zip(vs, vs[1:]):
                if (f, v0) in pts and (f, v1) in pts:
                    pc, t = effect(pts[(f, v0)][0], pts[(f, v1)][0])
                    rows.append("| speed %g → %g km/h at %g Hz | %+.1f %% | %+.2f |" % (v0, v1, f, pc, t))
        for v in vs:
            for f0, f1 in zip(fs, fs[1:]):
                if (f0, v) in pts and (f1, v) in pts:
                    pc, t = effect(pts[(f0, v)][0], pts[(f1, v)][0])
                    rows.append("| frequency %g → %g Hz at %g km/h | %+.1f %% | %+.2f |" % (f0, f1, v, pc, t))
        if rows:
            print("| change | draught | Welch t |")
            print("|---|---|---|")
            print("\n".join(rows))
            print()


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: trends.py RESULT.json ...  (outputs of `twin predict --format json`)")
    main(sys.argv[1:])
