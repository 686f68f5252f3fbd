#!/usr/bin/env python3
"""A real ROS 2 peer of the twin node: rclpy over rmw_fastrtps_cpp (PyPI ROS 2 wheels).

Where `peer.py` speaks DDS directly (Cyclone DDS with ROS 2's type names), this one is a ROS 2
client library: what it sees is what `ros2 param`, `ros2 topic` and an rclcpp node see, since
rclpy and rclcpp share rcl and the RMW. It:
- waits for the twin's node in the ROS graph (rmw's ros_discovery_info, not DDS endpoints);
- calls the node's parameter services the way `ros2 param list/get/describe/set` do;
- subscribes to /clock with the clock QoS and counts the samples;
- with `--harvester-msgs` (the package built from msgs/ by colcon is on the path): subscribes
  to plc/status with the sensor-data QoS through the generated PlcStatus type, publishes a
  VibrationCommand and sees the setpoint come back in plc/status;
and writes what it saw as JSON for the Rust test (tests/tests/ros_rclpy.rs) to assert on.

Must run inside the test's network namespace (scripts/netns.sh), like the node.
"""

import argparse
import json
import sys
import time

import rclpy
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import (DescribeParameters, GetParameters, GetParameterTypes,
                                ListParameters, SetParameters, SetParametersAtomically)
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rosgraph_msgs.msg import Clock


def value_json(v):
    """A ParameterValue as plain JSON (the type name and the one meaningful field)."""
    t = v.type
    if t == ParameterType.PARAMETER_BOOL:
        return {"type": "bool", "value": v.bool_value}
    if t == ParameterType.PARAMETER_INTEGER:
        return {"type": "integer", "value": v.integer_value}
    if t == ParameterType.PARAMETER_DOUBLE:
        return {"type": "double", "value": v.double_value}
    if t == ParameterType.PARAMETER_STRING:
        return {"type": "string", "value": v.string_value}
    if t == ParameterType.PARAMETER_NOT_SET:
        return {"type": "not_set", "value": None}
    return {"type": str(t), "value": None}


def harvester_traffic(node, a):
    """plc/status through the generated type; a VibrationCommand answered in plc/status."""
    from harvester_msgs.msg import PlcStatus, VibrationCommand
    from rclpy.qos import qos_profile_sensor_data

    ns = a.node.rpartition("/")[0]
    status = []
    node.create_subscription(PlcStatus, f"{ns}/plc/status", status.append, qos_profile_sensor_data)
    # Reliable, keep last 10: the default profile, as `ros2 topic pub` uses.
    cmd = node.create_publisher(VibrationCommand, f"{ns}/plc/cmd/vibration", 10)
    t0 = time.monotonic()
    while time.monotonic() - t0 < a.timeout and (len(status) < 10 or cmd.get_subscription_count() == 0):
        rclpy.spin_once(node, timeout_sec=0.05)
    out = {"matched_command_subscribers": cmd.get_subscription_count(), "before": len(status),
           "frequency_before_hz": status[-1].vibration_frequency_hz if status else None}
    msg = VibrationCommand()
    msg.frequency_hz = a.setpoint_hz
    cmd.publish(msg)
    sent_seq = status[-1].sequence_number if status else None
    seen_at = None
    t1 = time.monotonic()
    while time.monotonic() - t1 < a.timeout:
        rclpy.spin_once(node, timeout_sec=0.05)
        if status and abs(status[-1].vibration_frequency_setpoint_hz - a.setpoint_hz) < 1e-9:
            seen_at = status[-1].sequence_number
            break
    last = status[-1] if status else None
    out.update({
        "count": len(status),
        "sent_after_seq": sent_seq,
        "setpoint_seen_at_seq": seen_at,
        "last": None if last is None else {
            "stamp": last.header.stamp.sec + last.header.stamp.nanosec * 1e-9,
            "frame_id": last.header.frame_id,
            "sequence_number": last.sequence_number,
            "draught_force_n": last.draught_force_n,
            "vibration_frequency_hz": last.vibration_frequency_hz,
            "forward_speed_kmh": last.forward_speed_kmh,
            "working_depth_m": last.working_depth_m,
            "vibration_frequency_setpoint_hz": last.vibration_frequency_setpoint_hz,
            "vibration_state": last.vibration_state,
        },
    })
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", default="/harvester/twin", help="full name of the twin's node")
    ap.add_argument("--timeout", type=float, default=30.0, help="wall seconds for discovery")
    ap.add_argument("--clock-seconds", type=float, default=2.0, help="wall seconds on /clock")
    ap.add_argument("--harvester-msgs", action="store_true",
                    help="also talk to plc/status and plc/cmd/vibration with the colcon-built types")
    ap.add_argument("--setpoint-hz", type=float, default=12.5, help="vibration setpoint to send")
    ap.add_argument("--out", required=True, help="JSON report path")
    a = ap.parse_args()

    rclpy.init()
    node = rclpy.create_node("rclpy_peer")
    report = {"errors": []}
    ns, _, name = a.node.rpartition("/")
    ns = ns or "/"

    # 1. The graph: the twin's node appears by name and namespace.
    t0 = time.monotonic()
    found = False
    while time.monotonic() - t0 < a.timeout and not found:
        rclpy.spin_once(node, timeout_sec=0.1)
        found = (name, ns) in node.get_node_names_and_namespaces()
    report["node_found"] = found
    report["node_found_after_s"] = time.monotonic() - t0
    report["graph_nodes"] = [f"{n_ns.rstrip('/')}/{n}" for n, n_ns in node.get_node_names_and_namespaces()]

    def call(srv_type, suffix, request, label):
        client = node.create_client(srv_type, f"{a.node}/{suffix}")
        if not client.wait_for_service(timeout_sec=max(1.0, a.timeout - (time.monotonic() - t0))):
            report["errors"].append(f"{label}: service {a.node}/{suffix} not available")
            return None
        fut = client.call_async(request)
        rclpy.spin_until_future_complete(node, fut, timeout_sec=10.0)
        if not fut.done():
            report["errors"].append(f"{label}: no reply within 10 s")
            return None
        return fut.result()

    # 2. Parameter services, as the ros2 param verbs use them.
    r = call(ListParameters, "list_parameters", ListParameters.Request(), "list")
    if r is not None:
        report["list"] = sorted(r.result.names)

    names = ["time_scale", "plc_period", "soil", "shovel", "depth", "preset", "use_sim_time"]
    r = call(GetParameters, "get_parameters", GetParameters.Request(names=names), "get")
    if r is not None:
        report["get"] = {n: value_json(v) for n, v in zip(names, r.values)}

    r = call(GetParameterTypes, "get_parameter_types", GetParameterTypes.Request(names=names), "types")
    if r is not None:
        report["types"] = dict(zip(names, list(r.types)))

    r = call(DescribeParameters, "describe_parameters", DescribeParameters.Request(names=names), "describe")
    if r is not None:
        report["describe"] = {d.name: {"type": d.type, "read_only": d.read_only} for d in r.descriptors}

    def param(n, **kw):
        v = ParameterValue(**kw)
        return Parameter(name=n, value=v)

    sets = [
        param("time_scale", type=ParameterType.PARAMETER_DOUBLE, double_value=0.5),
        param("time_scale", type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0),
        param("soil", type=ParameterType.PARAMETER_STRING, string_value="sandy-loam"),
    ]
    r = call(SetParameters, "set_parameters", SetParameters.Request(parameters=sets), "set")
    if r is not None:
        report["set"] = [{"successful": x.successful, "reason": x.reason} for x in r.results]

    r = call(GetParameters, "get_parameters", GetParameters.Request(names=["time_scale", "soil"]), "get after set")
    if r is not None:
        report["get_after_set"] = {n: value_json(v) for n, v in zip(["time_scale", "soil"], r.values)}

    atomic = [param("time_scale", type=ParameterType.PARAMETER_DOUBLE, double_value=0.25),
              param("depth", type=ParameterType.PARAMETER_DOUBLE, double_value=0.3)]
    r = call(SetParametersAtomically, "set_parameters_atomically",
             SetParametersAtomically.Request(parameters=atomic), "set atomically")
    if r is not None:
        report["set_atomically"] = {"successful": r.result.successful, "reason": r.result.reason}

    # 3. /clock with the clock QoS (best effort, keep last 1), as use_sim_time nodes read it.
    stamps = []
    qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                     reliability=QoSReliabilityPolicy.BEST_EFFORT,
                     durability=QoSDurabilityPolicy.VOLATILE)
    node.create_subscription(Clock, "/clock", lambda m: stamps.append(m.clock.sec + m.clock.nanosec * 1e-9), qos)
    t1 = time.monotonic()
    while time.monotonic() - t1 < a.clock_seconds:
        rclpy.spin_once(node, timeout_sec=0.05)
    report["clock"] = {"count": len(stamps), "first": stamps[0] if stamps else None,
                       "last": stamps[-1] if stamps else None,
                       "monotonic": all(b >= x for x, b in zip(stamps, stamps[1:]))}

    if a.harvester_msgs:
        report["harvester"] = harvester_traffic(node, a)

    with open(a.out, "w") as f:
        json.dump(report, f, indent=1)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
