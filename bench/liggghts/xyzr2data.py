#!/usr/bin/env python3
"""Convert the benchmark bed (lines `id x y z radius`, '#' comments) into a
LIGGGHTS read_data file for atom_style granular
(Atoms columns: atom-ID atom-type diameter density x y z).

usage: xyzr2data.py IN.xyzr OUT.data [--density 2600] [--box 0 0.5 0 0.2 0 0.3]
                    [--perturb-seed K]

--perturb-seed K (K > 0) moves every particle by the seeded displacement of at most 10 um
per axis that `twin bench --physics-seeds` applies to its realisation K (twin_node/src/
bench.rs, `perturb`: SplitMix64 of (K * 0x100000001) ^ (3 i + axis), i = index in file
order), before case B's deletion, so that LIGGGHTS realisation K starts from the same
positions as dem_core's. Positions are then written with 17 significant digits (exact round
trip); y is wrapped into the periodic [YLO, YHI) if the displacement took it out.
"""
import argparse

M64 = (1 << 64) - 1


def splitmix64(z):
    """The SplitMix64 finaliser of bench.rs (`mix`), with 64-bit wrap-around."""
    z = (z + 0x9E3779B97F4A7C15) & M64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return z ^ (z >> 31)


def perturb(rows, seed):
    """rows: [(id, x, y, z, r)] in file order; returns the perturbed copy (seed 0: unchanged)."""
    if seed == 0:
        return list(rows)
    base = (seed * 0x100000001) & M64
    out = []
    for i, (pid, *pos, r) in enumerate(rows):
        for a in range(3):
            z = splitmix64(base ^ ((3 * i + a) & M64))
            u = float(z >> 11) / float(1 << 53) * 2.0 - 1.0
            pos[a] = pos[a] + 1e-5 * u
        out.append((pid, pos[0], pos[1], pos[2], r))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("xyzr")
    ap.add_argument("out")
    ap.add_argument("--density", type=float, default=2600.0)
    ap.add_argument("--box", type=float, nargs=6, default=[0, 0.5, 0, 0.2, 0, 0.3],
                    metavar=("XLO", "XHI", "YLO", "YHI", "ZLO", "ZHI"))
    ap.add_argument("--perturb-seed", type=int, default=0, metavar="K",
                    help="realisation K of `twin bench --physics-seeds` (0: the bed as settled)")
    a = ap.parse_args()
    if a.perturb_seed < 0:
        raise SystemExit("--perturb-seed must be >= 0")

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
    wrapped = 0
    if a.perturb_seed:
        rows = perturb(rows, a.perturb_seed)
        ly = yhi - ylo
        for k, (i, x, y, z, r) in enumerate(rows):
            if not ylo <= y < yhi:
                rows[k] = (i, x, y - ly * ((y - ylo) // ly), z, r)
                wrapped += 1
    for i, x, y, z, r in rows:
        if not (xlo <= x <= xhi and ylo <= y < yhi and zlo <= z <= zhi):
            raise SystemExit("atom %d at (%g,%g,%g) outside the box" % (i, x, y, z))

    # seed 0: the historical format (%.9g; the bed file has at most 6 significant digits)
    pfmt = "%.17g" if a.perturb_seed else "%.9g"
    line = "%d 1 %.9g %.9g " + " ".join([pfmt] * 3) + "\n"
    with open(a.out, "w") as f:
        tag = " perturbed with seed %d" % a.perturb_seed if a.perturb_seed else ""
        f.write("LIGGGHTS data file from %s%s (%d spheres)\n\n" % (a.xyzr, tag, len(rows)))
        f.write("%d atoms\n1 atom types\n\n" % len(rows))
        f.write("%.9g %.9g xlo xhi\n%.9g %.9g ylo yhi\n%.9g %.9g zlo zhi\n\n"
                % (xlo, xhi, ylo, yhi, zlo, zhi))
        f.write("Atoms\n\n")
        for i, x, y, z, r in rows:
            f.write(line % (i, 2.0 * r, a.density, x, y, z))
    print("wrote %s: %d atoms%s" % (a.out, len(rows), (", perturb seed %d (%d y wrapped)"
                                                       % (a.perturb_seed, wrapped))
                                    if a.perturb_seed else ""))


if __name__ == "__main__":
    main()
