#!/usr/bin/env python3
"""Opens a bag with two independent readers and checks counts and values.

Readers: `rosbags` (rosbags.rosbag2.Reader on the bag directory *and* on each .mcap file,
typestore = ROS 2 Jazzy + this project's harvester_msgs from msgs/msg + types the Jazzy store
lacks, such as can_msgs/msg/Frame, from the bag's own ros2msg schemas) and `mcap` +
`mcap-ros2-support` (decoding from the schema text embedded in the file).

Usage: check_bag.py BAG_DIR --msg-dir msgs/msg --expect EXPECT.json

EXPECT.json:
  {"topics": {"/topic": count, ...},          # exact per-topic counts (every topic listed)
   "values": [{"topic": "/t", "index": 0, "field": "header.stamp.sec", "value": 1.5,
               "tol": 1e-9}, ...],            # optional; "nan" for NaN, strings compare equal
   "rosbag2_metadata_record": true}           # optional: the MCAP must hold it

Every message is decoded by both readers. Prints one JSON line with what each reader saw and
exits 1 with the list of failures when anything disagrees. Exits 2 when a package is missing.
"""

import argparse
import json
import math
import sys
from pathlib import Path

try:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
except ImportError as exc:  # pragma: no cover - environment problem
    print(
        f"missing Python package ({exc}); install the bag readers with: "
        "pip install rosbags mcap mcap-ros2-support",
        file=sys.stderr,
    )
    sys.exit(2)


def typestore_with(msg_dir: Path):
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"harvester_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def register_bag_types(store, connections):
    """Adds the types the typestore lacks (e.g. can_msgs/msg/Frame) from the ros2msg schema the
    bag carries: so a wrong schema fails here, as it would for any reader of the bag."""
    for conn in connections:
        if conn.msgtype not in store.fielddefs and conn.msgdef.data:
            store.register(get_types_from_msg(conn.msgdef.data, conn.msgtype))


def field_of(msg, dotted: str):
    for part in dotted.split("."):
        msg = msg[int(part)] if part.isdigit() else getattr(msg, part)
    return msg


def same(got, want, tol) -> bool:
    if isinstance(want, str) and want.lower() == "nan":
        return isinstance(got, float) and math.isnan(got)
    if isinstance(want, (int, float)) and not isinstance(want, bool):
        return isinstance(got, (int, float)) and abs(float(got) - float(want)) <= tol
    return got == want


def check_values(reader_name, decoded_by_topic, expect, failures):
    for v in expect.get("values", []):
        msgs = decoded_by_topic.get(v["topic"], [])
        if v["index"] >= len(msgs):
            failures.append(f"{reader_name}: {v['topic']} has no message #{v['index']}")
            continue
        got = field_of(msgs[v["index"]], v["field"])
        if not same(got, v["value"], v.get("tol", 1e-9)):
            failures.append(
                f"{reader_name}: {v['topic']}[{v['index']}].{v['field']} = {got!r}, "
                f"expected {v['value']!r}"
            )


def check_counts(reader_name, counts, expect, failures):
    want = expect["topics"]
    if counts != want:
        failures.append(f"{reader_name}: counts {counts} != expected {want}")


def read_rosbags(path: Path, store, failures, name):
    counts, decoded = {}, {}
    with Reader(path) as reader:
        register_bag_types(store, reader.connections)
        for conn, _t, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            decoded.setdefault(conn.topic, []).append(msg)
        meta_total = reader.message_count
        conn_counts = {}
        for c in reader.connections:
            conn_counts[c.topic] = conn_counts.get(c.topic, 0) + c.msgcount
    total = sum(counts.values())
    if meta_total != total:
        # The silent-0 case of the reference (QoS mismatch) shows up exactly here.
        failures.append(f"{name}: metadata says {meta_total} messages, iterated {total}")
    if conn_counts != counts and total:
        failures.append(f"{name}: connection counts {conn_counts} != iterated {counts}")
    return counts, decoded


def read_mcap(files, failures, expect):
    counts, decoded = {}, {}
    profiles, stats_total, rosbag2_records = set(), 0, 0
    for f in files:
        with open(f, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
            profiles.add(reader.get_header().profile)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                failures.append(f"mcap: {f.name} has no summary statistics")
            else:
                stats_total += summary.statistics.message_count
            for _schema, channel, _message, ros_msg in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
                decoded.setdefault(channel.topic, []).append(ros_msg)
                if "offered_qos_profiles" not in channel.metadata:
                    failures.append(f"mcap: channel {channel.topic} lacks offered_qos_profiles")
            rosbag2_records += sum(1 for m in reader.iter_metadata() if m.name == "rosbag2")
    if profiles != {"ros2"}:
        failures.append(f"mcap: header profiles {profiles}, expected ros2")
    if stats_total != sum(counts.values()):
        failures.append(f"mcap: statistics say {stats_total}, decoded {sum(counts.values())}")
    if expect.get("rosbag2_metadata_record") and rosbag2_records == 0:
        failures.append("mcap: no rosbag2 metadata record")
    # Deduplicate channel-metadata complaints.
    failures[:] = list(dict.fromkeys(failures))
    return counts, decoded


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--msg-dir", type=Path, required=True)
    ap.add_argument("--expect", type=Path, required=True)
    args = ap.parse_args()
    expect = json.loads(args.expect.read_text())
    store = typestore_with(args.msg_dir)
    failures: list[str] = []
    files = sorted(args.bag.glob("*.mcap")) if args.bag.is_dir() else [args.bag]
    report = {}
    try:
        if args.bag.is_dir():
            c, d = read_rosbags(args.bag, store, failures, "rosbags(dir)")
            check_counts("rosbags(dir)", c, expect, failures)
            check_values("rosbags(dir)", d, expect, failures)
            report["rosbags_dir"] = c
        c = {}
        d = {}
        for f in files:
            fc, fd = read_rosbags(f, store, failures, f"rosbags({f.name})")
            for k, n in fc.items():
                c[k] = c.get(k, 0) + n
                d.setdefault(k, []).extend(fd[k])
        check_counts("rosbags(file)", c, expect, failures)
        check_values("rosbags(file)", d, expect, failures)
        report["rosbags_file"] = c
        c, d = read_mcap(files, failures, expect)
        check_counts("mcap_ros2", c, expect, failures)
        check_values("mcap_ros2", d, expect, failures)
        report["mcap_ros2"] = c
    except Exception as exc:  # a reader refusing the bag is a failure, with its reason
        failures.append(f"reader error: {type(exc).__name__}: {exc}")
    report["failures"] = failures
    print(json.dumps(report))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
