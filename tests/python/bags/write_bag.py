#!/usr/bin/env python3
"""Writes an MCAP file with `mcap-ros2-support`'s writer, for the twin's reader to read.

Usage: write_bag.py OUT.mcap --msgs-root msgs --count N

Topic /harvester/plc/status, type harvester_msgs/msg/PlcStatus, schema text = PlcStatus.msg
plus the std_msgs/Header and builtin_interfaces/Time dependency blocks. Message i has
sequence_number i, stamp i * 0.1 s (log time the same), draught_force_n 1000 + i,
vibration_frequency_hz 9.75, forward_speed_kmh 2.0, frame_id "hitch_link",
vibration_state 2. Note that this writer leaves the channel metadata empty (no QoS).
"""

import argparse
import sys
from pathlib import Path

try:
    from mcap_ros2.writer import Writer
except ImportError as exc:  # pragma: no cover - environment problem
    print(
        f"missing Python package ({exc}); install with: pip install rosbags mcap mcap-ros2-support",
        file=sys.stderr,
    )
    sys.exit(2)

SEP = "=" * 80


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--msgs-root", type=Path, required=True)
    ap.add_argument("--count", type=int, default=100)
    args = ap.parse_args()
    root = args.msgs_root
    text = (root / "msg/PlcStatus.msg").read_text()
    header = (root / "ros_std/std_msgs/msg/Header.msg").read_text()
    time = (root / "ros_std/builtin_interfaces/msg/Time.msg").read_text()
    msgdef = f"{text}\n{SEP}\nMSG: std_msgs/Header\n{header}\n{SEP}\nMSG: builtin_interfaces/Time\n{time}"
    with open(args.out, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("harvester_msgs/msg/PlcStatus", msgdef)
        for i in range(args.count):
            ns = i * 100_000_000
            msg = {
                "header": {
                    "stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
                    "frame_id": "hitch_link",
                },
                "sequence_number": i,
                "draught_force_n": 1000.0 + i,
                "vibration_frequency_hz": 9.75,
                "vibration_amplitude_m": 0.01,
                "forward_speed_kmh": 2.0,
                "working_depth_m": 0.2,
                "vibration_frequency_setpoint_hz": 9.75,
                "forward_speed_setpoint_kmh": 2.0,
                "vibration_state": 2,
            }
            w.write_message("/harvester/plc/status", schema, msg, log_time=ns, publish_time=ns, sequence=i)
        w.finish()
    print(f"wrote {args.count} messages to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
