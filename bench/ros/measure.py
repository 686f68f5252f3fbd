#!/usr/bin/env python3
"""ROS 2 node benchmark of `twin run` (run it through bench/ros/run.sh, inside a namespace).

Prints: achieved real-time factor at the twin preset (from /diagnostics), wall latency from a
setpoint published by the Cyclone DDS peer to the first plc/status that reflects it, PLC cycle
jitter in simulated time, and CPU and RSS of the node, loaded (time scale 1) and idle (time
scale 0.01: the DEM sleeps ~99 % of the time, what is left is the node and the runtime).
"""

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", ".."))
PEER = os.path.join(ROOT, "tests", "python", "ros", "peer.py")
TICK = os.sysconf("SC_CLK_TCK")


def proc_cpu_rss(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / TICK  # utime + stime, s
    rss = 0
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss = int(line.split()[1]) / 1024.0  # MiB
    return cpu, rss


def run(twin, scale, until, schedule, wall_limit):
    out = tempfile.mktemp(suffix=".json")
    peer_cmd = [sys.executable, PEER, "--until", str(until), "--timeout", str(wall_limit), "--out", out]
    for e in schedule:
        peer_cmd += ["--at", e]
    peer = subprocess.Popen(peer_cmd)
    node = subprocess.Popen([twin, "run", "--time-scale", str(scale), "--quiet", "--log", "warn"],
                            stdout=subprocess.DEVNULL)
    samples = []
    try:
        t0 = time.monotonic()
        while peer.poll() is None and time.monotonic() - t0 < wall_limit + 10:
            try:
                samples.append((time.monotonic(), *proc_cpu_rss(node.pid)))
            except FileNotFoundError:
                break
            time.sleep(1.0)
    finally:
        node.send_signal(signal.SIGTERM)
        try:
            node.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
        if peer.poll() is None:
            peer.kill()
    with open(out) as f:
        data = json.load(f)
    os.unlink(out)
    # CPU over the part where the DEM runs (skip the first samples: soil tile generation).
    s = samples[len(samples) // 3:]
    cpu_pct = 100.0 * (s[-1][1] - s[0][1]) / max(s[-1][0] - s[0][0], 1e-9) if len(s) > 1 else float("nan")
    rss = max((x[2] for x in samples), default=float("nan"))
    return data, cpu_pct, rss


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--twin", required=True)
    ap.add_argument("--sim", type=float, default=6.0, help="simulated seconds of the loaded run")
    a = ap.parse_args()

    # Loaded run: real time requested; vibration steps for the latency figures.
    steps = [f"{1.0 + 0.5 * i}:vibration:{9.0 if i % 2 else 12.0}" for i in range(int((a.sim - 1.5) / 0.5))]
    data, cpu, rss = run(a.twin, 1, a.sim, steps, wall_limit=a.sim * 15 + 60)
    rtf = [float(d["status"][0]["values"]["achieved_real_time_factor"]) for d in data["diagnostics"]
           if "achieved_real_time_factor" in d["status"][0]["values"]]
    rtf = rtf[1:] or rtf  # the first period includes discovery
    lat = [e["latency_s"] for e in data["sent"] if "latency_s" in e]
    stamps = [p["stamp"] for p in data["plc"]]
    seqs = [p["seq"] for p in data["plc"]]
    dev = [(b - a_) - 0.1 * (sb - sa) for a_, b, sa, sb in zip(stamps, stamps[1:], seqs, seqs[1:])]
    print("== twin run, twin preset, clay/fork/200 mm, time scale 1 ==")
    print(f"achieved real-time factor: mean {statistics.mean(rtf):.3f}, min {min(rtf):.3f}, max {max(rtf):.3f} ({len(rtf)} periods)")
    if lat:
        print(f"setpoint -> first reflecting plc/status, wall: median {statistics.median(lat) * 1e3:.0f} ms, "
              f"min {min(lat) * 1e3:.0f} ms, max {max(lat) * 1e3:.0f} ms ({len(lat)} setpoints)")
    print(f"PLC cycle jitter (simulated time): max |dt - 0.1 s| = {max(map(abs, dev), default=0.0):.2e} s over {len(dev)} cycles; "
          f"{sum(1 for x, y in zip(seqs, seqs[1:]) if y - x != 1)} sequence gaps")
    print(f"node CPU {cpu:.0f} % of one core, RSS max {rss:.1f} MiB")

    # Idle: the DEM sleeps most of the time.
    data, cpu, rss = run(a.twin, 0.01, 0.3, [], wall_limit=40)
    print("== idle (time scale 0.01) ==")
    print(f"node CPU {cpu:.1f} % of one core, RSS max {rss:.1f} MiB; {len(data['plc'])} plc/status, {data['counts']['clock']} clock received")
    return 0


if __name__ == "__main__":
    sys.exit(main())
