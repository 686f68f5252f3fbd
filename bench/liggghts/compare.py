#!/usr/bin/env python3
"""Parse the LIGGGHTS benchmark logs written by run.sh and compare them with
dem_core's `twin bench --format json` output (stdlib only).

usage: compare.py --outdir OUT [--dem-json FILE] [--json-out FILE]

OUT holds log.<case>_<rolling>_np<N>_rep<k> (timing runs), log.long_B_<rolling>_np2 and
force.long_B_<rolling>_np2.txt (12,500-step physics run), maxrss_kb.<tag> (optional).
"""
import argparse
import glob
import json
import math
import os
import re
import statistics
import sys

DT = 3.2e-5
PERIOD = 0.1          # blade oscillation period, s
WINDOW = 50           # steps per averaged force sample
T0, T1 = 0.2, 0.4     # physics comparison interval, s

LOOP_RE = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
SPLIT_RE = re.compile(r"^(Pair|Neigh|Comm|Outpt|Modify|Other)\s+time \(%\) = ([0-9.eE+-]+) \(([0-9.eE+-]+)\)")
TAG_RE = re.compile(r"^log\.([AB])_(\w+?)_np(\d+)_rep(\d+)$")


def parse_log(path):
    """Return dict for the last `run` in a LIGGGHTS log."""
    d = {"split": {}}
    with open(path) as f:
        for line in f:
            m = LOOP_RE.match(line)
            if m:
                d.update(loop_s=float(m.group(1)), procs=int(m.group(2)),
                         steps=int(m.group(3)), atoms=int(m.group(4)), split={})
                continue
            m = SPLIT_RE.match(line)
            if m:
                d["split"][m.group(1)] = float(m.group(3))
                continue
            if line.startswith("Neighbor list builds ="):
                d["rebuilds"] = int(line.split("=")[1])
            elif line.startswith("Ave neighs/atom ="):
                d["neighs_per_atom"] = float(line.split("=")[1])
            elif line.startswith("Memory usage per processor ="):
                d["mem_mb_per_proc"] = float(line.split("=")[1].split()[0])
            elif line.startswith("CASEB_ATOMS_AFTER_DELETE"):
                d["atoms_after_delete"] = int(line.split()[1])
    if "loop_s" not in d:
        raise ValueError("no 'Loop time' line in %s (run failed?)" % path)
    d["pss"] = d["atoms"] * d["steps"] / d["loop_s"]
    return d


def read_proc(outdir, tag):
    """Peak RSS (bytes, largest single process) and the share of the machine's CPU time
    used by *other* processes during the run, from run.sh's time.<tag> / stat.<tag>."""
    res = {"maxrss_bytes": None, "foreign_cpu": None}
    try:
        with open(os.path.join(outdir, "time." + tag)) as f:
            t = f.read().split("\n")
        vals = [l.split() for l in t if re.match(r"^\d+ [0-9.]+ [0-9.]+ [0-9.]+$", l.strip())]
        if vals:
            rss_kb, wall, usr, sys_ = int(vals[-1][0]), *map(float, vals[-1][1:])
            res["maxrss_bytes"] = rss_kb * 1024
            with open(os.path.join(outdir, "stat." + tag)) as f:
                lines = f.read().split("\n")
            ncpu = int(lines[0])
            a, b = ([int(x) for x in l.split()[1:]] for l in lines[1:3])
            busy = lambda v: v[0] + v[1] + v[2] + v[5] + v[6] + v[7]
            hz = os.sysconf("SC_CLK_TCK")
            other = (busy(b) - busy(a)) / hz - (usr + sys_)
            res["foreign_cpu"] = max(0.0, other / (ncpu * wall)) if wall > 0 else None
    except (OSError, ValueError, IndexError):
        pass
    return res


def collect_timing(outdir):
    """{(case, rolling, ranks): summary} using the median over repeats."""
    runs = {}
    for p in sorted(glob.glob(os.path.join(outdir, "log.*_np*_rep*"))):
        m = TAG_RE.match(os.path.basename(p))
        if not m:
            continue
        case, rolling, np_, _rep = m.group(1), m.group(2), int(m.group(3)), m.group(4)
        d = parse_log(p)
        d.update(read_proc(outdir, os.path.basename(p)[4:]))
        runs.setdefault((case, rolling, np_), []).append(d)
    out = {}
    for k, ds in runs.items():
        pss = [d["pss"] for d in ds]
        med = statistics.median(pss)
        rep = min(ds, key=lambda d: abs(d["pss"] - med))
        fc = [d["foreign_cpu"] for d in ds if d.get("foreign_cpu") is not None]
        out[k] = dict(rep, pss=med, pss_all=pss, pss_best=max(pss),
                      foreign_cpu_max=max(fc) if fc else None)
    return out


def read_force(path):
    """[(t_mid, fx, fy, fz)] from a fix ave/time file (step = end of a 50-step window)."""
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            s = line.split()
            step = int(s[0])
            t_mid = (step - (WINDOW - 1) / 2.0) * DT
            rows.append((t_mid, float(s[1]), float(s[2]), float(s[3])))
    return rows


def force_stats(rows):
    sel = [r for r in rows if T0 <= r[0] < T1]
    st = {"n_windows": len(sel), "t_end": rows[-1][0] if rows else 0.0}
    if not sel:
        return st
    st["mean_fx"] = statistics.fmean(r[1] for r in sel)
    st["mean_fy"] = statistics.fmean(r[2] for r in sel)
    st["mean_fz"] = statistics.fmean(r[3] for r in sel)
    st["min_fx"] = min(r[1] for r in sel)
    st["max_fx"] = max(r[1] for r in sel)
    st["sd_fx"] = statistics.pstdev(r[1] for r in sel)
    # successive 0.1 s windows (by window mid time)
    nwin = int(round(max(r[0] for r in rows) / 0.1 + 0.5))
    st["fx_per_0p1s"] = []
    for k in range(nwin):
        w = [r[1] for r in rows if 0.1 * k <= r[0] < 0.1 * (k + 1)]
        st["fx_per_0p1s"].append(statistics.fmean(w) if w else None)
    # by oscillation phase over [T0, T1): x = x0 + 0.5 t + A sin(2 pi t / P),
    # velocity maximal (fastest forward) at phase 0
    bins = [[] for _ in range(10)]
    for t, fx, _fy, _fz in sel:
        ph = (t / PERIOD) % 1.0
        bins[min(int(ph * 10), 9)].append(fx)
    st["fx_by_phase"] = [statistics.fmean(b) if b else None for b in bins]
    st["phase_bin_counts"] = [len(b) for b in bins]
    return st


def read_dem(path):
    recs = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line.startswith("{"):
                continue
            try:
                recs.append(json.loads(line))
            except json.JSONDecodeError:
                print("warning: skipping non-JSON line in %s: %.80s" % (path, line), file=sys.stderr)
    return recs


def fmt(x, f="%.3g"):
    return "n/a" if x is None else f % x


def fmtl(xs, f="%.1f"):
    return " ".join(fmt(x, f) for x in xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--outdir", required=True)
    ap.add_argument("--dem-json", help="file with one `twin bench --format json` object per line")
    ap.add_argument("--json-out", help="write the LIGGGHTS summary here (default OUTDIR/liggghts.json)")
    a = ap.parse_args()

    timing = collect_timing(a.outdir)
    if not timing:
        raise SystemExit("no LIGGGHTS timing logs in %s" % a.outdir)

    print("\nLIGGGHTS 3.8.0 timing (stepping loop only, median of repeats)")
    print("%-4s %-6s %5s %7s %6s %9s %11s %8s %7s  %s" % (
        "case", "roll", "ranks", "atoms", "steps", "loop_s", "p-steps/s", "rebuilds",
        "nb/atom", "split % pair/neigh/comm/other"))
    for k in sorted(timing):
        d = timing[k]
        s = d["split"]
        print("%-4s %-6s %5d %7d %6d %9.2f %11.3e %8s %7.2f  %s" % (
            k[0], k[1], k[2], d["atoms"], d["steps"], d["loop_s"], d["pss"],
            d.get("rebuilds", "?"), d.get("neighs_per_atom", float("nan")),
            "/".join("%.1f" % s.get(x, float("nan")) for x in ("Pair", "Neigh", "Comm", "Other"))))
        if len(d["pss_all"]) > 1 or d.get("foreign_cpu_max"):
            print("%16s repeats: %s   best %.3e   max CPU share used by others %s" % (
                "", " ".join("%.3e" % p for p in d["pss_all"]), d["pss_best"],
                fmt(d.get("foreign_cpu_max") and 100 * d["foreign_cpu_max"], "%.0f%%")))
    busy = [k for k, d in timing.items() if (d.get("foreign_cpu_max") or 0) > 0.10]
    if busy:
        print("WARNING: other processes used > 10%% of the CPUs during %d of the %d timing "
              "groups: those LIGGGHTS figures are low (rerun on an idle machine)."
              % (len(busy), len(timing)))
    for k in sorted(timing):
        if k[0] == "B" and "atoms_after_delete" in timing[k]:
            print("case B particles after deleting those within 6 mm of the blade: %d (deleted %d)"
                  % (timing[k]["atoms_after_delete"], 20000 - timing[k]["atoms_after_delete"]))
            break

    forces = {}
    for p in sorted(glob.glob(os.path.join(a.outdir, "force.long_B_*_np*.txt"))):
        rolling = os.path.basename(p).split("_")[2]
        rows = read_force(p)
        forces[rolling] = force_stats(rows)
        st = forces[rolling]
        print("\nLIGGGHTS case B blade force, %s, %s (%d 50-step windows in %.1f-%.1f s)"
              % (rolling, os.path.basename(p), st["n_windows"], T0, T1))
        if "mean_fx" in st:
            print("  mean Fx = %.2f N, mean Fy = %.2f N, mean Fz = %.2f N over t = %.1f-%.1f s"
                  % (st["mean_fx"], st["mean_fy"], st["mean_fz"], T0, T1))
            print("  50-step windows: Fx %.1f .. %.1f N, sd %.1f N"
                  % (st["min_fx"], st["max_fx"], st["sd_fx"]))
            print("  mean Fx per 0.1 s window, N: %s" % fmtl(st["fx_per_0p1s"]))
            print("  Fx by oscillation phase (10 bins, phase 0 = fastest forward), N: %s"
                  % fmtl(st["fx_by_phase"], "%.0f"))
        else:
            print("  run too short for the %.1f-%.1f s interval" % (T0, T1))

    summary = {
        "timing": [dict(case=k[0], rolling=k[1], ranks=k[2], particles=v["atoms"],
                        steps=v["steps"], loop_s=v["loop_s"], particle_steps_per_s=v["pss"],
                        particle_steps_per_s_all=v["pss_all"],
                        particle_steps_per_s_best=v["pss_best"],
                        foreign_cpu_share_max=v.get("foreign_cpu_max"),
                        rebuilds=v.get("rebuilds"),
                        neighs_per_atom=v.get("neighs_per_atom"), split_pct=v["split"],
                        maxrss_bytes_per_rank=v.get("maxrss_bytes"),
                        mem_mb_per_proc=v.get("mem_mb_per_proc"))
                   for k, v in sorted(timing.items())],
        "blade_force": forces,
    }
    with open(a.json_out or os.path.join(a.outdir, "liggghts.json"), "w") as f:
        json.dump(summary, f, indent=1)

    if not a.dem_json:
        return
    dem = read_dem(a.dem_json)
    if not dem:
        raise SystemExit("no JSON records in %s" % a.dem_json)

    print("\ndem_core vs LIGGGHTS, particle-steps/s (threads == MPI ranks)")
    print("%-4s %-6s %7s %11s %11s %8s %8s %12s %12s" % (
        "case", "roll", "threads", "dem_core", "LIGGGHTS", "ratio", "dem_N", "dem_rss_B/p",
        "lig_rss_B/p"))
    seen = set()
    for r in dem:
        if "particle_steps_per_s" not in r:
            continue
        k = (str(r.get("case")), str(r.get("rolling")), int(r.get("threads", 0)))
        seen.add(k)
        lig = timing.get(k)
        lp = lig["pss"] if lig else None
        ratio = r["particle_steps_per_s"] / lp if lp else None
        lrss = None
        if lig and lig.get("maxrss_bytes") and k[2] == 1:
            lrss = lig["maxrss_bytes"] / lig["atoms"]
        print("%-4s %-6s %7d %11.3e %11s %8s %8s %12s %12s" % (
            k[0], k[1], k[2], r["particle_steps_per_s"], fmt(lp, "%.3e"), fmt(ratio, "%.2f"),
            r.get("particles", "?"), fmt(r.get("peak_rss_bytes_per_particle"), "%.0f"),
            fmt(lrss, "%.0f")))
        if lig and r.get("particles") not in (None, lig["atoms"]):
            print("     note: particle counts differ (dem_core %s, LIGGGHTS %d)"
                  % (r.get("particles"), lig["atoms"]))
    for k in sorted(set(timing) - seen):
        print("%-4s %-6s %7d %11s %11.3e %8s   (no dem_core record)"
              % (k[0], k[1], k[2], "n/a", timing[k]["pss"], "n/a"))
    print("(lig_rss: peak RSS of the 1-rank LIGGGHTS process incl. MPI runtime / particles)")

    frec = [r for r in dem if r.get("case") == "B" and
            (r.get("mean_fx_n") is not None or r.get("mean_fz_n") is not None)]
    if frec:
        print("\nCase B blade force, mean over t = %.1f-%.1f s (N)" % (T0, T1))
        print("%-6s %7s %10s %10s %7s %10s %10s %7s" % (
            "roll", "threads", "dem Fx", "LIG Fx", "ratio", "dem Fz", "LIG Fz", "ratio"))
        for r in frec:
            st = forces.get(str(r.get("rolling")), {})
            lfx, lfz = st.get("mean_fx"), st.get("mean_fz")
            dfx, dfz = r.get("mean_fx_n"), r.get("mean_fz_n")
            rx = dfx / lfx if (dfx is not None and lfx) else None
            rz = dfz / lfz if (dfz is not None and lfz) else None
            print("%-6s %7s %10s %10s %7s %10s %10s %7s" % (
                r.get("rolling"), r.get("threads"), fmt(dfx, "%.2f"), fmt(lfx, "%.2f"),
                fmt(rx, "%.2f"), fmt(dfz, "%.2f"), fmt(lfz, "%.2f"), fmt(rz, "%.2f")))
        print("(LIGGGHTS from one 12,500-step run at 2 ranks; chaotic: compare over seeds)")


if __name__ == "__main__":
    main()
