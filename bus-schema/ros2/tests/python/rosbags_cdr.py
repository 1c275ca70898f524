"""Checks our CDR bytes against rosbags, for every sample.

Usage: rosbags_cdr.py SAMPLES.json, where the file is a list of
{"type": "pkg/msg/T", "value": {...}, "cdr_hex": "..."} written by the Rust test.
For each sample: rosbags serializes the value and the bytes must equal ours; rosbags
deserializes our bytes and the value must equal the sample. Exit 0 when all agree.
"""

import json
import sys

from ros_values import TYPESTORE, differences, from_plain, to_plain


def main(path):
    with open(path, encoding="utf-8") as file:
        samples = json.load(file)
    failures = []
    for index, sample in enumerate(samples):
        typename, ours = sample["type"], bytes.fromhex(sample["cdr_hex"])
        plain = to_plain(typename, sample["value"])
        theirs = bytes(TYPESTORE.serialize_cdr(from_plain(typename, sample["value"]), typename))
        if theirs != ours:
            failures.append(f"sample {index} {typename}: rosbags {theirs.hex()} != ours {ours.hex()}")
        decoded = to_plain(typename, TYPESTORE.deserialize_cdr(ours, typename))
        for difference in differences(plain, decoded):
            failures.append(f"sample {index} {typename}: rosbags decoded ours differently at {difference}")
    print(f"{len(samples)} samples, {len(failures)} failures")
    for failure in failures:
        print(failure)
    return 1 if failures or not samples else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
