"""Helpers of the interop suite: paths of the built artefacts, and the Agent and the PX4-like
client run as child processes whose JSON output lines are collected."""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

INTEROP = Path(__file__).resolve().parents[1]
CACHE = Path(os.environ.get("INTEROP_CACHE", INTEROP / ".cache"))
PREFIX = CACHE / "prefix"
AGENT = PREFIX / "bin" / "MicroXRCEAgent"
CLIENT = PREFIX / "bin" / "px4like_client"

#: The DDS domain of this test run: one of 100..199, so that other DDS programs on a shared
#: machine (domain 0 by default) neither see nor disturb it. INTEROP_DOMAIN overrides it.
DOMAIN = int(os.environ.get("INTEROP_DOMAIN", random.Random().randrange(100, 200)))


#: What the client's vehicle stub sends (interop/px4like/px4like_client.c, ODOMETRY_TEMPLATE).
ODOMETRY = {
    "pose_frame": 1, "velocity_frame": 1, "reset_counter": 7, "quality": 100,
    "position": [1.5, -2.25, -3.125], "q": [0.968912422, 0.0, 0.0, 0.247403959],
    "velocity": [0.25, -0.5, 0.125], "angular_velocity": [0.01, -0.02, 0.03],
    "position_variance": [0.001, 0.002, 0.003], "orientation_variance": [0.0004, 0.0005, 0.0006],
    "velocity_variance": [0.007, 0.008, 0.009],
}
ODOMETRY_SAMPLE_AGE_US = 2000
#: How far an epoch stamp may be from "now" where it is read [us]: tells the Unix epoch from a
#: boot or monotonic clock (decades apart), not a latency bound (test_odometry_latency_and_rate
#: measures that); 5 s because the suite runs niced on shared machines, where a process may wait
#: a second for a core (seen at load 11 on 2 cores: 1.0-1.2 s).
EPOCH_WINDOW_US = 5_000_000

def f32(x: float) -> float:
    return float(np.float32(x))


def now_epoch_us() -> int:
    return time.time_ns() // 1000


def wait_for(pred: Callable[[], Any], timeout: float, what: str, period: float = 0.01) -> Any:
    """Poll ``pred`` until it returns something truthy; that value."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        got = pred()
        if got:
            return got
        time.sleep(period)
    raise AssertionError(f"no {what} within {timeout} s")


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = f"{PREFIX / 'lib'}:{env.get('LD_LIBRARY_PATH', '')}".rstrip(":")
    return env


class Process:
    """A child process whose stdout lines are collected by a thread (JSON lines parsed)."""

    def __init__(self, argv: list[str], name: str, env: dict[str, str] | None = None) -> None:
        self.name = name
        self.argv = argv
        self.lines: list[str] = []
        self.events: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=_env() if env is None else env,
                                     start_new_session=True)
        self._out = threading.Thread(target=self._pump, args=(self.proc.stdout, True),
                                     daemon=True)
        self._err = threading.Thread(target=self._pump, args=(self.proc.stderr, False),
                                     daemon=True)
        self.stderr: list[str] = []
        self._out.start()
        self._err.start()

    def _pump(self, stream: Any, is_stdout: bool) -> None:
        for line in stream:
            line = line.rstrip("\n")
            with self._lock:
                if not is_stdout:
                    self.stderr.append(line)
                    continue
                self.lines.append(line)
                if line.startswith("{"):
                    try:
                        self.events.append(json.loads(line))
                    except json.JSONDecodeError:
                        pass

    def find(self, pred: Callable[[dict[str, Any]], bool]) -> list[dict[str, Any]]:
        """The events so far for which ``pred`` holds."""
        with self._lock:
            return [e for e in self.events if pred(e)]

    def wait_event(self, pred: Callable[[dict[str, Any]], bool], timeout: float,
                   what: str) -> dict[str, Any]:
        """The first event for which ``pred`` holds, waiting up to ``timeout`` s."""
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            found = self.find(pred)
            if found:
                return found[0]
            if self.proc.poll() is not None:
                break
            time.sleep(0.02)
        raise AssertionError(f"{self.name}: no {what} within {timeout} s; "
                             f"exit={self.proc.poll()} stderr tail={self.stderr[-8:]}")

    def stop(self, timeout: float = 5.0) -> int | None:
        """SIGTERM, then SIGKILL after ``timeout`` s; the exit status."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout)
        self._out.join(2.0)
        self._err.join(2.0)
        return self.proc.returncode


def start_agent(port: int) -> Process:
    """``MicroXRCEAgent udp4 -p PORT``, waiting until its UDP port is bound."""
    agent = Process([str(AGENT), "udp4", "-p", str(port)], "MicroXRCEAgent")
    t_end = time.monotonic() + 10.0
    while time.monotonic() < t_end:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return agent  # bound by the agent
        if agent.proc.poll() is not None:
            break
        time.sleep(0.05)
    agent.stop()
    raise AssertionError(f"MicroXRCEAgent did not bind UDP {port}: {agent.stderr[-8:]}")


def start_client(port: int, *, synct: bool, duration_s: float = 120.0,
                 key: int | None = None, extra: list[str] | None = None) -> Process:
    """The PX4-like client on the Agent at ``port``, in :data:`DOMAIN`."""
    key = key if key is not None else random.Random().randrange(1, 2**31)
    argv = [str(CLIENT), "--port", str(port), "--domain", str(DOMAIN), "--synct",
            "1" if synct else "0", "--duration", str(duration_s), "--key", str(key)]
    client = Process(argv + (extra or []), "px4like_client")
    client.wait_event(lambda e: e.get("ev") == "ready", 20.0, "'ready' (session and entities)")
    return client




# ---- ROS 2 (interop/build.sh, INTEROP_ROS) -----------------------------------------------------
ROS_NODE = INTEROP / "ros" / "px4_ros_node.py"


def ros_distros() -> list[str]:
    """The ROS 2 distributions whose venv and px4_msgs build are complete in the cache."""
    return sorted(p.name.removeprefix("ros-") for p in CACHE.glob("ros-*")
                  if (p / ".complete").exists()
                  and (CACHE / f"px4_msgs-{p.name.removeprefix('ros-')}" / ".complete").exists())


def ros_env(distro: str, **extra: str) -> dict[str, str]:
    """The environment of a ROS 2 ``distro`` process on the suite's domain (rmw_fastrtps_cpp)."""
    venv, msgs = CACHE / f"ros-{distro}", CACHE / f"px4_msgs-{distro}"
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("ROS_", "RMW_", "AMENT_", "PYTHON", "CYCLONEDDS", "FASTRTPS",
                                "FASTDDS", "VIRTUAL_ENV", "LD_LIBRARY_PATH"))}
    env.update({
        "AMENT_PREFIX_PATH": f"{msgs}:{venv}",
        "LD_LIBRARY_PATH": f"{msgs / 'lib'}:{venv / 'lib'}:{venv / 'lib64'}",
        "PYTHONPATH": str(msgs / "lib" / "python3.11" / "site-packages"),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_DOMAIN_ID": str(DOMAIN),
    })
    env.update(extra)
    return env


def start_ros_node(distro: str, args: list[str], **extra_env: str) -> Process:
    """``interop/ros/px4_ros_node.py ARGS`` with ``distro``'s Python, once it is 'ready'."""
    node = Process([str(CACHE / f"ros-{distro}" / "bin" / "python"), str(ROS_NODE), *args],
                   f"rclpy ({distro})", env=ros_env(distro, **extra_env))
    node.wait_event(lambda e: e.get("ev") == "ready", 60.0, "'ready' from the rclpy node")
    return node


COMSHIFT_SIDE = Path(__file__).resolve().parent / "comshift_side.py"
#: A user's Cyclone DDS XML (``$CYCLONEDDS_URI``) that takes comshift's default compatibility
#: setting back for Fast DDS: a vendor list without eProsima's 1.15 (RTI's 1.1 only), so Fast
#: DDS's type information is checked as with Cyclone's defaults (comshift.flight.dds). An empty
#: element would not do it: Cyclone skips empty elements when it merges, 1.15 would stay.
CHECK_FAST_DDS_TYPE_INFORMATION = (
    '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"><Compatibility>'
    "<IgnoreTypeInformation>1.1</IgnoreTypeInformation></Compatibility></Domain></CycloneDDS>")


def comshift_env(cyclonedds_uri: str = "") -> dict[str, str]:
    """The environment of a comshift process: this one's, ``CYCLONEDDS_URI`` as given only."""
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    if cyclonedds_uri:
        env["CYCLONEDDS_URI"] = cyclonedds_uri
    return env


def start_comshift(mode: str, ns: str, *, duration_s: float = 40.0,
                   cyclonedds_uri: str = "") -> Process:
    """``comshift_side.py MODE`` (comshift's link in a process of its own), once 'ready'."""
    argv = [sys.executable, str(COMSHIFT_SIDE), mode, "--domain", str(DOMAIN), "--ns", ns,
            "--duration", str(duration_s)]
    side = Process(argv, f"comshift {mode}", env=comshift_env(cyclonedds_uri))
    side.wait_event(lambda e: e.get("ev") == "ready", 30.0, "'ready' from comshift's side")
    return side
