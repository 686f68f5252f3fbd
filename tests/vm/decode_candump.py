#!/usr/bin/env python3
"""Decodes a candump -L log of the twin with cantools (independent of the Rust codec).

Messages are matched on their PGN, not the full identifier: the twin's harvester ECU sends
from the address it claimed (ISO 11783-5), which need not be the DBC's 0x80. Address Claimed
frames (PGN 0xEE00) are listed with their source address and NAME. Given the twin's NAME,
`claim_holdoff` lists each address the twin claimed, from its first claim there (a claim that
starts the log's twin traffic, or a move), with the time to the twin's next frame of the
DBC: ISO 11783-5 wants 250 ms at least.

usage: decode_candump.py harvester.dbc candump.log [TWIN_NAME_HEX]  -> one JSON summary on stdout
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
by_pgn = {cantools.j1939.pgn_from_frame_id(m.frame_id): m for m in db.messages}
claims = []
twin_name = int(sys.argv[3], 16) if len(sys.argv) > 3 else None
holdoff = []
twin_seen = False
last_sa = None
status_sources = []  # [source address, frames] runs of HarvesterStatus, in bus order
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
    t = float(parts[0].strip("()"))
    ident, payload = parts[2].split("#", 1)
    if payload.startswith("R") or len(ident) != 8:
        continue
    frame_id = int(ident, 16)
    data = bytes.fromhex(payload)
    pgn = cantools.j1939.pgn_from_frame_id(frame_id)
    if pgn == 0xEE00 and len(data) == 8:
        name, sa = int.from_bytes(data, "little"), frame_id & 0xFF
        claims.append({"sa": sa, "name": name})
        # A claim starts a hold-off when it is the twin's first (before any of its traffic) or
        # moves it to another address; others are answers and defences.
        if name == twin_name and sa != 0xFE:
            before = last_sa if last_sa is not None else (status_sources[-1][0] if status_sources else None)
            if (before is None and not twin_seen) or (before is not None and sa != before):
                holdoff.append({"sa": sa, "t": t, "gap_s": None})
            last_sa = sa
        continue
    msg = by_pgn.get(pgn)
    if msg is None:
        continue
    if msg.senders != ["TWIN"]:
        continue
    twin_seen = True
    for h in holdoff:
        if h["gap_s"] is None:
            h["gap_s"] = round(t - h["t"], 6)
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
        sa = frame_id & 0xFF
        if status_sources and status_sources[-1][0] == sa:
            status_sources[-1][1] += 1
        else:
            status_sources.append([sa, 1])
print(json.dumps({
    "counts": counts,
    "claims": claims,
    "claim_holdoff": holdoff,
    "status_sources": status_sources,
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
