"""comshift.flight.px4_msgs and .dds: CDR bytes equal to an independent ROS 2 serialiser, topic
names, constants, and a DDS round trip between two processes on the loopback interface.

The independent serialiser is rosbags: it builds its types from the pinned ``.msg`` texts (kept in
tests/data/px4_msgs/release-1.17) and writes ROS 2 CDR, the bytes a ROS 2 node (and PX4's
micro-CDR, which follows the same rules) puts on the wire. The negative controls below check that
a swapped field, a changed type or a changed array length is caught.

No ``from __future__ import annotations`` here: cyclonedds reads the test structs' annotations.
"""

import dataclasses
import os
import subprocess
import sys
import textwrap
import typing
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
pytest.importorskip("rosbags")

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as ct
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from comshift.flight import dds
from comshift.flight import px4_msgs as m
from conftest import DATA

MSG_DIR = DATA / "px4_msgs" / "release-1.17"
SRC = Path(__file__).parents[1] / "src"
# Messages comshift sends or receives (EscReport travels inside EscStatus).
NAMES = sorted(m.MESSAGE_TYPES)
# The 4-byte encapsulation header both serialisers write first: representation id CDR_LE
# (0x0001, XCDR1 little endian, big-endian on the wire) and two option bytes, 0.
CDR_LE_HEADER = b"\x00\x01\x00\x00"

_NP = {"bool": np.bool_, "int8": np.int8, "uint8": np.uint8, "int16": np.int16,
       "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
       "uint64": np.uint64, "float32": np.float32, "float64": np.float64}


@pytest.fixture(scope="module")
def store():
    st = get_typestore(Stores.EMPTY)
    types = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"px4_msgs/msg/{path.stem}"))
    st.register(types)
    return st


# ---- values: a distinct, exactly representable value for every field and array element --------

def _scalar(kind: str, k: int):
    if kind == "bool":
        return (k * 7) % 3 != 0
    if kind in ("float32", "float64"):
        v = (k % 17 + 1) * 1.25 * (-1) ** k  # exact in float32
        return v + 1e-9 * k if kind == "float64" else v
    bits = int(kind.lstrip("uint"))
    if kind.startswith("u"):
        return (0x0123456789ABCDEF * (k + 1)) % (1 << bits) or 1
    return ((k * 37 + 11) % (1 << (bits - 1))) * (-1) ** k


def _value(store, node, k: int):
    nodetype, desc = node
    if nodetype == Nodetype.BASE:
        return _scalar(desc[0], k)
    if nodetype == Nodetype.NAME:
        return _values(store, desc, k)
    assert nodetype == Nodetype.ARRAY, node
    sub, length = desc
    return [_value(store, sub, k * 31 + i) for i in range(length)]


def _values(store, typename: str, seed: int = 1) -> dict:
    _, fields = store.fielddefs[typename]
    return {name: _value(store, node, seed * 101 + i) for i, (name, node) in enumerate(fields)}


def _cyclone(cls, values: dict):
    """The cyclonedds instance of ``cls`` holding ``values`` (nested dicts -> nested structs)."""
    hints = typing.get_type_hints(cls, include_extras=True)
    kw = {}
    for name, v in values.items():
        if isinstance(v, dict):
            v = _cyclone(hints[name], v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            sub = typing.get_args(hints[name])[1].subtype
            v = [_cyclone(sub, e) for e in v]
        kw[name] = v
    return cls(**kw)


def _rosbags(store, typename: str, values: dict):
    _, fields = store.fielddefs[typename]
    kw = {}
    for name, node in fields:
        v = values[name]
        if node[0] == Nodetype.NAME:
            v = _rosbags(store, node[1], v)
        elif node[0] == Nodetype.ARRAY:
            (subtype, subdesc), _ = node[1]
            if subtype == Nodetype.NAME:
                v = [_rosbags(store, subdesc, e) for e in v]
            else:
                v = np.array(v, dtype=_NP[subdesc[0]])
        kw[name] = v
    return store.types[typename](**kw)


def _both(store, cls, name: str, seed: int = 1):
    """(cyclonedds bytes, rosbags bytes, the values) for type ``cls`` against ``name``.msg."""
    values = _values(store, f"px4_msgs/msg/{name}", seed)
    ours = _cyclone(cls, values).serialize()
    theirs = bytes(store.serialize_cdr(_rosbags(store, f"px4_msgs/msg/{name}", values),
                                       f"px4_msgs/msg/{name}"))
    return ours, theirs, values


# ---- byte compatibility ---------------------------------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_cdr_bytes_equal_rosbags_from_msg(store, name):
    cls = m.MESSAGE_TYPES[name]
    for seed in (1, 2):
        ours, theirs, _ = _both(store, cls, name, seed)
        # Both write the encapsulation header; compare it on its own, then the body, so a
        # header difference (e.g. XCDR2's 0x0007, or options) reads as such.
        assert ours[:4] == CDR_LE_HEADER
        assert theirs[:4] == CDR_LE_HEADER
        assert ours[4:] == theirs[4:], name


@pytest.mark.parametrize("name", NAMES)
def test_deserialise_each_way(store, name):
    cls = m.MESSAGE_TYPES[name]
    ours, theirs, values = _both(store, cls, name)
    assert cls.deserialize(theirs) == _cyclone(cls, values)
    back = store.deserialize_cdr(ours, f"px4_msgs/msg/{name}")
    again = bytes(store.serialize_cdr(back, f"px4_msgs/msg/{name}"))
    assert again == ours


def _spec_ours(hint):
    if hint is bool:
        return ("bool",)
    args = typing.get_args(hint)
    if not args:  # a nested struct
        return ("name", hint.__name__)
    holder = args[1]
    if isinstance(holder, str):
        return (holder,)
    return ("array", _spec_ours(holder.subtype), holder.length)


def _spec_theirs(node):
    nodetype, desc = node
    if nodetype == Nodetype.BASE:
        return (desc[0],)
    if nodetype == Nodetype.NAME:
        return ("name", desc.rsplit("/", 1)[-1])
    return ("array", _spec_theirs(desc[0]), desc[1])


@pytest.mark.parametrize("name", NAMES)
def test_fields_names_types_order_equal_msg(store, name):
    """Also catches what bytes cannot: two swapped fields holding equal values, a renamed one."""
    cls = m.MESSAGE_TYPES[name]
    hints = typing.get_type_hints(cls, include_extras=True)
    ours = [(f.name, _spec_ours(hints[f.name])) for f in dataclasses.fields(cls)]
    theirs = [(n, _spec_theirs(node)) for n, node in store.fielddefs[f"px4_msgs/msg/{name}"][1]]
    assert ours == theirs
    assert cls.__idl_typename__ == f"px4_msgs::msg::dds_::{name}_"


# Negative controls: wrong layouts that the byte test must reject.
@dataclasses.dataclass
class _SwappedTrajectory(IdlStruct, typename="comshift_test::SwappedTrajectory_"):
    timestamp: ct.uint64 = 0
    position: ct.array[ct.float32, 3] = dataclasses.field(default_factory=lambda: [0.0] * 3)
    acceleration: ct.array[ct.float32, 3] = dataclasses.field(default_factory=lambda: [0.0] * 3)
    velocity: ct.array[ct.float32, 3] = dataclasses.field(default_factory=lambda: [0.0] * 3)
    jerk: ct.array[ct.float32, 3] = dataclasses.field(default_factory=lambda: [0.0] * 3)
    yaw: ct.float32 = 0.0
    yawspeed: ct.float32 = 0.0


@dataclasses.dataclass
class _ShortServos(IdlStruct, typename="comshift_test::ShortServos_"):
    timestamp: ct.uint64 = 0
    timestamp_sample: ct.uint64 = 0
    control: ct.array[ct.float32, 7] = dataclasses.field(default_factory=lambda: [0.0] * 7)


@dataclasses.dataclass
class _Float32Param5Command(IdlStruct, typename="comshift_test::Float32Param5Command_"):
    timestamp: ct.uint64 = 0
    param1: ct.float32 = 0.0
    param2: ct.float32 = 0.0
    param3: ct.float32 = 0.0
    param4: ct.float32 = 0.0
    param5: ct.float32 = 0.0
    param6: ct.float64 = 0.0
    param7: ct.float32 = 0.0
    command: ct.uint32 = 0
    target_system: ct.uint8 = 0
    target_component: ct.uint8 = 0
    source_system: ct.uint8 = 0
    source_component: ct.uint16 = 0
    confirmation: ct.uint8 = 0
    from_external: bool = False


def test_byte_test_catches_swap_length_and_type(store):
    ours, theirs, _ = _both(store, _SwappedTrajectory, "TrajectorySetpoint")
    assert ours != theirs  # velocity <-> acceleration swapped
    values = _values(store, "px4_msgs/msg/ActuatorServos")
    values["control"] = values["control"][:7]
    short = _ShortServos(**values).serialize()
    _, theirs, _ = _both(store, m.ActuatorServos, "ActuatorServos")
    assert short != theirs  # float32[7] instead of float32[8]
    values = _values(store, "px4_msgs/msg/VehicleCommand")
    values["param5"] = float(np.float32(values["param5"]))
    wrong = _Float32Param5Command(**values).serialize()
    _, theirs, _ = _both(store, m.VehicleCommand, "VehicleCommand")
    assert wrong != theirs  # float32 param5 instead of float64


# ---- constants and topics -------------------------------------------------------------------


def test_constants_equal_msg(store):
    for msg, names in m.MSG_CONSTANTS.items():
        consts = {c[0]: c[2] for c in store.fielddefs[f"px4_msgs/msg/{msg}"][0]}
        for n in names:
            assert getattr(m, n) == consts[n], (msg, n)
    for name, cls in m.MESSAGE_TYPES.items():
        consts = {c[0]: c[2] for c in store.fielddefs[f"px4_msgs/msg/{name}"][0]}
        assert getattr(cls, "MESSAGE_VERSION", 0) == consts.get("MESSAGE_VERSION", 0), name
        for attr in ("NUM_CONTROLS", "ACTUATOR_FUNCTION_MOTOR1"):
            if attr in consts:
                assert getattr(cls, attr) == consts[attr], (name, attr)


def test_frames_module_velocity_frames_equal_msg():
    from comshift.flight import frames

    assert frames._VELOCITY_FRAME_NED == m.VELOCITY_FRAME_NED
    assert frames._VELOCITY_FRAME_FRD == m.VELOCITY_FRAME_FRD
    assert frames._VELOCITY_FRAME_BODY_FRD == m.VELOCITY_FRAME_BODY_FRD


EXPECTED_TOPICS = {  # as PX4 v1.17's uxrce_dds_client names them (version suffix for v >= 1)
    "vehicle_odometry": ("in", "rt/fmu/out/vehicle_odometry", "VehicleOdometry"),
    "vehicle_status": ("in", "rt/fmu/out/vehicle_status_v1", "VehicleStatus"),
    "esc_status": ("in", "rt/fmu/out/esc_status", "EscStatus"),
    "vehicle_command_ack": ("in", "rt/fmu/out/vehicle_command_ack", "VehicleCommandAck"),
    "offboard_control_mode": ("out", "rt/fmu/in/offboard_control_mode", "OffboardControlMode"),
    "trajectory_setpoint": ("out", "rt/fmu/in/trajectory_setpoint", "TrajectorySetpoint"),
    "actuator_motors": ("out", "rt/fmu/in/actuator_motors", "ActuatorMotors"),
    "actuator_servos": ("out", "rt/fmu/in/actuator_servos", "ActuatorServos"),
    "vehicle_command": ("out", "rt/fmu/in/vehicle_command", "VehicleCommand"),
}


def test_topic_table():
    assert set(m.TOPICS) == set(EXPECTED_TOPICS)
    for key, (direction, dds_name, typ) in EXPECTED_TOPICS.items():
        tp = m.TOPICS[key]
        assert (tp.direction, tp.dds_name(), tp.type.__name__) == (direction, dds_name, typ)
        assert m.topic_name(key) == dds_name
        assert tp.ros_name() == dds_name[2:]
        assert tp.type_name == f"px4_msgs::msg::dds_::{typ}_"
        assert tp.dds_name("uav1") == dds_name.replace("rt/", "rt/uav1/", 1)
        assert tp.dds_name("/fleet/uav1/") == dds_name.replace("rt/", "rt/fleet/uav1/", 1)
    assert [k for k, tp in m.TOPICS.items() if not tp.in_default_yaml] == ["esc_status"]
    assert set(m.MESSAGE_TYPES) - {tp.type.__name__ for tp in m.TOPICS.values()} == {"EscReport"}
    for bad in ("a b", "1uav", "uav//1", "uav-1"):
        with pytest.raises(ValueError):
            m.topic_name("vehicle_status", bad)


def test_domain_id_from_env():
    assert dds.domain_id_from_env({}) == 0
    assert dds.domain_id_from_env({"ROS_DOMAIN_ID": ""}) == 0
    assert dds.domain_id_from_env({"ROS_DOMAIN_ID": " 42 "}) == 42
    for bad in ("x", "-1", "233"):
        with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
            dds.domain_id_from_env({"ROS_DOMAIN_ID": bad})


# ---- DDS round trip between two processes on the loopback interface -------------------------

ODOM = dict(timestamp=123456789, timestamp_sample=123456000, pose_frame=m.POSE_FRAME_NED,
            position=[1.5, -2.25, -3.0], q=[0.5, 0.5, -0.5, 0.5], velocity_frame=1,
            velocity=[0.25, 0.5, -0.75], angular_velocity=[0.125, -0.25, 0.375],
            position_variance=[2**-20, 2**-19, 3 * 2**-20],
            orientation_variance=[2**-16, 5 * 2**-16, 6 * 2**-16],
            velocity_variance=[2**-10, 3 * 2**-10, 5 * 2**-10], reset_counter=3,
            quality=-1)  # values exact in float32

PUBLISHER = textwrap.dedent("""
    import sys, time
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from comshift.flight import dds, px4_msgs as m
    tp = m.TOPICS["vehicle_odometry"]
    dp = dds.participant(int(sys.argv[1]), dds.loopback_config())
    writer = DataWriter(dp, Topic(dp, tp.dds_name(), tp.type), qos=dds.writer_qos())
    sample = m.VehicleOdometry(**eval(sys.argv[2]))
    end = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < end:  # until the reader has it; best effort, so keep sending
        writer.write(sample)
        time.sleep(0.02)
""")


def test_dds_round_trip_between_processes_on_loopback():
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    # A domain of its own (other test runs may share this host's loopback).
    domain = 100 + os.getpid() % 120
    tp = m.TOPICS["vehicle_odometry"]
    dp = dds.participant(domain, dds.loopback_config())
    reader = DataReader(dp, Topic(dp, tp.dds_name(), tp.type), qos=dds.reader_qos())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    child = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(domain), repr(ODOM), "8"],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        ws = WaitSet(dp)
        ws.attach(ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any))
        got = ws.wait(duration(seconds=6)) and reader.take(1)
        if not got:
            child.kill()
            out = child.communicate(timeout=5)[0].decode(errors="replace")
            pytest.fail(f"no VehicleOdometry within 6 s on domain {domain}; publisher said: {out}")
        assert got[0] == m.VehicleOdometry(**ODOM)
        pubs = [reader.get_matched_publication_data(h) for h in reader.get_matched_publications()]
        assert [(p.topic_name, p.type_name) for p in pubs] == [
            ("rt/fmu/out/vehicle_odometry", "px4_msgs::msg::dds_::VehicleOdometry_")]
    finally:
        child.kill()
        child.wait(timeout=5)


def test_participant_refuses_a_second_config_for_one_domain():
    domain = 100 + (os.getpid() + 7) % 120
    dds.participant(domain, dds.loopback_config())
    with pytest.raises(ValueError, match="another configuration"):
        dds.participant(domain, dds.loopback_config(max_participants=3))
    with pytest.raises(ValueError):
        dds.participant(500)


# ---- the hot topics' NumPy codec (comshift.flight.cdr) against both serialisers ----------------

def _codec_or_none(cls):
    from comshift.flight.cdr import Codec

    try:
        return Codec(cls)
    except TypeError:  # strings or sequences: not a fixed-size type
        return None


def _fill(rec, values: dict) -> None:
    """Write nested ``values`` into a structured record (a view into the codec's buffer)."""
    for name, v in values.items():
        if isinstance(v, dict):
            _fill(rec[name], v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, e in enumerate(v):
                _fill(rec[name][i], e)
        else:
            rec[name] = v


def _equal(rec, values: dict) -> None:
    for name, v in values.items():
        if isinstance(v, dict):
            _equal(rec[name], v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, e in enumerate(v):
                _equal(rec[name][i], e)
        else:
            got = rec[name]
            np.testing.assert_array_equal(np.asarray(got).astype(type(np.asarray(v).flat[0])), v,
                                          err_msg=name)


@pytest.mark.parametrize("name", NAMES)
def test_codec_bytes_equal_both_serialisers(store, name):
    """The codec's record, filled with distinct values, is byte for byte what rosbags (from the
    .msg) and the binding write, padded to 4 bytes as Cyclone sends it; and it reads theirs."""
    cls = m.MESSAGE_TYPES[name]
    codec = _codec_or_none(cls)
    if codec is None:
        pytest.skip(f"{name} has strings or sequences (not a codec type)")
    for seed in (1, 2):
        ours, theirs, values = _both(store, cls, name, seed)
        buf, rec = codec.new()
        _fill(rec[0], values)
        sent = bytes(buf[:codec.size])
        assert sent == theirs.ljust(codec.size, b"\0"), name
        assert sent == ours.ljust(codec.size, b"\0"), name
        _equal(codec.decode(theirs), values)


def test_the_hot_topics_have_codecs():
    for name in ("vehicle_odometry", "esc_status", "actuator_motors", "actuator_servos",
                 "offboard_control_mode"):
        assert _codec_or_none(m.TOPICS[name].type) is not None, name


def test_codec_refuses_a_wrong_payload():
    from comshift.flight.cdr import Codec

    c = Codec(m.ActuatorMotors)
    good = m.ActuatorMotors(timestamp=3).serialize()
    assert int(c.decode(good)["timestamp"]) == 3
    with pytest.raises(ValueError, match="XCDR1"):
        c.decode(good[:20])
    with pytest.raises(ValueError, match="XCDR1"):
        c.decode(b"\x00\x00" + good[2:])  # big-endian header


def test_link_and_bus_in_one_process_through_the_codec():
    """The node's link and the vehicle's bus over DDS on loopback: odometry in comshift's frames
    (a pose with yaw, pitch and body rates, against the frames module), rotor speeds, actuator
    commands with their time stamps, the heartbeat's mode, and the per-sample latency."""
    import time

    from comshift.flight.config import FlightConfig
    from comshift.flight.link import DdsBus, DdsLink
    from comshift.model.rotations import rpy_to_R

    cfg = FlightConfig(domain_id=100 + (os.getpid() + 13) % 120)
    bus, link = DdsBus(cfg), DdsLink(cfg)
    R = rpy_to_R(0.1, -0.2, 0.7)
    p, v, w = np.array([0.5, -1.0, 1.5]), np.array([0.2, 0.1, -0.3]), np.array([0.01, 0.4, -0.2])
    omega = np.linspace(400.0, 700.0, 8)
    inp = None
    for _ in range(300):  # discovery takes a moment
        bus.odometry(0.0, p, v, R, w, age_s=0.005)
        bus.esc(omega)
        time.sleep(0.01)
        inp = link.poll()
        if inp.odometry is not None and inp.rotor_speeds_rad_s is not None:
            break
    o = inp.odometry
    assert o is not None, "no odometry over DDS in 3 s"
    np.testing.assert_allclose(o.p_WB, p, atol=1e-6)
    np.testing.assert_allclose(o.v_WB_W, v, atol=1e-6)
    np.testing.assert_allclose(o.R_WB, R, atol=1e-6)
    np.testing.assert_allclose(o.w_WB_B, w, atol=1e-6)
    assert o.sample_us == o.stamp_us - 5000 and abs(o.q_norm - 1.0) < 1e-6
    rpm_step = 2 * np.pi / 60  # EscReport.esc_rpm is an integer rpm
    np.testing.assert_allclose(inp.rotor_speeds_rad_s, omega, atol=rpm_step)
    motors = np.linspace(0.1, 0.9, 12).astype(np.float32)
    servos = np.full(8, np.nan, np.float32)
    servos[0] = -0.25
    c = None
    for _ in range(300):
        link.heartbeat(direct_actuator=True, position=False)
        link.actuators(motors, servos, o.sample_us)
        time.sleep(0.01)
        c = bus.poll_commands()
        if c.motors is not None and c.heartbeat is not None:
            break
    np.testing.assert_array_equal(c.motors, motors.astype(float))
    np.testing.assert_array_equal(c.servos[:1], [-0.25])
    assert np.isnan(c.servos[1:]).all() and c.heartbeat == (True, False)
    assert len(bus.latency_us) == 1  # one figure per odometry sample: its first command
    assert 0 < bus.latency_sent_us[0] <= bus.latency_us[0] < 10_000_000
