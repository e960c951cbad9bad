#!/usr/bin/env python3
"""Reads a metrics folder of cider_continual --tensorboard with the standard library only.

The event file: every record's two masked CRC-32Cs (length and data) are checked, every record is
decoded from the protobuf wire format by hand (Event: wall_time 1, step 2, file_version 3,
summary 5; Summary.Value: tag 1, simple_value 2), the first must hold file version brain.Event:2,
and no (tag, step) may appear twice. metrics.jsonl: every whole line parses, no (tag, step)
twice, and its values are the event file's (as 32-bit floats).

Usage: check_events.py FOLDER [--partial]     a folder (--partial: a record or line cut short at
                                              the end is allowed, as a kill leaves)
       check_events.py FOLDER --same-as REF   and its values equal those of REF, wall times and
                                              the */wall_seconds tags aside
Exit status 0 when every check holds, 1 otherwise (with the reason).
"""
import json
import pathlib
import struct
import sys


def crc_table():
    table = []
    for byte in range(256):
        r = byte
        for _ in range(8):
            r = (r >> 1) ^ 0x82F63B78 if r & 1 else r >> 1
        table.append(r)
    return table


TABLE = crc_table()


def masked_crc32c(data):
    r = 0xFFFFFFFF
    for b in data:
        r = TABLE[(r ^ b) & 0xFF] ^ (r >> 8)
    c = r ^ 0xFFFFFFFF
    return (((c >> 15) | (c << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def varint(buf, i):
    value = shift = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def fields(buf):
    i = 0
    while i < len(buf):
        key, i = varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = varint(buf, i)
        elif wire == 1:
            value, i = buf[i:i + 8], i + 8
        elif wire == 2:
            n, i = varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wire == 5:
            value, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        yield number, wire, value


def decode_event(buf):
    event = {"wall_time": 0.0, "step": 0, "file_version": None, "values": []}
    for number, wire, value in fields(buf):
        if number == 1 and wire == 1:
            event["wall_time"] = struct.unpack("<d", value)[0]
        elif number == 2 and wire == 0:
            event["step"] = value - (1 << 64) if value >= 1 << 63 else value
        elif number == 3 and wire == 2:
            event["file_version"] = value.decode()
        elif number == 5 and wire == 2:
            for n2, w2, v2 in fields(value):
                if (n2, w2) != (1, 2):
                    raise ValueError("a summary field other than value")
                tag, x = None, None
                for n3, w3, v3 in fields(v2):
                    if n3 == 1 and w3 == 2:
                        tag = v3.decode()
                    elif n3 == 2 and w3 == 5:
                        x = struct.unpack("<f", v3)[0]
                if tag is None or x is None:
                    raise ValueError("a summary value without a tag or a simple_value")
                event["values"].append((tag, x))
    return event


def fail(message):
    print("check_events:", message)
    sys.exit(1)


def read_event_file(path, partial):
    data = path.read_bytes()
    events, at = [], 0
    while at < len(data):
        if len(data) - at < 12 or len(data) - at < 16 + struct.unpack("<Q", data[at:at + 8])[0]:
            if not partial:
                fail(f"{path}: a record cut short at offset {at}")
            print(f"check_events: {path.name}: the last {len(data) - at} bytes are a record cut short (a kill mid-write)")
            break
        header = data[at:at + 8]
        (n,) = struct.unpack("<Q", header)
        if struct.unpack("<I", data[at + 8:at + 12])[0] != masked_crc32c(header):
            fail(f"{path}: the length CRC of the record at offset {at} does not match")
        body = data[at + 12:at + 12 + n]
        if struct.unpack("<I", data[at + 12 + n:at + 16 + n])[0] != masked_crc32c(body):
            fail(f"{path}: the data CRC of the record at offset {at} does not match")
        events.append(decode_event(body))
        at += 16 + n
    if not events:
        return {}
    if events[0]["file_version"] != "brain.Event:2":
        fail(f"{path}: the first record is not the file version: {events[0]}")
    values = {}
    for e in events[1:]:
        if e["file_version"] is not None or not e["values"]:
            fail(f"{path}: a record after the first is not a summary of scalars: {e}")
        for tag, x in e["values"]:
            if (tag, e["step"]) in values:
                fail(f"{path}: {tag} at step {e['step']} appears twice")
            values[(tag, e["step"])] = x
    return values


def read_jsonl(path, partial):
    values = {}
    text = path.read_text() if path.exists() else ""
    lines = text.split("\n")
    if lines[-1] and not partial:
        fail(f"{path}: the last line is cut short")
    for line in lines[:-1]:
        r = json.loads(line)
        key = (r["tag"], r["step"])
        if key in values:
            fail(f"{path}: {key[0]} at step {key[1]} appears twice")
        values[key] = r["value"]
    return values


def read_folder(folder, partial):
    files = sorted(folder.glob("events.out.tfevents.*"))
    if len(files) != 1:
        fail(f"{folder}: {len(files)} event files, expected 1")
    events = read_event_file(files[0], partial)
    lines = read_jsonl(folder / "metrics.jsonl", partial)
    # The two files are flushed one after the other: after a kill one may hold a point more.
    common = events.keys() & lines.keys()
    extra = (events.keys() | lines.keys()) - common
    if extra and not partial:
        fail(f"{folder}: values in one file only: {sorted(extra)[:5]}")
    for key in common:
        v = lines[key]
        if v is not None and struct.unpack("<f", struct.pack("<f", v))[0] != events[key]:
            fail(f"{folder}: {key} is {events[key]} in the event file, {v} in metrics.jsonl")
    return events


def main(argv):
    if not argv:
        fail(__doc__)
    folder = pathlib.Path(argv[0])
    partial = "--partial" in argv
    values = read_folder(folder, partial)
    markers = sorted(step for tag, step in values if tag == "stage/completed")
    print(f"check_events: {folder}: {len(values)} values, stages ended {markers}")
    if "--same-as" in argv:
        ref = read_folder(pathlib.Path(argv[argv.index("--same-as") + 1]), False)
        strip = lambda d: {k: v for k, v in d.items() if not k[0].endswith("wall_seconds")}
        a, b = strip(values), strip(ref)
        if a != b:
            diff = sorted(set(a.items()) ^ set(b.items()))[:8]
            fail(f"{folder}: {len(a)} values, the reference {len(b)}; differing: {diff}")
        print("check_events: the same values as the reference (wall times aside)")


if __name__ == "__main__":
    main(sys.argv[1:])
