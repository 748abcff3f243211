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
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from comshift.flight import frames, odometry
from comshift.flight import px4_msgs as msg
from comshift.flight.cdr import Codec, RawWriter, take_raw
from comshift.flight.config import FlightConfig
from comshift.flight.dds import (
    compatibility_config,
    loopback_config,
    participant,
    reader_qos,
    writer_qos,
)
from comshift.flight.engage import Ack
from comshift.flight.node import Inputs
from comshift.flight.sitl import NAV_OFFBOARD, Commands
from comshift.model.rotations import R_to_quat

#: This node's MAVLink identity in ``VehicleCommand`` (PX4 acks to it: target = our source).
SOURCE_SYSTEM, SOURCE_COMPONENT = 1, 1
#: PX4's custom main modes (px4_custom_mode.h) for ``DO_SET_MODE`` param2 (param3: sub mode).
PX4_MAIN_MODE_AUTO, PX4_MAIN_MODE_OFFBOARD = 4, 6
PX4_SUB_MODE_AUTO_LOITER = 3
_RPM_TO_RAD_S = 2.0 * math.pi / 60.0


def _now_us() -> int:
    """Time stamps of outgoing messages: the companion's Unix-epoch clock [us].

    That is the agent's clock, which PX4 (time sync on) converts to its own with the offset it
    measured; ROS 2 nodes stamp the same way (docs/conventions.md, "Flight clock").
    """
    return time.time_ns() // 1000


def dds_config(cfg: FlightConfig, environ: Mapping[str, str] | None = None) -> str:
    """The Cyclone DDS configuration of a participant: a list Cyclone merges, later wins.

    comshift's compatibility settings (:func:`comshift.flight.dds.compatibility_config`: Fast DDS
    2.x and 3.x peers match), then its loopback configuration (``interfaces: loopback``), then
    ``$CYCLONEDDS_URI`` (a user's settings), then ``cfg.dds_config``; with ``cfg.security``, its
    ``<Security>`` element (:func:`comshift.flight.security.security_xml`; the binding is checked
    for DDS Security first, one line if it has none).

    Args:
        cfg: the flight configuration.
        environ: the environment (None: ``os.environ``).

    Returns:
        The configuration for ``Domain(id, config)``.
    """
    env = os.environ if environ is None else environ
    parts = [compatibility_config()]
    if cfg.interfaces == "loopback":
        parts.append(loopback_config())
    uri = env.get("CYCLONEDDS_URI", "").strip()
    if uri:
        parts.append(uri)
    if cfg.dds_config is not None:
        parts.append(Path(cfg.dds_config).resolve().as_uri())
    if cfg.security is not None:
        from comshift.flight.security import check_cyclone_security, security_xml

        element = security_xml(Path(cfg.security.dir), cfg.security.name)
        check_cyclone_security()
        parts.append(f'<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any">{element}'
                     "</Domain></CycloneDDS>")
    return ",".join(parts)


class Endpoints:
    """Readers and writers of the topics of :data:`comshift.flight.px4_msgs.TOPICS`."""

    def __init__(self, cfg: FlightConfig, reads: tuple[str, ...], writes: tuple[str, ...],
                 writer_transient: bool = False) -> None:
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic

        self.dp = participant(cfg.resolved_domain_id(), dds_config(cfg))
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
        self.own = str(self.dp.guid)
        #: Only samples written by this participant are taken (None: anyone's; see watch).
        self.trusted: str | None = None
        self.dropped: list[str] = []
        self._writer_of: dict[int, str] = {}

    def latest(self, name: str) -> Any:
        """The newest valid sample of topic ``name`` since the last call, or None."""
        samples = self.valid(name)
        return samples[-1] if samples else None

    def valid(self, name: str) -> list[Any]:
        """Every valid sample of topic ``name`` since the last call from the trusted writer.

        Instance-state changes (a writer leaving) come as invalid samples and are dropped;
        samples of another participant than :attr:`trusted` (once set) are dropped and named
        in :attr:`dropped`.
        """
        from cyclonedds.sub import InvalidSample

        reader = self.readers[name]
        out = []
        for x in reader.take(N=64):
            if isinstance(x, InvalidSample):
                continue
            if self.trusted is not None:
                who = self.writer_of(reader, x.sample_info.publication_handle)
                if who != self.trusted:
                    self.dropped.append(f"writer: a sample of {name} from participant {who}, "
                                        f"not the vehicle's {self.trusted}")
                    continue
            out.append(x)
        return out

    def writer_of(self, reader: Any, handle: int) -> str:
        """The participant GUID of the writer behind a sample's publication handle."""
        who = self._writer_of.get(handle)
        if who is None:
            try:
                who = str(reader.get_matched_publication_data(handle).participant_key)
            except Exception:  # (the writer left before we asked)
                who = "unknown"
            self._writer_of[handle] = who
        return who

    def write(self, name: str, sample: Any) -> None:
        """Publish ``sample`` on topic ``name``."""
        self.writers[name].write(sample)

    def raw_writer(self, name: str) -> RawWriter:
        """A preallocated message of topic ``name`` to fill and send (``flight.cdr``)."""
        return RawWriter(self.writers[name], msg.TOPICS[name].type)

    def valid_raw(self, name: str) -> list[tuple[bytes, Any]]:
        """:meth:`valid`, as payload bytes with their sample info (decode with a ``Codec``)."""
        reader = self.readers[name]
        out = []
        for data, info in take_raw(reader):
            if data is None:
                continue
            if self.trusted is not None:
                who = self.writer_of(reader, info.publication_handle)
                if who != self.trusted:
                    self.dropped.append(f"writer: a sample of {name} from participant {who}, "
                                        f"not the vehicle's {self.trusted}")
                    continue
            out.append((data, info))
        return out


class DdsLink:
    """The flight node's link to PX4 (a :class:`comshift.flight.node.Link`).

    Args:
        cfg: the flight configuration (domain, namespace, interfaces, the motor map).
    """

    def __init__(self, cfg: FlightConfig) -> None:
        self.cfg = cfg
        self.io = Endpoints(cfg, ("vehicle_odometry", "vehicle_status", "esc_status",
                                   "vehicle_command_ack"),
                             ("offboard_control_mode", "trajectory_setpoint", "actuator_motors",
                              "actuator_servos", "vehicle_command"))
        self._index = np.array(cfg.motors.index)
        self.watch = WriterWatch(self.io, cfg.namespace or None)
        # the hot topics without per-field Python (comshift.flight.cdr)
        self._odometry_of = odometry.Decoder(Codec(msg.VehicleOdometry))
        self._esc = Codec(msg.EscStatus)
        self._motors = self.io.raw_writer("actuator_motors")
        self._servos = self.io.raw_writer("actuator_servos")
        self._heartbeat = self.io.raw_writer("offboard_control_mode")
        self._odometry_ready = None  # (WaitSet, ReadCondition) once waited on

    def poll(self) -> Inputs:
        """Everything the vehicle sent since the last call, in comshift's frames.

        Only samples of the vehicle's participant are taken (the writer of the first odometry
        sample, once no other participant writes the vehicle's topics); another writer on the
        vehicle's topics or on this node's is reported in ``Inputs.intrusion``.
        """
        inp = self.poll_odometry()
        rest = self.poll_rest()
        rest.odometry, rest.rejected = inp.odometry, inp.rejected + rest.rejected
        return rest

    def poll_odometry(self) -> Inputs:
        """The newest odometry sample of the vehicle since the last call (``Inputs.odometry``).

        The flight node's hot path: the command computed from it is sent before
        :meth:`poll_rest` takes the other topics.
        """
        inp = Inputs()
        data = self._trust_and_pick(take_raw(self.io.readers["vehicle_odometry"]))
        if data is not None:
            inp.odometry = self._odometry_of(data)
        inp.rejected, self.io.dropped = self.io.dropped, []
        return inp

    def poll_rest(self) -> Inputs:
        """Everything but the odometry since the last call: status, ESC report, acks, writers."""
        inp = Inputs()
        inp.intrusion = self.watch.poll()
        s = self.io.latest("vehicle_status")
        if s is not None:
            inp.armed = s.arming_state == msg.ARMING_STATE_ARMED
            inp.offboard = s.nav_state == msg.NAVIGATION_STATE_OFFBOARD
            inp.px4_failsafe = bool(s.failsafe)
        esc = self.io.valid_raw("esc_status")
        if esc:
            rpm = self._esc.decode(esc[-1][0])["esc"]["esc_rpm"]
            inp.rotor_speeds_rad_s = np.abs(rpm[self._index].astype(float)) * _RPM_TO_RAD_S
        for a in self.io.valid("vehicle_command_ack"):
            if (a.target_system, a.target_component) in ((0, 0), (SOURCE_SYSTEM,
                                                                  SOURCE_COMPONENT)):
                inp.acks.append(Ack(int(a.command), int(a.result)))
        inp.rejected, self.io.dropped = self.io.dropped, []
        return inp

    def _trust_and_pick(self, raw: list[tuple[bytes | None, Any]]) -> bytes | None:
        """The newest odometry payload of the vehicle; the first one's writer becomes trusted."""
        reader = self.io.readers["vehicle_odometry"]
        pick = None
        for data, info in raw:
            if data is None:
                continue
            who = self.io.writer_of(reader, info.publication_handle)
            if self.io.trusted is None and self.watch.sole_vehicle_writer(who):
                self.io.trusted = who
            if who != self.io.trusted:
                self.io.dropped.append(f"writer: odometry from participant {who}, not the "
                                       f"vehicle's {self.io.trusted or '(none yet)'}")
                continue
            pick = data
        return pick

    def wait_odometry(self, timeout_s: float) -> bool:
        """Block until an odometry sample is waiting, at most ``timeout_s``; whether one is."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
        from cyclonedds.util import duration

        if self._odometry_ready is None:
            reader = self.io.readers["vehicle_odometry"]
            cond = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
            ws = WaitSet(self.io.dp)
            ws.attach(cond)
            self._odometry_ready = (ws, duration)
        ws, duration = self._odometry_ready
        return ws.wait(duration(microseconds=max(0, round(timeout_s * 1e6)))) > 0

    def heartbeat(self, *, direct_actuator: bool, position: bool) -> None:
        """``OffboardControlMode``."""
        h = self._heartbeat
        h.field("timestamp")[0] = _now_us()
        h.field("position")[0], h.field("direct_actuator")[0] = position, direct_actuator
        h.send()

    def actuators(self, motors: np.ndarray, servos: np.ndarray, sample_us: int = 0) -> None:
        """``ActuatorMotors`` and ``ActuatorServos``.

        ``timestamp_sample`` is ``sample_us``, the time stamp of the odometry they come from (the
        vehicle measures the latency with it).
        """
        t = _now_us()
        ts = int(sample_us) or t
        for w, u in ((self._motors, motors), (self._servos, servos)):
            w.field("timestamp")[0], w.field("timestamp_sample")[0] = t, ts
            w.field("control")[:] = u
            w.send()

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
            param3=float(p[3]), target_system=1, target_component=1,
            source_system=SOURCE_SYSTEM, source_component=SOURCE_COMPONENT, from_external=True))


class DdsBus:
    """The SITL vehicle's side (a :class:`comshift.flight.sitl.VehicleBus`): PX4's topics.

    Args:
        cfg: the flight configuration (domain, namespace, interfaces, the motor map).
    """

    def __init__(self, cfg: FlightConfig) -> None:
        self.cfg = cfg
        self.io = Endpoints(cfg, ("offboard_control_mode", "trajectory_setpoint",
                                   "actuator_motors", "actuator_servos", "vehicle_command"),
                             ("vehicle_odometry", "vehicle_status", "esc_status",
                              "vehicle_command_ack"), writer_transient=True)
        self._index = list(cfg.motors.index)
        #: Odometry-to-command latencies [us], one per odometry sample a command came from (its
        #: first command): from the sample's publication to the command's receipt here, and to
        #: its publication by the node (its DDS source time stamp; the same clock on one computer).
        self.latency_us: list[int] = []
        self.latency_sent_us: list[int] = []
        self._age_us = 0
        self._last_sample_us = 0
        self._codecs = {n: Codec(msg.TOPICS[n].type) for n in
                        ("offboard_control_mode", "actuator_motors", "actuator_servos")}
        self._odometry = self.io.raw_writer("vehicle_odometry")
        self._esc = self.io.raw_writer("esc_status")
        self._arrivals()
        self._odometry.rec["pose_frame"] = msg.POSE_FRAME_NED
        self._odometry.rec["velocity_frame"] = msg.VELOCITY_FRAME_NED
        self._esc.rec["esc_count"] = 8

    def poll_commands(self) -> Commands:
        """Everything the node sent since the last call, in comshift's frames."""
        c = Commands()
        h = self._latest("offboard_control_mode")
        if h is not None:
            c.heartbeat = (bool(h["direct_actuator"]), bool(h["position"]))
        m = self._latest("actuator_motors")
        if m is not None:
            c.motors = m["control"].astype(float)
        s = self._latest("actuator_servos")
        if s is not None:
            c.servos = s["control"].astype(float)
        sp = self.io.latest("trajectory_setpoint")
        if sp is not None:
            c.setpoint = (frames.ned_to_world(np.array(sp.position, dtype=float)),
                          float(frames.yaw_ned_to_world(sp.yaw)))
        for v in self.io.valid("vehicle_command"):
            c.commands.append(_command_name(v))
        return c

    def _arrivals(self) -> None:
        """Date each actuator command on its arrival (a listener in Cyclone's receive thread).

        For the first command from each odometry sample (its ``timestamp_sample``): the time
        from the sample's publication to the command's arrival here (:attr:`latency_us`) and to
        its publication by the node (its DDS source time stamp, :attr:`latency_sent_us`).
        """
        from cyclonedds.core import InstanceState, Listener, SampleState, ViewState

        from comshift.flight.cdr import ddspy_read

        if ddspy_read is None:  # pragma: no cover - no C layer: no latency figures
            return
        codec, mask = self._codecs["actuator_motors"], (
            SampleState.NotRead | ViewState.Any | InstanceState.Any)

        def arrived(reader: Any) -> None:
            now = _now_us()
            for data, info in ddspy_read(reader._ref, mask, 8):
                if not info.valid_data:
                    continue
                ts = int(codec.decode(data)["timestamp_sample"])
                if ts and ts != self._last_sample_us:
                    self._last_sample_us = ts
                    published = ts + self._age_us
                    self.latency_us.append(now - published)
                    self.latency_sent_us.append(info.source_timestamp // 1000 - published)

        # kept: a listener collected while its callback runs deadlocks (the GIL against
        # Cyclone's delete, which waits for the callback)
        self._listener = Listener(on_data_available=arrived)
        self.io.readers["actuator_motors"].set_listener(self._listener)

    def _latest(self, name: str) -> Any:
        """The newest valid sample of a hot topic since the last call, as a record, or None."""
        got = self.io.valid_raw(name)
        return self._codecs[name].decode(got[-1][0]) if got else None

    def odometry(self, t_s: float, p_WB: np.ndarray, v_WB_W: np.ndarray, R_WB: np.ndarray,
                 w_WB_B: np.ndarray, age_s: float = 0.0) -> None:
        """``VehicleOdometry`` in NED/FRD, stamped as PX4 does (epoch; sample ``age_s`` ago)."""
        t = _now_us()
        r = self._odometry.rec
        self._age_us = round(age_s * 1e6)
        r["timestamp"], r["timestamp_sample"] = t, t - self._age_us
        r["position"] = frames.world_to_ned(p_WB)
        r["q"] = R_to_quat(frames.rotmat_world_body_to_ned_frd(R_WB))
        r["velocity"] = frames.world_to_ned(v_WB_W)
        r["angular_velocity"] = frames.flu_to_frd(w_WB_B)
        self._odometry.send()

    def status(self, armed: bool, nav_state: int, failsafe: bool = False) -> None:
        """``VehicleStatus`` (``failsafe``: PX4's own failsafe flag)."""
        self.io.write("vehicle_status", msg.VehicleStatus(
            timestamp=_now_us(), nav_state=nav_state, failsafe=bool(failsafe),
            arming_state=msg.ARMING_STATE_ARMED if armed else msg.ARMING_STATE_DISARMED))

    def ack(self, name: str, result: int) -> None:
        """``VehicleCommandAck`` to the node (target: its MAVLink identity)."""
        from comshift.flight.engage import COMMAND_IDS

        self.io.write("vehicle_command_ack", msg.VehicleCommandAck(
            timestamp=_now_us(), command=COMMAND_IDS.get(name, 0), result=int(result),
            target_system=SOURCE_SYSTEM, target_component=SOURCE_COMPONENT,
            from_external=False))

    def esc(self, omega_rad_s: np.ndarray) -> None:
        """``EscStatus``: each rotor's speed on the ESC of its motor output."""
        r = self._esc.rec
        r["timestamp"] = _now_us()
        rpm = r["esc"]["esc_rpm"]
        for i, out in enumerate(self._index):
            if out < 8:
                rpm[out] = round(omega_rad_s[i] / _RPM_TO_RAD_S)
        self._esc.send()


class WriterWatch:
    """Every writer on the domain of a topic of :data:`~comshift.flight.px4_msgs.TOPICS`.

    Discovery (DDS's built-in publication topic) names each writer's participant. This node's
    own topics (``fmu/in``) may be written by this participant only; the vehicle's (``fmu/out``)
    by one participant, PX4's agent: the first writer of odometry, trusted only while no other
    participant writes any vehicle topic. Anything else is an intrusion.

    Args:
        io: the node's endpoints (its participant, and the trusted writer it sets).
        namespace: PX4's client namespace, or None.
    """

    def __init__(self, io: Endpoints, namespace: str | None) -> None:
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication

        self.io = io
        self.ours = {msg.topic_name(n, namespace): n for n, tp in msg.TOPICS.items()
                     if tp.direction == "out"}
        self.vehicle = {msg.topic_name(n, namespace): n for n, tp in msg.TOPICS.items()
                        if tp.direction == "in"}
        self.reader = BuiltinDataReader(io.dp, BuiltinTopicDcpsPublication)
        #: participant GUID -> the vehicle topics it writes
        self.vehicle_writers: dict[str, set[str]] = {}
        self.intrusion: str | None = None
        self._n = 0

    def poll(self, force: bool = False) -> str | None:
        """The first intrusion seen so far (one line), or None.

        Reads the writers discovered since the last read, every fifth call (50 Hz at 250 Hz)
        unless ``force``.
        """
        from cyclonedds.sub import InvalidSample

        self._n += 1
        if self._n % 5 and not force:
            return self.intrusion
        for ep in self.reader.take(N=256):
            if isinstance(ep, InvalidSample):
                continue
            who, topic = str(ep.participant_key), ep.topic_name
            if topic in self.ours and who != self.io.own:
                self._flag(f"another writer on this node's topic {topic} (participant {who})")
            elif topic in self.vehicle:
                self.vehicle_writers.setdefault(who, set()).add(self.vehicle[topic])
                trusted = self.io.trusted
                if trusted is not None and who != trusted:
                    self._flag(f"another writer on the vehicle's topic {topic} (participant "
                               f"{who}; the vehicle is {trusted})")
        return self.intrusion

    def sole_vehicle_writer(self, who: str) -> bool:
        """Whether ``who`` may be trusted as the vehicle: no other participant writes its topics.

        Flags an intrusion when another does (then nobody is trusted: the node will not engage).
        """
        self.poll(force=True)
        others = sorted(p for p in self.vehicle_writers if p != who)
        if others:
            self._flag(f"more than one participant writes the vehicle's topics ({who} and "
                       f"{', '.join(others)}): cannot tell the vehicle")
            return False
        return True

    def _flag(self, line: str) -> None:
        if self.intrusion is None:
            self.intrusion = line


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
