"""The flight node against the SITL vehicle: the plan flown, forces as simulated, every failsafe.

Most tests run the node and the vehicle in one process, in lock step (the node's sleep steps the
vehicle's physics; the in-process link carries what DDS would). One test runs ``comshift sitl``
and ``comshift fly`` as two processes over Cyclone DDS on the loopback interface.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from comshift.flight.config import (
    FlightConfig,
    MotorMap,
    ServoMap,
    motor_controls,
    rotor_speeds,
    servo_controls,
    tilt_of_servo,
)
from comshift.flight.node import Node
from comshift.flight.sitl import NAV_AUTO_LAND, NAV_AUTO_LOITER, SitlVehicle, sitl_setup
from comshift.flight.supervisor import Supervisor, SupervisorConfig
from comshift.params import load_params
from comshift.sim.run import run
from comshift.testing.local import LocalLink
from conftest import push_scenario, start_sitl

P = load_params()


class Lockstep:
    """The node's clock and sleep, driving the vehicle's physics (no wall-clock time)."""

    def __init__(self, vehicle: SitlVehicle, faults: dict | None = None) -> None:
        self.v = vehicle
        self.faults = faults or {}

    def clock(self) -> int:
        return round(self.v.t * 1e9)

    def sleep(self, s: float) -> None:
        for _ in range(max(1, round(s / self.v.dt))):
            for t_fault, fault in list(self.faults.items()):
                if self.v.t >= t_fault:
                    fault(self.v)
                    del self.faults[t_fault]
            self.v.step()


def fly(scn, faults=None, cfg=None, operator=None):
    cfg = cfg or FlightConfig()
    link = LocalLink()
    setup = sitl_setup(scn)
    v = SitlVehicle(setup, cfg, link)
    ls = Lockstep(v, faults)
    v.link = link
    node = Node(scn, setup.controller_params, cfg, link, arm=True,
                supervisor=Supervisor(SupervisorConfig.from_mapping(cfg.supervisor)),
                clock=ls.clock, sleep=ls.sleep)
    res = node.run(operator=operator)
    return res, v, link


def causes(res, engage=False):
    """The events' causes; without ``engage``, less the engagement's own (``engage_*``)."""
    return [e["cause"] for e in res.summary["events"]
            if engage or not e["cause"].startswith("engage_")]


def t_of(res, cause):
    return next(e["t_s"] for e in res.summary["events"] if e["cause"] == cause)


# ----------------------------------------------------------------------------- actuator maps
def test_motor_map_inverts_and_matches_the_thrust_closed_form():
    k_t = np.full(8, P.rotor.k_t)
    t_max = k_t * P.rotor.omega_max_rad_s**2
    omega = np.linspace(100.0, 990.0, 8)
    for cfg in (MotorMap(), MotorMap(index=[7, 6, 5, 4, 3, 2, 1, 0]),
                MotorMap(thrust_model="throttle", thr_mdl_fac=0.3)):
        out = np.zeros(12)
        motor_controls(omega, k_t, t_max, cfg, out)
        used = np.array(cfg.index)
        assert np.isnan(np.delete(out, used)).all()
        n = k_t * omega**2 / t_max
        u = out[used]
        if cfg.thrust_model == "throttle":  # PX4's curve: n = f u^2 + (1 - f) u
            np.testing.assert_allclose(0.3 * u**2 + 0.7 * u, n, rtol=1e-12)
        else:
            np.testing.assert_allclose(u, n, rtol=1e-12)
        np.testing.assert_allclose(rotor_speeds(out, k_t, t_max, cfg), omega, rtol=1e-12)
    s = np.zeros(8)
    cfg = ServoMap(index=3, tilt_min_deg=-90, tilt_max_deg=90)
    servo_controls(math.radians(45.0), cfg, s)
    assert s[3] == pytest.approx(0.5) and np.isnan(np.delete(s, 3)).all()
    assert tilt_of_servo(0.5, cfg) == pytest.approx(math.radians(45.0))


def test_bad_flight_config_gives_one_line_and_exit_2(tmp_path, capsys):
    from comshift.cli import main

    bad = tmp_path / "flight.yaml"
    for text, needle in (("motors: {index: [0, 0, 1, 2, 3, 4, 5, 6]}", "eight different"),
                         ("rate_hz: -5", "rate_hz"), ("nosuch: 1", "unknown key 'nosuch'"),
                         ("servo: {tilt_min_deg: 10, tilt_max_deg: 0}", "tilt_min_deg")):
        bad.write_text(text)
        assert main(["fly", "hover", "--config", str(bad), "--dry-run", "--quiet"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0]


# ----------------------------------------------------------------------------- the plan flown
@pytest.fixture(scope="module")
def push_flight():
    scn = push_scenario(dp=0.6, hold=5.0)
    return scn, *fly(scn)


def test_push_flown_through_the_sitl_vehicle_gives_the_simulated_force(push_flight):
    scn, res, v, link = push_flight
    assert res.summary["outcome"] == "complete", res.summary["events"]
    assert causes(res)[:2] == ["engaged", "mode_switch"]
    truth = np.array(v.record)
    sim = run(sitl_setup(scn), observer=False)
    push = next(p for p in sim.summary["phases"] if p["name"] == "push")
    # the last 2.5 s of the push, flown (plan time) and simulated; then off the wall
    t_end = res.summary["plan_end_s"]
    f_fly = truth[(truth[:, 0] > t_end - 2.5) & (truth[:, 0] <= t_end), 4].mean()
    assert res.summary["end"] == "plan_end_retreat" and truth[-1, 4] == 0.0
    assert f_fly == pytest.approx(push["f_contact_mean_N"], rel=0.03)
    assert f_fly == pytest.approx(22.0 * 0.6 / (1 + 22.0 / 3000.0), rel=0.03)  # K dp in series
    # the flight log reads like a simulate log: the wrench observer runs on it unchanged
    from comshift.estimation.observer import add_estimates

    log = add_estimates(res.log, P, np.array([-1.0, 0.0, 0.0]))
    in_plan = log.t_s < scn.duration_s - 1e-6  # (then the retreat, at the plan's last time)
    pushing = log[in_plan & (log.phase_index == 2)].tail(400)
    assert pushing.f_n_est_N.mean() == pytest.approx(f_fly, rel=0.1)
    # ... and online in the node: the log's f_n_N is the observer's, every cycle
    assert pushing.f_n_N.notna().all() and log.f_C_W_x_N.notna().all()
    assert pushing.f_n_N.mean() == pytest.approx(f_fly, rel=0.1)
    assert pushing.f_n_N.mean() == pytest.approx(pushing.f_n_est_N.mean(), rel=0.05)
    assert {"compute_us", "period_us", "odometry_age_ms", "deadline_missed"} <= set(log.columns)
    # PX4 flew navigation (set points), comshift the interaction (actuators)
    assert link.sent["setpoint"] > 100 and link.sent["actuators"] > 100


# ----------------------------------------------------------------------------- failsafes
def test_odometry_stopped_hands_back_to_px4_then_lands():
    def stop(v):
        v.link.odometry_stopped = True

    res, v, _ = fly(push_scenario(dp=0.6, hold=8.0), faults={7.0: stop})
    t_hold = t_of(res, "odometry_stale")
    cfg = SupervisorConfig()
    assert t_hold - 7.0 <= cfg.odometry_timeout_s + 0.02  # timeout plus a period or two
    assert v.nav_state in (NAV_AUTO_LOITER, NAV_AUTO_LAND)
    assert t_of(res, "land_after_hold") - t_hold == pytest.approx(cfg.hold_then_land_s, abs=0.01)
    assert v.nav_state == NAV_AUTO_LAND
    assert causes(res).count("odometry_stale") == 1


def test_nan_odometry_hands_back_to_px4():
    def nan(v):
        v.link.odometry_nan = True

    res, v, _ = fly(push_scenario(dp=0.6, hold=3.0), faults={6.5: nan})
    assert "odometry_non_finite" in causes(res) or "odometry_stale" in causes(res)
    assert res.summary["supervisor_state"] in ("hold", "land")
    assert v.nav_state in (NAV_AUTO_LOITER, NAV_AUTO_LAND)


def test_contact_lost_retreats_to_a_standoff():
    def no_wall(v):  # the wall disappears: the vehicle surges toward its set point inside it
        v.plant.model.geom_contype[v.plant.model.geom("wall").id] = 0
        v.plant.model.geom_conaffinity[v.plant.model.geom("wall").id] = 0

    res, v, _ = fly(push_scenario(dp=0.6, hold=8.0), faults={9.0: no_wall})
    t_lost = t_of(res, "contact_lost")
    assert 9.0 < t_lost < 9.0 + 1.5
    assert res.summary["supervisor_state"] == "retreat"
    p_set, _ = v.setpoint  # the retreat point: the tip 0.3 m before the wall's plane
    assert p_set[0] + P.tip_x_m == pytest.approx(1.0 - SupervisorConfig().standoff_m, abs=0.02)
    tip = np.array(v.record)[-250:, 1] + P.tip_x_m
    assert tip.max() < 1.0 - 0.15  # backed off and holding there


def test_operator_kill_cuts_the_motors_and_latches():
    keys = iter([None] * 1500 + ["kill"] + [None] * 100000)
    res, v, link = fly(push_scenario(dp=0.6, hold=4.0), operator=lambda: next(keys))
    assert "operator_kill" in causes(res)
    assert res.summary["supervisor_state"] == "killed"
    assert v.killed and not v.armed and np.all(v.omega_cmd == 0.0)
    assert link.sent.get("kill", 0) >= 1


# ----------------------------------------------------------------------------- over DDS
def _env():
    return {**os.environ, "ROS_DOMAIN_ID": str(40 + os.getpid() % 50)}


def test_fly_without_a_vehicle_says_so_and_exits_1(tmp_path):
    pytest.importorskip("cyclonedds")
    cfg = tmp_path / "flight.yaml"
    cfg.write_text("wait_for_vehicle_s: 1.0\n")
    proc = subprocess.run([sys.executable, "-m", "comshift", "fly", "hover", "--config",
                           str(cfg), "--dry-run", "--quiet", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60, env=_env())
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no vehicle" in lines[0] and "DDS domain" in lines[0]


def test_sitl_and_fly_as_two_processes_over_dds(tmp_path):
    pytest.importorskip("cyclonedds")
    env = _env()
    sitl, plan, cfg = start_sitl(tmp_path, push_scenario(dp=0.6, hold=3.0), env)
    try:
        proc = subprocess.run([sys.executable, "-m", "comshift", "fly", str(plan), "--arm",
                               "--config", str(cfg), "--quiet", "--out", str(tmp_path / "fly")],
                              capture_output=True, text=True, timeout=120, env=env)
    finally:
        sitl.send_signal(signal.SIGINT)  # as Ctrl-C: the vehicle writes its truth
        sitl.wait(timeout=60)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "fly" / "summary.json").read_text())
    assert s["outcome"] == "complete"
    # (a stale sample from DDS's history at the start is rejected, counted: not a failure)
    assert [e["cause"] for e in s["events"] if not e["cause"].startswith("engage_")
            and e["cause"] not in ("odometry_rejected", "cycle")][:2] == ["engaged",
                                                                           "mode_switch"]
    # the SITL's odometry at PX4's stock 100 Hz: the node measured it and cycles on its clock
    assert s["cycle"] == "clock"
    assert "odometry at 100 Hz" in next(e["message"] for e in s["events"]
                                        if e["cause"] == "cycle")
    import pandas as pd

    log = pd.read_parquet(tmp_path / "fly" / "log.parquet")
    in_plan = log.t_s < push_scenario(dp=0.6, hold=3.0).duration_s - 1e-6
    assert log[in_plan & (log.phase_index == 2)].in_contact.tail(200).all()
    assert s["end"] == "plan_end_retreat" and not log.in_contact.iloc[-1]  # then off the wall
    # the summary has simulate's per-phase figures (the observer's force) and provenance
    push = next(p for p in s["phases"] if p["name"] == "push")
    assert push["f_contact_mean_N"] == pytest.approx(22.0 * 0.6 / (1 + 22.0 / 3000.0), rel=0.1)
    assert push["contact_fraction"] == 1.0 and s["scenario"] == "test_push"
    assert {"comshift_version", "scenario", "controller_params", "flight_config"} \
        <= set(s["provenance"])
    assert "wrench observer" in s["force_source"]
    # one time base: the node's time_us and the SITL's timestamp_us (PX4's epoch stamps)
    truth = pd.read_parquet(tmp_path / "sitl" / "truth.parquet")
    push = log[in_plan & (log.phase_index == 2)].tail(500)
    t_us = push.time_us.to_numpy()
    assert truth.timestamp_us.iloc[0] < t_us[0] and t_us[-1] < truth.timestamp_us.iloc[-1]
    assert (push.odometry_sample_us.to_numpy() <= t_us).all()
    f_true = np.interp(t_us, truth.timestamp_us.to_numpy(), truth.f_n_N.to_numpy())
    assert push.f_n_N.mean() == pytest.approx(f_true.mean(), rel=0.1)  # observer vs truth
    from comshift.cli import main

    assert main(["plot", str(tmp_path / "fly")]) == 0  # a fly folder draws as a simulate one
    assert (tmp_path / "fly" / "figures.png").is_file()


# ----------------------------------------------------------------------------- the plate servo
PLATE = {"speed_m_s": 0.02, "pitch_m_per_rev": 0.008, "stall_time_s": 0.5, "timeout_s": 1.0}


class YieldingLockstep(Lockstep):
    """Lock step that lets the servo's threads (emulator, plate bus) run every period."""

    def sleep(self, s: float) -> None:
        import time

        time.sleep(2e-4)
        super().sleep(s)


def fly_with_plate(scn, faults=None):
    from comshift.flight.plate import PlateServoConfig
    from comshift.flight.plate_thread import PlateThread
    from comshift.testing.dxl_emulator import DxlEmulator

    cfg = FlightConfig(plate={**PLATE, "port": "unused"})
    link = LocalLink()
    setup = sitl_setup(scn)
    servo = PlateServoConfig.from_mapping({**PLATE, "port": "unused"})
    with DxlEmulator(present_ticks=servo.ticks_of(0.0), velocity_limit=4000,
                     speed_ticks_s=40000.0) as emu:
        v = SitlVehicle(setup, cfg, link, plate=(emu, servo))
        v.link, v.emulator = link, emu
        ls = YieldingLockstep(v, faults)
        plate = PlateThread(PlateServoConfig.from_mapping({**PLATE, "port": emu.path}))
        try:
            node = Node(scn, setup.controller_params, cfg, link, arm=True,
                        supervisor=Supervisor(SupervisorConfig.from_mapping(
                            {"plate_tolerance_m": 0.01, "plate_stall_s": 2.0})),
                        clock=ls.clock, sleep=ls.sleep, plate=plate)
            res = node.run()
        finally:
            plate.close()
    return res, v


def test_plate_servo_moves_the_simulated_plate_while_pushing():
    sys.setswitchinterval(5e-4)
    scn = push_scenario(dp=0.6, hold=4.0, plate=0.02, plate_speed=0.01)
    res, v = fly_with_plate(scn)
    assert res.summary["outcome"] == "complete", res.summary["events"]
    # the plan, then its end: off the wall (a navigation set point), PX4 holds
    assert causes(res) == ["engaged", "mode_switch", "plan_end_retreat", "mode_switch"], \
        res.summary["events"]
    assert res.summary["plate_goals"][0]["reached"] is True
    assert v.plant.state.plate_l_m == pytest.approx(0.02, abs=0.5e-3)
    assert res.log.plate_l_m.iloc[-1] == pytest.approx(0.02, abs=0.5e-3)  # read back


def test_plate_stall_stops_and_holds_the_plate():
    def stall(v):
        v.emulator.set_stall(True)

    sys.setswitchinterval(5e-4)
    scn = push_scenario(dp=0.6, hold=4.0, plate=0.03, plate_speed=0.01)
    res, v = fly_with_plate(scn, faults={10.5: stall})
    assert {"plate_fault", "plate_not_following"} & set(causes(res)), res.summary["events"]
    assert v.plant.state.plate_l_m < 0.03 - 0.005


@pytest.mark.parametrize("dry_run", [True, False])
def test_without_arm_or_in_a_dry_run_nothing_is_sent(dry_run):
    scn = push_scenario(dp=0.6, hold=2.0)
    link = LocalLink()
    setup = sitl_setup(scn)
    v = SitlVehicle(setup, FlightConfig(), link)
    v.armed, v.nav_state, v.last_heartbeat = True, 14, math.inf  # armed, offboard: another hand
    ls = Lockstep(v)
    node = Node(scn, setup.controller_params, FlightConfig(), link, arm=False, dry_run=dry_run,
                supervisor=Supervisor(), clock=ls.clock, sleep=ls.sleep)
    res = node.run()
    assert link.sent == {}
    assert res.summary["outcome"] == "monitored"
    assert res.summary["flight_time_s"] == pytest.approx(scn.duration_s, abs=0.01)
    assert np.isfinite(res.log.omega_cmd_1_rad_s).all()  # the controller ran all along
