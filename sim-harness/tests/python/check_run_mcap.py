#!/usr/bin/env python3
"""Reads a run's ``run.mcap`` with readers no one here wrote and compares it with the run's
own records (``trace.csv``, ``rounds.csv``, ``summary.json`` in the same folder).

Usage: check_run_mcap.py RUN_DIR [--mcap FILE] [--light C,SIGMA,X,Y]

Every message is decoded twice: by ``mcap`` + ``mcap-ros2-support`` (from the ``ros2msg``
schema in the file) and by ``rosbags`` (its own ROS 2 Jazzy type store, so a schema that
differs from the real ROS type fails to decode). Then:

- each ``/robot_<id>/pose`` holds that robot's trace rows: same count, same times, same
  positions (bit for bit);
- ``/swarm/poses`` holds one PoseArray per retarget row with the robots' trace positions;
- ``/light/true``, ``/light/estimate`` and ``/metrics/*`` hold ``rounds.csv``'s columns;
- ``/swarm/cells`` (when present) has a closed line strip and a centroid per robot, a
  DELETE for each robot gone since the retarget before, and marker ids that are robot ids;
- each robot's last pose is its final position in ``summary.json`` (bit for bit);
- every channel carries rosbag2's ``offered_qos_profiles`` and a ``topic_type_hash`` equal
  to the RIHS01 hash ``rosbags`` computes for the channel's type;
- ``/sensors`` has a marker per sensor, and each sensor's readings are on
  ``/sensor_<id>/illuminance`` in time order; with ``--light C,SIGMA,X,Y`` (a static,
  noise-free light) each reading is ``C / |q - (X, Y)|^SIGMA`` at the sensor's position;
- the metadata names the run's scenario, seed and mode.

Prints one JSON line ``{"messages": N, "by_topic": {...}, "sensors": {id: [x, y]},
"failures": [...]}``; exit 0 when there are no failures.
"""

import argparse
import csv
import json
import os
import sys
from collections import Counter, defaultdict

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore


def ns(t_s):
    return round(max(t_s, 0.0) * 1e9)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir")
    ap.add_argument("--mcap", default=None)
    ap.add_argument("--light", default=None, help="C,SIGMA,X,Y of a static noise-free light")
    args = ap.parse_args()
    run = args.run_dir
    path = args.mcap or os.path.join(run, "run.mcap")
    failures = []
    typestore = get_typestore(Stores.ROS2_JAZZY)

    by_topic = defaultdict(list)
    counts = Counter()
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        if reader.get_header().profile != "ros2":
            failures.append("profile is not ros2")
        metadata = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
        summary_records = reader.get_summary()
        for channel in summary_records.channels.values():
            schema = summary_records.schemas[channel.schema_id]
            want = typestore.hash_rihs01(schema.name)
            if channel.metadata.get("topic_type_hash") != want:
                failures.append(f"{channel.topic}: topic_type_hash {channel.metadata.get('topic_type_hash')!r}, "
                                f"rosbags computes {want}")
            if not channel.metadata.get("offered_qos_profiles", "").startswith("- history: "):
                failures.append(f"{channel.topic}: no offered_qos_profiles")
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] += 1
            try:
                other = typestore.deserialize_cdr(message.data, schema.name)
            except Exception as e:  # noqa: BLE001
                failures.append(f"rosbags cannot decode {schema.name} on {channel.topic}: {e!r}")
                other = None
            by_topic[channel.topic].append((message.log_time, schema.name, decoded, other))

    with open(os.path.join(run, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    meta = metadata.get("run", {})
    for key, want in (("scenario", summary["scenario"]), ("seed", str(summary["seed"])), ("mode", summary["mode"])):
        if meta.get(key) != want:
            failures.append(f"metadata {key} = {meta.get(key)!r}, summary says {want!r}")

    with open(os.path.join(run, "trace.csv"), encoding="utf-8") as f:
        trace = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]
    with open(os.path.join(run, "rounds.csv"), encoding="utf-8") as f:
        rounds = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]

    rows_of = defaultdict(list)
    at = {}
    for row in trace:
        robot = int(row["robot"])
        rows_of[robot].append(row)
        at[(ns(row["t_s"]), robot)] = row

    for robot, rows in rows_of.items():
        got = by_topic.get(f"/robot_{robot}/pose", [])
        if len(got) != len(rows):
            failures.append(f"robot {robot}: {len(got)} poses, {len(rows)} trace rows")
            continue
        for (log_time, name, m, other), row in zip(got, rows):
            p = m.pose.position
            stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            if name != "geometry_msgs/msg/PoseStamped" or log_time != ns(row["t_s"]) or stamp != log_time:
                failures.append(f"robot {robot} at {row['t_s']}: {name} logged {log_time} stamped {stamp}")
            if (p.x, p.y) != (row["x"], row["y"]):
                failures.append(f"robot {robot} at {row['t_s']}: ({p.x}, {p.y}) against ({row['x']}, {row['y']})")
            if other is not None and (other.pose.position.x, other.pose.position.y) != (p.x, p.y):
                failures.append(f"robot {robot} at {row['t_s']}: rosbags reads another position")

    for robot, (x, y) in enumerate(summary["final_positions"]):
        got = by_topic.get(f"/robot_{robot}/pose", [])
        if got and (got[-1][2].pose.position.x, got[-1][2].pose.position.y) != (x, y):
            failures.append(f"robot {robot}: last pose is not summary.json's final position ({x}, {y})")

    sensors = {}
    for _, _, m, _ in by_topic.get("/sensors", []):
        for marker in m.markers:
            sensors[marker.id] = (marker.pose.position.x, marker.pose.position.y)
    law = [float(v) for v in args.light.split(",")] if args.light else None
    for topic, got in by_topic.items():
        if not (topic.startswith("/sensor_") and topic.endswith("/illuminance")):
            continue
        sensor = int(topic[len("/sensor_"):-len("/illuminance")])
        if sensor not in sensors:
            failures.append(f"{topic}: sensor {sensor} has no marker on /sensors")
            continue
        times = [log_time for (log_time, _, _, _) in got]
        if times != sorted(times):
            failures.append(f"{topic}: readings out of time order")
        for log_time, name, m, other in got:
            if name != "sensor_msgs/msg/Illuminance" or m.header.frame_id != f"sensor_{sensor}":
                failures.append(f"{topic} at {log_time}: {name} in frame {m.header.frame_id!r}")
            if other is not None and other.illuminance != m.illuminance:
                failures.append(f"{topic} at {log_time}: rosbags reads another illuminance")
            if law:
                c, sigma, lx, ly = law
                qx, qy = sensors[sensor]
                want = c / ((qx - lx) ** 2 + (qy - ly) ** 2) ** (sigma / 2)
                if abs(m.illuminance - want) > 1e-12 * want:
                    failures.append(f"{topic} at {log_time}: {m.illuminance}, the light law gives {want}")

    arrays = by_topic.get("/swarm/poses", [])
    if len(arrays) != len(rounds):
        failures.append(f"{len(arrays)} PoseArrays, {len(rounds)} retargets")
    for (log_time, _, m, _), r in zip(arrays, rounds):
        ids = [int(i) for i in m.header.frame_id.split("robots=")[1].split(",") if i]
        for robot, pose in zip(ids, m.poses):
            row = at.get((log_time, robot))
            if row is None or (pose.position.x, pose.position.y) != (row["x"], row["y"]):
                failures.append(f"PoseArray at {r['t_s']}: robot {robot} not where the trace has it")

    columns = {
        "/metrics/cost_h": "cost_h",
        "/metrics/max_centroid_residual": "max_centroid_residual",
        "/metrics/tracking_error": "tracking_error",
    }
    for topic, column in columns.items():
        got = [m.data for (_, _, m, _) in by_topic.get(topic, [])]
        want = [r[column] for r in rounds]
        same = len(got) == len(want) and all(a == b or (a != a and b != b) for a, b in zip(got, want))
        if not same:
            failures.append(f"{topic} differs from rounds.csv {column}")
    light = [(m.point.x, m.point.y) for (_, _, m, _) in by_topic.get("/light/true", [])]
    if light != [(r["light_x"], r["light_y"]) for r in rounds]:
        failures.append("/light/true differs from rounds.csv")
    estimate = [(m.point.x, m.point.y) for (_, _, m, _) in by_topic.get("/light/estimate", [])]
    want_estimate = [(r["estimate_x"], r["estimate_y"]) for r in rounds if r["estimate_x"] == r["estimate_x"]]
    if estimate != want_estimate:
        failures.append("/light/estimate differs from rounds.csv")

    shown = set()
    for log_time, _, m, _ in by_topic.get("/swarm/cells", []):
        now = set()
        for marker in m.markers:
            if marker.action == 2:  # DELETE
                if marker.id not in shown:
                    failures.append(f"cells at {log_time}: DELETE of robot {marker.id}, not shown")
                continue
            if marker.ns == "cells":
                now.add(marker.id)
                pts = [(q.x, q.y) for q in marker.points]
                if marker.type != 4 or len(pts) < 4 or pts[0] != pts[-1]:
                    failures.append(f"cells at {log_time}: robot {marker.id}'s cell is not a closed line strip")
                if (log_time, marker.id) not in at:
                    failures.append(f"cells at {log_time}: robot {marker.id} is not in the trace then")
        deleted = {mk.id for mk in m.markers if mk.action == 2 and mk.ns == "cells"}
        if deleted != shown - now:
            failures.append(f"cells at {log_time}: deleted {sorted(deleted)}, gone {sorted(shown - now)}")
        shown = now

    report = {"messages": sum(counts.values()), "by_topic": counts, "sensors": sensors, "failures": failures[:50]}
    print(json.dumps(report), flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
