#!/usr/bin/env python3
"""Independent ROS 2 peer of the twin node: Cyclone DDS (PyPI `cyclonedds`), no ROS install.

It subscribes to the twin's topics with the DDS type names and QoS a ROS 2 tool would use
(sensor data for plc/status and tool/wrench, ClockQoS for /clock, the default reliable
profile for /diagnostics), publishes setpoints on a schedule of simulated times read from
plc/status, and writes what it saw as JSON for the Rust test to assert on.

Must run inside the test's network namespace (scripts/netns.sh), like the node.

Schedule entries (--at, repeatable): SIM_TIME:ACTION[:VALUE]
  vibration:HZ      harvester_msgs/VibrationCommand (value may be 'nan')
  speed:KMH         harvester_msgs/SpeedCommand
  malformed_speed   a message on plc/cmd/speed whose payload lacks speed_kmh (truncated CDR)
"""

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field

import cyclonedds.idl.annotations as annotate
from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsPublication,
                                BuiltinTopicDcpsSubscription)
from cyclonedds.core import Policy, Qos, ReadCondition, SampleState, ViewState, InstanceState, WaitSet
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration


# --- ROS 2 types as IDL, with the DDS type names ROS 2 uses (pkg::msg::dds_::Name_) -------
@dataclass
@annotate.final
class Time_(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
@annotate.final
class Header_(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time_
    frame_id: str


@dataclass
@annotate.final
class PlcStatus_(IdlStruct, typename="harvester_msgs::msg::dds_::PlcStatus_"):
    header: Header_
    sequence_number: uint32
    draught_force_n: float64
    vibration_frequency_hz: float64
    vibration_amplitude_m: float64
    forward_speed_kmh: float64
    working_depth_m: float64
    vibration_frequency_setpoint_hz: float64
    forward_speed_setpoint_kmh: float64
    vibration_state: uint8


@dataclass
@annotate.final
class VibrationCommand_(IdlStruct, typename="harvester_msgs::msg::dds_::VibrationCommand_"):
    header: Header_
    frequency_hz: float64


@dataclass
@annotate.final
class TruncatedSpeedCommand_(IdlStruct, typename="harvester_msgs::msg::dds_::SpeedCommand_"):
    """SpeedCommand without its speed_kmh: the node must count and drop it, not crash."""
    header: Header_


@dataclass
@annotate.final
class Clock_(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time_


@dataclass
@annotate.final
class Vector3_(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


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
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue_]


@dataclass
@annotate.final
class DiagnosticArray_(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header_
    status: sequence[DiagnosticStatus_]


# --- QoS as the ROS 2 client libraries define them ------------------------------------------
SENSOR_DATA = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))
CLOCK = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1))
DEFAULT = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
              Policy.Durability.Volatile, Policy.History.KeepLast(10))
# Deep reader history for plc/status: the test wants every cycle, however the peer is scheduled.
SENSOR_DATA_DEEP = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1000))


def secs(t):
    return t.sec + t.nanosec * 1e-9


def now_header():
    return Header_(stamp=Time_(sec=0, nanosec=0), frame_id="")


def parse_at(s):
    parts = s.split(":")
    if len(parts) < 2:
        raise argparse.ArgumentTypeError(f"bad --at {s!r}: SIM_TIME:ACTION[:VALUE]")
    t, action = float(parts[0]), parts[1]
    value = float(parts[2]) if len(parts) > 2 else None
    if action not in ("vibration", "speed", "malformed_speed"):
        raise argparse.ArgumentTypeError(f"unknown action {action!r}")
    return {"sim_time": t, "action": action, "value": value}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--namespace", default="/harvester")
    ap.add_argument("--node", default="twin")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--until", type=float, required=True, help="stop at this simulated time (plc/status stamp)")
    ap.add_argument("--timeout", type=float, default=150.0, help="wall-clock limit, s")
    ap.add_argument("--at", type=parse_at, action="append", default=[])
    ap.add_argument("--out", required=True, help="JSON output file")
    a = ap.parse_args()
    ns = a.namespace.strip("/")
    t_start = time.monotonic()

    dp = DomainParticipant(a.domain)
    # Two plc/status readers: sensor-data (must receive) and reliable (must not match the
    # node's best-effort writer: a ROS 2 tool needs --qos-reliability best_effort).
    t_plc = Topic(dp, f"rt/{ns}/plc/status", PlcStatus_)
    r_plc = DataReader(dp, t_plc, qos=SENSOR_DATA_DEEP)
    r_plc_sensor = DataReader(dp, t_plc, qos=SENSOR_DATA)
    r_plc_rel = DataReader(dp, t_plc, qos=DEFAULT)
    r_clock = DataReader(dp, Topic(dp, "rt/clock", Clock_), qos=CLOCK)
    r_wrench = DataReader(dp, Topic(dp, f"rt/{ns}/tool/wrench", WrenchStamped_), qos=SENSOR_DATA)
    r_diag = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray_),
                        qos=Qos(Policy.Reliability.Reliable(duration(milliseconds=100)),
                                Policy.Durability.Volatile, Policy.History.KeepLast(100)))
    w_vib = DataWriter(dp, Topic(dp, f"rt/{ns}/plc/cmd/vibration", VibrationCommand_), qos=DEFAULT)
    w_bad_speed = DataWriter(dp, Topic(dp, f"rt/{ns}/plc/cmd/speed", TruncatedSpeedCommand_), qos=DEFAULT)
    r_pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    r_subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)

    ws = WaitSet(dp)
    any_sample = SampleState.NotRead | ViewState.Any | InstanceState.Any
    for r in (r_plc, r_plc_sensor, r_plc_rel, r_clock, r_wrench, r_diag):
        ws.attach(ReadCondition(r, any_sample))

    plc, clock, diag = [], [], []
    counts = {"plc_sensor_qos": 0, "plc_reliable_qos": 0, "wrench": 0, "clock": 0}
    wrench_last = None
    schedule = sorted(a.at, key=lambda e: e["sim_time"])
    sent = []
    endpoints = {"publications": {}, "subscriptions": {}}
    sim_now = None
    done_reason = "timeout"

    def valid(samples):
        return [s for s in samples if not type(s).__name__.startswith("Invalid")]

    while time.monotonic() - t_start < a.timeout:
        ws.wait(duration(milliseconds=50))
        wall = time.monotonic() - t_start
        for s in valid(r_plc.take(N=1000)):
            sim_now = secs(s.header.stamp)
            plc.append({
                "wall": wall, "stamp": sim_now, "seq": s.sequence_number, "frame": s.header.frame_id,
                "draught_n": s.draught_force_n, "frequency_hz": s.vibration_frequency_hz,
                "speed_kmh": s.forward_speed_kmh, "depth_m": s.working_depth_m,
                "frequency_setpoint_hz": s.vibration_frequency_setpoint_hz,
                "speed_setpoint_kmh": s.forward_speed_setpoint_kmh, "state": s.vibration_state,
            })
            for e in sent:
                if e.get("reflected_wall") is None and e["action"] == "vibration" and e["value"] == s.vibration_frequency_setpoint_hz:
                    e["reflected_wall"] = wall
                    e["reflected_stamp"] = sim_now
        counts["plc_sensor_qos"] += len(valid(r_plc_sensor.take(N=100)))
        counts["plc_reliable_qos"] += len(valid(r_plc_rel.take(N=100)))
        cs = valid(r_clock.take(N=100))
        counts["clock"] += len(cs)
        for s in cs:
            clock.append(secs(s.clock))
        ws_ = valid(r_wrench.take(N=100))
        counts["wrench"] += len(ws_)
        if ws_:
            w = ws_[-1]
            wrench_last = {"stamp": secs(w.header.stamp), "frame": w.header.frame_id,
                           "fx": w.wrench.force.x, "fz": w.wrench.force.z, "ty": w.wrench.torque.y}
        for d in valid(r_diag.take(N=100)):
            diag.append({"wall": wall, "stamp": secs(d.header.stamp), "status": [
                {"level": int(st.level), "name": st.name, "message": st.message,
                 "values": {kv.key: kv.value for kv in st.values}} for st in d.status]})
        # Endpoints of the other participants (the node), as discovery announces them.
        for kind, reader in (("publications", r_pubs), ("subscriptions", r_subs)):
            for s in reader.take(N=100):
                if s.participant_key != dp.guid:
                    endpoints[kind][s.topic_name] = s.type_name

        # Setpoints due at the simulated time the node reports.
        while schedule and sim_now is not None and sim_now >= schedule[0]["sim_time"]:
            e = dict(schedule.pop(0))
            e["sent_wall"] = time.monotonic() - t_start
            e["sent_stamp"] = sim_now
            if e["action"] == "vibration":
                w_vib.write(VibrationCommand_(header=now_header(), frequency_hz=e["value"]))
            elif e["action"] == "malformed_speed":
                w_bad_speed.write(TruncatedSpeedCommand_(header=now_header()))
            e["matched_readers"] = len((w_vib if e["action"] == "vibration" else w_bad_speed).get_matched_subscriptions())
            sent.append(e)
        if sim_now is not None and sim_now >= a.until:
            done_reason = "until"
            break

    # NaN is not valid JSON: write it as a string.
    for e in sent:
        if isinstance(e.get("value"), float) and math.isnan(e["value"]):
            e["value"] = "nan"
    for e in sent:
        if e.get("reflected_wall") is not None:
            e["latency_s"] = e["reflected_wall"] - e["sent_wall"]
    out = {
        "done": done_reason, "wall_s": time.monotonic() - t_start, "plc": plc, "clock_first": clock[:1],
        "clock_last": clock[-1:], "clock_samples": clock, "counts": counts, "wrench_last": wrench_last,
        "diagnostics": diag, "sent": sent, "unsent": schedule, "endpoints": endpoints,
    }
    with open(a.out, "w") as f:
        json.dump(out, f)
    print(f"peer: {done_reason} after {out['wall_s']:.1f} s wall; {len(plc)} plc/status, "
          f"{counts['clock']} clock, {counts['wrench']} wrench, {len(diag)} diagnostics, "
          f"{len(sent)} setpoints sent", file=sys.stderr)
    return 0 if done_reason == "until" else 3


if __name__ == "__main__":
    sys.exit(main())
