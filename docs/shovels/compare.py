#!/usr/bin/env python3
"""Fork vs S-shaped shovel table from `twin predict ... --seeds N --format json` outputs.

Usage: compare.py RESULT.json ... > table.md
Each file is one (soil, shovel, frequency, speed) point; the per-seed runs in "runs" give the
mean ± SD over seeds and Welch's t of S minus fork for each soil and operating point.
"""
import json
import math
import sys

QUANTITIES = [
    ("draught_n", "draught (N)", "%.0f"),
    ("translocation_kg_s", "translocation (kg/s)", "%.1f"),
    ("bulk_density_behind", "bulk density behind (kg/m³)", "%.0f"),
]


def stats(xs):
    n = len(xs)
    m = sum(xs) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1)) if n > 1 else float("nan")
    return m, sd, n


def main(paths):
    points = {}
    for p in paths:
        with open(p) as f:
            r = json.load(f)
        key = (r["soil"], r["frequency_hz"], r["speed_kmh"])
        points.setdefault(key, {})[r["shovel"]] = r
    print("| soil, operating point | shovel | seeds | " + " | ".join(q[1] for q in QUANTITIES) + " |")
    print("|---|---|---|" + "---|" * len(QUANTITIES))
    for (soil, f, v), by in sorted(points.items()):
        for shovel, r in sorted(by.items()):
            cells = []
            for key, _, fmt in QUANTITIES:
                m, sd, n = stats([run[key] for run in r["runs"]])
                cells.append((fmt + " ± " + fmt) % (m, sd))
            print("| %s, %g Hz, %g km/h | %s | %d | %s |"
                  % (soil, f, v, shovel, len(r["runs"]), " | ".join(cells)))
    print()
    print("S-shaped minus fork, Welch's t:")
    print()
    print("| soil, operating point | " + " | ".join(q[1] for q in QUANTITIES) + " |")
    print("|---|" + "---|" * len(QUANTITIES))
    for (soil, f, v), by in sorted(points.items()):
        if not {"fork", "s-shaped"} <= by.keys():
            continue
        cells = []
        for key, _, fmt in QUANTITIES:
            a = stats([run[key] for run in by["fork"]["runs"]])
            b = stats([run[key] for run in by["s-shaped"]["runs"]])
            d = b[0] - a[0]
            se = math.sqrt(a[1] ** 2 / a[2] + b[1] ** 2 / b[2])
            cells.append(("%+" + fmt[1:] + " (t = %+.2f)") % (d, d / se if se > 0 else float("nan")))
        print("| %s, %g Hz, %g km/h | %s |" % (soil, f, v, " | ".join(cells)))


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: compare.py RESULT.json ...  (outputs of `twin predict --format json`)")
    main(sys.argv[1:])
