"""The DDS link to PX4: the node's side (:class:`DdsLink`) and the SITL vehicle's (:class:`DdsBus`).

Both speak PX4's uXRCE-DDS topics and message types (:mod:`comshift.flight.px4_msgs`, pinned
release there) through Eclipse Cyclone DDS, so no ROS 2 installation is needed; a ROS 2 node or
PX4 itself on the same domain sees the same samples. Values cross in PX4's frames (NED, FRD) and
are converted here (:mod:`comshift.flight.frames`): everything above this module is in
comshift's frames (W z up, B FLU).

Vehicle commands: ``arm``/``disarm`` (``VEHICLE_CMD_COMPONENT_ARM_DISARM``), ``kill`` (the same,
forced: PX4's flight termination by disarm in the air), ``offboard`` and ``hold``
(``VEHICLE_CMD_DO_SET_MODE`` with PX4's custom main mode OFFBOARD, or AUTO/LOITER), ``land``
(``VEHICLE_CMD_NAV_LAND``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from comshift.flight import frames
from comshift.flight import px4_msgs as msg
from comshift.flight.config import FlightConfig
from comshift.flight.dds import loopback_config, participant, reader_qos, writer_qos
from comshift.flight.node import Inputs, Odometry
from comshift.flight.sitl import NAV_OFFBOARD, Commands

#: PX4's custom main modes (px4_custom_mode.h) for ``DO_SET_MODE`` param2 (param3: sub mode).
PX4_MAIN_MODE_AUTO, PX4_MAIN_MODE_OFFBOARD = 4, 6
PX4_SUB_MODE_AUTO_LOITER = 3
_RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def _now_us() -> int:
    return time.monotonic_ns() // 1000


def _config(cfg: FlightConfig) -> str | None:
    return loopback_config() if cfg.interfaces == "loopback" else None


class _Endpoints:
    """Readers and writers of the topics of :data:`comshift.flight.px4_msgs.TOPICS`."""

    def __init__(self, cfg: FlightConfig, reads: tuple[str, ...], writes: tuple[str, ...],
                 writer_transient: bool = False) -> None:
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.dp = participant(cfg.resolved_domain_id(), _config(cfg))
        ns = cfg.namespace or None
        self.readers: dict[str, Any] = {}
        self.writers: dict[str, Any] = {}
        for name in reads:
            tp = Topic(self.dp, msg.topic_name(name, ns), msg.TOPICS[name].type)
            self.readers[name] = DataReader(self.dp, tp, qos=reader_qos())
        for name in writes:
            tp = Topic(self.dp, msg.topic_name(name, ns), msg.TOPICS[name].type)
            self.writers[name] = DataWriter(self.dp, tp,
                                            qos=writer_qos(transient_local=writer_transient))

    def latest(self, name: str) -> Any:
        """The newest valid sample of topic ``name`` since the last call, or None."""
        samples = self.valid(name)
        return samples[-1] if samples else None

    def valid(self, name: str) -> list[Any]:
        """Every valid sample of topic ``name`` since the last call.

        Instance-state changes (a writer leaving) come as invalid samples and are dropped.
        """
        from cyclonedds.sub import InvalidSample

        return [x for x in self.readers[name].take(N=64) if not isinstance(x, InvalidSample)]

    def write(self, name: str, sample: Any) -> None:
        """Publish ``sample`` on topic ``name``."""
        self.writers[name].write(sample)


class DdsLink:
    """The flight node's link to PX4 (a :class:`comshift.flight.node.Link`).

    Args:
        cfg: the flight configuration (domain, namespace, interfaces, the motor map).
    """

    def __init__(self, cfg: FlightConfig) -> None:
        self.cfg = cfg
        self.io = _Endpoints(cfg, ("vehicle_odometry", "vehicle_status", "esc_status"),
                             ("offboard_control_mode", "trajectory_setpoint", "actuator_motors",
                              "actuator_servos", "vehicle_command"))
        self._index = np.array(cfg.motors.index)

    def poll(self) -> Inputs:
        """Everything PX4 sent since the last call, in comshift's frames."""
        inp = Inputs()
        o = self.io.latest("vehicle_odometry")
        if o is not None:
            w = frames.odometry_to_world(o.position, o.q, o.velocity, o.angular_velocity,
                                         o.velocity_frame)
            inp.odometry = Odometry(o.timestamp_sample * 1e-6, w.p_W, w.v_W, w.R_WB, w.w_B,
                                    int(o.timestamp))
        s = self.io.latest("vehicle_status")
        if s is not None:
            inp.armed = s.arming_state == msg.ARMING_STATE_ARMED
            inp.offboard = s.nav_state == msg.NAVIGATION_STATE_OFFBOARD
        e = self.io.latest("esc_status")
        if e is not None:
            rpm = np.array([e.esc[i].esc_rpm for i in range(len(e.esc))], dtype=float)
            inp.rotor_speeds_rad_s = np.abs(rpm[self._index]) * _RPM_TO_RAD_S
        return inp

    def heartbeat(self, *, direct_actuator: bool, position: bool) -> None:
        """``OffboardControlMode``."""
        self.io.write("offboard_control_mode", msg.OffboardControlMode(
            timestamp=_now_us(), position=position, direct_actuator=direct_actuator))

    def actuators(self, motors: np.ndarray, servos: np.ndarray, sample_us: int = 0) -> None:
        """``ActuatorMotors`` and ``ActuatorServos``.

        ``timestamp_sample`` is ``sample_us``, the time stamp of the odometry they come from (the
        vehicle measures the latency with it).
        """
        t = _now_us()
        ts = int(sample_us) or t
        self.io.write("actuator_motors", msg.ActuatorMotors(
            timestamp=t, timestamp_sample=ts, control=[float(x) for x in motors]))
        self.io.write("actuator_servos", msg.ActuatorServos(
            timestamp=t, timestamp_sample=ts, control=[float(x) for x in servos]))

    def setpoint(self, p_WD: np.ndarray, yaw_rad: float) -> None:
        """``TrajectorySetpoint``: position and yaw, the rest not controlled (NaN)."""
        f = frames.trajectory_setpoint_from_world(p_W=p_WD, yaw_W=yaw_rad)
        self.io.write("trajectory_setpoint", msg.TrajectorySetpoint(
            timestamp=_now_us(), position=[float(x) for x in f["position"]],
            velocity=[float(x) for x in f["velocity"]],
            acceleration=[float(x) for x in f["acceleration"]],
            jerk=[float(x) for x in f["jerk"]], yaw=float(f["yaw"]),
            yawspeed=float(f["yawspeed"])))

    def command(self, name: str) -> None:
        """``VehicleCommand`` ``name`` (module docstring)."""
        p = {"arm": (msg.VEHICLE_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0),
             "disarm": (msg.VEHICLE_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0, 0.0),
             "kill": (msg.VEHICLE_CMD_COMPONENT_ARM_DISARM, 0.0, msg.ARM_DISARM_FORCE_MAGIC, 0.0),
             "offboard": (msg.VEHICLE_CMD_DO_SET_MODE, 1.0, PX4_MAIN_MODE_OFFBOARD, 0.0),
             "hold": (msg.VEHICLE_CMD_DO_SET_MODE, 1.0, PX4_MAIN_MODE_AUTO,
                      PX4_SUB_MODE_AUTO_LOITER),
             "land": (msg.VEHICLE_CMD_NAV_LAND, 0.0, 0.0, 0.0)}[name]
        self.io.write("vehicle_command", msg.VehicleCommand(
            timestamp=_now_us(), command=p[0], param1=p[1], param2=float(p[2]),
            param3=float(p[3]), target_system=1, target_component=1, source_system=1,
            source_component=1, from_external=True))


class DdsBus:
    """The SITL vehicle's side (a :class:`comshift.flight.sitl.VehicleBus`): PX4's topics.

    Args:
        cfg: the flight configuration (domain, namespace, interfaces, the motor map).
    """

    def __init__(self, cfg: FlightConfig) -> None:
        self.cfg = cfg
        self.io = _Endpoints(cfg, ("offboard_control_mode", "trajectory_setpoint",
                                   "actuator_motors", "actuator_servos", "vehicle_command"),
                             ("vehicle_odometry", "vehicle_status", "esc_status"))
        self._index = list(cfg.motors.index)
        #: Odometry-to-command latencies measured on the commands received [us].
        self.latency_us: list[int] = []

    def poll_commands(self) -> Commands:
        """Everything the node sent since the last call, in comshift's frames."""
        c = Commands()
        h = self.io.latest("offboard_control_mode")
        if h is not None:
            c.heartbeat = (bool(h.direct_actuator), bool(h.position))
        m = self.io.latest("actuator_motors")
        if m is not None:
            c.motors = np.array(m.control, dtype=float)
            if m.timestamp_sample:  # odometry published -> command received, one clock
                self.latency_us.append(_now_us() - int(m.timestamp_sample))
        s = self.io.latest("actuator_servos")
        if s is not None:
            c.servos = np.array(s.control, dtype=float)
        sp = self.io.latest("trajectory_setpoint")
        if sp is not None:
            c.setpoint = (frames.ned_to_world(np.array(sp.position, dtype=float)),
                          float(frames.yaw_ned_to_world(sp.yaw)))
        for v in self.io.valid("vehicle_command"):
            c.commands.append(_command_name(v))
        return c

    def odometry(self, t_s: float, p_WB: np.ndarray, v_WB_W: np.ndarray, R_WB: np.ndarray,
                 w_WB_B: np.ndarray) -> None:
        """``VehicleOdometry`` in NED/FRD."""
        t = _now_us()
        q = frames.rotmat_to_quat(frames.rotmat_world_body_to_ned_frd(R_WB))
        self.io.write("vehicle_odometry", msg.VehicleOdometry(
            timestamp=t, timestamp_sample=round(t_s * 1e6), pose_frame=msg.POSE_FRAME_NED,
            position=[float(x) for x in frames.world_to_ned(p_WB)],
            q=[float(x) for x in q], velocity_frame=msg.VELOCITY_FRAME_NED,
            velocity=[float(x) for x in frames.world_to_ned(v_WB_W)],
            angular_velocity=[float(x) for x in frames.flu_to_frd(w_WB_B)]))

    def status(self, armed: bool, nav_state: int) -> None:
        """``VehicleStatus``."""
        self.io.write("vehicle_status", msg.VehicleStatus(
            timestamp=_now_us(), nav_state=nav_state,
            arming_state=msg.ARMING_STATE_ARMED if armed else msg.ARMING_STATE_DISARMED))

    def esc(self, omega_rad_s: np.ndarray) -> None:
        """``EscStatus``: each rotor's speed on the ESC of its motor output."""
        reports = [msg.EscReport() for _ in range(8)]
        for i, out in enumerate(self._index):
            if out < 8:
                reports[out] = msg.EscReport(esc_rpm=round(omega_rad_s[i] / _RPM_TO_RAD_S))
        self.io.write("esc_status", msg.EscStatus(timestamp=_now_us(), esc_count=8,
                                                  esc=reports))


def _command_name(v: Any) -> str:
    """The node's name of a ``VehicleCommand`` (the inverse of :meth:`DdsLink.command`)."""
    if v.command == msg.VEHICLE_CMD_COMPONENT_ARM_DISARM:
        if v.param1 >= 0.5:
            return "arm"
        return "kill" if v.param2 == msg.ARM_DISARM_FORCE_MAGIC else "disarm"
    if v.command == msg.VEHICLE_CMD_DO_SET_MODE:
        return "offboard" if round(v.param2) == PX4_MAIN_MODE_OFFBOARD else "hold"
    if v.command == msg.VEHICLE_CMD_NAV_LAND:
        return "land"
    return f"unknown:{v.command}"


__all__ = ["NAV_OFFBOARD", "DdsBus", "DdsLink"]
