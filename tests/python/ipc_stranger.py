#!/usr/bin/env python3
"""A stranger process on the host of a running CVT swarm over iceoryx2 (PyPI ``iceoryx2``
0.10.x), knowing only the documented wire format.

It opens the swarm's services under the run's iceoryx2 prefix and directory (payload a slice of bytes,
user header a u64 sequence: ``bus-transport``'s ``ipc`` module) and tries to become a
publisher on every member's topic: each robot's ``cvt/<swarm>/robot/<id>``, each
sensor's ``cvt/<swarm>/sensor/<id>`` and the light ``cvt/<swarm>/light``. While the
member runs, iceoryx2 admits one publisher per such topic, so every attempt must fail.
A topic it does get a publisher on, it floods with a forged frame (a NaN pose, a reading
of a light at (0.9, 0.9) with sequence 2^63, a light at (0.9, 0.9)).

A robot id no robot runs has no service yet: the stranger creates it and floods it (a
ghost robot nobody subscribed to).

Prints one JSON line: per topic, ``"refused: <error>"``, ``"published N"`` or
``"unopenable: <error>"`` (the service did not match: the test then shows nothing).
"""

import argparse
import ctypes
import json
import math
import sys

import iceoryx2 as iox2

import forge


def forged(kind, ident):
    if kind == "robot":
        return forge.pose(ident, forge.ROUND, 1, math.nan, math.nan)
    if kind == "sensor":
        return forge.reading(ident, 0.5, 0.5, 1e6, 2**63)
    return forge.light_truth(0.9, 0.9, 1.0, 0.3)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--prefix", required=True, help="the run's iceoryx2 prefix (global.prefix)")
    ap.add_argument("--root", help="the run's iceoryx2 directory (global.root-path), if not iceoryx2's own")
    ap.add_argument("--swarm", required=True)
    ap.add_argument("--robots", type=int, required=True)
    ap.add_argument("--sensors", type=int, required=True)
    ap.add_argument("--count", type=int, default=1000, help="frames to send on a topic it gets")
    args = ap.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Fatal)
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(args.prefix)
    if args.root:
        config.global_cfg.root_path = iox2.Path.new(args.root.rstrip("/") + "/")
    node = iox2.NodeBuilder.new().config(config).create(iox2.ServiceType.Ipc)

    topics = [("robot", i) for i in range(args.robots)] + [("sensor", j) for j in range(args.sensors)] + [("light", 0)]
    result = {}
    for kind, ident in topics:
        name = f"cvt/{args.swarm}/light" if kind == "light" else f"cvt/{args.swarm}/{kind}/{ident}"
        try:
            service = (
                node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(iox2.Slice[ctypes.c_uint8])
                .user_header(ctypes.c_uint64)
                .open_or_create()
            )
        except Exception as e:  # noqa: BLE001 - any refusal is the answer
            result[name] = f"unopenable: {e!r}"
            continue
        try:
            publisher = service.publisher_builder().initial_max_slice_len(256).create()
        except Exception as e:  # noqa: BLE001
            result[name] = f"refused: {e!r}"
            continue
        frame = forged(kind, ident)
        sent = 0
        try:
            for seq in range(args.count):
                sample = publisher.loan_slice_uninit(len(frame))
                ptr = sample.payload_ptr
                ctypes.memmove(ptr() if callable(ptr) else ptr, frame, len(frame))
                head = sample.user_header_ptr
                ctypes.c_uint64.from_address(head() if callable(head) else head).value = seq + 1
                sample.assume_init().send()
                sent += 1
        except Exception as e:  # noqa: BLE001
            result[name] = f"publisher created, {sent} sent, then {e!r}"
            continue
        result[name] = f"published {sent}"
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
