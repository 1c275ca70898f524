"""Frames of the CVT swarm's wire format (``bus-schema``: postcard, schema version 2), as a
stranger writes them from the documentation: varints are unsigned LEB128, floats f64
little-endian, options a 0/1 tag. Used by ``stranger.py`` and ``ipc_stranger.py``.
"""

import struct

SCHEMA_VERSION = 2
POSE, READING, LIGHT_TRUTH, JOIN, LEAVE = 0, 1, 2, 3, 4
ROUND, SEQUENCE = 0, 1


def varint(n):
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def f64(*xs):
    return b"".join(struct.pack("<d", x) for x in xs)


def frame(kind, body):
    return varint(SCHEMA_VERSION) + varint(kind) + body


def pose(robot_id, stamp_kind, stamp, x, y, vx=0.0, vy=0.0):
    return frame(POSE, varint(robot_id) + varint(stamp_kind) + varint(stamp) + f64(x, y, vx, vy) + varint(0) + b"\x00")


def reading(sensor_id, x, y, intensity, sequence):
    return frame(READING, varint(sensor_id) + f64(x, y, intensity) + varint(sequence) + varint(0))


def light_truth(x, y, c, sigma):
    return frame(LIGHT_TRUTH, f64(x, y, 0.0, 0.0, c, sigma) + varint(0))


def membership(kind, robot_id, round_):
    return frame(kind, varint(robot_id) + varint(round_) + varint(0))


def attachment(publisher_id, sequence):
    return struct.pack("<QQ", publisher_id, sequence)
