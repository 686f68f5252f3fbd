#!/usr/bin/env python3
"""Parse the LIGGGHTS benchmark logs written by run.sh and compare them with
dem_core's `twin bench --format json` output (stdlib only).

usage: compare.py --outdir OUT [--dem-json FILE] [--json-out FILE] [--physics-only]

OUT holds log.<case>_<rolling>_np<N>_rep<k> (timing runs), log.long_B_<rolling>_np<N> and
force.long_B_<rolling>_np<N>.txt (12,500-step physics run), maxrss_kb.<tag> (optional).
With run.sh's PHYSICS_SEEDS > 1 the physics runs are log/force.long_B_<rolling>_np<N>_seed<k>
(realisation k of the bed, as `twin bench --physics-seeds`); they are then compared seed by
seed with dem_core's fx_seeds_n / fz_seeds_n, and as means over the seeds +- standard error.
--physics-only: ignore the timing logs (run.sh --physics-only) and print only the forces.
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
CLEAN = 0.10          # a timing run is "clean" if others used < 10 % of all CPU time meanwhile

LOOP_RE = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
SPLIT_RE = re.compile(r"^(Pair|Neigh|Comm|Outpt|Modify|Other)\s+time \(%\) = ([0-9.eE+-]+) \(([0-9.eE+-]+)\)")
TAG_RE = re.compile(r"^log\.([AB])_(\w+?)_np(\d+)_rep(\d+)$")
FORCE_RE = re.compile(r"^force\.long_B_(\w+?)_np(\d+)(?:_seed(\d+))?\.txt$")
WITHIN = 0.15         # case-B physics criterion: |dem/LIGGGHTS - 1| <= 15 %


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
        # "clean" runs: other processes used < CLEAN of the machine's CPU time meanwhile
        clean = [d for d in ds if d.get("foreign_cpu") is not None and d["foreign_cpu"] < CLEAN]
        use = clean or ds
        pss = [d["pss"] for d in use]
        med = statistics.median(pss)
        rep = min(use, key=lambda d: abs(d["pss"] - med))
        out[k] = dict(rep, pss=med, pss_best=max(d["pss"] for d in ds), n_used=len(use),
                      n_clean=len(clean), all_runs=[(d["pss"], d.get("foreign_cpu")) for d in ds])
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


def collect_forces(outdir):
    """The long case-B runs: [dict(rolling, ranks, seed (None: no seed suffix), file, stats,
    atoms)] sorted by rolling, seed."""
    out = []
    for p in glob.glob(os.path.join(outdir, "force.long_B_*_np*.txt")):
        m = FORCE_RE.match(os.path.basename(p))
        if not m:
            continue
        rolling, np_, seed = m.group(1), int(m.group(2)), m.group(3)
        seed = int(seed) if seed is not None else None
        d = dict(rolling=rolling, ranks=np_, seed=seed, file=os.path.basename(p),
                 stats=force_stats(read_force(p)), atoms=None, loop_s=None)
        log = os.path.join(outdir, "log." + os.path.basename(p)[len("force."):-len(".txt")])
        try:
            lg = parse_log(log)
            d["atoms"], d["loop_s"] = lg.get("atoms_after_delete", lg.get("atoms")), lg["loop_s"]
        except (OSError, ValueError):
            pass
        out.append(d)
    out.sort(key=lambda d: (d["rolling"], -1 if d["seed"] is None else d["seed"], d["ranks"]))
    return out


def mean_se(xs):
    """Mean and standard error of the mean (sample sd / sqrt(n); None for n < 2)."""
    xs = [x for x in xs if x is not None]
    if not xs:
        return None, None
    m = statistics.fmean(xs)
    return m, (statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else None)


def ratio_se(md, sd, ml, sl):
    """md/ml and its first-order standard error, the two means taken as independent."""
    if md is None or not ml:
        return None, None
    r = md / ml
    if sd is None or sl is None or md == 0:
        return r, None
    return r, abs(r) * math.sqrt((sd / md) ** 2 + (sl / ml) ** 2)


def verdict(r, se):
    if r is None:
        return "n/a"
    ok = abs(r - 1.0) <= WITHIN + 1e-12
    txt = "yes" if ok else "NO"
    if se is not None:
        lo, hi = r - se, r + se
        inside = lambda x: abs(x - 1.0) <= WITHIN
        if inside(lo) != inside(hi) or (lo < 1 - WITHIN and hi > 1 + WITHIN):
            txt += " (the +-1 SE range %.2f-%.2f straddles the %d %% bound)" % (lo, hi, 100 * WITHIN)
    return txt


def print_seed_comparison(rolling, r, lig):
    """Paired per-seed table of dem_core (fx_seeds_n / fz_seeds_n, or the single mean as
    seed 0) vs LIGGGHTS (force.long_B_<rolling>_np<N>_seed<k>), then means +- SE."""
    dfx = r.get("fx_seeds_n") or ([r["mean_fx_n"]] if r.get("mean_fx_n") is not None else [])
    dfz = r.get("fz_seeds_n") or ([r["mean_fz_n"]] if r.get("mean_fz_n") is not None else [])
    lseeds = {d["seed"]: d for d in lig}
    n = max(len(dfx), max(lseeds) + 1 if lseeds else 0)
    ranks = sorted({d["ranks"] for d in lig})
    print("\nCase B blade force per realisation (seed) of the bed, %s, mean over t = %.1f-%.1f s (N)"
          % (rolling, T0, T1))
    print("(seed k: dem_core `--physics-seeds` realisation k, LIGGGHTS from `xyzr2data.py"
          " --perturb-seed k`: the same initial positions; LIGGGHTS at %s MPI rank(s))"
          % "/".join(map(str, ranks)))
    print("%4s %9s %9s %9s %9s %8s %8s %9s" % (
        "seed", "dem Fx", "LIG Fx", "dem Fz", "LIG Fz", "Fx d/L", "Fz d/L", "LIG atoms"))
    pfx, pfz = [], []
    lfx_all, lfz_all = [], []
    for k in range(n):
        dx = dfx[k] if k < len(dfx) else None
        dz = dfz[k] if k < len(dfz) else None
        st = lseeds[k]["stats"] if k in lseeds else {}
        lx, lz = st.get("mean_fx"), st.get("mean_fz")
        if k in lseeds:
            lfx_all.append(lx)
            lfz_all.append(lz)
        rx = dx / lx if (dx is not None and lx) else None
        rz = dz / lz if (dz is not None and lz) else None
        if rx is not None:
            pfx.append(rx)
        if rz is not None:
            pfz.append(rz)
        print("%4d %9s %9s %9s %9s %8s %8s %9s" % (
            k, fmt(dx, "%.2f"), fmt(lx, "%.2f"), fmt(dz, "%.2f"), fmt(lz, "%.2f"),
            fmt(rx, "%.3f"), fmt(rz, "%.3f"),
            lseeds[k]["atoms"] if k in lseeds and lseeds[k]["atoms"] is not None else "n/a"))
    if len(dfx) != len(lseeds):
        print("note: dem_core has %d realisations, LIGGGHTS %d; the means use each code's own"
              % (len(dfx), len(lseeds)))
    res = {}
    print("mean +- standard error over the seeds (sample sd / sqrt(n)):")
    for name, d, l in (("Fx", dfx, lfx_all), ("Fz", dfz, lfz_all)):
        md, sd = mean_se(d)
        ml, sl = mean_se(l)
        print("  %s  dem_core %s +- %s N (n = %d)   LIGGGHTS %s +- %s N (n = %d)" % (
            name, fmt(md, "%.2f"), fmt(sd, "%.2f"), len([x for x in d if x is not None]),
            fmt(ml, "%.2f"), fmt(sl, "%.2f"), len([x for x in l if x is not None])))
        res[name] = (md, sd, ml, sl)
    print("ratio of the means dem_core/LIGGGHTS (+- first-order SE), within %d %%?" % (100 * WITHIN))
    for name in ("Fx", "Fz"):
        rr, rse = ratio_se(*res[name])
        print("  %s  %s +- %s   within %d %%: %s" % (
            name, fmt(rr, "%.3f"), fmt(rse, "%.3f"), 100 * WITHIN, verdict(rr, rse)))
    print("paired per-seed ratios dem_core/LIGGGHTS:")
    for name, pr in (("Fx", pfx), ("Fz", pfz)):
        m, se = mean_se(pr)
        print("  %s  %s   mean %s +- %s" % (name, fmtl(pr, "%.3f"), fmt(m, "%.3f"), fmt(se, "%.3f")))
    if r.get("fx_per_0_1s_window_n") or r.get("fx_by_phase_n"):
        st0 = lseeds.get(0, {}).get("stats", {})
        print("seed 0 only (dem_core reports these for its realisation 0):")
        print("  Fx per 0.1 s window  dem_core: %s" % fmtl(r.get("fx_per_0_1s_window_n") or []))
        print("                       LIGGGHTS: %s" % fmtl(st0.get("fx_per_0p1s") or []))
        print("  Fx by phase (10 bins) dem_core: %s" % fmtl(r.get("fx_by_phase_n") or [], "%.0f"))
        print("                        LIGGGHTS: %s" % fmtl(st0.get("fx_by_phase") or [], "%.0f"))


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
    ap.add_argument("--physics-only", action="store_true",
                    help="ignore timing logs; compare only the case-B forces")
    a = ap.parse_args()

    timing = {} if a.physics_only else collect_timing(a.outdir)
    if not timing and not a.physics_only:
        raise SystemExit("no LIGGGHTS timing logs in %s" % a.outdir)
    if timing:
        print_timing(timing)
    main_rest(a, timing)


def print_timing(timing):
    print("\nLIGGGHTS 3.8.0 timing (stepping loop only; median of the clean repeats, i.e. others"
          " used < %d%% of the CPUs meanwhile, or of all repeats if none was clean: '*')"
          % (100 * CLEAN))
    print("%-4s %-6s %5s %7s %6s %9s %12s %11s %8s %7s  %s" % (
        "case", "roll", "ranks", "atoms", "steps", "loop_s", "p-steps/s", "best", "rebuilds",
        "nb/atom", "split % pair/neigh/comm/other"))
    for k in sorted(timing):
        d = timing[k]
        s = d["split"]
        print("%-4s %-6s %5d %7d %6d %9.2f %11.3e%1s %11.3e %8s %7.2f  %s" % (
            k[0], k[1], k[2], d["atoms"], d["steps"], d["loop_s"], d["pss"],
            "" if d["n_clean"] else "*", d["pss_best"],
            d.get("rebuilds", "?"), d.get("neighs_per_atom", float("nan")),
            "/".join("%.1f" % s.get(x, float("nan")) for x in ("Pair", "Neigh", "Comm", "Other"))))
        print("%17s runs (p-steps/s, others' CPU share): %s" % ("", ", ".join(
            "%.2e (%s)" % (p, fmt(f and 100 * f, "%.0f%%")) for p, f in d["all_runs"])))
    bad = [k for k, d in timing.items() if not d["n_clean"]]
    if bad:
        print("WARNING: no clean run for %d of the %d groups (*): those figures are low; rerun"
              " on an idle machine (WAIT_IDLE=600 REP_OFFSET=n run.sh adds repeats)."
              % (len(bad), len(timing)))
    for k in sorted(timing):
        if k[0] == "B" and "atoms_after_delete" in timing[k]:
            print("case B particles after deleting those within 6 mm of the blade: %d (deleted %d)"
                  % (timing[k]["atoms_after_delete"], 20000 - timing[k]["atoms_after_delete"]))
            break


def main_rest(a, timing):
    forces = {}         # rolling -> stats of the unseeded run (or seed 0)
    seeded = {}         # rolling -> [runs with a _seed<k> suffix]
    long_runs = collect_forces(a.outdir)
    for d in long_runs:
        rolling, st = d["rolling"], d["stats"]
        if d["seed"] is not None:
            seeded.setdefault(rolling, []).append(d)
        if d["seed"] is None or (d["seed"] == 0 and rolling not in forces):
            forces[rolling] = st
        print("\nLIGGGHTS case B blade force, %s, %s (%d 50-step windows in %.1f-%.1f s%s)"
              % (rolling, d["file"], st["n_windows"], T0, T1,
                 "" if d["atoms"] is None else ", %d particles" % d["atoms"]))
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
                        particle_steps_per_s_best=v["pss_best"], clean_runs=v["n_clean"],
                        runs_pss_foreign_cpu=v["all_runs"],
                        rebuilds=v.get("rebuilds"),
                        neighs_per_atom=v.get("neighs_per_atom"), split_pct=v["split"],
                        maxrss_bytes_per_rank=v.get("maxrss_bytes"),
                        mem_mb_per_proc=v.get("mem_mb_per_proc"))
                   for k, v in sorted(timing.items())],
        "blade_force": forces,
        "blade_force_seeds": {r: {str(d["seed"]): dict(d["stats"], ranks=d["ranks"], atoms=d["atoms"])
                                  for d in ds} for r, ds in seeded.items()},
    }
    if a.physics_only:
        summary.pop("timing")
    with open(a.json_out or os.path.join(a.outdir, "liggghts.json"), "w") as f:
        json.dump(summary, f, indent=1)

    if not a.dem_json:
        return
    dem = read_dem(a.dem_json)
    if not dem:
        raise SystemExit("no JSON records in %s" % a.dem_json)

    base = [r for r in dem if "particle_steps_per_s" in r and r.get("replicate") is None]
    if a.physics_only:
        print("\n(physics only: dem_core's %s-step timing is not compared)"
              % "/".join(sorted({str(r.get("steps")) for r in base})))
    else:
        print_throughput(dem, timing)
    print_forces(base, forces, seeded, sorted({d["ranks"] for d in long_runs}))


def print_throughput(dem, timing):
    # scaling runs of `twin bench --scaling` carry "replicate" (the 20,000-particle one [1, 1]
    # too): listed apart
    base = [r for r in dem if "particle_steps_per_s" in r and r.get("replicate") is None]
    scal = [r for r in dem if "particle_steps_per_s" in r and r.get("replicate") is not None]
    print("\ndem_core vs LIGGGHTS, particle-steps/s (threads == MPI ranks); ratio = dem_core/LIGGGHTS")
    print("%-4s %-6s %7s %11s %12s %7s %7s %9s %9s %11s %11s" % (
        "case", "roll", "threads", "dem_core", "LIGGGHTS", "ratio", "N",
        "rebuilds", "pairs/p", "dem_rss B/p", "lig_rss B/p"))
    seen = set()
    for r in base:
        k = (str(r.get("case")), str(r.get("rolling")), int(r.get("threads", 0)))
        seen.add(k)
        lig = timing.get(k)
        lp = lig["pss"] if lig else None
        ratio = r["particle_steps_per_s"] / lp if lp else None
        lrss = None
        if lig and lig.get("maxrss_bytes") and k[2] == 1:
            lrss = lig["maxrss_bytes"] / lig["atoms"]
        reb = "%s/%s" % (r.get("rebuilds", "?"), lig.get("rebuilds", "?") if lig else "?")
        prs = "%s/%s" % (fmt(r.get("pairs_per_particle"), "%.2f"),
                         fmt(lig.get("neighs_per_atom") if lig else None, "%.2f"))
        print("%-4s %-6s %7d %11.3e %11s%1s %7s %7s %9s %9s %11s %11s" % (
            k[0], k[1], k[2], r["particle_steps_per_s"], fmt(lp, "%.3e"),
            "*" if lig and not lig["n_clean"] else "", fmt(ratio, "%.2f"),
            r.get("particles", "?"), reb, prs,
            fmt(r.get("peak_rss_bytes_per_particle"), "%.0f"), fmt(lrss, "%.0f")))
        if lig and r.get("particles") not in (None, lig["atoms"]):
            print("     note: particle counts differ (dem_core %s, LIGGGHTS %d)"
                  % (r.get("particles"), lig["atoms"]))
    for k in sorted(set(timing) - seen):
        print("%-4s %-6s %7d %11s %11.3e%1s %7s   (no dem_core record)"
              % (k[0], k[1], k[2], "n/a", timing[k]["pss"],
                 "" if timing[k]["n_clean"] else "*", "n/a"))
    print("(rebuilds, pairs/p: dem_core/LIGGGHTS; LIGGGHTS pairs = 'Ave neighs/atom', half list."
          " lig_rss: peak RSS of the 1-rank LIGGGHTS process incl. MPI runtime, per particle."
          " *: no clean LIGGGHTS run)")
    if scal:
        print("\ndem_core scaling runs (replicated bed; cost = ns per particle-step relative to the"
              " smallest run)")
        for r in scal:
            print("  %s %s threads %s replicate %s: N %s, %.3e particle-steps/s, %s ns/particle-step,"
                  " cost %s"
                  % (r.get("case"), r.get("rolling"), r.get("threads"), r.get("replicate"),
                     r.get("particles"), r["particle_steps_per_s"],
                     fmt(r.get("ns_per_particle_step"), "%.1f"),
                     fmt(r.get("cost_vs_smallest"), "%.3fx")))



def print_forces(base, forces, seeded, ranks=None):
    # case-B force statistics: identical on every case-B line of one rolling model
    frec = {}
    for r in base:
        if r.get("case") == "B" and (r.get("mean_fx_n") is not None or r.get("mean_fz_n") is not None):
            frec.setdefault(str(r.get("rolling")), r)
    single = {k: r for k, r in frec.items() if not (k in seeded or r.get("fx_seeds_n"))}
    if single:
        print("\nCase B blade force, mean over t = %.1f-%.1f s (N); ratio = dem_core/LIGGGHTS"
              % (T0, T1))
        print("%-6s %10s %10s %7s %10s %10s %7s" % (
            "roll", "dem Fx", "LIG Fx", "ratio", "dem Fz", "LIG Fz", "ratio"))
        for rolling, r in sorted(single.items()):
            st = forces.get(rolling, {})
            lfx, lfz = st.get("mean_fx"), st.get("mean_fz")
            dfx, dfz = r.get("mean_fx_n"), r.get("mean_fz_n")
            rx = dfx / lfx if (dfx is not None and lfx) else None
            rz = dfz / lfz if (dfz is not None and lfz) else None
            print("%-6s %10s %10s %7s %10s %10s %7s" % (
                rolling, fmt(dfx, "%.2f"), fmt(lfx, "%.2f"), fmt(rx, "%.2f"),
                fmt(dfz, "%.2f"), fmt(lfz, "%.2f"), fmt(rz, "%.2f")))
            if r.get("fx_per_0_1s_window_n") or st.get("fx_per_0p1s"):
                print("  Fx per 0.1 s window  dem_core: %s" % fmtl(r.get("fx_per_0_1s_window_n") or []))
                print("                       LIGGGHTS: %s" % fmtl(st.get("fx_per_0p1s") or []))
            if r.get("fx_by_phase_n") or st.get("fx_by_phase"):
                print("  Fx by phase (10 bins) dem_core: %s" % fmtl(r.get("fx_by_phase_n") or [], "%.0f"))
                print("                        LIGGGHTS: %s" % fmtl(st.get("fx_by_phase") or [], "%.0f"))
        print("(LIGGGHTS: one 12,500-step run at %s ranks; one chaotic realisation each:"
              " compare statistics over seeds, not single samples: run.sh PHYSICS_SEEDS=N)"
              % ("/".join(map(str, ranks)) if ranks else "?"))
    for rolling, r in sorted(frec.items()):
        if rolling not in single:
            print_seed_comparison(rolling, r, seeded.get(rolling, []))


if __name__ == "__main__":
    main()
