"""``comshift fly`` itself (the command line, comshift's default DDS configuration, no user XML)
against vehicles nobody here wrote the DDS side of.

Two vehicles, each answering commands as PX4 does (see their docstrings): the PX4-like client
through eProsima's Micro-XRCE-DDS-Agent (Fast DDS 2.14), and an rclpy node on each ROS 2
distribution built (Jazzy: Fast DDS 2.14; Kilted: Fast DDS 3.2) in place of the SITL. The node
engages as PX4 documents it (set points, offboard, arm, each acknowledged); the vehicle then stops
its odometry, so the node's supervisor holds and lands, each acknowledged; and a vehicle that
answers arm DENIED (a hand-made ack) ends the flight named, never armed.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from interop_support import (
    DOMAIN,
    Process,
    comshift_env,
    free_udp_port,
    ros_distros,
    start_agent,
    start_client,
    start_ros_node,
)

pytest.importorskip("cyclonedds", reason="comshift[flight] (cyclonedds) not installed")

pytestmark = pytest.mark.interop

#: VehicleCommand ids and VehicleCommandAck results (px4_msgs v1.17).
SET_MODE, ARM_DISARM, NAV_LAND = 176, 400, 21
ACCEPTED, DENIED = 0, 2
ODOMETRY_STOP_S = 0.5  # the vehicle's odometry stops this long after it armed
HOLD_THEN_LAND_S = 1.0


def vehicles() -> list[Any]:
    return ["px4like"] + [f"rclpy-{d}" for d in ros_distros()]


class Vehicle:
    """One vehicle on namespace ``ns``: its processes and its acks (name, command, result)."""

    def __init__(self, kind: str, ns: str, extra: list[str]) -> None:
        self.kind, self.ns, self.procs = kind, ns, []
        if kind == "px4like":
            port = free_udp_port()
            self.procs.append(start_agent(port))
            self.procs.append(start_client(port, synct=True, duration_s=60.0,
                                           extra=["--ns", ns, *extra]))
        else:
            self.procs.append(start_ros_node(kind.removeprefix("rclpy-"), [
                "publish", "--duration", "60", "--ns", ns, *extra],
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
        self.main: Process = self.procs[-1]

    def acks(self) -> list[tuple[int, int]]:
        """(command, result) of every ack the vehicle sent, in order."""
        return [(e["command"], e["result"]) for e in self.main.find(lambda e: e.get("ev") == "ack")]

    def stop(self) -> None:
        for p in reversed(self.procs):
            p.stop()


@pytest.fixture
def vehicle(request) -> Iterator[Any]:
    made: list[Vehicle] = []

    def make(ns: str, *extra: str) -> Vehicle:
        v = Vehicle(request.param, ns, list(extra))
        made.append(v)
        return v

    yield make
    for v in made:
        v.stop()


def fly(tmp_path: Path, ns: str) -> tuple[subprocess.CompletedProcess[str], dict[str, Any]]:
    """``comshift fly hover --arm`` on namespace ``ns`` in the suite's domain; its summary."""
    cfg = tmp_path / "flight.yaml"
    cfg.write_text(f"domain_id: {DOMAIN}\nnamespace: {ns}\nwait_for_vehicle_s: 20.0\n"
                   f"supervisor: {{hold_then_land_s: {HOLD_THEN_LAND_S}}}\n")
    out = tmp_path / "fly"
    proc = subprocess.run([sys.executable, "-m", "comshift", "fly", "hover", "--arm", "--config",
                           str(cfg), "--quiet", "--out", str(out)], capture_output=True,
                          text=True, timeout=120, env=comshift_env())
    summary = out / "summary.json"
    assert summary.exists(), proc.stderr
    return proc, json.loads(summary.read_text())


def causes(summary: dict[str, Any]) -> list[str]:
    return [e["cause"] for e in summary["events"]]


@pytest.mark.parametrize("vehicle", vehicles(), indirect=True)
def test_fly_engages_then_holds_and_lands_each_acknowledged(vehicle, tmp_path):
    v = vehicle("flyeng", "--odometry-stop-after-arm", str(ODOMETRY_STOP_S))
    proc, s = fly(tmp_path, "flyeng")
    acks = v.acks()
    # PX4's order, each answered: offboard, arm, then the supervisor's hold and land
    assert [a for a in acks if a[1] == ACCEPTED][:4] == [
        (SET_MODE, ACCEPTED), (ARM_DISARM, ACCEPTED), (SET_MODE, ACCEPTED),
        (NAV_LAND, ACCEPTED)], (acks, s.get("outcome"), s.get("reason"), causes(s),
                                proc.stderr[-2000:])
    assert v.main.find(lambda e: e.get("ev") == "odometry_stopped")
    c = causes(s)
    assert "engaged" in c, c
    assert c.index("engaged") < c.index("odometry_stale") < c.index("land_after_hold"), c
    assert s["outcome"] == "odometry_stale", s["outcome"]
    assert proc.returncode == 1, proc.stderr  # a failsafe is no complete flight


@pytest.mark.parametrize("vehicle", vehicles(), indirect=True)
def test_fly_ends_named_on_a_denying_ack_and_never_arms(vehicle, tmp_path):
    v = vehicle("flydeny", "--deny", "arm")
    proc, s = fly(tmp_path, "flydeny")
    acks = v.acks()
    assert (SET_MODE, ACCEPTED) in acks and (ARM_DISARM, DENIED) in acks, acks
    assert (ARM_DISARM, ACCEPTED) not in acks
    assert acks.count((ARM_DISARM, DENIED)) == 1, acks  # denied: not tried again
    assert s["outcome"] == "arm_denied", (s["outcome"], s.get("reason"))
    assert "denied" in s.get("reason", ""), s.get("reason")
    assert proc.returncode == 1, proc.stderr
