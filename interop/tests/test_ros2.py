"""comshift <-> ROS 2 (rclpy from the PyPI wheels, rmw_fastrtps_cpp) with px4_msgs v1.17.0.

The rclpy node (``interop/ros/px4_ros_node.py``) runs with the ROS venv's Python, built by
``interop/build.sh`` (``INTEROP_ROS``, default ``jazzy,kilted``); each case
runs for every distribution found built in the cache and is skipped when there is none.
comshift's side (``comshift_side.py``) runs in a process of its own with its loopback
configuration and starts first, as ``comshift fly`` or ``comshift sitl`` would be running when
a ROS 2 tool is started; the ROS 2 node then uses ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
(see ``test_ros2_default_discovery_does_not_find_comshift``). Each case has a namespace of its
own (``rt/<ns>/...``).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

from interop_support import (
    CHECK_FAST_DDS_TYPE_INFORMATION,
    EPOCH_WINDOW_US,
    ODOMETRY,
    Process,
    f32,
    free_udp_port,
    ros_distros,
    start_agent,
    start_client,
    start_comshift,
    start_ros_node,
    wait_for,
)

pytest.importorskip("cyclonedds", reason="comshift[flight] (cyclonedds) not installed")

pytestmark = pytest.mark.interop
LOCALHOST = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
KILTED_ARRAYS = ("without comshift's <Compatibility><IgnoreTypeInformation>1.15: Cyclone DDS "
                 "rejects Fast DDS 3's type object of a message with a fixed array "
                 "('ddsi_xt_type_add_typeobj with invalid type object'), nothing matches")


def distros(kilted_xfail: str | None = None) -> pytest.MarkDecorator:
    """Parametrize over the built distributions; Kilted xfail (strict) with ``kilted_xfail``."""
    if not ros_distros():
        return pytest.mark.parametrize("distro", [pytest.param("none", marks=pytest.mark.skip(
            reason="no ROS 2 environment built (interop/build.sh with INTEROP_ROS=jazzy)"))])
    params = []
    for d in ros_distros():
        marks = [pytest.mark.xfail(strict=True, reason=kilted_xfail)] \
            if kilted_xfail and d == "kilted" else []
        params.append(pytest.param(d, marks=marks))
    return pytest.mark.parametrize("distro", params)


def _rx(topic: str):
    return lambda e: e.get("ev") == "rx" and e.get("topic") == topic


def wait_all(node: Process, ns: str, direction: str, topics, timeout: float, what: str) -> None:
    """Until the node has had a sample of each of ``topics``; else which ones it had."""
    def seen():
        return [k for k in topics if node.find(_rx(f"/{ns}/fmu/{direction}/{k}"))]

    try:
        wait_for(lambda: len(seen()) == len(topics), timeout, what, 0.05)
    except AssertionError as exc:
        raise AssertionError(f"{exc}; had only: {seen()}") from None


def stop(*procs: Process | None) -> None:
    for p in procs:
        if p is not None:
            p.stop()


FMU_IN = {"offboard_control_mode": "OffboardControlMode",
          "trajectory_setpoint": "TrajectorySetpoint", "actuator_motors": "ActuatorMotors",
          "actuator_servos": "ActuatorServos", "vehicle_command": "VehicleCommand"}
FMU_OUT = {"vehicle_odometry": "VehicleOdometry", "vehicle_status_v1": "VehicleStatus",
           "esc_status": "EscStatus"}


def echo_args(ns: str, direction: str, topics: dict[str, str], qos: str) -> list[str]:
    return ["echo", "--duration", "40", "--qos", qos] + [
        f"/{ns}/fmu/{direction}/{k}:{v}" for k, v in topics.items()]


def test_every_requested_ros2_distribution_is_built():
    """The ROS cases run for the distributions found built; this one fails where one that
    ``INTEROP_ROS`` asks for (default ``jazzy,kilted``, as ``interop/build.sh``) is missing, so
    a half-built cache cannot pass as a run on both."""
    wanted = [d for d in os.environ.get("INTEROP_ROS", "jazzy,kilted").split(",") if d]
    missing = [d for d in wanted if d not in ros_distros()]
    assert not missing, f"ROS 2 {missing} not built in the cache (interop/build.sh)"


# ---- the Agent (Fast DDS 2.14) as ROS 2 sees it ------------------------------------------------

@distros()
def test_ros2_reads_the_agents_px4_topics_with_px4s_qos(distro):
    """The PX4-like client through the Agent: PX4's names, types, QoS and values."""
    port = free_udp_port()
    agent = start_agent(port)
    client = node = None
    try:
        client = start_client(port, synct=True, duration_s=60.0, extra=["--ns", "px4a"])
        node = start_ros_node(distro, echo_args(
            "px4a", "out", {"vehicle_odometry": "VehicleOdometry",
                            "vehicle_status_v1": "VehicleStatus"}, "px4"))
        o = node.wait_event(_rx("/px4a/fmu/out/vehicle_odometry"), 20.0, "odometry")["msg"]
        for k, v in ODOMETRY.items():
            assert o[k] == ([f32(x) for x in v] if isinstance(v, list) else v), k
        assert o["timestamp"] - o["timestamp_sample"] == 2000
        assert abs(time.time_ns() // 1000 - o["timestamp"]) < EPOCH_WINDOW_US  # epoch (synct)
        s = node.wait_event(_rx("/px4a/fmu/out/vehicle_status_v1"), 10.0, "status")["msg"]
        assert (s["arming_state"], s["nav_state"], s["system_id"]) == (1, 2, 1)
        assert s["valid_nav_states_mask"] == 0x0027401F and s["pre_flight_checks_pass"] is True
    finally:
        stop(node, client, agent)


# ---- comshift fly's fmu/in topics ---------------------------------------------------------------

def _check_fmu_in(node: Process, ns: str) -> None:
    last = {k: node.find(_rx(f"/{ns}/fmu/in/{k}"))[-1]["msg"] for k in FMU_IN}
    m = last["actuator_motors"]
    assert m["control"][:8] == [f32(0.0625 * i) for i in range(8)]
    assert m["control"][8:] == ["nan"] * 4 and m["timestamp_sample"] == 777
    assert last["actuator_servos"]["control"] == [-0.5] + ["nan"] * 7
    h = last["offboard_control_mode"]
    assert h["direct_actuator"] is True and h["position"] is False
    sp = last["trajectory_setpoint"]
    assert sp["position"] == [0.5, 1.0, -2.0] and sp["yaw"] == 0.75  # NWU -> NED
    c = last["vehicle_command"]
    assert (c["command"], c["param1"], c["target_system"], c["from_external"]) == \
        (400, 1.0, 1, True)


@distros()
def test_ros2_echoes_every_fmu_in_topic_comshift_fly_writes(distro):
    """DdsLink's writers with comshift's defaults (no user XML), read with PX4's own reader QoS
    (best effort, volatile)."""
    side = start_comshift("fly", "fly")
    node = None
    try:
        node = start_ros_node(distro, echo_args("fly", "in", FMU_IN, "volatile"), **LOCALHOST)
        wait_all(node, "fly", "in", FMU_IN, 20.0, "every fmu/in topic at the rclpy node")
        _check_fmu_in(node, "fly")
    finally:
        stop(node, side)


@distros(kilted_xfail=KILTED_ARRAYS)
def test_ros2_without_comshifts_compatibility_setting(distro):
    """A user's XML that takes the default back (Fast DDS's type information checked, vendor
    list ``1.1``): Jazzy (Fast DDS 2) still matches, Kilted (Fast DDS 3) does not: the default is
    what makes it."""
    side = start_comshift("fly", "flyi", cyclonedds_uri=CHECK_FAST_DDS_TYPE_INFORMATION)
    node = None
    try:
        node = start_ros_node(distro, echo_args("flyi", "in", FMU_IN, "volatile"), **LOCALHOST)
        wait_all(node, "flyi", "in", FMU_IN, 20.0, "every fmu/in topic at the rclpy node")
        _check_fmu_in(node, "flyi")
    finally:
        stop(node, side)


@distros()
@pytest.mark.xfail(strict=True, reason="issue 21, ROS 2 discovery: comshift's loopback "
                   "configuration has no multicast and Fast DDS's default range (SUBNET) "
                   "announces by multicast only, so a ROS 2 node started after comshift never "
                   "finds it (LOCALHOST: found in ~1 s)")
def test_ros2_default_discovery_does_not_find_comshift(distro):
    side = start_comshift("fly", "flyd")
    node = None
    try:
        node = start_ros_node(distro, echo_args(
            "flyd", "in", {"offboard_control_mode": "OffboardControlMode"}, "volatile"))
        node.wait_event(_rx("/flyd/fmu/in/offboard_control_mode"), 15.0,
                        "OffboardControlMode with ROS 2's default discovery")
    finally:
        stop(node, side)


# ---- comshift sitl's fmu/out topics -------------------------------------------------------------

@distros()
@pytest.mark.parametrize("qos", ["volatile", "px4"])
def test_ros2_echoes_every_fmu_out_topic_comshift_sitl_writes(distro, qos):
    """DdsBus's writers (the SITL vehicle), read as ROS 2 users read PX4 (``px4``) or volatile."""
    ns = f"sitl{qos[0]}"
    side = start_comshift("sitl", ns)
    node = None
    try:
        node = start_ros_node(distro, echo_args(ns, "out", FMU_OUT, qos), **LOCALHOST)
        wait_all(node, ns, "out", FMU_OUT, 15.0, f"every fmu/out topic (qos {qos})")
        o = node.find(_rx(f"/{ns}/fmu/out/vehicle_odometry"))[-1]["msg"]
        assert o["position"] == [1.0, -2.0, -3.0] and o["q"] == [1.0, 0.0, 0.0, 0.0]
        assert o["velocity"] == [f32(0.1), f32(-0.2), f32(-0.3)]
        assert o["timestamp"] - o["timestamp_sample"] == 12_500  # epoch, the sample's age
        assert abs(time.time_ns() // 1000 - o["timestamp"]) < EPOCH_WINDOW_US
        s = node.find(_rx(f"/{ns}/fmu/out/vehicle_status_v1"))[-1]["msg"]
        assert (s["arming_state"], s["nav_state"]) == (2, 14)
        e = node.find(_rx(f"/{ns}/fmu/out/esc_status"))[-1]["msg"]
        assert e["esc_count"] == 8 and e["esc"][0]["esc_rpm"] == round(100.0 * 60 / (2 * math.pi))
    finally:
        stop(node, side)


# ---- an rclpy vehicle for comshift's link -------------------------------------------------------

@distros()
def test_rclpy_vehicle_replaces_the_sitl_for_comshifts_link(distro):
    """An rclpy publisher (PX4's QoS, epoch stamps) as the vehicle; DdsLink reads it."""
    side = start_comshift("link", "rosveh")
    node = None
    try:
        node = start_ros_node(distro, ["publish", "--duration", "40", "--ns", "rosveh"],
                              **LOCALHOST)
        odo = side.wait_event(lambda e: e.get("what") == "odometry", 20.0,
                              "odometry from the rclpy vehicle at DdsLink")
        st = side.wait_event(lambda e: e.get("what") == "status", 10.0, "status at DdsLink")
        np.testing.assert_allclose(odo["p_WB"], [4.0, 5.0, 6.5], atol=1e-6)
        np.testing.assert_allclose(odo["v_WB_W"], [-0.75, -1.25, -0.5], atol=1e-6)
        np.testing.assert_allclose(odo["w_WB_B"], [0.1, -0.2, 0.3], atol=1e-6)
        R = np.array(odo["R_WB"])
        assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.3, abs=1e-6)
        assert 0 <= odo["t_us"] - odo["stamp_us"] < EPOCH_WINDOW_US  # a ROS 2 node's epoch
        assert odo["stamp_us"] - odo["sample_us"] == 3000
        assert st["armed"] is False and st["offboard"] is False  # disarmed, position mode
    finally:
        stop(node, side)
