#!/usr/bin/env python3
"""Optional cross-check of the msgs crate against independent ROS 2 serializers (not run in CI).

    pip install rosbags cyclonedds
    python3 msgs/scripts/cdr_crosscheck.py          # from the repository root

1. rosbags (pure Python, its own .msg parser and CDR codec):
   - the crate's ros_std/*.msg files define the same constants and fields as rosbags' built-in
     ROS 2 Jazzy types;
   - every type's ros2msg schema (as written into MCAP) parses, and the harvester types
     registered from it decode the crate's CDR bytes and re-encode them byte for byte.
2. Cyclone DDS (the C serializer behind its Python binding, plain XCDR1 with @final types):
   PlcStatus, DiagnosticArray, WrenchStamped and Clock built from the same sample values
   serialize to the crate's bytes.

The sample values come from `cargo run -p msgs --example cdr_samples` (msgs/tests/common).
"""

import math
import os
import subprocess
import sys
from dataclasses import dataclass

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MSGS = os.path.join(ROOT, "msgs")


def rust_samples():
    env = dict(os.environ)
    env.setdefault("CARGO_TARGET_DIR", "/tmp/msgs_target")
    out = subprocess.run(
        ["cargo", "run", "-q", "-p", "msgs", "--example", "cdr_samples"],
        cwd=ROOT, env=env, check=True, capture_output=True, text=True,
    ).stdout
    samples = {}
    for line in out.splitlines():
        name, cdr, schema = line.split(" ")
        samples[name] = (bytes.fromhex(cdr), bytes.fromhex(schema).decode())
    return samples


def normalise(fielddefs):
    """(constants, fields) of rosbags with type references as plain names, for comparison."""
    consts, fields = fielddefs

    def kind(desc):
        node, arg = desc
        if node.name == "BASE":
            return ("base",) + tuple(arg)
        if node.name == "NAME":
            return ("name", arg)
        inner, size = arg
        return (node.name.lower(), kind(inner), size)

    return [tuple(c) for c in consts], [(n, kind(d)) for n, d in fields]


def check_rosbags(samples):
    failures = 0
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    # 1a. Upstream definitions agree with rosbags' copy of them.
    for pkg in sorted(os.listdir(os.path.join(MSGS, "ros_std"))):
        msgdir = os.path.join(MSGS, "ros_std", pkg, "msg")
        if not os.path.isdir(msgdir):
            continue
        for fname in sorted(os.listdir(msgdir)):
            name = f"{pkg}/msg/{fname[:-4]}"
            with open(os.path.join(msgdir, fname)) as f:
                ours = get_types_from_msg(f.read(), name)[name]
            same = normalise(ours) == normalise(jazzy.fielddefs[name])
            failures += not same
            print(f"{'ok  ' if same else 'FAIL'} rosbags definition  {name}")
    # 1b. Schemas parse; bytes decode and re-encode identically.
    store = get_typestore(Stores.ROS2_JAZZY)
    for name, (cdr, schema) in samples.items():
        types = get_types_from_msg(schema, name)
        store.register({k: v for k, v in types.items() if k.startswith("harvester_msgs/")})
        msg = store.deserialize_cdr(cdr, name)
        again = store.serialize_cdr(msg, name)
        same = bytes(again) == cdr
        failures += not same
        print(f"{'ok  ' if same else 'FAIL'} rosbags round trip {name} ({len(cdr)} bytes)")
        if name == "harvester_msgs/msg/PlcStatus":
            assert msg.header.frame_id == "hitch_link" and msg.sequence_number == 2**32 - 1
            assert msg.draught_force_n == 12345.678 and msg.vibration_state == 1
        if name == "diagnostic_msgs/msg/DiagnosticArray":
            assert msg.status[0].message == "below real time — ü"
            assert msg.status[0].values[1].value == "20000"
    return failures


def check_cyclonedds(samples):
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl import annotations as annotate
    from cyclonedds.idl import types as t

    @dataclass
    @annotate.final
    class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
        sec: t.int32
        nanosec: t.uint32

    @dataclass
    @annotate.final
    class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
        stamp: Time_
        frame_id: str

    @dataclass
    @annotate.final
    class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
        clock: Time_

    @dataclass
    @annotate.final
    class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
        x: t.float64
        y: t.float64
        z: t.float64

    @dataclass
    @annotate.final
    class Wrench_(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
        force: Vector3_
        torque: Vector3_

    @dataclass
    @annotate.final
    class WrenchStamped_(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
        header: Header_
        wrench: Wrench_

    @dataclass
    @annotate.final
    class KeyValue_(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
        key: str
        value: str

    @dataclass
    @annotate.final
    class DiagnosticStatus_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
        level: t.uint8  # IDL octet
        name: str
        message: str
        hardware_id: str
        values: t.sequence[KeyValue_]

    @dataclass
    @annotate.final
    class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
        header: Header_
        status: t.sequence[DiagnosticStatus_]

    @dataclass
    @annotate.final
    class PlcStatus_(IdlStruct, typename="harvester_msgs::msg::dds_::PlcStatus_"):
        header: Header_
        sequence_number: t.uint32
        draught_force_n: t.float64
        vibration_frequency_hz: t.float64
        vibration_amplitude_m: t.float64
        forward_speed_kmh: t.float64
        working_depth_m: t.float64
        vibration_frequency_setpoint_hz: t.float64
        forward_speed_setpoint_kmh: t.float64
        vibration_state: t.uint8

    stamp = Time_(1_700_000_123, 456_789_000)
    status = DiagnosticStatus_(1, "twin: DEM solver", "below real time — ü", "twin",
                               [KeyValue_("real_time_factor", "0.93"), KeyValue_("particles", "20000")])
    built = {
        "rosgraph_msgs/msg/Clock": Clock_(stamp),
        "geometry_msgs/msg/WrenchStamped": WrenchStamped_(
            Header_(stamp, "shovel_link"),
            Wrench_(Vector3_(-12000.5, 3.25, 1e-9), Vector3_(0.1, -0.2, 0.3))),
        "diagnostic_msgs/msg/DiagnosticArray": DiagnosticArray_(
            Header_(stamp, "shovel_link"),
            [status, DiagnosticStatus_(0, "", "", "", [KeyValue_("", "")])]),
        "harvester_msgs/msg/PlcStatus": PlcStatus_(
            Header_(stamp, "hitch_link"), 2**32 - 1, 12345.678, 12.5, 0.012, 3.6, 0.25, 12.0, 4.0, 1),
    }
    failures = 0
    for name, value in built.items():
        data = value.serialize(use_version_2=False)
        same = data == samples[name][0]
        failures += not same
        print(f"{'ok  ' if same else 'FAIL'} cyclonedds bytes   {name} ({len(data)} bytes)")
        if not same:
            print("  cyclone:", data.hex())
            print("  rust:   ", samples[name][0].hex())
    return failures


def main():
    samples = rust_samples()
    failures = check_rosbags(samples)
    try:
        failures += check_cyclonedds(samples)
    except ImportError as e:
        print(f"skip cyclonedds ({e})")
    print("all agree" if failures == 0 else f"{failures} mismatches")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
