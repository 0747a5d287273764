"""REP 2011 type hashes (RIHS01) of .msg files, written from the REP and rosidl's
rosidl_generator_type_description, without ROS 2 installed and without reading
spiralwatch's Rust implementation (src/daemon/ros2/type_hash.rs): a second, independent
computation for tests/ros2_hashes.rs.

Usage: type_hash.py MSG_DIR [PACKAGE]

Checks itself first against hashes ROS 2 Jazzy publishes for standard types (exit 1 if
one differs), then prints "pkg/msg/Name RIHS01_<hex>" for every MSG_DIR/*.msg of
PACKAGE (default spiral_msgs), sorted by name. Standard library only.

The hash is sha256 over the JSON of the type description with default values removed:
{"type_description": {"type_name", "fields": [{"name", "type": {"type_id", "capacity",
"string_capacity", "nested_type_name"}}]}, "referenced_type_descriptions": [...]},
every referenced type (transitively) sorted by name, json.dumps with separators
(", ", ": "). Field type ids are those of type_description_interfaces/FieldType:
scalars 1..22, +48 for a fixed array, +96 for a bounded sequence, +144 for an
unbounded sequence. Comments and constants do not enter it.
"""

import hashlib
import json
import os
import re
import sys

NESTED = 1
PRIMITIVES = {
    "int8": 2, "uint8": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "char": 13,
    "bool": 15, "byte": 16, "string": 17, "wstring": 18,
}
ARRAY, BOUNDED_SEQUENCE, UNBOUNDED_SEQUENCE = 48, 96, 144
BOUNDED_STRING, BOUNDED_WSTRING = 21, 22

# Field lines of standard types as ROS 2 Jazzy ships them, and their published hashes.
STANDARD = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/String": "string data\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "diagnostic_msgs/msg/KeyValue": "string key\nstring value\n",
    "diagnostic_msgs/msg/DiagnosticStatus":
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\n"
        "string message\nstring hardware_id\nKeyValue[] values\n",
    "diagnostic_msgs/msg/DiagnosticArray": "std_msgs/Header header\nDiagnosticStatus[] status\n",
}
PUBLISHED = {
    "std_msgs/msg/String":
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "builtin_interfaces/msg/Time":
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    "std_msgs/msg/Header":
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    "diagnostic_msgs/msg/DiagnosticArray":
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
}


def parse(type_name, text):
    """(fields, nested type names) of a .msg text; fields are (name, type dict)."""
    package = type_name.split("/")[0]
    fields, nested = [], []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise ValueError(f"{type_name}: cannot read {line!r}")
        ty, rest = parts
        name = rest.split()[0]
        if "=" in name or rest[len(name):].strip().startswith("="):
            continue  # a constant
        m = re.fullmatch(r"([A-Za-z0-9_/]+?)(?:<=(\d+))?(\[(<=)?(\d*)\])?", ty)
        if not m:
            raise ValueError(f"{type_name}: cannot read type {ty!r}")
        base, str_bound, arr, arr_bounded, arr_n = m.groups()
        capacity, string_capacity, nested_name = 0, 0, ""
        if base in PRIMITIVES:
            tid = PRIMITIVES[base]
            if str_bound:
                tid = BOUNDED_STRING if base == "string" else BOUNDED_WSTRING
                string_capacity = int(str_bound)
        else:
            tid = NESTED
            pkg, _, short = base.rpartition("/")
            nested_name = f"{pkg or package}/msg/{short}"
            nested.append(nested_name)
        if arr is not None:
            if arr_bounded:
                tid += BOUNDED_SEQUENCE
                capacity = int(arr_n)
            elif arr_n:
                tid += ARRAY
                capacity = int(arr_n)
            else:
                tid += UNBOUNDED_SEQUENCE
        fields.append({"name": name, "type": {
            "type_id": tid, "capacity": capacity, "string_capacity": string_capacity,
            "nested_type_name": nested_name}})
    return fields, nested


def type_hash(name, texts):
    """RIHS01 hash of `name`, with `texts` holding the .msg text of every type."""
    fields, nested = parse(name, texts[name])
    seen, todo = {}, list(nested)
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        if t not in texts:
            raise ValueError(f"{name} references {t}, whose definition is missing")
        f, n = parse(t, texts[t])
        seen[t] = f
        todo.extend(n)
    desc = {
        "type_description": {"type_name": name, "fields": fields},
        "referenced_type_descriptions": [
            {"type_name": t, "fields": seen[t]} for t in sorted(seen)],
    }
    text = json.dumps(desc, ensure_ascii=True, separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


def main():
    msg_dir = sys.argv[1]
    package = sys.argv[2] if len(sys.argv) > 2 else "spiral_msgs"
    texts = dict(STANDARD)
    for name, want in PUBLISHED.items():
        got = type_hash(name, texts)
        if got != want:
            print(f"self-check failed for {name}: {got}, Jazzy publishes {want}",
                  file=sys.stderr)
            sys.exit(1)
    ours = []
    for f in sorted(os.listdir(msg_dir)):
        if f.endswith(".msg"):
            name = f"{package}/msg/{f[:-4]}"
            with open(os.path.join(msg_dir, f)) as fh:
                texts[name] = fh.read()
            ours.append(name)
    for name in ours:
        print(name, type_hash(name, texts))


if __name__ == "__main__":
    main()
