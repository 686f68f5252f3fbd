#!/usr/bin/env python3
"""Decodes a candump -L log of the twin with cantools (independent of the Rust codec).

usage: decode_candump.py harvester.dbc candump.log  -> one JSON summary on stdout
"""
import collections
import json
import sys

import cantools


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


db = cantools.database.load_file(sys.argv[1])
counts = collections.Counter()
bad_crc = collections.Counter()
counter_gaps = collections.Counter()
last_counter = {}
setpoints = []
status = []
undecodable = 0
for line in open(sys.argv[2], errors="replace"):
    parts = line.split()
    if len(parts) != 3 or "#" not in parts[2]:
        continue
    ident, payload = parts[2].split("#", 1)
    if payload.startswith("R") or len(ident) != 8:
        continue
    frame_id = int(ident, 16)
    data = bytes.fromhex(payload)
    try:
        msg = db.get_message_by_frame_id(frame_id)
    except KeyError:
        continue
    if msg.senders != ["TWIN"]:
        continue
    try:
        sig = msg.decode(data, decode_choices=False)
    except Exception:
        undecodable += 1
        continue
    counts[msg.name] += 1
    ck = [s.name for s in msg.signals if s.name.endswith("Checksum")]
    if ck:
        pgn = cantools.j1939.pgn_from_frame_id(frame_id)
        if sig[ck[0]] != crc8_j1850(pgn.to_bytes(3, "little") + data[:7]):
            bad_crc[msg.name] += 1
        cn = [s.name for s in msg.signals if s.name.endswith("Counter")][0]
        c = int(sig[cn])
        if msg.name in last_counter and (c - last_counter[msg.name]) % 16 != 1:
            counter_gaps[msg.name] += 1
        last_counter[msg.name] = c
    if msg.name == "HarvesterSetpoints":
        setpoints.append(sig)
    if msg.name == "HarvesterStatus":
        status.append(sig)
print(json.dumps({
    "counts": counts,
    "bad_crc": bad_crc,
    "counter_gaps": counter_gaps,
    "undecodable": undecodable,
    "frequency_setpoints": sorted({round(s["FrequencySetpoint"], 2) for s in setpoints}),
    "speed_setpoints": sorted({round(s["SpeedSetpoint"], 2) for s in setpoints}),
    "sources": sorted({int(s["SetpointSource"]) for s in setpoints}),
    "fallback_seen": any(int(s["CommandFallback"]) == 1 for s in setpoints),
    "last_setpoints": setpoints[-1] if setpoints else None,
    "draught_range": [min(s["Draught"] for s in status), max(s["Draught"] for s in status)] if status else None,
}))
