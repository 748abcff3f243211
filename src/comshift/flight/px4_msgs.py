"""PX4 message types for Cyclone DDS, byte-compatible with PX4's uXRCE-DDS bridge and ROS 2.

Pinned release
--------------
PX4 **v1.17.0**: the ``.msg`` files of `PX4/px4_msgs <https://github.com/PX4/px4_msgs>`_, branch
``release/1.17``, commit ``86d8239e962f6939e05c3737784f60c02fa884db`` (tag ``v1.17.0``, the sync of
PX4-Autopilot ``a64536802b5a5b6ba8fe6ef1b7dcb6a54a0a99ea``). Copies of the files used are in
``tests/data/px4_msgs/release-1.17/`` (``SOURCE.md`` there names the source and its licence).

Why 1.17: it is the newest tagged PX4 release line (px4_msgs tag ``v1.17.0``; ``release/1.18``
is still moving and ``main`` tracks development). It has message versioning (1.16+), so the topic
names carry the version suffixes that current firmware uses (``vehicle_status_v1``), and the fields
comshift needs are all there. Moving to another release means new ``.msg`` copies, a new pin here,
and the byte-compatibility test run against them (``tests/test_flight_px4_msgs.py``).

Wire format
-----------
Each struct is a ``cyclonedds.idl.IdlStruct`` dataclass whose type name is ROS 2's DDS name,
``px4_msgs::msg::dds_::<Name>_``, and whose fields have the ``.msg``'s names, types, fixed array
lengths and order. ``.msg`` constants are not fields (rosidl puts them in a separate
``<Name>_Constants`` module); the ones comshift needs are module constants below with the
``.msg``'s names, and per-type ones that would clash across messages (``MESSAGE_VERSION``,
``NUM_CONTROLS``) are class attributes. Samples go out as XCDR1 ("classic" CDR, 8-byte alignment
of 64-bit fields, little endian), which is what ROS 2 and PX4's micro-CDR use; see
:mod:`comshift.flight.dds` for the QoS that pins this.

Topics
------
:data:`TOPICS` is the one table of the topics comshift uses: uORB name -> type, direction (seen
from comshift: ``"in"`` is what PX4 publishes on ``/fmu/out/...``) and whether the release's
default ``src/modules/uxrce_dds_client/dds_topics.yaml`` carries it. DDS topic names are built as
PX4's client builds them: ``rt/[<ns>/]fmu/<in|out>/<name>[_v<MESSAGE_VERSION>]`` (no suffix for
version 0; ``uxrce_dds_client``'s ``generate_topic_name`` and the message-versioning rule of PX4's
translation-node docs). The topic entries were read from PX4-Autopilot's ``dds_topics.yaml`` at
commit ``00743c6306f23163572e51338abdf75ca785a711`` (a 1.17-line version: it has the topics 1.17
added, e.g. ``rover_speed_setpoint``); the file at exactly ``a6453680...`` and the full v1.17
``dds_topics`` documentation page were not available to read. ``esc_status`` is not in PX4's default
``dds_topics.yaml``: the firmware needs the entry ``{topic: /fmu/out/esc_status, type:
px4_msgs::msg::EscStatus}`` added (a custom build) for rotor speeds to reach comshift over DDS.

This module imports ``cyclonedds`` (the ``comshift[flight]`` extra). It has no
``from __future__ import annotations``: cyclonedds reads the field annotations as objects.
"""

import re
from dataclasses import dataclass, field
from functools import partial
from typing import Literal

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

#: PX4 release, px4_msgs branch and commit the types follow (see the module docstring).
PX4_RELEASE = "v1.17.0"
PX4_MSGS_BRANCH = "release/1.17"
PX4_MSGS_COMMIT = "86d8239e962f6939e05c3737784f60c02fa884db"
PX4_AUTOPILOT_COMMIT = "a64536802b5a5b6ba8fe6ef1b7dcb6a54a0a99ea"

_NS = "px4_msgs::msg::dds_::"


def _zeros(n: int) -> list[float]:
    """``n`` zeros: the default of a float array field (``field(default_factory=...)``)."""
    return [0.0] * n


# --------------------------------------------------------------------------------------------
# Constants, with the .msg's names (values checked against the .msg texts by the tests).
# --------------------------------------------------------------------------------------------

# VehicleOdometry.msg
POSE_FRAME_UNKNOWN = 0
POSE_FRAME_NED = 1  # North-East-Down, aligned with true north
POSE_FRAME_FRD = 2  # Forward-Right-Down world frame, constant arbitrary heading; z down
VELOCITY_FRAME_UNKNOWN = 0
VELOCITY_FRAME_NED = 1
VELOCITY_FRAME_FRD = 2
VELOCITY_FRAME_BODY_FRD = 3

# VehicleStatus.msg
ARMING_STATE_DISARMED = 1
ARMING_STATE_ARMED = 2
NAVIGATION_STATE_MANUAL = 0
NAVIGATION_STATE_ALTCTL = 1
NAVIGATION_STATE_POSCTL = 2
NAVIGATION_STATE_AUTO_MISSION = 3
NAVIGATION_STATE_AUTO_LOITER = 4
NAVIGATION_STATE_AUTO_RTL = 5
NAVIGATION_STATE_POSITION_SLOW = 6
NAVIGATION_STATE_ALTITUDE_CRUISE = 8
NAVIGATION_STATE_ACRO = 10
NAVIGATION_STATE_DESCEND = 12
NAVIGATION_STATE_TERMINATION = 13
NAVIGATION_STATE_OFFBOARD = 14
NAVIGATION_STATE_STAB = 15
NAVIGATION_STATE_AUTO_TAKEOFF = 17
NAVIGATION_STATE_AUTO_LAND = 18
NAVIGATION_STATE_AUTO_FOLLOW_TARGET = 19
NAVIGATION_STATE_AUTO_PRECLAND = 20
NAVIGATION_STATE_ORBIT = 21
NAVIGATION_STATE_AUTO_VTOL_TAKEOFF = 22
NAVIGATION_STATE_MAX = 31

# VehicleCommand.msg
VEHICLE_CMD_NAV_RETURN_TO_LAUNCH = 20
VEHICLE_CMD_NAV_LAND = 21
VEHICLE_CMD_DO_SET_MODE = 176
VEHICLE_CMD_DO_FLIGHTTERMINATION = 185
VEHICLE_CMD_COMPONENT_ARM_DISARM = 400
VEHICLE_CMD_SET_NAV_STATE = 100001  # PX4-internal: param1 = nav_state
ARMING_ACTION_DISARM = 0
ARMING_ACTION_ARM = 1

# VehicleCommandAck.msg
VEHICLE_CMD_RESULT_ACCEPTED = 0
VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED = 1
VEHICLE_CMD_RESULT_DENIED = 2
VEHICLE_CMD_RESULT_UNSUPPORTED = 3
VEHICLE_CMD_RESULT_FAILED = 4
VEHICLE_CMD_RESULT_IN_PROGRESS = 5
VEHICLE_CMD_RESULT_CANCELLED = 6

# EscStatus.msg
CONNECTED_ESC_MAX = 8

#: Which .msg each module constant above comes from (the tests compare every value).
MSG_CONSTANTS: dict[str, tuple[str, ...]] = {
    "VehicleOdometry": (
        "POSE_FRAME_UNKNOWN", "POSE_FRAME_NED", "POSE_FRAME_FRD", "VELOCITY_FRAME_UNKNOWN",
        "VELOCITY_FRAME_NED", "VELOCITY_FRAME_FRD", "VELOCITY_FRAME_BODY_FRD",
    ),
    "VehicleStatus": (
        "ARMING_STATE_DISARMED", "ARMING_STATE_ARMED", "NAVIGATION_STATE_MANUAL",
        "NAVIGATION_STATE_ALTCTL", "NAVIGATION_STATE_POSCTL", "NAVIGATION_STATE_AUTO_MISSION",
        "NAVIGATION_STATE_AUTO_LOITER", "NAVIGATION_STATE_AUTO_RTL",
        "NAVIGATION_STATE_POSITION_SLOW", "NAVIGATION_STATE_ALTITUDE_CRUISE",
        "NAVIGATION_STATE_ACRO", "NAVIGATION_STATE_DESCEND", "NAVIGATION_STATE_TERMINATION",
        "NAVIGATION_STATE_OFFBOARD", "NAVIGATION_STATE_STAB", "NAVIGATION_STATE_AUTO_TAKEOFF",
        "NAVIGATION_STATE_AUTO_LAND", "NAVIGATION_STATE_AUTO_FOLLOW_TARGET",
        "NAVIGATION_STATE_AUTO_PRECLAND", "NAVIGATION_STATE_ORBIT",
        "NAVIGATION_STATE_AUTO_VTOL_TAKEOFF", "NAVIGATION_STATE_MAX",
    ),
    "VehicleCommand": (
        "VEHICLE_CMD_NAV_RETURN_TO_LAUNCH", "VEHICLE_CMD_NAV_LAND", "VEHICLE_CMD_DO_SET_MODE",
        "VEHICLE_CMD_DO_FLIGHTTERMINATION", "VEHICLE_CMD_COMPONENT_ARM_DISARM",
        "VEHICLE_CMD_SET_NAV_STATE", "ARMING_ACTION_DISARM", "ARMING_ACTION_ARM",
    ),
    "VehicleCommandAck": (
        "VEHICLE_CMD_RESULT_ACCEPTED", "VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED",
        "VEHICLE_CMD_RESULT_DENIED", "VEHICLE_CMD_RESULT_UNSUPPORTED",
        "VEHICLE_CMD_RESULT_FAILED", "VEHICLE_CMD_RESULT_IN_PROGRESS",
        "VEHICLE_CMD_RESULT_CANCELLED",
    ),
    "EscStatus": ("CONNECTED_ESC_MAX",),
}

# Not in any .msg: MAVLink / PX4 values the runtime needs with VEHICLE_CMD_DO_SET_MODE and
# VEHICLE_CMD_COMPONENT_ARM_DISARM (MAVLink common.xml; PX4's commander/px4_custom_mode.h).
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1  # DO_SET_MODE param1
PX4_CUSTOM_MAIN_MODE_POSCTL = 3  # DO_SET_MODE param2
PX4_CUSTOM_MAIN_MODE_AUTO = 4
PX4_CUSTOM_MAIN_MODE_OFFBOARD = 6
PX4_CUSTOM_SUB_MODE_AUTO_LOITER = 3  # DO_SET_MODE param3 with PX4_CUSTOM_MAIN_MODE_AUTO
PX4_CUSTOM_SUB_MODE_AUTO_LAND = 6
ARM_DISARM_FORCE_MAGIC = 21196.0  # COMPONENT_ARM_DISARM param2: force (disarm in flight = kill)


# --------------------------------------------------------------------------------------------
# Types. Field order, types and array lengths are the .msg's; do not reorder.
# --------------------------------------------------------------------------------------------


@dataclass
class VehicleOdometry(IdlStruct, typename=_NS + "VehicleOdometry_"):
    """``VehicleOdometry.msg``: pose and twist in PX4's frames (see :mod:`.frames`).

    position [m] and velocity [m/s] in the ``pose_frame``/``velocity_frame`` (NED or world FRD,
    z down; or body FRD for ``VELOCITY_FRAME_BODY_FRD``); q = (w, x, y, z) rotates body FRD to
    the pose frame; angular_velocity [rad/s] in body FRD. Timestamps [us] since PX4 boot.
    """

    MESSAGE_VERSION = 0
    timestamp: t.uint64 = 0
    timestamp_sample: t.uint64 = 0
    pose_frame: t.uint8 = 0
    position: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    q: t.array[t.float32, 4] = field(default_factory=partial(_zeros, 4))
    velocity_frame: t.uint8 = 0
    velocity: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    angular_velocity: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    position_variance: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    orientation_variance: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    velocity_variance: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    reset_counter: t.uint8 = 0
    quality: t.int8 = 0


@dataclass
class VehicleStatus(IdlStruct, typename=_NS + "VehicleStatus_"):
    """``VehicleStatus.msg`` (message version 1): arming state, navigation state, failsafe."""

    MESSAGE_VERSION = 1
    timestamp: t.uint64 = 0
    armed_time: t.uint64 = 0
    takeoff_time: t.uint64 = 0
    arming_state: t.uint8 = 0
    latest_arming_reason: t.uint8 = 0
    latest_disarming_reason: t.uint8 = 0
    nav_state_timestamp: t.uint64 = 0
    nav_state_user_intention: t.uint8 = 0
    nav_state: t.uint8 = 0
    executor_in_charge: t.uint8 = 0
    valid_nav_states_mask: t.uint32 = 0
    can_set_nav_states_mask: t.uint32 = 0
    failure_detector_status: t.uint16 = 0
    hil_state: t.uint8 = 0
    vehicle_type: t.uint8 = 0
    failsafe: bool = False
    failsafe_and_user_took_over: bool = False
    failsafe_defer_state: t.uint8 = 0
    gcs_connection_lost: bool = False
    gcs_connection_lost_counter: t.uint8 = 0
    high_latency_data_link_lost: bool = False
    is_vtol: bool = False
    is_vtol_tailsitter: bool = False
    in_transition_mode: bool = False
    in_transition_to_fw: bool = False
    system_type: t.uint8 = 0
    system_id: t.uint8 = 0
    component_id: t.uint8 = 0
    safety_button_available: bool = False
    safety_off: bool = False
    power_input_valid: bool = False
    usb_connected: bool = False
    open_drone_id_system_present: bool = False
    open_drone_id_system_healthy: bool = False
    parachute_system_present: bool = False
    parachute_system_healthy: bool = False
    rc_calibration_in_progress: bool = False
    calibration_enabled: bool = False
    pre_flight_checks_pass: bool = False


@dataclass
class EscReport(IdlStruct, typename=_NS + "EscReport_"):
    """``EscReport.msg``: one ESC; esc_rpm [rpm], negative for reverse rotation."""

    timestamp: t.uint64 = 0
    esc_errorcount: t.uint32 = 0
    esc_rpm: t.int32 = 0
    esc_voltage: t.float32 = 0.0
    esc_current: t.float32 = 0.0
    esc_temperature: t.float32 = 0.0
    esc_address: t.uint8 = 0
    esc_cmdcount: t.uint8 = 0
    esc_state: t.uint8 = 0
    actuator_function: t.uint8 = 0
    failures: t.uint16 = 0
    esc_power: t.int8 = 0


@dataclass
class EscStatus(IdlStruct, typename=_NS + "EscStatus_"):
    """``EscStatus.msg``: up to 8 ESC reports (the rotor speeds for the wrench observer)."""

    timestamp: t.uint64 = 0
    counter: t.uint16 = 0
    esc_count: t.uint8 = 0
    esc_connectiontype: t.uint8 = 0
    esc_online_flags: t.uint8 = 0
    esc_armed_flags: t.uint8 = 0
    esc: t.array[EscReport, 8] = field(default_factory=lambda: [EscReport() for _ in range(8)])


@dataclass
class OffboardControlMode(IdlStruct, typename=_NS + "OffboardControlMode_"):
    """``OffboardControlMode.msg``: the offboard heartbeat and which set point level is used."""

    timestamp: t.uint64 = 0
    position: bool = False
    velocity: bool = False
    acceleration: bool = False
    attitude: bool = False
    body_rate: bool = False
    thrust_and_torque: bool = False
    direct_actuator: bool = False


@dataclass
class ActuatorMotors(IdlStruct, typename=_NS + "ActuatorMotors_"):
    """``ActuatorMotors.msg``: normalised thrust [-1, 1] for up to 12 motors; NaN stops one."""

    MESSAGE_VERSION = 0
    NUM_CONTROLS = 12
    ACTUATOR_FUNCTION_MOTOR1 = 101
    timestamp: t.uint64 = 0
    timestamp_sample: t.uint64 = 0
    reversible_flags: t.uint16 = 0
    control: t.array[t.float32, 12] = field(default_factory=partial(_zeros, 12))


@dataclass
class ActuatorServos(IdlStruct, typename=_NS + "ActuatorServos_"):
    """``ActuatorServos.msg``: normalised servo outputs [-1, 1] for up to 8 servos."""

    MESSAGE_VERSION = 0
    NUM_CONTROLS = 8
    timestamp: t.uint64 = 0
    timestamp_sample: t.uint64 = 0
    control: t.array[t.float32, 8] = field(default_factory=partial(_zeros, 8))


@dataclass
class TrajectorySetpoint(IdlStruct, typename=_NS + "TrajectorySetpoint_"):
    """``TrajectorySetpoint.msg``: NED set points [m, m/s, m/s^2, m/s^3], yaw [rad]; NaN = free."""

    MESSAGE_VERSION = 0
    timestamp: t.uint64 = 0
    position: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    velocity: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    acceleration: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    jerk: t.array[t.float32, 3] = field(default_factory=partial(_zeros, 3))
    yaw: t.float32 = 0.0
    yawspeed: t.float32 = 0.0


@dataclass
class VehicleCommand(IdlStruct, typename=_NS + "VehicleCommand_"):
    """``VehicleCommand.msg``: a MAVLink-style command (arm, mode, land, ...)."""

    MESSAGE_VERSION = 0
    timestamp: t.uint64 = 0
    param1: t.float32 = 0.0
    param2: t.float32 = 0.0
    param3: t.float32 = 0.0
    param4: t.float32 = 0.0
    param5: t.float64 = 0.0
    param6: t.float64 = 0.0
    param7: t.float32 = 0.0
    command: t.uint32 = 0
    target_system: t.uint8 = 0
    target_component: t.uint8 = 0
    source_system: t.uint8 = 0
    source_component: t.uint16 = 0
    confirmation: t.uint8 = 0
    from_external: bool = False


@dataclass
class VehicleCommandAck(IdlStruct, typename=_NS + "VehicleCommandAck_"):
    """``VehicleCommandAck.msg``: PX4's answer to a VehicleCommand."""

    MESSAGE_VERSION = 0
    timestamp: t.uint64 = 0
    command: t.uint32 = 0
    result: t.uint8 = 0
    result_param1: t.uint8 = 0
    result_param2: t.int32 = 0
    target_system: t.uint8 = 0
    target_component: t.uint16 = 0
    from_external: bool = False


#: Every type of this module, by .msg name.
MESSAGE_TYPES: dict[str, type[IdlStruct]] = {
    cls.__name__: cls
    for cls in (VehicleOdometry, VehicleStatus, EscReport, EscStatus, OffboardControlMode,
                ActuatorMotors, ActuatorServos, TrajectorySetpoint, VehicleCommand,
                VehicleCommandAck)
}


# --------------------------------------------------------------------------------------------
# Topics
# --------------------------------------------------------------------------------------------

_NAMESPACE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class Topic:
    """One row of :data:`TOPICS`.

    Attributes:
        name: uORB topic name, as in PX4's ``dds_topics.yaml`` (``vehicle_status``).
        type: The IDL struct carried.
        direction: Seen from comshift: ``"in"`` (PX4 publishes on ``fmu/out``) or ``"out"``
            (comshift publishes, PX4 subscribes on ``fmu/in``).
        in_default_yaml: Whether the pinned release's default ``dds_topics.yaml`` bridges it;
            ``False`` means the firmware needs the entry added.
    """

    name: str
    type: type[IdlStruct]
    direction: Literal["in", "out"]
    in_default_yaml: bool = True

    @property
    def version(self) -> int:
        """The message version (``MESSAGE_VERSION`` of the .msg; 0 where it has none)."""
        return int(getattr(self.type, "MESSAGE_VERSION", 0))

    @property
    def type_name(self) -> str:
        """The DDS type name, ``px4_msgs::msg::dds_::<Name>_``."""
        return self.type.__idl_typename__

    def ros_name(self, namespace: str | None = None) -> str:
        """ROS 2 topic name: ``/[<ns>/]fmu/<in|out>/<name>[_v<version>]``."""
        px4_dir = "out" if self.direction == "in" else "in"
        suffix = f"_v{self.version}" if self.version else ""
        prefix = f"/{_check_namespace(namespace)}" if namespace else ""
        return f"{prefix}/fmu/{px4_dir}/{self.name}{suffix}"

    def dds_name(self, namespace: str | None = None) -> str:
        """DDS topic name (ROS 2's ``rt`` prefix): ``rt/[<ns>/]fmu/<in|out>/<name>[_v<n>]``."""
        return "rt" + self.ros_name(namespace)


def _check_namespace(namespace: str) -> str:
    ns = namespace.strip("/")
    if not _NAMESPACE.match(ns):
        raise ValueError(f"bad DDS namespace {namespace!r}: want ROS 2 name tokens split by '/'")
    return ns


#: The one table of the topics comshift uses, by uORB name.
TOPICS: dict[str, Topic] = {
    tp.name: tp
    for tp in (
        Topic("vehicle_odometry", VehicleOdometry, "in"),
        Topic("vehicle_status", VehicleStatus, "in"),
        Topic("esc_status", EscStatus, "in", in_default_yaml=False),
        Topic("vehicle_command_ack", VehicleCommandAck, "in"),
        Topic("offboard_control_mode", OffboardControlMode, "out"),
        Topic("trajectory_setpoint", TrajectorySetpoint, "out"),
        Topic("actuator_motors", ActuatorMotors, "out"),
        Topic("actuator_servos", ActuatorServos, "out"),
        Topic("vehicle_command", VehicleCommand, "out"),
    )
}


def topic_name(name: str, namespace: str | None = None) -> str:
    """DDS topic name of the uORB topic ``name`` of :data:`TOPICS`, e.g. ``rt/fmu/out/...``.

    Args:
        name: A key of :data:`TOPICS`.
        namespace: PX4's client namespace (``UXRCE_DDS_NS`` / ``-n``), or None for none.
    """
    return TOPICS[name].dds_name(namespace)
