"""comshift <-> eProsima Micro-XRCE-DDS-Agent v2.4.3 <-> a PX4-like XRCE client (v2.4.3).

The client (``interop/px4like``) creates its entities, QoS and time sync as PX4 v1.17's
``uxrce_dds_client`` does and lays out its payloads as PX4's generated ucdr code does; the Agent
turns them into Fast DDS 2.14 (ROS 2 Jazzy's) samples; comshift reads and writes them with its
own Cyclone DDS link (:class:`comshift.flight.link.DdsLink`) and message types. Values are
checked field by field against the ``.msg`` files of px4_msgs release/1.17 as the client sends
them, in PX4's frames (NED, FRD) and units (m, m/s, rad, rad/s, us).
"""

from __future__ import annotations

import json
import math
import statistics
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from interop_support import (
    CACHE,
    DOMAIN,
    EPOCH_WINDOW_US,
    ODOMETRY,
    ODOMETRY_SAMPLE_AGE_US,
    Process,
    f32,
    free_udp_port,
    now_epoch_us,
    start_agent,
    start_client,
    wait_for,
)

cyclonedds = pytest.importorskip("cyclonedds", reason="comshift[flight] (cyclonedds) not installed")

from cyclonedds.sub import DataReader, InvalidSample  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402

from comshift.flight import px4_msgs as msg  # noqa: E402
from comshift.flight.config import FlightConfig  # noqa: E402
from comshift.flight.dds import participant, reader_qos  # noqa: E402
from comshift.flight.link import DdsLink, dds_config  # noqa: E402

pytestmark = pytest.mark.interop

#: Results of this run (timings), written to interop/.cache/results-agent.json.
RESULTS: dict[str, Any] = {"domain": DOMAIN}


class Raw:
    """Plain Cyclone DDS readers on PX4's DDS names, with comshift's message types."""

    def __init__(self, namespace: str = "") -> None:
        # comshift's own configuration (the same Domain as DdsLink's in this process)
        self.dp = participant(DOMAIN, dds_config(FlightConfig(domain_id=DOMAIN)))
        self.prefix = f"rt/{namespace}/" if namespace else "rt/"
        self.readers: dict[str, DataReader] = {}
        for name, typ in (("rt/fmu/out/vehicle_odometry", msg.VehicleOdometry),
                          ("rt/fmu/out/vehicle_status_v1", msg.VehicleStatus),
                          ("rt/fmu/out/vehicle_command_ack", msg.VehicleCommandAck)):
            dds_name = self.prefix + name.removeprefix("rt/")
            self.readers[name] = DataReader(self.dp, Topic(self.dp, dds_name, typ),
                                            qos=reader_qos(depth=64))

    def take(self, name: str) -> list[Any]:
        """The valid samples of ``name`` (spelt without the namespace) since the last call."""
        return [s for s in self.readers[name].take(N=64) if not isinstance(s, InvalidSample)]


@pytest.fixture(scope="module")
def comshift_side() -> Iterator[tuple[DdsLink, Raw]]:
    """comshift's link (the flight node's) and raw readers, loopback, in the suite's domain."""
    link = DdsLink(FlightConfig(domain_id=DOMAIN))  # interfaces: loopback, the default
    yield link, Raw()
    (CACHE / "results-agent.json").write_text(json.dumps(RESULTS, indent=2) + "\n")


def _rx(client: Process, topic: str) -> Callable[[dict[str, Any]], bool]:
    return lambda e: e.get("ev") == "rx" and e.get("topic") == topic


def stream_until_matched(link: DdsLink, client: Process, timeout: float = 10.0) -> None:
    """Heartbeats at 50 Hz until the client has one: discovery through the Agent is done."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        link.heartbeat(direct_actuator=True, position=False)
        if client.find(_rx(client, "offboard_control_mode")):
            return
        time.sleep(0.02)
    raise AssertionError(f"no OffboardControlMode at the client within {timeout} s "
                         f"(stderr tail {client.stderr[-4:]})")


# ---- PX4 -> comshift ---------------------------------------------------------------------------

def test_time_sync_puts_the_client_on_the_agents_epoch_clock(vehicle_synct):
    _, client = vehicle_synct
    sync = client.wait_event(lambda e: e.get("ev") == "sync", 10.0, "time sync reply")
    # PX4's offset (its clock minus the Agent's, negated) against the two clocks read together
    expected = sync["epoch_us"] - sync["hrt_us"]
    assert abs(sync["time_offset_us"] - expected) < 5_000, sync
    assert sync["rtt_us"] < 50_000, sync
    # the client's clock is PX4's boot clock (seconds), the Agent's the Unix epoch
    assert sync["hrt_us"] < 10**12 < sync["epoch_us"]
    RESULTS["sync_rtt_us"] = sync["rtt_us"]


def test_odometry_arrives_in_comshift_with_px4s_values_and_epoch_stamps(vehicle_synct,
                                                                        comshift_side):
    link, raw = comshift_side
    samples = wait_for(lambda: raw.take("rt/fmu/out/vehicle_odometry"), 10.0,
                       "VehicleOdometry via the Agent")
    t_rx = now_epoch_us()
    s = samples[-1]
    for k, v in ODOMETRY.items():
        got = getattr(s, k)
        if isinstance(v, list):
            assert [float(x) for x in got] == [f32(x) for x in v], k
        else:
            assert got == v, k
    # time sync on: both stamps in the Agent's clock (Unix epoch us), one sample age apart
    assert s.timestamp - s.timestamp_sample == ODOMETRY_SAMPLE_AGE_US
    assert 0 <= t_rx - s.timestamp < EPOCH_WINDOW_US, (t_rx, s.timestamp)

    # the same sample through comshift's link, in comshift's frames (W = NWU, B = FLU)
    odo = wait_for(lambda: link.poll().odometry, 5.0, "DdsLink odometry")
    np.testing.assert_allclose(odo.p_WB, [1.5, 2.25, 3.125], rtol=0, atol=1e-6)
    np.testing.assert_allclose(odo.v_WB_W, [0.25, 0.5, -0.125], rtol=0, atol=1e-6)
    np.testing.assert_allclose(odo.w_WB_B, [0.01, 0.02, -0.03], rtol=0, atol=1e-6)
    yaw_W = math.atan2(odo.R_WB[1, 0], odo.R_WB[0, 0])
    assert yaw_W == pytest.approx(-0.5, abs=1e-6)  # 0.5 rad NED (clockwise from above)
    assert odo.stamp_us - odo.sample_us == ODOMETRY_SAMPLE_AGE_US
    assert abs(now_epoch_us() - odo.sample_us) < EPOCH_WINDOW_US  # epoch (time sync)


def test_odometry_latency_and_rate(vehicle_synct, comshift_side):
    """Measured, not asserted tightly: agent-epoch stamp -> comshift take, and the rate."""
    _, raw = comshift_side
    raw.take("rt/fmu/out/vehicle_odometry")
    lat, stamps = [], []
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        for s in raw.take("rt/fmu/out/vehicle_odometry"):
            lat.append(now_epoch_us() - s.timestamp)
            stamps.append(s.timestamp)
        time.sleep(0.002)
    assert len(stamps) > 100
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-6)
    lat.sort()
    RESULTS["odometry_rate_hz"] = round(rate, 1)
    RESULTS["odometry_latency_us"] = {"median": statistics.median(lat),
                                      "p95": lat[int(0.95 * (len(lat) - 1))], "n": len(lat)}
    assert 80.0 < rate < 105.0  # PX4 v1.17 dds_topics.yaml: rate_limit 100
    assert 0 <= statistics.median(lat) < 50_000


def test_vehicle_status_v1_layout_and_state(vehicle_synct, comshift_side):
    link, raw = comshift_side
    s = wait_for(lambda: raw.take("rt/fmu/out/vehicle_status_v1"), 5.0, "VehicleStatus v1")[-1]
    # fields before and after the runs of 1-byte fields: the layout holds end to end
    assert (s.arming_state, s.nav_state, s.nav_state_user_intention) == (1, 2, 2)
    assert s.valid_nav_states_mask == 0x0027401F
    assert s.can_set_nav_states_mask == 0x0007401F
    assert (s.vehicle_type, s.system_type, s.system_id, s.component_id) == (1, 14, 1, 1)
    assert s.gcs_connection_lost_counter == 3
    assert s.power_input_valid and s.pre_flight_checks_pass
    assert not (s.failsafe or s.safety_off or s.calibration_enabled)
    assert 0 <= now_epoch_us() - s.timestamp < EPOCH_WINDOW_US
    inp = wait_for(lambda: (i := link.poll()).armed is not None and i, 5.0, "DdsLink status")
    assert inp.armed is False and inp.offboard is False


# ---- comshift -> PX4 ---------------------------------------------------------------------------

def test_motors_servos_setpoint_and_heartbeat_reach_px4_with_values(vehicle_synct,
                                                                    comshift_side):
    _, client = vehicle_synct
    link, _ = comshift_side
    stream_until_matched(link, client)
    motors = np.array([0.125 * i for i in range(8)] + [math.nan] * 4)
    servos = np.array([0.5, -0.25] + [math.nan] * 6)
    t_sent = {}
    for k in range(40):
        motors[0] = 0.001 * k  # marks each sample, for the latency
        t_sent[k] = now_epoch_us()
        link.heartbeat(direct_actuator=True, position=False)
        link.actuators(motors, servos, sample_us=123_456)
        link.setpoint(np.array([1.0, 2.0, 3.0]), 0.25)
        time.sleep(0.02)
    m = client.wait_event(_rx(client, "actuator_motors"), 5.0, "ActuatorMotors at the client")
    assert m["len"] == 8 + 8 + 2 + 2 + 12 * 4  # XCDR1: u16 then padding to the float32 array
    assert m["control"][1:8] == [f32(0.125 * i) for i in range(1, 8)]
    assert all(math.isnan(x) for x in m["control"][8:])
    assert m["timestamp_sample"]["raw"] == 123_456
    sv = client.wait_event(_rx(client, "actuator_servos"), 5.0, "ActuatorServos")
    assert sv["control"][:2] == [0.5, -0.25] and all(math.isnan(x) for x in sv["control"][2:])
    hb = client.wait_event(_rx(client, "offboard_control_mode"), 5.0, "OffboardControlMode")
    assert hb["direct_actuator"] is True and hb["position"] is False
    assert not any(hb[k] for k in ("velocity", "acceleration", "attitude", "body_rate",
                                   "thrust_and_torque"))
    sp = client.wait_event(_rx(client, "trajectory_setpoint"), 5.0, "TrajectorySetpoint")
    assert sp["position"] == [1.0, -2.0, -3.0]  # NWU -> NED
    assert sp["yaw"] == [f32(-0.25)]
    assert all(math.isnan(x) for x in sp["velocity"] + sp["acceleration"] + sp["jerk"])
    # one-way latency comshift write -> PX4-like client read, from the marked samples
    lat = []
    for e in client.find(_rx(client, "actuator_motors")):
        k = round(e["control"][0] / 0.001)
        if k in t_sent and abs(e["control"][0] - f32(0.001 * k)) < 1e-9:
            lat.append(e["epoch_us"] - t_sent[k])
    assert len(lat) >= 20, len(lat)
    lat.sort()
    RESULTS["motors_latency_us"] = {"median": statistics.median(lat),
                                    "p95": lat[int(0.95 * (len(lat) - 1))], "n": len(lat)}


def _acks(raw: Raw) -> list[Any]:
    return raw.take("rt/fmu/out/vehicle_command_ack")


def _command(link: DdsLink, raw: Raw, client: Process, name: str, code: int) -> Any:
    """Send command ``name`` once; the ack for it (``code``) that came back through the Agent."""
    n_before = len(client.find(_rx(client, "vehicle_command")))
    link.command(name)
    wait_for(lambda: len(client.find(_rx(client, "vehicle_command"))) > n_before, 5.0,
             f"vehicle_command {name} at the client")
    acks = wait_for(lambda: [a for a in _acks(raw) if a.command == code], 5.0,
                    f"vehicle_command_ack for {name}")
    return acks[-1]


def test_commands_and_acks_arm_offboard_hold_land(vehicle_synct, comshift_side):
    _, client = vehicle_synct
    link, raw = comshift_side
    stream_until_matched(link, client)
    _acks(raw)
    # offboard without a heartbeat in the last 0.5 s: the stub rejects (as PX4 does without
    # an offboard signal)
    time.sleep(0.7)
    ack = _command(link, raw, client, "offboard", msg.VEHICLE_CMD_DO_SET_MODE)
    assert ack.result == msg.VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED
    cmd = client.find(_rx(client, "vehicle_command"))[-1]
    assert (cmd["command"], cmd["param1"], cmd["param2"]) == (176, 1.0, 6.0)
    assert (cmd["target_system"], cmd["target_component"]) == (1, 1)
    assert (cmd["source_system"], cmd["source_component"], cmd["from_external"]) == (1, 1, True)
    assert (ack.target_system, ack.target_component) == (1, 1)
    assert 0 <= now_epoch_us() - ack.timestamp < EPOCH_WINDOW_US  # epoch via time sync

    # with the heartbeat streaming: offboard, then arm (PX4's order), then hold and land
    stop = time.monotonic() + 6.0

    def beat() -> None:
        if time.monotonic() < stop:
            link.heartbeat(direct_actuator=True, position=False)

    for _ in range(10):
        beat()
        time.sleep(0.02)
    for name, code, nav in (("offboard", msg.VEHICLE_CMD_DO_SET_MODE, 14),
                            ("arm", msg.VEHICLE_CMD_COMPONENT_ARM_DISARM, None),
                            ("hold", msg.VEHICLE_CMD_DO_SET_MODE, 4),
                            ("land", msg.VEHICLE_CMD_NAV_LAND, 18)):
        beat()
        ack = _command(link, raw, client, name, code)
        assert ack.result == msg.VEHICLE_CMD_RESULT_ACCEPTED, name

        def state(nav=nav, name=name):
            beat()
            s = raw.take("rt/fmu/out/vehicle_status_v1")
            ok = [x for x in s if (nav is None or x.nav_state == nav)
                  and (name == "offboard" or x.arming_state == msg.ARMING_STATE_ARMED)]
            return ok[-1] if ok else None

        wait_for(state, 3.0, f"vehicle_status after {name}", period=0.02)
        if name == "offboard":
            inp = wait_for(lambda: (i := link.poll()).offboard and i, 2.0, "offboard")
            assert inp.offboard is True
    hold = [e for e in client.find(_rx(client, "vehicle_command")) if e["param2"] == 4.0]
    assert hold and hold[-1]["param3"] == 3.0  # AUTO / LOITER


# ---- PX4's rule for incoming stamps ------------------------------------------------------------

def test_comshift_stamps_survive_px4s_rule_with_time_sync(vehicle_synct, comshift_side):
    """comshift stamps in the epoch (the Agent's clock): PX4's ``min(ts - offset, now)`` gives
    its boot time back, unclamped, a few ms old (issue 21 item 1)."""
    _, client = vehicle_synct
    link, _ = comshift_side
    stream_until_matched(link, client)
    ts = client.find(_rx(client, "offboard_control_mode"))[-1]["timestamp"]
    assert not ts["clamped"], ts
    assert 0 <= ts["now"] - ts["px4"] < 100_000, ts


def test_time_sync_off_stamps_are_px4_boot_time():
    """UXRCE_DDS_SYNCT=0: the client's stamps are its own boot clock, not the epoch.

    A second vehicle, in the namespace ``px4b`` (PX4's ``UXRCE_DDS_NS``), beside the first.
    """
    port = free_udp_port()
    agent = start_agent(port)
    try:
        client = start_client(port, synct=False, duration_s=30.0, extra=["--ns", "px4b"])
        try:
            raw = Raw("px4b")
            s = wait_for(lambda: raw.take("rt/fmu/out/vehicle_odometry"), 10.0,
                         "VehicleOdometry (time sync off)")[-1]
            ready = client.find(lambda e: e.get("ev") == "ready")[0]
            assert ready["time_offset_us"] == 0
            assert s.timestamp < 10**12  # seconds since the client started, in us
            assert s.timestamp - s.timestamp_sample == ODOMETRY_SAMPLE_AGE_US
            assert not client.find(lambda e: e.get("ev") == "sync")
        finally:
            client.stop()
    finally:
        agent.stop()
