"""Flight safety against what comshift did not command: stray kills, disarms, PX4's failsafes,
stray actuator writers, a vehicle that is not there, tampered odometry.

The node and the SITL vehicle run in one process, in lock step (as in ``test_flight_node``); a
fault is applied to the vehicle (or to what the link carries) at a set simulated time, the way
another hand on the vehicle would act. Every case must end named, never ``complete``, and the
node must never send "arm" again once the vehicle armed (or more often than its tries).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comshift.flight.config import FlightConfig
from comshift.flight.engage import Engagement
from comshift.flight.node import FAILSAFE_CAUSES, Node
from comshift.flight.sitl import NAV_AUTO_LAND, NAV_POSCTL, STATUS_HZ, SitlVehicle, sitl_setup
from comshift.flight.supervisor import Supervisor, SupervisorConfig
from comshift.testing.local import LocalLink
from conftest import push_scenario
from test_flight_node import Lockstep, causes

#: A fault time inside the push (engaged ~1.4 s, interaction from ~5.4 s, push ramp to ~7.9 s).
T_FAULT = 8.5
#: Control cycles before the node can know of a disarm: PX4's status period (5 Hz), plus two.
LAG = round(250 / STATUS_HZ) + 2


def fly(scn, faults=None, link=None, vehicle=None, sup=None):
    link = link or LocalLink()
    setup = sitl_setup(scn)
    v = vehicle or SitlVehicle(setup, FlightConfig(), link)
    ls = Lockstep(v, faults)
    node = Node(scn, setup.controller_params, FlightConfig(), link, arm=True,
                supervisor=Supervisor(SupervisorConfig.from_mapping(sup or {})),
                clock=ls.clock, sleep=ls.sleep)
    return node.run(), v, link


def sent_after(link, when):
    """A fault helper: ``link.sent`` at the fault time is kept in ``when['sent']``."""
    def f(v):
        when["sent"] = dict(link.sent)
    return f


# ----------------------------------------------------------------------------- item 1: arming
@pytest.mark.parametrize("how", ["stray_kill", "rc_disarm", "stray_disarm"])
def test_a_disarm_comshift_did_not_command_latches_and_never_rearms(how):
    """Another hand disarms (a kill from another process, the RC switch, a disarm command)."""
    link = LocalLink()
    mark: dict = {}

    def disarm(v):
        mark["sent"] = dict(link.sent)
        if how == "stray_kill":
            v._command("kill")  # as a vehicle_command from a ground station: PX4 obeys it
        elif how == "stray_disarm":
            v._command("disarm")
        else:
            v.armed = False  # the RC kill switch: no command at all, status says disarmed

    res, v, link = fly(push_scenario(dp=0.6, hold=8.0), faults={T_FAULT: disarm}, link=link)
    assert link.sent["arm"] == 1  # armed once, at the start
    assert link.sent["arm"] == mark["sent"]["arm"]  # and never again
    assert "disarmed" in causes(res)
    assert res.summary["outcome"] == "disarmed" and res.summary["supervisor_state"] == "disarmed"
    assert not v.armed
    # it stopped commanding once PX4's status told it
    assert link.sent.get("actuators", 0) - mark["sent"].get("actuators", 0) <= LAG
    # and left within a linger of the disarm, not running the plan on
    assert res.summary["flight_time_s"] < T_FAULT + 2.0


def test_px4_failsafe_hands_over_and_is_never_fought():
    """PX4 raises its own failsafe (e.g. battery, geofence): it lands, the node gives way."""
    link = LocalLink()
    mark: dict = {}

    def px4_failsafe(v):
        mark["sent"] = dict(link.sent)
        v.failsafe, v.nav_state = True, NAV_AUTO_LAND
        v.hold_point = v.plant.state.p_WB.copy()

    res, v, link = fly(push_scenario(dp=0.6, hold=8.0), faults={T_FAULT: px4_failsafe},
                       link=link)
    assert res.summary["outcome"] == "px4_failsafe", res.summary["events"]
    assert link.sent["arm"] == 1 and link.sent.get("offboard") == mark["sent"].get("offboard")
    assert link.sent.get("actuators", 0) - mark["sent"].get("actuators", 0) <= LAG
    assert v.nav_state == NAV_AUTO_LAND  # nothing switched it back


def test_arm_refused_is_tried_a_bounded_number_of_times_then_named():
    """A killed vehicle refuses to arm: the node tries at most its tries, then says so."""
    def killed(v):
        v.killed = True

    res, v, link = fly(push_scenario(dp=0.6, hold=2.0), faults={0.0: killed})
    assert 1 <= link.sent.get("arm", 0) <= Engagement().tries
    assert res.summary["outcome"] == "arm_rejected", res.summary["events"]
    assert not v.armed and res.summary["plan_time_s"] == 0.0


# ----------------------------------------------------------------------------- item 2: truth
def _stray_motors(value, duration_s):
    """From the fault on, for ``duration_s``, the rotors get ``value`` of their maximum."""
    def f(v):
        t0, step = v.t, v.plant.step
        w_max = v.setup.plant_params.rotor.omega_max_rad_s

        def stray(omega, tilt, plate, *a):
            if v.t < t0 + duration_s:
                omega = np.full(8, value * w_max)
            return step(omega, tilt, plate, *a)
        v.plant.step = stray
    return f


@pytest.mark.parametrize(("value", "duration_s", "expect"), [
    # all zero: it falls and tumbles, and its ESC report shows the rotors stopped
    (0.0, 1.3, {"altitude_error", "attitude", "rate", "rotor_lost"}),
    (1.0, 2.0, {"altitude_error", "attitude", "rate"})])  # all full: it shoots up
def test_stray_motor_commands_are_noticed_and_never_complete(value, duration_s, expect):
    res, _, _ = fly(push_scenario(dp=0.6, hold=6.0),
                    faults={T_FAULT: _stray_motors(value, duration_s)})
    first = next(e for e in res.summary["events"] if e["cause"] in FAILSAFE_CAUSES)
    assert first["cause"] in expect, res.summary["events"]
    assert first["t_s"] - T_FAULT < 0.8  # within the tracking window and a few periods
    assert res.summary["outcome"] == first["cause"] != "complete"


class StillVehicle:
    """No vehicle at all: a process that sends steady odometry and status, and answers nothing.

    ``lie``: its status claims armed and offboard as soon as anything is asked of it.
    """

    def __init__(self, link: LocalLink, lie: bool = False, dt: float = 1e-3) -> None:
        self.link, self.lie, self.dt, self.t = link, lie, dt, 0.0
        self.asked = False

    def step(self) -> None:
        c = self.link.poll_commands()
        self.asked |= bool(c.commands)
        self.t = round(self.t + self.dt, 9)
        if round(self.t / self.dt) % 10 == 0:
            self.link.odometry(self.t, np.array([0.0, 0.0, 1.0]), np.zeros(3), np.eye(3),
                               np.zeros(3), age_s=0.002)
        if round(self.t / self.dt) % 200 == 0:
            self.link.status(self.lie and self.asked, 14 if self.lie and self.asked
                             else NAV_POSCTL)


def test_a_vehicle_that_never_answers_is_not_flown():
    link = LocalLink()
    v = StillVehicle(link)
    res, _, link = fly(push_scenario(dp=0.6, hold=2.0), link=link, vehicle=v)
    assert res.summary["outcome"] == "no_ack", res.summary["events"]
    assert link.sent.get("arm", 0) == 0  # never got as far as arming
    assert link.sent.get("offboard", 0) <= Engagement().tries
    assert res.summary["plan_time_s"] == 0.0


def test_a_vehicle_that_claims_to_fly_but_does_not_move_is_noticed():
    """Status says armed and offboard, odometry stands still: the plan is not being followed."""
    link = LocalLink()
    v = StillVehicle(link, lie=True)
    res, _, _ = fly(push_scenario(dp=0.6, hold=3.0), link=link, vehicle=v)
    assert res.summary["outcome"] not in ("complete", "monitored"), res.summary["events"]
    assert res.summary["outcome"] in FAILSAFE_CAUSES


# ----------------------------------------------------------------------------- item 3: odometry
def _tamper(**fields):
    def f(v):
        v.bus.odometry_over = dict(fields)
    return f


@pytest.mark.parametrize(("fields", "reason"), [
    ({"pose_frame": 2}, "pose_frame"),  # FRD read as NED was a 7.4 m climb
    ({"velocity_frame": 0}, "velocity_frame"),
    ({"sample_us": 5_000_000}, "not_monotonic"),  # stamped 3.5 s back, again and again
    ({"sample_us": 2**63 - 1}, "future"),
    ({"sample_us": 0}, "timestamp_sample"),
    ({"quality": -1}, "quality"),
    ({"position_variance": np.full(3, 1e9)}, "position_variance"),
    ({"q_norm": 5.0}, "quaternion"),
    ({"p_WB": lambda o: o.p_WB + np.array([0.5, 0.0, 0.0])}, "jump"),  # a spoofed offset
])
def test_tampered_odometry_is_rejected_named_and_counted_as_missing(fields, reason):
    res, v, _ = fly(push_scenario(dp=0.6, hold=3.0), faults={T_FAULT: _tamper(**fields)})
    rejected = res.summary["odometry_rejected"]
    assert reason in rejected and rejected[reason] > 0, rejected
    ev = next(e for e in res.summary["events"] if e["cause"] == "odometry_rejected")
    assert ev["reason"] == reason and ev["t_s"] >= T_FAULT
    # rejected samples are missing ones: the stale rule handed the vehicle back to PX4
    assert res.summary["outcome"] == "odometry_stale", res.summary["events"]
    t_stale = next(e["t_s"] for e in res.summary["events"] if e["cause"] == "odometry_stale")
    assert t_stale - T_FAULT <= SupervisorConfig().odometry_timeout_s + 0.05
    if reason == "jump":  # the spoof never steered it: the vehicle stayed near the plan
        tip = np.array(v.record)
        near = tip[(tip[:, 0] > T_FAULT) & (tip[:, 0] < T_FAULT + 0.5)]
        assert np.abs(near[:, 1] - near[0, 1]).max() < 0.1


def test_a_rotor_that_stops_hands_the_vehicle_to_px4():
    """Rotor 3 fails mid-push (the SITL spins it down, its ESC report says so): the rotor rule
    hands the vehicle to PX4's hold within its persistence time, and the node sends no
    actuator command after the cycle that decided it."""
    def lose(v):
        v.rotors_lost.append(2)

    res, _, _ = fly(push_scenario(dp=0.6, hold=4.0), faults={T_FAULT: lose})
    assert res.summary["outcome"] == "rotor_lost", res.summary["events"]
    ev = next(e for e in res.summary["events"] if e["cause"] == "rotor_lost")
    assert ev["rotor"] == 3 and ev["rotor_meas_rad_s"] < 0.5 * ev["rotor_cmd_rad_s"]
    cfg = SupervisorConfig()
    # the ESC report (100 Hz) and the spin-down come first, then rotor_lost_s
    assert T_FAULT + cfg.rotor_lost_s < ev["t_s"] < T_FAULT + cfg.rotor_lost_s + 0.15
    assert res.summary["supervisor_state"] in ("hold", "land")
    log = res.log
    after = log[log.t_s > ev["t_s"] + 0.01]
    assert (after.supervisor_state != 2).all()  # no longer INTERACTION: PX4 flies


def test_sitl_odometry_is_accepted_whole():
    """The real thing passes every check: nothing rejected in a clean flight (no false alarm)."""
    res, _, _ = fly(push_scenario(dp=0.6, hold=2.0))
    assert res.summary["odometry_rejected"] == {}
    assert res.summary["outcome"] == "complete"
    ages = res.log.odometry_age_ms.to_numpy()[50:]
    assert (ages >= 0).all() and math.isfinite(ages.max())
