#!/usr/bin/env python3
"""Cyclone DDS subscriber for the `twin replay` tests (tests/tests/dds_bags.rs): receives what a
DDS replay publishes and writes every sample with its wall arrival time as JSON.

Subscribes with the QoS a ROS 2 tool would use, with deep reader histories so that the peer
itself loses nothing: plc/status, tool/wrench (best effort), /clock (best effort),
/diagnostics (reliable). Types and names as in peer.py (imported from beside this file).

Must run inside the test's network namespace (scripts/netns.sh), like the replay.
Ends when nothing arrived for --idle seconds after the first sample, or at --timeout.
"""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from cyclonedds.core import InstanceState, Policy, Qos, ReadCondition, SampleState, ViewState, WaitSet  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from peer import Clock_, DiagnosticArray_, PlcStatus_, WrenchStamped_, secs  # noqa: E402

BEST_EFFORT_DEEP = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1000))
RELIABLE_DEEP = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
                    Policy.Durability.Volatile, Policy.History.KeepLast(1000))


def valid(samples):
    return [s for s in samples if not type(s).__name__.startswith("Invalid")]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--namespace", default="/harvester")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--idle", type=float, default=1.5, help="stop after this long without samples, s")
    ap.add_argument("--timeout", type=float, default=30.0, help="wall-clock limit, s")
    ap.add_argument("--ready", required=True, help="file created once the readers exist")
    ap.add_argument("--out", required=True, help="JSON output file")
    a = ap.parse_args()
    ns = a.namespace.strip("/")

    dp = DomainParticipant(a.domain)
    readers = {
        "plc": DataReader(dp, Topic(dp, f"rt/{ns}/plc/status", PlcStatus_), qos=BEST_EFFORT_DEEP),
        "wrench": DataReader(dp, Topic(dp, f"rt/{ns}/tool/wrench", WrenchStamped_), qos=BEST_EFFORT_DEEP),
        "clock": DataReader(dp, Topic(dp, "rt/clock", Clock_), qos=BEST_EFFORT_DEEP),
        "diagnostics": DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray_), qos=RELIABLE_DEEP),
    }
    ws = WaitSet(dp)
    for r in readers.values():
        ws.attach(ReadCondition(r, SampleState.NotRead | ViewState.Any | InstanceState.Any))
    Path(a.ready).write_text("ready\n")

    t_start = time.monotonic()
    got = {k: [] for k in readers}
    last = None
    done = "timeout"
    while time.monotonic() - t_start < a.timeout:
        ws.wait(duration(milliseconds=20))
        wall = time.monotonic()
        n = 0
        for s in valid(readers["plc"].take(N=1000)):
            got["plc"].append({
                "wall": wall, "stamp": secs(s.header.stamp), "seq": s.sequence_number,
                "frame": s.header.frame_id, "draught_n": s.draught_force_n,
                "frequency_hz": s.vibration_frequency_hz, "amplitude_m": s.vibration_amplitude_m,
                "speed_kmh": s.forward_speed_kmh, "depth_m": s.working_depth_m,
                "frequency_setpoint_hz": s.vibration_frequency_setpoint_hz,
                "speed_setpoint_kmh": s.forward_speed_setpoint_kmh, "state": s.vibration_state,
            })
            n += 1
        for s in valid(readers["wrench"].take(N=1000)):
            got["wrench"].append({"wall": wall, "stamp": secs(s.header.stamp), "fx": s.wrench.force.x})
            n += 1
        for s in valid(readers["clock"].take(N=1000)):
            got["clock"].append({"wall": wall, "t": secs(s.clock)})
            n += 1
        for s in valid(readers["diagnostics"].take(N=1000)):
            got["diagnostics"].append({"wall": wall, "stamp": secs(s.header.stamp), "n_status": len(s.status)})
            n += 1
        if n:
            last = wall
        elif last is not None and wall - last >= a.idle:
            done = "idle"
            break

    out = {"done": done, "wall_s": time.monotonic() - t_start, **got}
    Path(a.out).write_text(json.dumps(out))
    print(f"replay peer: {done} after {out['wall_s']:.1f} s; " +
          ", ".join(f"{len(v)} {k}" for k, v in got.items()), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
