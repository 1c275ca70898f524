#!/usr/bin/env python3
"""A stand-in ROS 2 differential-drive robot speaking rmw_zenoh's wire format, over Zenoh
(PyPI ``eclipse-zenoh`` 1.10.x; ``rosbags`` 0.11 for CDR and RIHS01 type hashes).

It behaves like a robot driver on a ROS 2 Jazzy robot running ``rmw_zenoh``, for tests
that run our agents against "a real robot":

- subscribes ``<ns>/cmd_vel`` (``geometry_msgs/msg/Twist``) and uses ``linear.x`` as the
  forward speed and ``angular.z`` as the turn rate, clamped to ``--max-speed`` /
  ``--max-turn``; a command is accepted only if its payload decodes as CDR, its values
  are finite, its key carries the Twist type name and hash, and it has rmw_zenoh's
  33-byte attachment; anything else is counted as ``malformed`` and ignored (never fatal);
- integrates the unicycle ``x += v cos(theta) dt, y += v sin(theta) dt,
  theta += omega dt`` on a monotonic clock at ``--rate`` (and also at each accepted
  command, so the previous command acts exactly until the new one arrives); a command
  acts for at most ``--cmd-timeout`` seconds (the robot-side watchdog), so a late tick
  does not integrate a stale command;
- publishes each tick ``<ns>/odom`` (``nav_msgs/msg/Odometry``, frames ``odom`` /
  ``base_link``) or, with ``--pose-type pose-stamped``, ``<ns>/pose``
  (``geometry_msgs/msg/PoseStamped``, frame ``map``: a motion-capture system);
- declares the liveliness tokens of its node (``<ns without slashes>_base``), its
  publisher and its subscription, as ``ros2 node list`` / ``ros2 topic list`` expect.

Zenoh key of a topic: ``<domain>/<topic without leading '/'>/<pkg>::msg::dds_::<Type>_/
RIHS01_<hex>``; payload CDR with its encapsulation header; attachment 33 bytes:
sequence i64 LE (1, 2, ...), source timestamp i64 LE (ns since the Unix epoch), 0x10,
16-byte publisher GID.

stdout: ``{"event": "ready", "zid": "<session id>"}`` once declared and subscribed, then
on SIGTERM/SIGINT ``{"event": "final", "pose": [x, y, theta], "cmds": N, "malformed": M,
"watchdog_stops": K, "odom_published": P, "last_cmd": [v, w], "pose_at_stop": [x, y, theta]
or null, "cmds_after_pose_stop": C, "moving_cmds_after_pose_stop": D}`` and exit 0. ``cmds`` counts accepted
commands, ``malformed`` rejected ones, ``watchdog_stops`` the times a moving command
expired (moving -> stopped because of the watchdog), ``odom_published`` the pose
messages sent (on ``odom`` or ``pose``). Exit 2 when the router cannot be reached.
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

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
# Keep-last depth 10, reliable, volatile: rmw_zenoh's default QoS in a liveliness token.
QOS = "::,10:,:,:,,"
ATTACHMENT_LEN = 33
GID_MARKER = 0x10


def dds_type(typename):
    pkg, kind, name = typename.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name):
    return name.replace("/", "%")


def attachment(sequence, stamp_ns, gid):
    return struct.pack("<qq", sequence, stamp_ns) + bytes([GID_MARKER]) + gid


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--connect", required=True, help="Zenoh router endpoint, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    p.add_argument("--namespace", required=True, help="node namespace, e.g. /robot_0")
    p.add_argument("--start", default="0,0,0", help="initial pose X,Y,THETA (m, m, rad; default 0,0,0)")
    p.add_argument("--rate", type=float, default=50.0, help="integration and pose rate, Hz (default 50)")
    p.add_argument("--max-speed", type=float, default=0.5, help="|linear.x| limit, m/s (default 0.5)")
    p.add_argument("--max-turn", type=float, default=3.0, help="|angular.z| limit, rad/s (default 3.0)")
    p.add_argument("--cmd-timeout", type=float, default=0.5,
                   help="watchdog: stop when the last cmd_vel is older than this, s (default 0.5)")
    p.add_argument("--pose-type", choices=["odometry", "pose-stamped"], default="odometry",
                   help="publish <ns>/odom (nav_msgs/Odometry) or <ns>/pose (geometry_msgs/PoseStamped)")
    p.add_argument("--pose-stops-after", type=float, default=None, metavar="S",
                   help="stop publishing poses S seconds after ready (a failed localisation), "
                        "while still obeying commands")
    args = p.parse_args(argv)
    ns = "/" + args.namespace.strip("/")
    if ns == "/":
        p.error("--namespace must name a robot, e.g. /robot_0")
    args.namespace = ns
    try:
        start = [float(v) for v in args.start.split(",")]
    except ValueError:
        start = []
    if len(start) != 3 or not all(math.isfinite(v) for v in start):
        p.error("--start takes X,Y,THETA (three finite numbers)")
    args.start = start
    for name in ("rate", "max_speed", "max_turn", "cmd_timeout"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            p.error(f"--{name.replace('_', '-')} must be a positive number")
    return args


class Robot:
    """The unicycle, its commands and its counters; shared by the zenoh callback thread
    (commands) and the main thread (ticks), under one lock."""

    def __init__(self, args):
        self.lock = threading.Lock()
        self.max_speed = args.max_speed
        self.max_turn = args.max_turn
        self.timeout = args.cmd_timeout
        self.x, self.y, self.theta = args.start
        self.v = 0.0
        self.w = 0.0
        self.expiry = 0.0  # monotonic time at which the current command stops acting
        self.moving = False  # a non-zero command is acting
        self.t = time.monotonic()
        self.cmds = 0
        self.malformed = 0
        self.watchdog_stops = 0
        self.last_cmd = None  # (v, w) of the last accepted command
        self.pose_stopped = False  # poses are no longer published
        self.cmds_after_pose_stop = 0
        self.moving_cmds_after_pose_stop = 0

    def _integrate(self, dt):
        if dt <= 0.0 or (self.v == 0.0 and self.w == 0.0):
            return
        self.x += self.v * math.cos(self.theta) * dt
        self.y += self.v * math.sin(self.theta) * dt
        self.theta = math.atan2(math.sin(self.theta + self.w * dt), math.cos(self.theta + self.w * dt))

    def advance(self, now):
        """Integrates from the last update to ``now`` (the lock held): the command acts
        until its expiry, then the watchdog stops the robot."""
        if now <= self.t:
            return
        if self.moving and now >= self.expiry:
            self._integrate(self.expiry - self.t)
            self.v = self.w = 0.0
            self.moving = False
            self.watchdog_stops += 1
        else:
            self._integrate(now - self.t)
        self.t = now

    def command(self, v, w, now):
        with self.lock:
            self.advance(now)
            self.v = max(-self.max_speed, min(self.max_speed, v))
            self.w = max(-self.max_turn, min(self.max_turn, w))
            self.expiry = now + self.timeout
            self.moving = self.v != 0.0 or self.w != 0.0
            self.cmds += 1
            self.last_cmd = (self.v, self.w)
            if self.pose_stopped:
                self.cmds_after_pose_stop += 1
                self.moving_cmds_after_pose_stop += int(self.moving)

    def reject(self):
        with self.lock:
            self.malformed += 1

    def state(self, now):
        with self.lock:
            self.advance(now)
            return self.x, self.y, self.theta, self.v, self.w


def main(argv):
    args = parse_args(argv)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    T = typestore.types
    ns = args.namespace
    node_name = ns.strip("/").replace("/", "_") + "_base"
    domain = args.domain

    if args.pose_type == "odometry":
        pose_topic, pose_type = f"{ns}/odom", ODOMETRY
    else:
        pose_topic, pose_type = f"{ns}/pose", POSE_STAMPED
    cmd_topic = f"{ns}/cmd_vel"
    twist_hash = typestore.hash_rihs01(TWIST)
    pose_hash = typestore.hash_rihs01(pose_type)
    pose_key = f"{domain}/{pose_topic[1:]}/{dds_type(pose_type)}/{pose_hash}"
    cmd_key_prefix = f"{domain}/{cmd_topic[1:]}/"
    cmd_key = f"{cmd_key_prefix}{dds_type(TWIST)}/{twist_hash}"

    robot = Robot(args)
    stop = threading.Event()

    def on_signal(_signum, _frame):
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    try:
        session = zenoh.open(conf)
    except Exception as e:  # noqa: BLE001 - the router is not there
        print(json.dumps({"event": "error", "error": f"cannot open a zenoh session: {e}"}), flush=True)
        return 2

    def on_cmd(sample):
        try:
            now = time.monotonic()
            if sample.kind != zenoh.SampleKind.PUT or str(sample.key_expr) != cmd_key:
                robot.reject()
                return
            att = sample.attachment
            att = att.to_bytes() if att is not None else b""
            if len(att) != ATTACHMENT_LEN or att[16] != GID_MARKER:
                robot.reject()
                return
            msg = typestore.deserialize_cdr(sample.payload.to_bytes(), TWIST)
            v, w = float(msg.linear.x), float(msg.angular.z)
            if not (math.isfinite(v) and math.isfinite(w)):
                robot.reject()
                return
            robot.command(v, w, now)
        except Exception:  # noqa: BLE001 - bad CDR or anything else: count it, never die
            robot.reject()

    zid = str(session.info.zid())
    lv = f"@ros2_lv/{domain}/{zid}/0"
    ns_m = mangle(ns)
    tokens_keys = [
        f"{lv}/0/NN/%/{ns_m}/{node_name}",
        f"{lv}/1/MP/%/{ns_m}/{node_name}/{mangle(pose_topic)}/{dds_type(pose_type)}/{pose_hash}/{QOS}",
        f"{lv}/2/MS/%/{ns_m}/{node_name}/{mangle(cmd_topic)}/{dds_type(TWIST)}/{twist_hash}/{QOS}",
    ]
    # The wildcard lets the robot count (as malformed) commands with a wrong type or hash,
    # which a real rmw_zenoh robot would silently never see; only the exact key acts.
    subscriber = session.declare_subscriber(f"{cmd_key_prefix}*/*", on_cmd)
    publisher = session.declare_publisher(pose_key)
    tokens = [session.liveliness().declare_token(k) for k in tokens_keys]
    print(json.dumps({"event": "ready", "zid": zid}), flush=True)

    gid = os.urandom(16)
    sequence = 0
    published = 0
    period = 1.0 / args.rate
    next_tick = time.monotonic()
    pose_stop_at = None if args.pose_stops_after is None else next_tick + args.pose_stops_after
    pose_at_stop = None

    if pose_type == ODOMETRY:
        zero36 = np.zeros(36, dtype=np.float64)

        def message(stamp, x, y, theta, v, w):
            return T[ODOMETRY](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="odom"),
                child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=pose_msg(x, y, theta), covariance=zero36),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T[TWIST](linear=vec3(v, 0.0, 0.0), angular=vec3(0.0, 0.0, w)),
                    covariance=zero36),
            )
    else:
        def message(stamp, x, y, theta, _v, _w):
            return T[POSE_STAMPED](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id="map"),
                pose=pose_msg(x, y, theta))

    def vec3(x, y, z):
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def pose_msg(x, y, theta):
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0)))

    try:
        while not stop.is_set():
            x, y, theta, v, w = robot.state(time.monotonic())
            if pose_stop_at is not None and time.monotonic() >= pose_stop_at:
                if pose_at_stop is None:
                    pose_at_stop = [x, y, theta]
                    with robot.lock:
                        robot.pose_stopped = True
                next_tick += period
                stop.wait(max(0.0, next_tick - time.monotonic()))
                continue
            stamp_ns = time.time_ns()
            stamp = T["builtin_interfaces/msg/Time"](sec=stamp_ns // 1_000_000_000,
                                                     nanosec=stamp_ns % 1_000_000_000)
            try:
                payload = typestore.serialize_cdr(message(stamp, x, y, theta, v, w), pose_type)
                sequence += 1
                publisher.put(bytes(payload), attachment=attachment(sequence, stamp_ns, gid))
                published += 1
            except Exception as e:  # noqa: BLE001 - keep driving; report on stderr
                print(f"publish failed: {e}", file=sys.stderr, flush=True)
            next_tick += period
            now = time.monotonic()
            if next_tick < now:  # late: skip the missed ticks, dt still covers them
                next_tick = now
            stop.wait(next_tick - now)
    finally:
        x, y, theta, _, _ = robot.state(time.monotonic())
        for token in tokens:
            try:
                token.undeclare()
            except Exception:  # noqa: BLE001
                pass
        for entity in (subscriber, publisher):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001
                pass
        try:
            session.close()
        except Exception:  # noqa: BLE001
            pass
        with robot.lock:
            final = {
                "event": "final",
                "pose": [x, y, theta],
                "cmds": robot.cmds,
                "malformed": robot.malformed,
                "watchdog_stops": robot.watchdog_stops,
                "odom_published": published,
                "last_cmd": robot.last_cmd,
                "pose_at_stop": pose_at_stop,
                "cmds_after_pose_stop": robot.cmds_after_pose_stop,
                "moving_cmds_after_pose_stop": robot.moving_cmds_after_pose_stop,
            }
        print(json.dumps(final), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
