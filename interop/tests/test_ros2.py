"""comshift <-> ROS 2 (rclpy from the PyPI wheels, rmw_fastrtps_cpp) with px4_msgs v1.17.0.

The rclpy node (``interop/ros/px4_ros_node.py``) runs with the ROS venv's Python, built by
``interop/build.sh`` (``INTEROP_ROS``, default ``jazzy``); each case runs for every distribution
found built in the cache and is skipped when there is none. comshift's side runs in this
process with its loopback configuration; each case uses a namespace of its own (``rt/<ns>/...``)
so that the cases do not see each other's samples.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from interop_support import (
    DOMAIN,
    ODOMETRY,
    f32,
    free_udp_port,
    ros_distros,
    start_agent,
    start_client,
    start_ros_node,
    wait_for,
)

cyclonedds = pytest.importorskip("cyclonedds", reason="comshift[flight] (cyclonedds) not installed")

from comshift.flight.config import FlightConfig  # noqa: E402
from comshift.flight.link import DdsBus, DdsLink  # noqa: E402

pytestmark = pytest.mark.interop
DISTROS = ros_distros()
distro = pytest.mark.parametrize(
    "distro", DISTROS or [pytest.param("none", marks=pytest.mark.skip(
        reason="no ROS 2 environment built (interop/build.sh with INTEROP_ROS=jazzy)"))])


def _rx(topic: str):
    return lambda e: e.get("ev") == "rx" and e.get("topic") == topic


def _cfg(ns: str) -> FlightConfig:
    return FlightConfig(domain_id=DOMAIN, namespace=ns, interfaces="loopback")


@distro
def test_ros2_reads_the_agents_px4_topics_with_px4s_qos(distro):
    """The PX4-like client as ROS 2 sees it: PX4's names, types, QoS and values."""
    port = free_udp_port()
    agent = start_agent(port)
    client = node = None
    try:
        client = start_client(port, synct=True, duration_s=60.0, extra=["--ns", "px4a"])
        node = start_ros_node(distro, [
            "echo", "--duration", "30", "--qos", "px4",
            "/px4a/fmu/out/vehicle_odometry:VehicleOdometry",
            "/px4a/fmu/out/vehicle_status_v1:VehicleStatus"])
        o = node.wait_event(_rx("/px4a/fmu/out/vehicle_odometry"), 20.0, "odometry")["msg"]
        for k, v in ODOMETRY.items():
            assert o[k] == ([f32(x) for x in v] if isinstance(v, list) else v), k
        assert o["timestamp"] - o["timestamp_sample"] == 2000
        assert abs(time.time_ns() // 1000 - o["timestamp"]) < 1_000_000  # epoch (time sync)
        s = node.wait_event(_rx("/px4a/fmu/out/vehicle_status_v1"), 10.0, "status")["msg"]
        assert (s["arming_state"], s["nav_state"], s["system_id"]) == (1, 2, 1)
        assert s["valid_nav_states_mask"] == 0x0027401F and s["pre_flight_checks_pass"] is True
    finally:
        for p in (node, client, agent):
            if p is not None:
                p.stop()


@distro
@pytest.mark.parametrize("discovery", ["default", "LOCALHOST"])
def test_ros2_echoes_every_fmu_in_topic_comshift_fly_writes(distro, discovery):
    """DdsLink's writers, read with PX4's own reader QoS (best effort, volatile)."""
    ns = f"fly{discovery[0].lower()}"
    extra = {} if discovery == "default" else {"ROS_AUTOMATIC_DISCOVERY_RANGE": discovery}
    topics = {"offboard_control_mode": "OffboardControlMode",
              "trajectory_setpoint": "TrajectorySetpoint", "actuator_motors": "ActuatorMotors",
              "actuator_servos": "ActuatorServos", "vehicle_command": "VehicleCommand"}
    node = start_ros_node(distro, ["echo", "--duration", "30", "--qos", "volatile"]
                          + [f"/{ns}/fmu/in/{k}:{v}" for k, v in topics.items()], **extra)
    try:
        link = DdsLink(_cfg(ns))
        motors = np.array([0.0625 * i for i in range(8)] + [math.nan] * 4)
        servos = np.array([-0.5] + [math.nan] * 7)

        def all_seen():
            link.heartbeat(direct_actuator=True, position=False)
            link.actuators(motors, servos, sample_us=777)
            link.setpoint(np.array([0.5, -1.0, 2.0]), -0.75)
            link.command("arm")
            return all(node.find(_rx(f"/{ns}/fmu/in/{k}")) for k in topics)

        wait_for(all_seen, 20.0, f"every fmu/in topic at the rclpy node ({discovery})", 0.05)
        last = {k: node.find(_rx(f"/{ns}/fmu/in/{k}"))[-1]["msg"] for k in topics}
        m = last["actuator_motors"]
        assert m["control"][:8] == [f32(x) for x in motors[:8]]
        assert m["control"][8:] == ["nan"] * 4 and m["timestamp_sample"] == 777
        assert last["actuator_servos"]["control"] == [-0.5] + ["nan"] * 7
        h = last["offboard_control_mode"]
        assert h["direct_actuator"] is True and h["position"] is False
        sp = last["trajectory_setpoint"]
        assert sp["position"] == [0.5, 1.0, -2.0] and sp["yaw"] == 0.75
        c = last["vehicle_command"]
        assert (c["command"], c["param1"], c["target_system"], c["from_external"]) == \
            (400, 1.0, 1, True)
    finally:
        node.stop()


@distro
@pytest.mark.parametrize("qos", [
    "volatile",
    pytest.param("px4", marks=pytest.mark.xfail(
        strict=True, reason="issue 21 item 4: comshift sitl's fmu/out writers are VOLATILE; a "
        "TRANSIENT_LOCAL reader (PX4's ROS 2 examples) does not match them")),
])
def test_ros2_echoes_every_fmu_out_topic_comshift_sitl_writes(distro, qos):
    """DdsBus's writers (the SITL vehicle), read as ROS 2 users read PX4 (``px4``) or volatile."""
    ns = f"sitl{qos[0]}"
    topics = {"vehicle_odometry": "VehicleOdometry", "vehicle_status_v1": "VehicleStatus",
              "esc_status": "EscStatus"}
    node = start_ros_node(distro, ["echo", "--duration", "30", "--qos", qos]
                          + [f"/{ns}/fmu/out/{k}:{v}" for k, v in topics.items()])
    try:
        bus = DdsBus(_cfg(ns))
        R = np.eye(3)

        def all_seen():
            bus.odometry(12.5, np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3]), R,
                         np.array([0.01, 0.02, 0.03]))
            bus.status(True, 14)
            bus.esc(np.full(8, 100.0))
            return all(node.find(_rx(f"/{ns}/fmu/out/{k}")) for k in topics)

        wait_for(all_seen, 10.0, f"every fmu/out topic at the rclpy node (qos {qos})", 0.05)
        o = node.find(_rx(f"/{ns}/fmu/out/vehicle_odometry"))[-1]["msg"]
        assert o["position"] == [1.0, -2.0, -3.0] and o["q"] == [1.0, 0.0, 0.0, 0.0]
        assert o["velocity"] == [f32(0.1), f32(-0.2), f32(-0.3)]
        assert o["timestamp_sample"] == 12_500_000
        s = node.find(_rx(f"/{ns}/fmu/out/vehicle_status_v1"))[-1]["msg"]
        assert (s["arming_state"], s["nav_state"]) == (2, 14)
        e = node.find(_rx(f"/{ns}/fmu/out/esc_status"))[-1]["msg"]
        assert e["esc_count"] == 8 and e["esc"][0]["esc_rpm"] == round(100.0 * 60 / (2 * math.pi))
    finally:
        node.stop()


@distro
def test_rclpy_vehicle_replaces_the_sitl_for_comshifts_link(distro):
    """An rclpy publisher (PX4's QoS, epoch stamps) as the vehicle; DdsLink reads it."""
    ns = "rosveh"
    node = start_ros_node(distro, ["publish", "--duration", "30", "--ns", ns])
    try:
        link = DdsLink(_cfg(ns))
        got: dict = {}

        def seen():
            inp = link.poll()
            if inp.odometry is not None:
                got["odo"] = inp.odometry
            if inp.armed is not None:
                got["armed"], got["offboard"] = inp.armed, inp.offboard
            return "odo" in got and "armed" in got

        wait_for(seen, 20.0, "odometry and status from the rclpy vehicle")
        odo = got["odo"]
        np.testing.assert_allclose(odo.p_WB, [4.0, 5.0, 6.5], atol=1e-6)
        np.testing.assert_allclose(odo.v_WB_W, [-0.75, -1.25, -0.5], atol=1e-6)
        np.testing.assert_allclose(odo.w_WB_B, [0.1, -0.2, 0.3], atol=1e-6)
        assert math.atan2(odo.R_WB[1, 0], odo.R_WB[0, 0]) == pytest.approx(0.3, abs=1e-6)
        assert abs(time.time_ns() // 1000 - odo.stamp_us) < 1_000_000  # a ROS 2 node's epoch
        assert got["armed"] is True and got["offboard"] is True
    finally:
        node.stop()
