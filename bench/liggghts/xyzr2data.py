#!/usr/bin/env python3
"""Convert the benchmark bed (lines `id x y z radius`, '#' comments) into a
LIGGGHTS read_data file for atom_style granular
(Atoms columns: atom-ID atom-type diameter density x y z).

usage: xyzr2data.py IN.xyzr OUT.data [--density 2600] [--box 0 0.5 0 0.2 0 0.3]
"""
import argparse


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("xyzr")
    ap.add_argument("out")
    ap.add_argument("--density", type=float, default=2600.0)
    ap.add_argument("--box", type=float, nargs=6, default=[0, 0.5, 0, 0.2, 0, 0.3],
                    metavar=("XLO", "XHI", "YLO", "YHI", "ZLO", "ZHI"))
    a = ap.parse_args()

    rows = []
    with open(a.xyzr) as f:
        for line in f:
            s = line.split("#", 1)[0].split()
            if not s:
                continue
            i, x, y, z, r = int(s[0]), *map(float, s[1:5])
            rows.append((i, x, y, z, r))
    ids = [r[0] for r in rows]
    if len(set(ids)) != len(ids):
        raise SystemExit("duplicate atom ids in %s" % a.xyzr)
    xlo, xhi, ylo, yhi, zlo, zhi = a.box
    for i, x, y, z, r in rows:
        if not (xlo <= x <= xhi and ylo <= y < yhi and zlo <= z <= zhi):
            raise SystemExit("atom %d at (%g,%g,%g) outside the box" % (i, x, y, z))

    with open(a.out, "w") as f:
        f.write("LIGGGHTS data file from %s (%d spheres)\n\n" % (a.xyzr, len(rows)))
        f.write("%d atoms\n1 atom types\n\n" % len(rows))
        f.write("%.9g %.9g xlo xhi\n%.9g %.9g ylo yhi\n%.9g %.9g zlo zhi\n\n"
                % (xlo, xhi, ylo, yhi, zlo, zhi))
        f.write("Atoms\n\n")
        for i, x, y, z, r in rows:
            f.write("%d 1 %.9g %.9g %.9g %.9g %.9g\n" % (i, 2.0 * r, a.density, x, y, z))
    print("wrote %s: %d atoms" % (a.out, len(rows)))


if __name__ == "__main__":
    main()
