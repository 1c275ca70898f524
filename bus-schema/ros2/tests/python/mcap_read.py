"""Reads an MCAP file written by our recorder with the `mcap` and `mcap_ros2` packages.

Usage: mcap_read.py RUN.mcap EXPECTED.json, where the JSON is
{"metadata": {"name": ..., "entries": {...}},
 "messages": [{"topic": ..., "type": ..., "log_time_ns": ..., "value": {...}}, ...]}
in the order written. Checks the header profile, the metadata record, one schema per type
(encoding ros2msg), channel encodings (cdr), and that every message decodes with
mcap_ros2 to the value written. Exit 0 when all agree.
"""

import json
import sys

from ros_values import differences, to_plain

try:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
except ImportError as error:
    print(f"missing Python package ({error}): python3 -m pip install rosbags mcap mcap-ros2-support")
    sys.exit(2)


def main(mcap_path, expected_path):
    with open(expected_path, encoding="utf-8") as file:
        expected = json.load(file)
    failures = []
    with open(mcap_path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        if header.profile != "ros2":
            failures.append(f"profile {header.profile!r} != 'ros2'")
        metadata = [(record.name, dict(record.metadata)) for record in reader.iter_metadata()]
        wanted = (expected["metadata"]["name"], expected["metadata"]["entries"])
        if metadata != [wanted]:
            failures.append(f"metadata {metadata!r} != [{wanted!r}]")
        summary = reader.get_summary()
        schema_names = sorted(schema.name for schema in summary.schemas.values())
        if len(schema_names) != len(set(schema_names)):
            failures.append(f"a schema is written more than once: {schema_names}")
        for schema in summary.schemas.values():
            if schema.encoding != "ros2msg":
                failures.append(f"schema {schema.name} encoding {schema.encoding!r}")
        for channel in summary.channels.values():
            if channel.message_encoding != "cdr":
                failures.append(f"channel {channel.topic} encoding {channel.message_encoding!r}")
        decoded = list(reader.iter_decoded_messages(log_time_order=False))
    if len(decoded) != len(expected["messages"]):
        failures.append(f"{len(decoded)} messages read, {len(expected['messages'])} written")
    for index, ((schema, channel, message, value), wanted) in enumerate(zip(decoded, expected["messages"])):
        where = f"message {index} on {channel.topic}"
        if channel.topic != wanted["topic"] or schema.name != wanted["type"]:
            failures.append(f"{where}: {channel.topic} {schema.name} != {wanted['topic']} {wanted['type']}")
            continue
        if message.log_time != wanted["log_time_ns"] or message.publish_time != wanted["log_time_ns"]:
            failures.append(f"{where}: log time {message.log_time} != {wanted['log_time_ns']}")
        typename = wanted["type"]
        for difference in differences(to_plain(typename, wanted["value"]), to_plain(typename, value)):
            failures.append(f"{where}: {difference}")
    print(f"{len(decoded)} messages, {len(failures)} failures")
    for failure in failures:
        print(failure)
    return 1 if failures or not decoded else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
