#!/usr/bin/env python3
"""Subscribe to a running CVT swarm's poses over zenoh and print them.

Needs the PyPI package ``eclipse-zenoh`` 1.10.x (``pip install "eclipse-zenoh==1.10.*"``).
Decodes the postcard frames by hand, following the wire format documented in
``bus-schema/src/lib.rs`` (schema version 2):

    varint version (=2) | varint kind (0 = Pose) | varint robot_id
    | varint stamp kind (0 Round, 1 Sequence) | varint stamp
    | f64 LE x | f64 LE y | f64 LE vx | f64 LE vy | varint timestamp_ns
    | previous: 0x00, or 0x01 | f64 LE x | f64 LE y | f64 LE vx | f64 LE vy | varint timestamp_ns

Varints are unsigned LEB128 (7 bits per byte, low group first, high bit = more bytes).
No zigzag: the schema has no signed integers. Nothing may follow the last field.

Example::

    python3 subscribe_poses.py --connect tcp/127.0.0.1:7447 --swarm cvt

Prints ``ready`` once subscribed, then one line per pose in the same format as
``bus-probe echo``.
"""

import argparse
import json
import struct
import sys
import threading

SCHEMA_VERSION = 2
KIND_POSE = 0
STAMP_KINDS = {0: "round", 1: "sequence"}


class FrameError(ValueError):
    """A frame that is not a valid schema-2 message."""


def read_varint(buf, i, max_bytes):
    """Decodes an unsigned LEB128 varint at ``buf[i:]``; returns (value, next index)."""
    value = 0
    for n in range(max_bytes):
        if i >= len(buf):
            raise FrameError("truncated varint")
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << (7 * n)
        if b & 0x80 == 0:
            return value, i
    raise FrameError("varint too long")


def read_f64(buf, i):
    if i + 8 > len(buf):
        raise FrameError("truncated f64")
    return struct.unpack_from("<d", buf, i)[0], i + 8


def decode_pose(buf):
    """Returns a dict for a Pose frame, None for another message kind; raises FrameError."""
    version, i = read_varint(buf, 0, 3)
    if version != SCHEMA_VERSION:
        raise FrameError(f"unsupported schema version {version}")
    kind, i = read_varint(buf, i, 5)
    if kind != KIND_POSE:
        return None
    robot_id, i = read_varint(buf, i, 5)
    stamp_kind, i = read_varint(buf, i, 5)
    if stamp_kind not in STAMP_KINDS:
        raise FrameError(f"unknown stamp kind {stamp_kind}")
    stamp, i = read_varint(buf, i, 10)
    x, i = read_f64(buf, i)
    y, i = read_f64(buf, i)
    vx, i = read_f64(buf, i)
    vy, i = read_f64(buf, i)
    timestamp_ns, i = read_varint(buf, i, 10)
    if i >= len(buf):
        raise FrameError("truncated option tag")
    has_previous = buf[i]
    i += 1
    if has_previous == 1:
        for _ in range(4):
            _, i = read_f64(buf, i)
        _, i = read_varint(buf, i, 10)
    elif has_previous != 0:
        raise FrameError(f"bad option tag {has_previous}")
    if i != len(buf):
        raise FrameError(f"{len(buf) - i} trailing bytes")
    return {
        "robot_id": robot_id,
        "stamp_kind": STAMP_KINDS[stamp_kind],
        "seq": stamp,
        "position": [x, y],
        "velocity": [vx, vy],
        "timestamp_ns": timestamp_ns,
    }


def format_pose(p):
    x, y = p["position"]
    vx, vy = p["velocity"]
    return (
        f"pose robot_id={p['robot_id']} seq={p['seq']} x={x:.6f} y={y:.6f} "
        f"vx={vx:.6f} vy={vy:.6f} t_ns={p['timestamp_ns']}"
    )


def self_test():
    # The 41-byte golden pose of bus-schema's codec tests (no previous pose).
    golden = bytes.fromhex(
        "020007002a"
        + "000000000000d03f" + "000000000000e83f" + "000000000000f0bf" + "000000000000e03f"
        + "c0843d"
        + "00"
    )
    p = decode_pose(golden)
    assert p == {"robot_id": 7, "stamp_kind": "round", "seq": 42, "position": [0.25, 0.75],
                 "velocity": [-1.0, 0.5], "timestamp_ns": 1_000_000}, p
    for n in range(1, len(golden)):
        try:
            decode_pose(golden[:n])
            raise AssertionError(f"prefix {n} accepted")
        except FrameError:
            pass
    print("self-test ok")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--connect", action="append", default=[], help="zenoh endpoint, e.g. tcp/127.0.0.1:7447")
    ap.add_argument("--listen", action="append", default=[], help="zenoh endpoint to listen on (peer mode)")
    ap.add_argument("--mode", default="client", choices=["client", "peer"])
    ap.add_argument("--swarm", default="cvt")
    ap.add_argument("--count", type=int, default=0, help="exit 0 after this many poses (0 = run until timeout)")
    ap.add_argument("--timeout", type=float, default=0, help="exit 1 after this many seconds (0 = never)")
    ap.add_argument("--self-test", action="store_true", help="check the decoder on the golden frame and exit")
    args = ap.parse_args()
    if args.self_test:
        self_test()
        return 0

    import zenoh  # imported here so --self-test runs without the package

    conf = {
        "mode": args.mode,
        "connect": {"endpoints": args.connect},
        "scouting": {"multicast": {"enabled": False}},
    }
    if args.listen:
        conf["listen"] = {"endpoints": args.listen}
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    done = threading.Event()
    lock = threading.Lock()
    state = {"seen": 0, "bad": 0}

    def on_sample(sample):
        try:
            pose = decode_pose(sample.payload.to_bytes())
        except FrameError as e:
            with lock:
                state["bad"] += 1
            print(f"malformed frame on {sample.key_expr}: {e}", file=sys.stderr)
            return
        if pose is None:
            return
        with lock:
            if done.is_set():
                return
            print(format_pose(pose), flush=True)
            state["seen"] += 1
            if args.count and state["seen"] >= args.count:
                done.set()

    sub = session.declare_subscriber(f"cvt/{args.swarm}/robot/*", on_sample)
    print("ready", flush=True)
    finished = done.wait(args.timeout if args.timeout > 0 else None)
    sub.undeclare()
    session.close()
    if not finished:
        print(f"timeout with {state['seen']} poses", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
