"""A third participant on the DDS domain: three processes on the loopback interface.

``comshift sitl`` plays PX4, ``comshift fly --arm`` flies, and a third process (another hand on
the domain, built here on Cyclone DDS) writes on the node's or the vehicle's topics. The node
must notice the writer by DDS discovery, hold (or refuse to engage), say so and exit non-zero.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from conftest import push_scenario, start_sitl

pytest.importorskip("cyclonedds")

#: The stray process: waits for the vehicle to be armed and in offboard (``after_engaged``), or
#: starts at once, then writes ``topic`` at 250 Hz for ``seconds``.
STRAY = textwrap.dedent("""
    import sys, time
    import numpy as np
    from comshift.flight import px4_msgs as msg
    from comshift.flight.config import FlightConfig
    from comshift.flight.link import Endpoints
    topic, after_engaged, seconds = sys.argv[1], sys.argv[2] == "1", float(sys.argv[3])
    io = Endpoints(FlightConfig(), ("vehicle_status",), ())
    t_end = time.monotonic() + 120
    while after_engaged and time.monotonic() < t_end:
        s = io.latest("vehicle_status")
        if s is not None and s.arming_state == msg.ARMING_STATE_ARMED \\
                and s.nav_state == msg.NAVIGATION_STATE_OFFBOARD:
            break
        time.sleep(0.01)
    time.sleep(0.5)
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic
    from comshift.flight.dds import writer_qos
    tp = Topic(io.dp, msg.topic_name(topic), msg.TOPICS[topic].type)
    io.writers[topic] = DataWriter(io.dp, tp, qos=writer_qos())
    print("stray writing", flush=True)
    t_stop = time.monotonic() + seconds
    while time.monotonic() < t_stop:
        now = time.time_ns() // 1000
        if topic == "actuator_motors":
            io.write(topic, msg.ActuatorMotors(timestamp=now, timestamp_sample=now,
                                               control=[0.0] * 8 + [float("nan")] * 4))
        else:
            io.write(topic, msg.VehicleOdometry(timestamp=now, timestamp_sample=now,
                                                pose_frame=msg.POSE_FRAME_NED,
                                                position=[0.5, 0.0, -1.0], q=[1.0, 0, 0, 0]))
        time.sleep(0.004)
    print("stray done", flush=True)
""")


def _env():
    return {**os.environ, "ROS_DOMAIN_ID": str(100 + os.getpid() % 100)}


def _three(tmp_path, topic, after_engaged, seconds):
    env = _env()
    sitl, plan, cfg = start_sitl(tmp_path, push_scenario(dp=0.6, hold=4.0), env)
    stray = subprocess.Popen([sys.executable, "-c", STRAY, topic, "1" if after_engaged else "0",
                              str(seconds)], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        proc = subprocess.run([sys.executable, "-m", "comshift", "fly", str(plan), "--arm",
                               "--config", str(cfg), "--quiet", "--out", str(tmp_path / "fly")],
                              capture_output=True, text=True, timeout=150, env=env)
    finally:
        for p in (stray, sitl):
            p.terminate()
            p.wait(timeout=30)
    summary = tmp_path / "fly" / "summary.json"
    return proc, json.loads(summary.read_text()) if summary.exists() else None


def test_a_stray_actuator_writer_in_flight_is_an_intrusion_and_holds(tmp_path):
    proc, s = _three(tmp_path, "actuator_motors", after_engaged=True, seconds=1.3)
    assert proc.returncode == 1, proc.stderr
    assert s["outcome"] == "intrusion", s["events"]
    assert "actuator_motors" in s["intrusion"]
    ev = next(e for e in s["events"] if e["cause"] == "intrusion")
    assert ev["state"] == "hold"
    assert "intrusion" in proc.stderr.strip().splitlines()[-1]


def test_a_second_odometry_writer_stops_the_node_from_engaging(tmp_path):
    proc, s = _three(tmp_path, "vehicle_odometry", after_engaged=False, seconds=60.0)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert "intrusion" in lines[-1] and "will not engage" in lines[-1], lines
    assert "more than one participant writes the vehicle's topics" in lines[-1] \
        or "another writer on the vehicle's topic rt/fmu/out/vehicle_odometry" in lines[-1]
    if s is None:  # refused before the first cycle: one line, nothing written
        assert len(lines) == 1, lines
    else:  # discovery came after the vehicle's first sample: found idle, never engaged
        assert s["outcome"] == "intrusion" and s["supervisor_state"] == "idle", s["events"]
        assert not {"engage_offboard", "engage_arm", "engaged"} & {e["cause"]
                                                                  for e in s["events"]}
