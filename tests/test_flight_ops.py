"""What an operator relies on: the plate flown as planned, the console, the plan's end.

The node runs against the SITL vehicle in one process, in lock step (``test_flight_node``); the
plate servo is a stand-in whose measured position follows its command up to a cap, so a plate
that does not reach its goal is made on purpose.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from comshift.errors import ComshiftInputError
from comshift.flight.config import FlightConfig
from comshift.flight.node import Node
from comshift.flight.plate import PlateServoConfig
from comshift.flight.preflight import check_plate_plan, plate_plan_problems
from comshift.flight.sitl import SitlVehicle, sitl_setup
from comshift.flight.supervisor import Supervisor, SupervisorConfig
from comshift.params import load_params
from comshift.scenarios import load_scenario
from comshift.sim.phases import plan_phases
from comshift.testing.local import LocalLink
from conftest import push_scenario
from test_flight_node import Lockstep, causes

P = load_params()
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "flight-sitl.yaml"


class FakePlate:
    """A plate servo whose measured position follows its command, never beyond ``cap_m``."""

    def __init__(self, cap_m: float = math.inf) -> None:
        self.cap_m, self.l_m, self.fault = cap_m, 0.0, None
        self.holds: list[bool] = []

    def command(self, l_m: float, hold: bool) -> None:
        self.holds.append(hold)
        if not hold and math.isfinite(l_m):
            self.l_m = min(l_m, self.cap_m)

    def close(self) -> None:
        pass


def fly(scn, *, plate=None, sup=None, arm=True, dry_run=False, operator=None, on_event=None):
    link = LocalLink()
    setup = sitl_setup(scn)
    v = SitlVehicle(setup, FlightConfig(), link)
    ls = Lockstep(v)
    node = Node(scn, setup.controller_params, FlightConfig(), link, arm=arm, dry_run=dry_run,
                supervisor=Supervisor(SupervisorConfig.from_mapping(sup or {})),
                clock=ls.clock, sleep=ls.sleep, plate=plate)
    node.on_event = on_event
    return node.run(operator=operator), v, link


# ----------------------------------------------------------------------------- plan vs servo
def _servo(**kw):
    return PlateServoConfig(**{"port": "unused", "speed_m_s": 0.02, "pitch_m_per_rev": 0.008,
                               **kw})


def _problems(scn, servo, sup=None):
    return plate_plan_problems(plan_phases(scn, P.tip_x_m), P, servo, sup or SupervisorConfig(),
                               scn.initial.plate_l_m)


def test_a_plan_faster_than_its_servo_is_refused_naming_the_phase():
    scn = load_scenario("push_map_fast")  # the plate at 0.05 m/s
    problems = _problems(scn, _servo())
    assert problems and "phase 'plate'" in problems[0] and "0.02 m/s" in problems[0]
    with pytest.raises(ComshiftInputError, match="cannot be flown with this servo"):
        check_plate_plan(plan_phases(scn, P.tip_x_m), P, _servo(), SupervisorConfig(), 0.0)
    assert _problems(scn, _servo(speed_m_s=0.05, stall_time_s=1.0)) != []  # lag > 5 mm
    assert _problems(scn, _servo(speed_m_s=0.05, stall_time_s=1.0),
                     SupervisorConfig(plate_tolerance_m=0.01)) == []


def test_range_and_duration_are_checked():
    scn = push_scenario(plate=0.1, plate_speed=0.01)
    assert _problems(scn, _servo()) == []
    assert any("servo's range" in p for p in _problems(scn, _servo(l_max_m=0.05)))
    assert any("supervisor's plate range" in p
               for p in _problems(scn, _servo(), SupervisorConfig(plate_max_m=0.05)))
    d = scn.model_dump(mode="json")
    d["phases"][-1].update(duration_s=5.0, settle_s=4.0)  # 0.1 m at 0.01 m/s needs 10 s
    short = type(scn).model_validate(d)
    assert any("takes 10.0 s" in p for p in _problems(short, _servo()))


def test_the_shipped_example_flies_the_readme_plan_and_refuses_the_fast_map(capsys):
    from comshift.cli import main
    from comshift.flight.config import load_flight_config

    servo = PlateServoConfig.from_mapping(load_flight_config(EXAMPLE).plate)
    assert _problems(load_scenario("scenario1-fast-v1"), servo) == []
    # refused before anything starts (no DDS, no servo): one line, exit 2
    assert main(["fly", "push_map_fast", "--config", str(EXAMPLE), "--arm", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "phase 'plate'" in err[0]


# ----------------------------------------------------------------------------- plate goals
def test_a_plate_that_reaches_every_goal_completes():
    scn = push_scenario(dp=0.6, hold=3.0, plate=0.03, plate_speed=0.01)
    res, _, _ = fly(scn, plate=FakePlate())
    s = res.summary
    assert s["outcome"] == "complete", s["events"]
    (goal,) = s["plate_goals"]
    assert goal["phase"] == "plate" and goal["reached"] is True
    assert abs(goal["error_m"]) <= goal["tolerance_m"] == 0.005


def test_a_plate_short_of_its_goal_is_not_complete():
    scn = push_scenario(dp=0.6, hold=3.0, plate=0.03, plate_speed=0.01)
    # the supervisor's plate rule stops it named ...
    res, _, _ = fly(scn, plate=FakePlate(cap_m=0.012))
    assert res.summary["outcome"] == "plate_not_following", res.summary["events"]
    # ... and with that rule off, the goal not reached still is no success
    res, _, _ = fly(scn, plate=FakePlate(cap_m=0.012), sup={"disable": ["plate"]})
    s = res.summary
    assert s["outcome"] == "plate_short", s["events"]
    assert "0.0120 m" in s["reason"] and "18.0 mm" in s["reason"]
    assert s["plate_goals"][0]["reached"] is False


def test_without_arm_or_dry_the_plate_is_held():
    scn = push_scenario(dp=0.6, hold=2.0, plate=0.01, plate_speed=0.01)
    for kw in ({"arm": False}, {"arm": False, "dry_run": True}):
        plate = FakePlate()
        res, _, link = fly(scn, plate=plate, **kw)
        assert res.summary["outcome"] == "monitored"
        assert plate.holds and all(plate.holds) and plate.l_m == 0.0
        assert link.sent == {}


# ----------------------------------------------------------------------------- the console
def test_every_event_reaches_the_operator_as_it_fires():
    seen = []
    keys = iter([None] * 2000 + ["hold"] + [None] * 100000)
    res, _, _ = fly(push_scenario(dp=0.6, hold=6.0), operator=lambda: next(keys),
                    on_event=seen.append)
    assert seen == res.summary["events"]
    assert "operator_hold" in causes(res)
    from comshift.flight.console import event_line

    line = event_line(next(e for e in seen if e["cause"] == "operator_hold"))
    assert "hold" in line and "operator_hold: operator hold" in line


def test_the_commanded_force_is_frozen_while_holding():
    keys = iter([None] * 2200 + ["hold"] + [None] * 100000)
    res, _, _ = fly(push_scenario(dp=0.6, hold=6.0), operator=lambda: next(keys))
    log = res.log
    held = log[log.supervisor_state == 4]
    assert len(held) > 100
    f = held["F_des_B_x_N"].to_numpy()
    assert np.all(f == f[0]), (f.min(), f.max())


def test_numbers_are_formatted():
    from comshift.flight.console import fmt_us

    assert fmt_us(26626.579320000004) == "26.6 ms"
    assert fmt_us(765.4) == "765 us"
    assert fmt_us(None) == "-"


# ----------------------------------------------------------------------------- the plan's end
def test_a_plan_ending_at_the_wall_retreats_to_the_standoff_then_holds():
    res, v, link = fly(push_scenario(dp=0.6, hold=3.0))
    s = res.summary
    assert s["outcome"] == "complete", s["events"]
    assert s["end"] == "plan_end_retreat"
    tip = v.plant.state.p_WB[0] + P.tip_x_m
    standoff = SupervisorConfig().standoff_m
    assert tip == pytest.approx(1.0 - standoff, abs=0.05)  # off the wall, at the standoff
    assert link.sent.get("hold") == 1  # then PX4 holds
    assert v.plant.state.f_n_N == 0.0


def test_a_plan_ending_off_the_wall_is_a_named_hold():
    scn = load_scenario("hover")
    res, _, link = fly(scn)
    assert res.summary["end"] == "plan_end_hold", res.summary["events"]
    assert link.sent.get("hold") == 1


# ----------------------------------------------------------------------------- configuration
def test_print_config_documents_every_key_with_unit_default_and_meaning(capsys):
    from comshift.cli import main
    from comshift.flight.config import FlightConfig, MotorMap, Security, ServoMap

    assert main(["fly", "--print-config"]) == 0
    text = capsys.readouterr().out
    rows = {}
    for line in text.splitlines():
        if line.startswith("#"):
            continue
        key, rest = line.split(" = ", 1)
        rows[key] = rest
    want = [*FlightConfig.model_fields, *(f"motors.{k}" for k in MotorMap.model_fields),
            *(f"servo.{k}" for k in ServoMap.model_fields),
            *(f"security.{k}" for k in Security.model_fields),
            *(f"supervisor.{k}" for k in SupervisorConfig.model_fields),
            *(f"plate.{k}" for k in PlateServoConfig.model_fields)]
    assert sorted(rows) == sorted(want)
    for key, rest in rows.items():
        meaning = rest.split("  ", 3)[-1]
        assert len(meaning) > 10, (key, rest)  # every key says what it means
    assert rows["rate_hz"].startswith("250  [Hz]  [50, 1000]")
    assert rows["supervisor.plate_tolerance_m"].startswith("0.005  [m]  [0.0005, 0.05]")
    assert rows["plate.speed_m_s"].startswith("0.001  [m/s]")
    assert rows["plate.port"].startswith("(required)")


def _env(tag: int) -> dict:
    import os

    return {**os.environ, "ROS_DOMAIN_ID": str(100 + (os.getpid() + tag) % 100)}


def _check(tmp_path, plan, config, env):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "comshift", "fly", str(plan), "--check",
                           "--config", str(config), "--out", str(tmp_path / "fly")],
                          capture_output=True, text=True, timeout=180, env=env)


def _items(stdout: str) -> dict[str, str]:
    lines = stdout.strip().splitlines()
    assert lines[-1].startswith("pre-flight check:")
    out = {}
    for line in lines[:-1]:
        verdict, rest = line.split("  ", 1)
        assert verdict in ("PASS", "FAIL"), line
        out[rest.split(":", 1)[0]] = line
    return out


def test_check_fails_without_vehicle_or_servo_and_beyond_the_envelope(tmp_path):
    pytest.importorskip("cyclonedds")
    import yaml

    plan = tmp_path / "plan.yaml"  # a push at dp 1.8 m: K dp about 39 N, the envelope 45 N
    plan.write_text(yaml.safe_dump(push_scenario(dp=1.8, hold=3.0).model_dump(mode="json")))
    cfg = tmp_path / "flight.yaml"
    cfg.write_text(f"wait_for_vehicle_s: 1.0\nplate: {{port: {tmp_path / 'no-servo'}, "
                   "speed_m_s: 0.02}\n")
    proc = _check(tmp_path, plan, cfg, _env(1))
    assert proc.returncode == 1, proc.stderr
    items = _items(proc.stdout)
    assert len(items) == 13
    for name in ("vehicle_odometry", "vehicle_status", "esc_status", "px4_clock", "arming",
                 "plate_servo", "envelope"):
        assert items[name].startswith("FAIL"), items[name]
    assert "cannot open the port" in items["plate_servo"]
    assert "39." in items["envelope"] and "at most 80%" in items["envelope"]
    for name in ("plan", "dds", "plate_plan", "rotor_margin", "supervisor", "log_folder"):
        assert items[name].startswith("PASS"), items[name]
    assert not (tmp_path / "fly").exists()  # the check writes nothing


def test_check_passes_against_the_sitl_vehicle_with_its_plate(tmp_path):
    pytest.importorskip("cyclonedds")
    pytest.importorskip("dynamixel_sdk")
    import subprocess
    import sys
    import time

    import yaml

    env = _env(2)
    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(push_scenario(dp=0.6, hold=3.0, plate=0.02,
                                                 plate_speed=0.01).model_dump(mode="json")))
    link = tmp_path / "plate"
    cfg = tmp_path / "flight.yaml"
    cfg.write_text(f"wait_for_vehicle_s: 60.0\nplate: {{port: {link}, speed_m_s: 0.02}}\n")
    sitl = subprocess.Popen([sys.executable, "-m", "comshift", "sitl", str(plan), "--config",
                             str(cfg), "--duration", "120", "--plate-link", str(link)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        for line in sitl.stderr:  # the vehicle is up once it says so
            if "start `comshift fly` now" in line:
                break
        time.sleep(2.0)
        proc = _check(tmp_path, plan, cfg, env)
    finally:
        sitl.terminate()
        sitl.wait(timeout=30)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    items = _items(proc.stdout)
    assert all(v.startswith("PASS") for v in items.values()), proc.stdout
    assert "model 1020" in items["plate_servo"] and "l = 0.0000 m" in items["plate_servo"]


# ----------------------------------------------------------------------------- a late node
class _Bus:
    """The vehicle's side of a link: a heartbeat from the node from poll ``beat_at`` on."""

    def __init__(self, beat_at: int | None) -> None:
        self.beat_at, self.polls, self.odometry_n = beat_at, 0, 0

    def poll_commands(self):
        from comshift.flight.sitl import Commands

        self.polls += 1
        beat = self.beat_at is not None and self.polls >= self.beat_at
        return Commands(heartbeat=(False, True) if beat else None)

    def odometry(self, *a, **k):
        self.odometry_n += 1

    def status(self, *a, **k):
        pass

    def ack(self, *a, **k):
        pass

    def esc(self, *a, **k):
        pass


def test_sitl_plan_clock_starts_at_the_node_heartbeat():
    pytest.importorskip("mujoco")
    from comshift.flight.config import FlightConfig
    from comshift.flight.sitl import SitlVehicle, sitl_setup

    setup = sitl_setup(push_scenario(dp=0.6, hold=2.0))
    bus = _Bus(beat_at=300)  # the node's first heartbeat 0.3 s into the vehicle's life
    v = SitlVehicle(setup, FlightConfig(), bus)
    seen = []
    assert v.run(0.2, realtime=False, wait_for_node_s=60.0, on_node=seen.append) is True
    assert bus.polls == 300 + 200  # the wait, then the whole duration after the heartbeat
    assert bus.odometry_n > 40 and len(seen) == 1  # topics published while waiting
    bus = _Bus(beat_at=None)  # no node: the wait ends, nothing more is stepped
    v = SitlVehicle(setup, FlightConfig(), bus)
    told = []
    assert v.run(10.0, wait_for_node_s=0.3, on_wait=told.append) is False
    assert v.t < 1.0 and told == []


def test_sitl_says_it_is_waiting_and_exits_1_without_a_node(tmp_path, capsys, monkeypatch):
    pytest.importorskip("mujoco")
    from comshift.cli import main

    monkeypatch.setattr("comshift.cli.flight._dds", lambda kind, cfg, command: _Bus(None))
    assert main(["sitl", "hover", "--wait-for-node", "0.5", "--duration", "1"]) == 1
    err = capsys.readouterr().err
    assert "waiting up to 0.5 s" in err and "no heartbeat from the node in 0.5 s" in err
    assert main(["sitl", "hover", "--wait-for-node", "-1"]) == 2
    assert "--wait-for-node -1.0: must be in [0, 86400] s" in capsys.readouterr().err


def test_the_load_generator_keeps_busy_processes_and_ends_them():
    from cpu_load import cpu_load

    with cpu_load(2) as procs:
        assert len(procs) == 2 and all(p.poll() is None for p in procs)
    assert all(p.poll() is not None for p in procs)
    with pytest.raises(ValueError, match=r"cpu load -1: must be >= 0"):
        with cpu_load(-1):
            pass
