"""Checks our type metadata against rosbags' Jazzy typestore.

Usage: rosbags_types.py TYPES.json, where the file is a list of
{"type": "pkg/msg/T", "type_hash": "RIHS01_...", "ros2msg": "..."} written by the Rust
test. For each type, rosbags' `hash_rihs01` and `generate_msgdef(ros_version=2)` must
give the same hash and schema text. Exit 0 when all agree.
"""

import json
import sys

from ros_values import TYPESTORE


def main(path):
    with open(path, encoding="utf-8") as file:
        types = json.load(file)
    failures = []
    for entry in types:
        typename = entry["type"]
        theirs_hash = TYPESTORE.hash_rihs01(typename)
        if theirs_hash != entry["type_hash"]:
            failures.append(f"{typename}: rosbags hash {theirs_hash} != ours {entry['type_hash']}")
        theirs_text = TYPESTORE.generate_msgdef(typename, ros_version=2)[0]
        if theirs_text != entry["ros2msg"]:
            failures.append(f"{typename}: rosbags schema text\n{theirs_text}\n!= ours\n{entry['ros2msg']}")
    print(f"{len(types)} types, {len(failures)} failures")
    for failure in failures:
        print(failure)
    return 1 if failures or not types else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
