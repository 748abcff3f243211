"""The flight clock over real DDS: what comshift stamps, as PX4's client would read it.

A PX4 stand-in on the domain (plain Cyclone DDS endpoints, PX4's QoS) sends odometry stamped as
PX4 does with time sync on (its boot clock plus the offset to the agent's epoch clock) and reads
what the node sends. PX4's incoming rule: a stamp ``ts`` from the agent becomes ``ts - offset``
on PX4's boot clock, and the offboard heartbeat counts while ``now < timestamp + COM_OF_LOSS_T``
(docs/conventions.md, "Flight clock").
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from comshift.flight import px4_msgs as msg
from comshift.flight.config import FlightConfig
from comshift.flight.link import DdsLink, Endpoints

COM_OF_LOSS_T_US = 500_000
BOOT_AGO_US = 123_000_000  # PX4 booted two minutes before the test


def _px4_now(offset_us: int) -> int:
    """PX4's boot clock (hrt_absolute_time) [us], with ``offset_us`` = epoch - boot."""
    return time.time_ns() // 1000 - offset_us


def _wait(pred, timeout_s=10.0):
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        got = pred()
        if got:
            return got
        time.sleep(0.01)
    raise AssertionError("nothing arrived over DDS")


def test_stamps_read_fresh_on_px4s_clock_and_carry_the_odometry_sample():
    cfg = FlightConfig(domain_id=60 + os.getpid() % 60)
    node = DdsLink(cfg)
    px4 = Endpoints(cfg, ("actuator_motors", "offboard_control_mode", "vehicle_command"),
                     ("vehicle_odometry",), writer_transient=True)
    offset = time.time_ns() // 1000 - BOOT_AGO_US  # epoch at PX4's boot: what time sync finds
    sent_sample = []

    def odometry():  # PX4 serialises hrt stamps plus the offset: epoch time on the wire
        t_px4 = _px4_now(offset)
        s = t_px4 - 4_000 + offset  # measured 4 ms before
        sent_sample.append(s)
        px4.write("vehicle_odometry", msg.VehicleOdometry(
            timestamp=t_px4 + offset, timestamp_sample=s, pose_frame=msg.POSE_FRAME_NED,
            velocity_frame=msg.VELOCITY_FRAME_NED, q=[1.0, 0.0, 0.0, 0.0],
            position=[0.0, 0.0, -1.0]))

    def taken():
        odometry()
        return node.poll().odometry

    o = _wait(taken)
    assert o.sample_us in sent_sample
    node.heartbeat(direct_actuator=True, position=False)
    node.actuators(np.zeros(12, np.float32), np.zeros(8, np.float32), o.sample_us)

    def got():
        node.heartbeat(direct_actuator=True, position=False)
        node.actuators(np.zeros(12, np.float32), np.zeros(8, np.float32), o.sample_us)
        return px4.latest("actuator_motors"), px4.latest("offboard_control_mode")

    motors, ocm = _wait(lambda: (lambda m: m if m[0] is not None and m[1] is not None
                                 else None)(got()))
    now = _px4_now(offset)
    for stamp in (motors.timestamp, ocm.timestamp):
        on_px4 = stamp - offset  # PX4's incoming rule with time sync
        assert 0 <= now - on_px4 < 200_000  # fresh on PX4's clock, never from the future
        assert now < on_px4 + COM_OF_LOSS_T_US  # the offboard heartbeat counts
    # the command says which measurement it was computed from (PX4 logs the latency with it)
    assert motors.timestamp_sample == o.sample_us
    # a monotonic-clock stamp, as before, lands long before PX4's boot on its clock
    assert time.monotonic_ns() // 1000 - offset < 0
