#!/usr/bin/env python3
"""What ``ros2 node list`` / ``ros2 topic list -t`` / ``ros2 topic echo`` would see of a
ROS 2 domain carried by rmw_zenoh, as a stranger on the Zenoh network (PyPI
``eclipse-zenoh`` 1.10.x; ``rosbags`` 0.11 for CDR and RIHS01 type hashes).

It knows only rmw_zenoh's wire format:

- liveliness tokens ``@ros2_lv/<domain>/<session id>/<node id>/<entity id>/<kind>/
  <enclave>/<namespace>/<node name>[/<topic>/<dds type>/<type hash>/<qos>]`` with kind
  NN (node), MP / MS (publisher / subscription), SS / SC (service server / client) and
  every ``/`` of a name replaced by ``%``;
- topic samples on ``<domain>/<topic without leading '/'>/<pkg>::msg::dds_::<Type>_/
  RIHS01_<hex>``: CDR payload with its encapsulation header, and a 33-byte attachment
  (sequence i64 LE, source timestamp i64 LE ns since the Unix epoch, 0x10, 16-byte GID).

It queries the tokens present (and subscribes, with history, to those declared later),
subscribes ``<domain>/**`` for ``--seconds`` (or until every ``--expect-topic`` has a
publisher token and ``--until-samples`` samples), and checks each sample: the key parses,
the type is known and its hash is rosbags' RIHS01 hash, the payload decodes, the
attachment is 33 bytes with 0x10 at byte 16, sequences of one GID increase by exactly one
(a jump is counted in ``gaps``, not a failure: a late subscriber misses samples; a repeat
or a step back is a failure) and the source timestamp is within 60 s of now.

Prints one JSON line ``{"nodes": ["/robot_0/robot_0_base", ...], "topics": {"/robot_0/pose":
{"type": "geometry_msgs/msg/PoseStamped", "publishers": 1, "subscribers": 0, "samples": 12,
"last": {...}}, ...}, "gaps": N, "failures": [...]}`` and exits 0 iff there are no
failures (1 otherwise). ``last`` is the last decoded message as plain JSON (non-finite
floats as the strings "nan", "inf", "-inf"); a topic seen only in tokens has
``"samples": 0, "last": null``.
"""

import argparse
import dataclasses
import json
import math
import re
import signal
import struct
import sys
import threading
import time

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

ATTACHMENT_LEN = 33
GID_MARKER = 0x10
MAX_CLOCK_SKEW_NS = 60 * 1_000_000_000
KINDS = {"NN", "MP", "MS", "SS", "SC"}
DDS_TYPE = re.compile(r"^([A-Za-z0-9_]+)::(msg|srv|action)::dds_::([A-Za-z0-9_]+)_$")
TYPE_HASH = re.compile(r"^RIHS01_[0-9a-f]{64}$")
MAX_FAILURES = 100


def ros_type(dds):
    """``pkg::msg::dds_::Type_`` -> ``pkg/msg/Type`` (None if it is not that shape)."""
    m = DDS_TYPE.match(dds)
    return f"{m.group(1)}/{m.group(2)}/{m.group(3)}" if m else None


def unmangle(name):
    return name.replace("%", "/")


def parse_token(key, domain):
    """A liveliness token as a dict, or None if it is not rmw_zenoh's shape."""
    parts = key.split("/")
    if len(parts) < 9 or parts[0] != "@ros2_lv" or parts[1] != str(domain):
        return None
    kind = parts[5]
    if kind not in KINDS:
        return None
    token = {
        "kind": kind,
        "zid": parts[2],
        "node_id": parts[3],
        "entity_id": parts[4],
        "enclave": unmangle(parts[6]),
        "namespace": unmangle(parts[7]),
        "node": parts[8],
    }
    if kind == "NN":
        return token if len(parts) == 9 else None
    if len(parts) != 13:
        return None
    token.update({
        "topic": unmangle(parts[9]),
        "dds_type": parts[10],
        "type": ros_type(parts[10]),
        "type_hash": parts[11],
        "qos": parts[12],
    })
    return token


def to_json(value):
    """A decoded rosbags message (dataclasses, numpy arrays) as plain JSON values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_json(getattr(value, f.name))
                for f in dataclasses.fields(value) if not f.name.startswith("__")}
    if isinstance(value, np.ndarray):
        return [to_json(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return to_json(value.item())
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


class Graph:
    def __init__(self, domain, typestore):
        self.lock = threading.Lock()
        self.domain = domain
        self.typestore = typestore
        self.tokens = {}  # key -> parsed token (alive)
        self.topics = {}  # topic -> {"types": set, "samples": int, "last": decoded message}
        self.last_sequence = {}  # gid -> last sequence seen
        self.gaps = 0
        self.failures = []
        self._failure_set = set()
        self._hashes = {}

    def fail(self, text):
        """Records a failure once (the lock held)."""
        if text not in self._failure_set and len(self.failures) < MAX_FAILURES:
            self._failure_set.add(text)
            self.failures.append(text)

    def type_hash(self, typename):
        if typename not in self._hashes:
            try:
                self._hashes[typename] = self.typestore.hash_rihs01(typename)
            except Exception:  # noqa: BLE001 - not in the store
                self._hashes[typename] = None
        return self._hashes[typename]

    def on_token(self, key, alive):
        with self.lock:
            if not alive:
                self.tokens.pop(key, None)
                return
            token = parse_token(key, self.domain)
            if token is None:
                self.fail(f"liveliness token not in rmw_zenoh's shape: {key}")
                return
            self.tokens[key] = token
            if token["kind"] in ("MP", "MS"):
                typename = token["type"]
                if typename is None or token["dds_type"].split("::")[1] != "msg":
                    self.fail(f"{token['topic']}: token type {token['dds_type']} is not a message type")
                elif self.type_hash(typename) is None:
                    self.fail(f"{token['topic']}: token type {typename} is unknown to rosbags")
                elif self.type_hash(typename) != token["type_hash"]:
                    self.fail(f"{token['topic']}: token type hash {token['type_hash']} of {typename} "
                              f"is not rosbags' {self.type_hash(typename)}")

    def on_sample(self, sample):
        key = str(sample.key_expr)
        now_ns = time.time_ns()
        with self.lock:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            parts = key.split("/")
            if len(parts) < 4 or parts[0] != str(self.domain) or not TYPE_HASH.match(parts[-1]):
                self.fail(f"sample key is not a ROS 2 topic key: {key}")
                return
            topic = "/" + "/".join(parts[1:-2])
            self.check_attachment(topic, sample.attachment, now_ns)
            typename = ros_type(parts[-2])
            if typename is None or parts[-2].split("::")[1] != "msg":
                self.fail(f"{topic}: sample type {parts[-2]} is not a message type")
                return
            expected_hash = self.type_hash(typename)
            if expected_hash is None:
                self.fail(f"{topic}: sample type {typename} is unknown to rosbags")
                return
            if parts[-1] != expected_hash:
                self.fail(f"{topic}: sample type hash {parts[-1]} of {typename} is not rosbags' {expected_hash}")
                return
            try:
                msg = self.typestore.deserialize_cdr(sample.payload.to_bytes(), typename)
            except Exception as e:  # noqa: BLE001 - bad CDR
                self.fail(f"{topic}: payload does not decode as {typename}: {e}")
                return
            entry = self.topics.setdefault(topic, {"types": set(), "samples": 0, "last": None})
            entry["types"].add(typename)
            entry["samples"] += 1
            entry["last"] = msg  # rendered to JSON in report()

    def check_attachment(self, topic, att, now_ns):
        """rmw_zenoh's 33-byte attachment (the lock held): shape, sequence, timestamp."""
        att = att.to_bytes() if att is not None else None
        if att is None:
            self.fail(f"{topic}: sample without an attachment")
            return
        if len(att) != ATTACHMENT_LEN or att[16] != GID_MARKER:
            self.fail(f"{topic}: attachment is {len(att)} bytes, not 33 with 0x10 at byte 16")
            return
        sequence, stamp_ns = struct.unpack_from("<qq", att, 0)
        gid = att[17:33]
        last = self.last_sequence.get(gid)
        if last is not None:
            if sequence <= last:
                self.fail(f"{topic}: sequence of publisher {gid.hex()} did not increase ({last} then {sequence})")
            elif sequence > last + 1:
                self.gaps += sequence - last - 1
        self.last_sequence[gid] = sequence if last is None else max(last, sequence)
        if abs(now_ns - stamp_ns) > MAX_CLOCK_SKEW_NS:
            self.fail(f"{topic}: source timestamp {stamp_ns} is more than 60 s from now")

    def publishers(self, topic):
        return sum(1 for t in self.tokens.values() if t["kind"] == "MP" and t["topic"] == topic)

    def done(self, expected, n):
        with self.lock:
            return all(self.topics.get(t, {}).get("samples", 0) >= n and self.publishers(t) > 0
                       for t in expected)

    def report(self, expected):
        with self.lock:
            nodes = sorted({
                (t["namespace"].rstrip("/") + "/" + t["node"])
                for t in self.tokens.values() if t["kind"] == "NN"
            })
            names = set(self.topics)
            names.update(t["topic"] for t in self.tokens.values() if t["kind"] in ("MP", "MS"))
            topics = {}
            for name in sorted(names):
                graph_types = {t["type"] for t in self.tokens.values()
                               if t["kind"] in ("MP", "MS") and t["topic"] == name}
                entry = self.topics.get(name, {"types": set(), "samples": 0, "last": None})
                types = sorted(graph_types | entry["types"])
                if len(types) > 1:
                    self.fail(f"{name}: more than one type: {', '.join(str(t) for t in types)}")
                topics[name] = {
                    "type": types[0] if len(types) == 1 else types,
                    "publishers": self.publishers(name),
                    "subscribers": sum(1 for t in self.tokens.values()
                                       if t["kind"] == "MS" and t["topic"] == name),
                    "samples": entry["samples"],
                    "last": None if entry["last"] is None else to_json(entry["last"]),
                }
            for name in expected:
                graph_types = {t["type"] for t in self.tokens.values() if t["kind"] == "MP" and t["topic"] == name}
                sample_types = self.topics.get(name, {"types": set()})["types"]
                if not graph_types:
                    self.fail(f"{name}: expected topic has no publisher in the graph")
                if not sample_types:
                    self.fail(f"{name}: expected topic has no samples")
                if graph_types and sample_types and graph_types != sample_types:
                    self.fail(f"{name}: graph type {sorted(graph_types)} differs from sample type {sorted(sample_types)}")
            return {"nodes": nodes, "topics": topics, "gaps": self.gaps, "failures": list(self.failures)}


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--connect", required=True, help="Zenoh router endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    p.add_argument("--seconds", type=float, default=3.0, help="how long to listen, s (default 3)")
    p.add_argument("--expect-topic", action="append", default=[], metavar="NAME",
                   help="a topic that must have a publisher and samples, e.g. /robot_0/pose (repeatable)")
    p.add_argument("--until-samples", type=int, default=1, metavar="N",
                   help="stop early once every expected topic has N samples (default 1)")
    args = p.parse_args(argv)
    expected = ["/" + t.strip("/") for t in args.expect_topic]

    typestore = get_typestore(Stores.ROS2_JAZZY)
    graph = Graph(args.domain, typestore)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    try:
        session = zenoh.open(conf)
    except Exception as e:  # noqa: BLE001 - no router
        print(json.dumps({"nodes": [], "topics": {}, "gaps": 0,
                          "failures": [f"cannot open a zenoh session: {e}"]}), flush=True)
        return 1

    deadline = time.monotonic() + args.seconds
    lv_key = f"@ros2_lv/{args.domain}/**"

    def on_token(sample):
        try:
            graph.on_token(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
        except Exception as e:  # noqa: BLE001
            with graph.lock:
                graph.fail(f"liveliness handling raised {e!r}")

    def on_sample(sample):
        try:
            graph.on_sample(sample)
        except Exception as e:  # noqa: BLE001
            with graph.lock:
                graph.fail(f"sample handling raised {e!r}")

    try:
        lv_sub = session.liveliness().declare_subscriber(lv_key, on_token, history=True)
        data_sub = session.declare_subscriber(f"{args.domain}/**", on_sample)
        replies = session.liveliness().get(lv_key, timeout=max(1.0, min(args.seconds, 5.0)))
        for reply in replies:
            if reply.ok is not None:
                graph.on_token(str(reply.ok.key_expr), True)
            if stop.is_set():
                break
        while not stop.is_set() and time.monotonic() < deadline:
            if expected and graph.done(expected, args.until_samples):
                break
            stop.wait(0.02)
        for entity in (data_sub, lv_sub):
            entity.undeclare()
    finally:
        report = graph.report(expected)
        try:
            session.close()
        except Exception:  # noqa: BLE001
            pass
    print(json.dumps(report), flush=True)
    return 0 if not report["failures"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
