#!/usr/bin/env python3
"""Cross-checks the Rust CAN codec's golden frames with cantools, in both directions.

usage: can_crosscheck.py harvester.dbc can_golden.json

For every vector: cantools decodes the Rust bytes to the same raw and physical values; cantools
encodes the raw values (and the physical ones where they are in range) to the same bytes
(undefined bits padded with ones, as J1939 sends reserved bits); the checksum is recomputed
here independently (CRC-8 SAE J1850 over PGN LE + bytes 0..6); the PGN follows from the
identifier by cantools.j1939. Exit status 1 on any disagreement.
"""
import json
import sys

import cantools
from cantools import j1939


def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def main():
    db = cantools.database.load_file(sys.argv[1])
    vectors = json.load(open(sys.argv[2]))["vectors"]
    errors = []
    assert crc8_j1850(b"123456789") == 0x4B
    for i, v in enumerate(vectors):
        frame_id = int(v["frame_id"], 16)
        data = bytes.fromhex(v["data"])
        msg = db.get_message_by_frame_id(frame_id)
        where = f"vector {i} {v['message']}"
        if msg.name != v["message"] or not msg.is_extended_frame:
            errors.append(f"{where}: cantools finds {msg.name}, extended={msg.is_extended_frame}")
            continue
        if j1939.pgn_from_frame_id(frame_id) != v["pgn"]:
            errors.append(f"{where}: PGN {j1939.pgn_from_frame_id(frame_id)} != {v['pgn']}")
        # Rust -> cantools: decode.
        raw = msg.decode(data, decode_choices=False, scaling=False)
        if raw != v["raw"]:
            errors.append(f"{where}: raw decode {raw} != {v['raw']}")
        phys = msg.decode(data, decode_choices=False, scaling=True)
        for k, want in v["physical"].items():
            if abs(phys[k] - want) > 1e-9 * (1 + abs(want)):
                errors.append(f"{where}: {k} decodes to {phys[k]}, Rust says {want}")
        # cantools -> Rust: encode.
        enc = msg.encode(v["raw"], scaling=False, padding=True, strict=False)
        if enc != data:
            errors.append(f"{where}: cantools encodes raw to {enc.hex()} != {data.hex()}")
        if v["physical_in_range"]:
            enc = msg.encode(v["physical"], scaling=True, padding=True, strict=True)
            if enc != data:
                errors.append(f"{where}: cantools encodes physical to {enc.hex()} != {data.hex()}")
        # Checksum, independently.
        names = [s.name for s in msg.signals if s.name.endswith("Checksum")]
        if names:
            want = crc8_j1850(v["pgn"].to_bytes(3, "little") + data[:7])
            if raw[names[0]] != want:
                errors.append(f"{where}: checksum {raw[names[0]]:#04x}, CRC-8 J1850 gives {want:#04x}")
    for e in errors:
        print("MISMATCH", e)
    if errors:
        sys.exit(1)
    print(f"{len(vectors)} vectors agree with cantools {cantools.__version__}")


if __name__ == "__main__":
    main()
