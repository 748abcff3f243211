"""An rclpy node for the interop suite, run with a ROS 2 environment's Python (not comshift's).

``echo``: subscribes to ``/[ns/]fmu/<in|out>/<name>`` topics with px4_msgs types and prints one
JSON object per sample (every field). ``publish``: publishes ``VehicleOdometry`` at 100 Hz and
``VehicleStatus`` (``_v1``) at 5 Hz, stamped as ROS 2 nodes stamp PX4 messages (the node's clock,
Unix epoch, in us), as a vehicle would. QoS: ``--qos px4`` is what PX4's ROS 2 examples use for
both directions (best effort, transient local, keep last), ``--qos volatile`` PX4's own reader
QoS for ``fmu/in`` (best effort, volatile, keep last).

Usage: python px4_ros_node.py echo --duration S --qos px4 TOPIC:Type [TOPIC:Type ...]
       python px4_ros_node.py publish --duration S [--ns NS]
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def qos(kind: str, depth: int = 10) -> QoSProfile:
    """The QoS ``kind`` (module docstring)."""
    durability = {"px4": DurabilityPolicy.TRANSIENT_LOCAL,
                  "volatile": DurabilityPolicy.VOLATILE}[kind]
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=durability,
                      history=HistoryPolicy.KEEP_LAST, depth=depth)


def to_json(value):
    """A rosidl message (or field value) as JSON-able data."""
    if hasattr(value, "get_fields_and_field_types"):
        return {k: to_json(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if hasattr(value, "tolist"):  # numpy arrays and scalars (rosidl's fixed arrays)
        value = value.tolist()
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)  # 'nan', 'inf'

    try:
        return [to_json(v) for v in value]
    except TypeError:
        return repr(value)


def msg_type(name: str):
    """``px4_msgs.msg.<name>``."""
    return getattr(importlib.import_module("px4_msgs.msg"), name)


def echo(args) -> None:
    """Print every sample of ``args.topics`` for ``args.duration`` s."""
    node = rclpy.create_node("interop_echo")
    counts = {}
    subs = []
    for spec in args.topics:
        topic, type_name = spec.split(":")
        counts[topic] = 0

        def cb(m, topic=topic):
            counts[topic] += 1
            print(json.dumps({"ev": "rx", "topic": topic, "t_us": time.time_ns() // 1000,
                              "msg": to_json(m)}), flush=True)

        subs.append(node.create_subscription(msg_type(type_name), topic, cb, qos(args.qos)))
    print(json.dumps({"ev": "ready", "node": node.get_name()}), flush=True)
    t_end = time.monotonic() + args.duration
    while time.monotonic() < t_end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"ev": "summary", "rx": counts}), flush=True)
    node.destroy_node()


def publish(args) -> None:
    """Act as the vehicle's ``fmu/out`` side for ``args.duration`` s."""
    node = rclpy.create_node("interop_vehicle")
    prefix = f"/{args.ns}" if args.ns else ""
    odometry_type, status_type = msg_type("VehicleOdometry"), msg_type("VehicleStatus")
    p_odo = node.create_publisher(odometry_type, f"{prefix}/fmu/out/vehicle_odometry",
                                  qos("px4", 1))
    status_topic = f"{prefix}/fmu/out/vehicle_status"
    if getattr(status_type, "MESSAGE_VERSION", 0):
        status_topic += f"_v{status_type.MESSAGE_VERSION}"
    p_status = node.create_publisher(status_type, status_topic, qos("px4", 1))
    print(json.dumps({"ev": "ready", "status_topic": status_topic}), flush=True)
    n = 0
    t_end = time.monotonic() + args.duration
    next_status = 0.0
    while time.monotonic() < t_end:
        now_us = node.get_clock().now().nanoseconds // 1000
        o = odometry_type()
        o.timestamp, o.timestamp_sample = now_us, now_us - 3000
        o.pose_frame, o.velocity_frame = 1, 1
        o.position = [4.0, -5.0, -6.5]
        o.q = [math.cos(-0.15), 0.0, 0.0, math.sin(-0.15)]  # yaw -0.3 rad in NED
        o.velocity = [-0.75, 1.25, 0.5]
        o.angular_velocity = [0.1, 0.2, -0.3]
        o.reset_counter, o.quality = 2, 90
        p_odo.publish(o)
        n += 1
        if time.monotonic() >= next_status:
            next_status = time.monotonic() + 0.2
            s = status_type()
            s.timestamp = now_us
            s.arming_state, s.nav_state = 2, 14  # armed, offboard
            s.system_id, s.component_id = 1, 1
            s.pre_flight_checks_pass = True
            p_status.publish(s)
        rclpy.spin_once(node, timeout_sec=0.0)
        time.sleep(0.01)
    print(json.dumps({"ev": "summary", "odometry": n}), flush=True)
    node.destroy_node()


def main(argv: list[str]) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("echo", "publish"))
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--qos", choices=("px4", "volatile"), default="px4")
    ap.add_argument("--ns", default="")
    ap.add_argument("topics", nargs="*")
    args = ap.parse_intermixed_args(argv)
    rclpy.init()
    try:
        echo(args) if args.mode == "echo" else publish(args)
    finally:
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
