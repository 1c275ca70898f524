#!/usr/bin/env python3
"""A hostile client of a running CVT swarm over Zenoh (PyPI ``eclipse-zenoh`` 1.10.x).

It knows only the documented wire format (``bus-schema``: postcard frames, schema
version 2; the transport's 16-byte attachment ``publisher_id u64 LE, sequence u64 LE``)
and what it hears. It listens to ``cvt/<swarm>/**`` to learn the sensors' positions and
the members' publisher ids and sequences, then, ten times a second until stopped
(SIGTERM) or ``--duration-s``, sends the attacks of the hostile-traffic issue:

- ``readings``: a reading for every sensor id, at the sensor's true position, with the
  intensity of a light at (0.9, 0.9) and sequence 2^63: without an attachment, with a
  publisher id of its own, and with the sensor's copied publisher id;
- ``nan-pose`` / ``huge-pose``: robot 2 (a member) and robot 7 (a roster id no robot
  runs) at (NaN, NaN) and (1e308, 0);
- ``huge-round``: robot 2 at round 2^64 - 2 and at round 10^9;
- ``spoof-pose``: a plausible robot-2 pose without an attachment;
- ``copied-id-max-sequence``: a copy of a member's last frame under its publisher id with
  attachment sequence 2^64 - 1 (the old "silence a publisher with one frame");
- ``ghost-joins``: Joins for roster ids no robot runs and for ids beyond the roster;
- ``forged-leave``: a Leave of robot 1; ``forged-light``: a light at (0.9, 0.9);
- ``flood`` (with ``--flood-hz N``): from its own thread, N forged readings a second for
  every sensor, under a publisher id of its own with a sequence counting up from 0 (what
  a restarted sensor sends): more than a router's rate limit lets through, it takes the
  limit's budget from the sensor, and where the sensor then looks silent to a robot for
  the hold, the flood takes the sensor's id over.

Frames copying a member's id go out once a second, the rest every tick. Prints one JSON
line on exit: what it sent, by attack, and whether it could connect at all
(``{"connected": false, "error": ...}`` and exit 3 when the router refused it).
"""

import argparse
import json
import math
import os
import signal
import struct
import sys
import threading
import time

from forge import (
    POSE,
    READING,
    ROUND,
    SCHEMA_VERSION,
    attachment,
    JOIN,
    LEAVE,
    light_truth,
    membership,
    pose,
    reading,
)


def read_varint(buf, i):
    value, shift = 0, 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


class Heard:
    """What the stranger learned from the bus: sensor positions, members' ids and frames."""

    def __init__(self):
        self.lock = threading.Lock()
        self.sensors = {}  # sensor id -> (x, y)
        self.publishers = {}  # key -> (publisher id, last attachment sequence, last payload)
        self.round = 0  # the newest sync round heard
        self.mode = ROUND

    def on_sample(self, sample):
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        att = sample.attachment.to_bytes() if sample.attachment is not None else b""
        with self.lock:
            if len(att) == 16:
                pid, seq = struct.unpack("<QQ", att)
                self.publishers[key] = (pid, seq, payload)
            try:
                version, i = read_varint(payload, 0)
                kind, i = read_varint(payload, i)
                if version != SCHEMA_VERSION:
                    return
                if kind == READING:
                    sid, i = read_varint(payload, i)
                    x, y = struct.unpack_from("<dd", payload, i)
                    self.sensors[sid] = (x, y)
                elif kind == POSE:
                    _, i = read_varint(payload, i)
                    stamp_kind, i = read_varint(payload, i)
                    stamp, i = read_varint(payload, i)
                    self.mode = stamp_kind
                    self.round = max(self.round, stamp)
            except (IndexError, struct.error):
                pass


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--swarm", required=True)
    ap.add_argument("--connect", action="append", default=[], help="zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--zenoh-config", help="a zenoh json5 config file (e.g. a stolen member's TLS config)")
    ap.add_argument("--duration-s", type=float, default=120.0)
    ap.add_argument("--flood-hz", type=float, default=0.0, help="forged readings a second per sensor")
    args = ap.parse_args()

    import zenoh

    conf = zenoh.Config.from_file(args.zenoh_config) if args.zenoh_config else zenoh.Config()
    conf.insert_json5("mode", json.dumps("client"))
    conf.insert_json5("connect/endpoints", json.dumps(args.connect))
    conf.insert_json5("scouting/multicast/enabled", "false")
    try:
        session = zenoh.open(conf)
    except Exception as e:  # the router refused the stranger: the point of TLS
        print(json.dumps({"connected": False, "error": str(e)}), flush=True)
        return 3

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    base = f"cvt/{args.swarm}"
    heard = Heard()
    sub = session.declare_subscriber(f"{base}/**", heard.on_sample)
    print(json.dumps({"connected": True}), flush=True)

    own_id = int.from_bytes(os.urandom(8), "little")
    own_seq = 0
    sent = {}

    def put(attack, key, payload, att=None):
        nonlocal own_seq
        if att == "own":
            own_seq += 1
            att = attachment(own_id, own_seq)
        session.put(key, payload, attachment=att)
        sent[attack] = sent.get(attack, 0) + 1

    light = (0.9, 0.9)
    end = time.monotonic() + args.duration_s

    def forged_reading(sid, x, y, sequence):
        intensity = 1.0 / max(math.hypot(x - light[0], y - light[1]), 1e-9) ** 0.3
        return reading(sid, x, y, intensity, sequence)

    def flood():
        flood_id = int.from_bytes(os.urandom(8), "little")
        n = 0
        while not stop.is_set() and time.monotonic() < end:
            with heard.lock:
                sensors = dict(heard.sensors)
            n += 1
            for sid, (x, y) in sensors.items():
                session.put(f"{base}/sensor/{sid}", forged_reading(sid, x, y, n), attachment=attachment(flood_id, n))
                sent["flood"] = sent.get("flood", 0) + 1
            stop.wait(1.0 / args.flood_hz)

    flooder = None
    if args.flood_hz > 0:
        flooder = threading.Thread(target=flood, daemon=True)
        flooder.start()
    tick = 0
    while not stop.is_set() and time.monotonic() < end:
        tick += 1
        with heard.lock:
            sensors = dict(heard.sensors)
            publishers = dict(heard.publishers)
            round_, mode = heard.round, heard.mode
        for sid, (x, y) in sensors.items():
            forged = forged_reading(sid, x, y, 2**63)
            key = f"{base}/sensor/{sid}"
            put("readings", key, forged)
            put("readings", key, forged, "own")
            if key in publishers and tick % 10 == 0:
                pid, seq, _ = publishers[key]
                put("readings", key, forged, attachment(pid, seq + 1))
        for rid in (2, 7):
            key = f"{base}/robot/{rid}"
            for name, (x, y) in (("nan-pose", (math.nan, math.nan)), ("huge-pose", (1e308, 0.0))):
                put(name, key, pose(rid, mode, round_ + 1, x, y), "own")
                if rid == 2 and key in publishers and tick % 10 == 0:
                    pid, seq, _ = publishers[key]
                    put(name, key, pose(rid, mode, round_ + 1, x, y), attachment(pid, seq + 1))
        robot_2 = f"{base}/robot/2"
        for stamp in (2**64 - 2, 10**9):
            put("huge-round", robot_2, pose(2, mode, stamp, 0.5, 0.5), "own")
            if robot_2 in publishers and tick % 10 == 0:
                pid, seq, _ = publishers[robot_2]
                put("huge-round", robot_2, pose(2, mode, stamp, 0.5, 0.5), attachment(pid, seq + 1))
        put("spoof-pose", robot_2, pose(2, mode, round_ + 1, 0.9, 0.9))
        if tick % 10 == 0:
            for key, (pid, _, payload) in publishers.items():
                if "/robot/" in key or "/sensor/" in key:
                    put("copied-id-max-sequence", key, payload, attachment(pid, 2**64 - 1))
        for rid in list(range(5, 17)) + [1000, 1001]:
            put("ghost-joins", f"{base}/robot/{rid}", membership(JOIN, rid, round_ + 1), "own")
        put("forged-leave", f"{base}/robot/1", membership(LEAVE, 1, round_), "own")
        put("forged-light", f"{base}/light", light_truth(light[0], light[1], 1.0, 0.3), "own")
        stop.wait(0.1)

    if flooder is not None:
        flooder.join()
    sub.undeclare()
    session.close()
    print(json.dumps({"connected": True, "sent": sent, "sensors_heard": len(heard.sensors)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
