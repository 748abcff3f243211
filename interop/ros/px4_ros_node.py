"""An rclpy node for the interop suite, run with a ROS 2 environment's Python (not comshift's).

``echo``: subscribes to ``/[ns/]fmu/<in|out>/<name>`` topics with px4_msgs types and prints one
JSON object per sample (every field). ``publish``: a vehicle in rclpy, in place of the SITL or
PX4: publishes ``VehicleOdometry`` at 100 Hz and ``VehicleStatus`` (``_v1``) at 5 Hz and at
once on a change, stamped as ROS 2 nodes stamp PX4 messages (the node's clock, Unix epoch, in
us), and answers each ``VehicleCommand`` for system 1 with a ``VehicleCommandAck`` as
the PX4-like client's stub does: arm/disarm accepted, offboard (DO_SET_MODE main mode 6) only
while ``OffboardControlMode`` arrived in the last 0.5 s (else TEMPORARILY_REJECTED), hold
(auto-loiter) and land accepted, anything else UNSUPPORTED; ``--deny NAME`` answers that command
DENIED, ``--odometry-stop-after-arm S`` stops the odometry S s after arming. QoS: ``--qos px4``
is what PX4's ROS 2 examples use for both directions (best effort, transient local, keep last),
``--qos volatile`` PX4's own reader QoS for ``fmu/in`` (best effort, volatile, keep last).

Usage: python px4_ros_node.py echo --duration S --qos px4 TOPIC:Type [TOPIC:Type ...]
       python px4_ros_node.py publish --duration S [--ns NS] [--deny arm|offboard|hold|land]
                                      [--odometry-stop-after-arm S]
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


ARMED, DISARMED = 2, 1  # VehicleStatus.ARMING_STATE_*
NAV_POSCTL, NAV_AUTO_LOITER, NAV_OFFBOARD, NAV_AUTO_LAND = 2, 4, 14, 18
CMD_NAV_LAND, CMD_DO_SET_MODE, CMD_ARM_DISARM = 21, 176, 400
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED = 0, 1, 2, 3


def command_name(c) -> str:
    """A ``VehicleCommand`` as ``--deny`` names it ("" for the others)."""
    if c.command == CMD_ARM_DISARM:
        return "arm" if c.param1 >= 0.5 else "disarm"
    if c.command == CMD_DO_SET_MODE:
        mode = (round(c.param2), round(c.param3))
        return "offboard" if mode[0] == 6 else "hold" if mode == (4, 3) else ""
    return "land" if c.command == CMD_NAV_LAND else ""


def publish(args) -> None:
    """Act as the vehicle for ``args.duration`` s (module docstring)."""
    node = rclpy.create_node("interop_vehicle")
    prefix = f"/{args.ns}" if args.ns else ""
    odometry_type, status_type = msg_type("VehicleOdometry"), msg_type("VehicleStatus")
    ack_type = msg_type("VehicleCommandAck")
    p_odo = node.create_publisher(odometry_type, f"{prefix}/fmu/out/vehicle_odometry",
                                  qos("px4", 1))
    status_topic = f"{prefix}/fmu/out/vehicle_status"
    if getattr(status_type, "MESSAGE_VERSION", 0):
        status_topic += f"_v{status_type.MESSAGE_VERSION}"
    p_status = node.create_publisher(status_type, status_topic, qos("px4", 1))
    p_ack = node.create_publisher(ack_type, f"{prefix}/fmu/out/vehicle_command_ack",
                                  qos("px4", 1))
    state = {"arming": DISARMED, "nav": NAV_POSCTL, "heartbeat": -1.0, "armed_at": None,
             "odometry_stopped": False}

    def now_us() -> int:
        return node.get_clock().now().nanoseconds // 1000

    def send_status() -> None:
        s = status_type()
        s.timestamp = now_us()
        s.arming_state, s.nav_state = state["arming"], state["nav"]
        s.nav_state_user_intention = state["nav"]
        s.system_id, s.component_id = 1, 1
        s.pre_flight_checks_pass = True
        p_status.publish(s)

    def on_heartbeat(_m) -> None:
        state["heartbeat"] = time.monotonic()

    def on_command(c) -> None:
        if c.target_system not in (0, 1):
            return
        name, result = command_name(c), UNSUPPORTED
        if args.deny and name == args.deny:
            result = DENIED
        elif name in ("arm", "disarm"):
            state["arming"] = ARMED if name == "arm" else DISARMED
            state["armed_at"] = time.monotonic() if name == "arm" else None
            result = ACCEPTED
        elif name == "offboard":
            if time.monotonic() - state["heartbeat"] < 0.5:
                state["nav"], result = NAV_OFFBOARD, ACCEPTED
            else:
                result = TEMPORARILY_REJECTED
        elif name in ("hold", "land"):
            state["nav"], result = (NAV_AUTO_LOITER if name == "hold" else NAV_AUTO_LAND), ACCEPTED
        a = ack_type()
        a.timestamp, a.command, a.result = now_us(), c.command, result
        a.target_system, a.target_component = c.source_system, c.source_component
        p_ack.publish(a)
        print(json.dumps({"ev": "ack", "name": name, "command": c.command, "result": result,
                          "from_external": bool(c.from_external)}), flush=True)
        send_status()

    subs = [node.create_subscription(msg_type("VehicleCommand"), f"{prefix}/fmu/in/vehicle_command",
                                     on_command, qos("volatile", 32)),
            node.create_subscription(msg_type("OffboardControlMode"),
                                     f"{prefix}/fmu/in/offboard_control_mode", on_heartbeat,
                                     qos("volatile"))]
    print(json.dumps({"ev": "ready", "status_topic": status_topic, "subscriptions": len(subs)}),
          flush=True)
    n = 0
    t_end = time.monotonic() + args.duration
    next_status = next_odometry = 0.0
    while time.monotonic() < t_end:
        t = time.monotonic()
        stop_s = args.odometry_stop_after_arm
        odometry_on = stop_s is None or state["armed_at"] is None or t - state["armed_at"] < stop_s
        if not odometry_on and not state["odometry_stopped"]:
            state["odometry_stopped"] = True
            print(json.dumps({"ev": "odometry_stopped", "after": n}), flush=True)
        if odometry_on and t >= next_odometry:
            next_odometry = max(next_odometry + 0.01, t)
            o = odometry_type()
            o.timestamp = now_us()
            o.timestamp_sample = o.timestamp - 3000
            o.pose_frame, o.velocity_frame = 1, 1
            o.position = [4.0, -5.0, -6.5]
            o.q = [math.cos(-0.15), 0.0, 0.0, math.sin(-0.15)]  # yaw -0.3 rad in NED
            o.velocity = [-0.75, 1.25, 0.5]
            o.angular_velocity = [0.1, 0.2, -0.3]
            o.reset_counter, o.quality = 2, 90
            p_odo.publish(o)
            n += 1
        if t >= next_status:
            next_status = t + 0.2
            send_status()
        rclpy.spin_once(node, timeout_sec=0.002)
    print(json.dumps({"ev": "summary", "odometry": n}), flush=True)
    node.destroy_node()


def main(argv: list[str]) -> int:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=("echo", "publish"))
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--qos", choices=("px4", "volatile"), default="px4")
    ap.add_argument("--ns", default="")
    ap.add_argument("--deny", choices=("arm", "offboard", "hold", "land"))
    ap.add_argument("--odometry-stop-after-arm", type=float, metavar="S")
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
