"""The flight supervisor: each failsafe from a synthetic input sequence, latching, the config."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comshift.errors import ComshiftInputError
from comshift.flight.supervisor import (
    COMMAND_OF,
    Cause,
    Command,
    Decision,
    Operator,
    PlanState,
    PlateFault,
    Supervisor,
    SupervisorConfig,
    SupervisorInput,
    SupervisorState,
)

DT = 0.004  # control period [s] (250 Hz)
ODOM_DT = 1.0 / 120.0  # motion capture period [s]
ODOM_LAT = 0.005  # motion capture latency [s]
S = SupervisorState
CFG = SupervisorConfig()
PUSH_DIR = np.array([1.0, 0.0, 0.0])  # into the wall at x = 1 m (outward normal -x_W)

# The nominal plan: approach (navigation, 0-4 s), hand-over (interaction, 4-5 s), push
# (interaction, dp > 0, 5-15 s, ramp 1.5 s); the tip touches the wall at 6 s.
T_PUSH, RAMP, T_TOUCH, T_END = 5.0, 1.5, 6.0, 15.0


def Rx(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def Rz(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def plan_at(t: float) -> PlanState:
    if t < 4.0:
        return PlanState(interaction=False, pushing=False, phase_start_s=0.0, ramp_s=2.0,
                         push_dir_W=PUSH_DIR)
    if t < T_PUSH:
        return PlanState(interaction=True, pushing=False, phase_start_s=4.0, ramp_s=0.0,
                         push_dir_W=PUSH_DIR)
    return PlanState(interaction=True, pushing=True, phase_start_s=T_PUSH, ramp_s=RAMP,
                     push_dir_W=PUSH_DIR)


def last_odom_stamp(t: float, stop: float = math.inf) -> float:
    """Stamp of the newest mocap sample that has arrived by ``t`` (samples stop after ``stop``)."""
    k = math.floor((min(t - ODOM_LAT, stop) + 1e-12) / ODOM_DT)
    return k * ODOM_DT


def nominal(t: float, **over) -> SupervisorInput:
    """A nominal push: armed at 0.2 s, offboard at 0.5 s, small wobble, plate moving at 1 mm/s
    from 7 s with a 0.5 mm lag, tip in contact from T_TOUCH."""
    stamp = last_odom_stamp(t)
    cmd = 0.0 if t < 7.0 else min(0.1, 0.001 * (t - 7.0))
    x = 0.3 + min(t, 4.0) / 4.0 * 0.2 + (0.1 if t > T_TOUCH else 0.0)
    inp = SupervisorInput(
        t=t, odom_stamp_s=stamp, odom_new=stamp > last_odom_stamp(t - DT),
        p_WB=np.array([x, 0.0, 1.0 + 0.001 * math.sin(3 * t)]),
        R_WB=Rx(2.0 * math.sin(t)), w_WB_B=np.array([0.05 * math.cos(t), 0.02, 0.0]),
        in_contact=t >= T_TOUCH, plan=plan_at(t), plate_cmd_m=cmd,
        plate_meas_m=max(0.0, cmd - 0.0005), saturated=False, armed=t >= 0.2, offboard=t >= 0.5)
    return dataclasses.replace(inp, **over)


def times(t0: float, t1: float) -> np.ndarray:
    return np.round(np.arange(round(t0 / DT), round(t1 / DT)) * DT, 9)


def fly(sup: Supervisor, t1: float, make=nominal, t0: float = 0.0) -> list[Decision]:
    return [sup.step(make(float(t))) for t in times(t0, t1)]


def first(decisions: list[Decision], state: S) -> float:
    return next(d.t for d in decisions if d.state is state)


def causes(sup: Supervisor, cause: Cause) -> list:
    return [e for e in sup.events if e.cause is cause]


FAILSAFE_CAUSES = {Cause.ODOMETRY_STALE, Cause.ODOMETRY_NON_FINITE, Cause.LAND_AFTER_HOLD,
                   Cause.CONTACT_LOST, Cause.ATTITUDE, Cause.RATE, Cause.PLATE_NOT_FOLLOWING,
                   Cause.PLATE_OUT_OF_RANGE, Cause.PLATE_FAULT, Cause.PX4_OFFBOARD_LOST,
                   Cause.SATURATED, Cause.PX4_FAILSAFE, Cause.INTRUSION, Cause.POSITION_ERROR,
                   Cause.ALTITUDE_ERROR, Cause.ROTOR_LOST}


# ---- nominal ----------------------------------------------------------------------------------

def test_nominal_push_no_false_triggers():
    sup = Supervisor()
    ds = fly(sup, T_END)
    assert [e.cause for e in sup.events] == [Cause.ENGAGED, Cause.MODE_SWITCH]
    assert sup.events[0].t == 0.5 and sup.events[1].t == 4.0
    assert first(ds, S.NAVIGATION) == 0.5 and first(ds, S.INTERACTION) == 4.0
    assert ds[-1].state is S.INTERACTION and ds[-1].command is Command.INTERACTION
    assert all(d.ready for d in ds if d.t >= 0.1)
    assert not any(d.plate_hold or d.motors_off for d in ds)
    assert all(d.setpoint_W is None for d in ds)
    assert max(d.odometry_age_s for d in ds if d.t > 0.1) < ODOM_DT + ODOM_LAT + DT


def test_idle_until_armed_and_offboard():
    sup = Supervisor()
    ds = fly(sup, 0.5)
    assert all(d.state is S.IDLE and d.command is Command.NONE for d in ds)
    assert not sup.events


def test_deterministic_and_clock_free():
    a, b = Supervisor(), Supervisor()
    da, db = fly(a, 9.0), fly(b, 9.0)
    assert [(d.t, d.state, d.plate_hold) for d in da] == [(d.t, d.state, d.plate_hold) for d in db]
    assert [e.record() for e in a.events] == [e.record() for e in b.events]


def test_time_going_back_is_ignored():
    sup = Supervisor()
    fly(sup, 2.0)
    d = sup.step(dataclasses.replace(nominal(2.0 - DT), t=1.0))  # older: taken as the last
    assert d.t == pytest.approx(2.0 - DT) and d.state is S.NAVIGATION
    d = sup.step(dataclasses.replace(nominal(2.0 - DT), t=math.nan))
    assert d.t == pytest.approx(2.0 - DT)


# ---- odometry ---------------------------------------------------------------------------------

def test_odometry_stopped_holds_then_lands():
    stop = 1.0

    def make(t):
        stamp = last_odom_stamp(t, stop)
        return nominal(t, odom_stamp_s=stamp, odom_new=stamp > last_odom_stamp(t - DT, stop))

    sup = Supervisor()
    ds = fly(sup, 8.0, make)
    stamp = last_odom_stamp(math.inf, stop)  # the last sample
    t_hold = first(ds, S.HOLD)
    assert CFG.odometry_timeout_s < t_hold - stamp <= CFG.odometry_timeout_s + DT + 1e-9
    assert t_hold <= stop + CFG.odometry_timeout_s + DT
    t_land = first(ds, S.LAND)
    assert t_hold + CFG.hold_then_land_s <= t_land < t_hold + CFG.hold_then_land_s + DT
    assert ds[-1].state is S.LAND and ds[-1].command is Command.LAND
    (ev,) = causes(sup, Cause.ODOMETRY_STALE)
    assert ev.t == t_hold and ev.state is S.HOLD and ev.values["odometry_age_s"] > 0.1
    (land,) = causes(sup, Cause.LAND_AFTER_HOLD)
    assert land.t == t_land and land.state is S.LAND
    d_hold = next(d for d in ds if d.state is S.HOLD)
    assert d_hold.entered and d_hold.command is Command.HOLD and d_hold.plate_hold
    assert not d_hold.ready and not d_hold.motors_off


def test_odometry_arriving_late_is_stale():
    """Samples keep arriving but stamped 0.2 s old (latency beyond the timeout)."""
    sup = Supervisor()
    fly(sup, 2.0)

    def make(t):
        return nominal(t, odom_stamp_s=t - 0.2, odom_new=True)

    ds = fly(sup, 3.0, make, t0=2.0)
    assert ds[0].state is S.HOLD and len(causes(sup, Cause.ODOMETRY_STALE)) == 1


def test_odometry_recovering_still_lands():
    """The odometry failsafe is latched: the landing comes even if odometry returns."""
    def make(t):
        if 2.0 <= t < 2.5:
            return nominal(t, odom_stamp_s=2.0, odom_new=False)
        return nominal(t)

    sup = Supervisor()
    ds = fly(sup, 9.0, make)
    t_hold = first(ds, S.HOLD)
    assert first(ds, S.LAND) == pytest.approx(t_hold + CFG.hold_then_land_s, abs=DT)
    assert len(causes(sup, Cause.ODOMETRY_STALE)) == 1


@pytest.mark.parametrize("field,bad", [
    ("p_WB", np.array([0.3, math.nan, 1.0])),
    ("R_WB", np.full((3, 3), math.inf)),
    ("w_WB_B", np.array([0.0, 0.0, -math.inf])),
    ("p_WB", np.zeros(2)),  # malformed counts as non-finite
])
def test_non_finite_odometry_holds_then_lands(field, bad):
    t_nan = 2.0

    def make(t):
        return nominal(t, **{field: bad}) if t >= t_nan else nominal(t)

    sup = Supervisor()
    ds = fly(sup, 8.0, make)
    assert first(ds, S.HOLD) == t_nan
    assert first(ds, S.LAND) == pytest.approx(t_nan + CFG.hold_then_land_s, abs=DT)
    (ev,) = causes(sup, Cause.ODOMETRY_NON_FINITE)
    assert ev.t == t_nan
    assert not causes(sup, Cause.ATTITUDE) and not causes(sup, Cause.RATE)


def test_single_nan_sample_still_latches():
    sup = Supervisor()
    ds = fly(sup, 5.0, lambda t: nominal(t, w_WB_B=np.full(3, math.nan)) if t == 2.0
             else nominal(t))
    assert first(ds, S.HOLD) == 2.0 and ds[-1].state is S.HOLD


def test_no_odometry_at_all_holds_on_engaging():
    sup = Supervisor()
    ds = fly(sup, 1.0, lambda t: nominal(t, odom_stamp_s=-math.inf, odom_new=False))
    assert not any(d.ready for d in ds)
    assert first(ds, S.HOLD) == 0.5 and math.isinf(causes(sup, Cause.ODOMETRY_STALE)[0]
                                                  .values["odometry_age_s"])


# ---- contact ----------------------------------------------------------------------------------

def test_contact_lost_retreats_at_a_standoff():
    t_lost = 8.0
    sup = Supervisor()
    ds = fly(sup, 10.0, lambda t: nominal(t, in_contact=T_TOUCH <= t < t_lost))
    t_ret = first(ds, S.RETREAT)
    assert t_lost + CFG.contact_lost_s < t_ret <= t_lost + CFG.contact_lost_s + DT + 1e-9
    (ev,) = causes(sup, Cause.CONTACT_LOST)
    assert ev.t == t_ret and ev.state is S.RETREAT
    d = next(d for d in ds if d.state is S.RETREAT)
    p = nominal(t_ret).p_WB
    np.testing.assert_allclose(d.setpoint_W, p - CFG.standoff_m * PUSH_DIR)
    assert d.command is Command.RETREAT and d.offboard and d.plate_hold
    # latched, the set point fixed, though contact comes back
    ds2 = fly(sup, 12.0, lambda t: nominal(t), t0=10.0)
    assert all(x.state is S.RETREAT for x in ds2)
    np.testing.assert_allclose(ds2[-1].setpoint_W, d.setpoint_W)
    assert len(causes(sup, Cause.CONTACT_LOST)) == 1


def test_contact_lost_without_push_direction_uses_level_x_B():
    yaw = 30.0

    def make(t):
        inp = nominal(t, in_contact=T_TOUCH <= t < 8.0, R_WB=Rz(yaw) @ Rx(5.0))
        return dataclasses.replace(inp, plan=dataclasses.replace(inp.plan, push_dir_W=None))

    sup = Supervisor()
    ds = fly(sup, 9.0, make)
    d = next(d for d in ds if d.state is S.RETREAT)
    b1 = np.array([math.cos(math.radians(yaw)), math.sin(math.radians(yaw)), 0.0])
    np.testing.assert_allclose(d.setpoint_W, make(d.t).p_WB - CFG.standoff_m * b1, atol=1e-12)


def test_contact_lost_counts_only_after_the_ramp():
    # out of contact from the push's start until just before its ramp ends: no failsafe
    sup = Supervisor()
    ds = fly(sup, 10.0, lambda t: nominal(t, in_contact=t >= T_PUSH + RAMP - 0.01))
    assert all(d.state is not S.RETREAT for d in ds) and not causes(sup, Cause.CONTACT_LOST)
    # never in contact: counts from the ramp's end
    sup = Supervisor()
    ds = fly(sup, 10.0, lambda t: nominal(t, in_contact=False))
    t_ret = first(ds, S.RETREAT)
    assert T_PUSH + RAMP + CFG.contact_lost_s < t_ret <= T_PUSH + RAMP + CFG.contact_lost_s + DT \
        + 1e-9


def test_contact_counts_from_the_settle_time_after_a_short_ramp():
    def make(t):
        inp = nominal(t, in_contact=False)
        if t >= T_PUSH:
            inp = dataclasses.replace(inp, plan=dataclasses.replace(inp.plan, ramp_s=0.2))
        return inp

    sup = Supervisor()
    t_ret = first(fly(sup, 8.0, make), S.RETREAT)
    start = T_PUSH + CFG.contact_settle_s
    assert start + CFG.contact_lost_s < t_ret <= start + CFG.contact_lost_s + DT + 1e-9


def test_no_contact_failsafe_when_not_pushing():
    def make(t):
        inp = nominal(t, in_contact=False)
        return dataclasses.replace(inp, plan=dataclasses.replace(inp.plan, pushing=False))

    sup = Supervisor()
    assert fly(sup, 12.0, make)[-1].state is S.INTERACTION
    assert not causes(sup, Cause.CONTACT_LOST)


# ---- attitude and rate -----------------------------------------------------------------------

def test_tilt_beyond_limit_hands_back_to_px4():
    t_bad = 3.0
    sup = Supervisor()
    ds = fly(sup, 12.0, lambda t: nominal(t, R_WB=Rx(CFG.max_tilt_deg + 1.0))
             if t_bad <= t < 3.2 else nominal(t))
    assert first(ds, S.HOLD) == t_bad
    assert ds[-1].state is S.HOLD  # latched, and no timed landing for attitude
    (ev,) = causes(sup, Cause.ATTITUDE)
    assert ev.t == t_bad and ev.values["tilt_deg"] == pytest.approx(CFG.max_tilt_deg + 1.0)
    assert not causes(sup, Cause.LAND_AFTER_HOLD)


def test_tilt_within_limit_is_nominal():
    sup = Supervisor()
    ds = fly(sup, 6.0, lambda t: nominal(t, R_WB=Rz(40.0) @ Rx(CFG.max_tilt_deg - 0.5)))
    assert ds[-1].state is S.INTERACTION and not causes(sup, Cause.ATTITUDE)


def test_rate_beyond_limit_hands_back_to_px4():
    sup = Supervisor()
    w_bad = np.array([0.0, CFG.max_rate_rad_s * 0.8, CFG.max_rate_rad_s * 0.7])  # norm > limit
    ds = fly(sup, 6.0, lambda t: nominal(t, w_WB_B=w_bad) if t >= 4.5 else nominal(t))
    assert first(ds, S.HOLD) == 4.5
    (ev,) = causes(sup, Cause.RATE)
    assert ev.values["rate_rad_s"] == pytest.approx(float(np.linalg.norm(w_bad)))


# ---- the plate --------------------------------------------------------------------------------

def test_plate_stall_stops_and_holds_the_plate():
    stuck = 0.002  # the plate stops here while its command moves on at 1 mm/s from 7 s

    def make(t):
        inp = nominal(t)
        return dataclasses.replace(inp, plate_meas_m=min(inp.plate_meas_m, stuck))

    sup = Supervisor()
    ds = fly(sup, 15.0, make)
    # |cmd - meas| exceeds the tolerance when cmd > stuck + tol, i.e. at 7 + 7 = 14 s
    t_off = 7.0 + (stuck + CFG.plate_tolerance_m) / 0.001
    d = next(d for d in ds if d.plate_hold)
    assert t_off + CFG.plate_stall_s < d.t <= t_off + CFG.plate_stall_s + 2 * DT
    assert d.plate_hold_m == pytest.approx(stuck)
    assert d.state is S.INTERACTION  # the vehicle keeps flying its plan
    (ev,) = causes(sup, Cause.PLATE_NOT_FOLLOWING)
    assert ev.t == d.t and ev.values["plate_meas_m"] == pytest.approx(stuck)
    assert all(x.plate_hold for x in ds if x.t >= d.t)


def test_plate_short_lag_is_no_stall():
    def make(t):  # 10 mm off for 0.4 s, then back
        inp = nominal(t)
        return dataclasses.replace(inp, plate_meas_m=inp.plate_cmd_m + (0.01 if 8 <= t < 8.4
                                                                         else 0.0))

    sup = Supervisor()
    ds = fly(sup, 10.0, make)
    assert not any(d.plate_hold for d in ds) and not causes(sup, Cause.PLATE_NOT_FOLLOWING)


@pytest.mark.parametrize("meas", [CFG.plate_max_m + 2 * CFG.plate_tolerance_m, -0.01, math.nan])
def test_plate_out_of_range_holds_it(meas):
    sup = Supervisor()
    fly(sup, 6.0)
    d = sup.step(nominal(6.0, plate_meas_m=meas, plate_cmd_m=meas))
    assert d.plate_hold and d.state is S.INTERACTION
    ds = fly(sup, 7.0, lambda t: nominal(t, plate_meas_m=meas, plate_cmd_m=meas), t0=6.0 + DT)
    assert all(x.plate_hold for x in ds)
    (ev,) = causes(sup, Cause.PLATE_OUT_OF_RANGE)
    assert ev.t == 6.0
    assert d.plate_hold_m == 0.0 if math.isnan(meas) else d.plate_hold_m == pytest.approx(meas)


@pytest.mark.parametrize("code", list(PlateFault))
def test_plate_fault_codes_hold_the_plate(code):
    sup = Supervisor()
    ds = fly(sup, 10.0, lambda t: nominal(t, plate_fault=code) if t >= 8.0 else nominal(t))
    d = next(d for d in ds if d.plate_hold)
    assert d.t == 8.0 and d.state is S.INTERACTION and not d.ready
    assert d.plate_hold_m == pytest.approx(nominal(8.0).plate_meas_m)
    (ev,) = causes(sup, Cause.PLATE_FAULT)
    assert ev.values["code"] == code.value and code.value in ev.message


def test_two_plate_fault_codes_log_one_event_each():
    def make(t):
        return nominal(t, plate_fault=PlateFault.STALL if t < 8.5 else PlateFault.COMM_LOSS) \
            if t >= 8.0 else nominal(t)

    sup = Supervisor()
    fly(sup, 9.0, make)
    assert [e.values["code"] for e in causes(sup, Cause.PLATE_FAULT)] == ["stall", "comm_loss"]


def test_plate_hold_cleared_by_the_operator_once_fault_gone():
    sup = Supervisor()
    fly(sup, 8.5, lambda t: nominal(t, plate_fault=PlateFault.STALL) if t >= 8.0 else nominal(t))
    d = sup.step(nominal(8.5, plate_fault=PlateFault.STALL, operator=Operator.CLEAR))
    assert d.plate_hold and causes(sup, Cause.OPERATOR_REFUSED)
    d = sup.step(nominal(8.504, operator=Operator.CLEAR))
    assert not d.plate_hold and d.state is S.INTERACTION and d.ready


# ---- operator ---------------------------------------------------------------------------------

def test_kill_latches_and_cuts_motors():
    sup = Supervisor()
    fly(sup, 6.0)
    d = sup.step(nominal(6.0, operator=Operator.KILL))
    assert d.state is S.KILLED and d.motors_off and d.command is Command.KILL and d.entered
    later = [sup.step(nominal(float(t), operator=op)) for t, op in zip(
        times(6.004, 8.0), [Operator.CLEAR, Operator.HOLD, Operator.LAND, Operator.RETREAT, None]
        * 200, strict=False)]
    assert all(x.state is S.KILLED and x.motors_off and not x.ready for x in later)
    assert len(causes(sup, Cause.OPERATOR_KILL)) == 1
    assert sup.events[-1].cause is Cause.OPERATOR_KILL


def test_kill_before_arming_prevents_engaging():
    sup = Supervisor()
    sup.step(nominal(0.0, operator=Operator.KILL))
    assert all(d.state is S.KILLED and d.motors_off for d in fly(sup, 2.0, t0=DT))


@pytest.mark.parametrize("op,state,cause", [
    (Operator.HOLD, S.HOLD, Cause.OPERATOR_HOLD),
    (Operator.LAND, S.LAND, Cause.OPERATOR_LAND),
    (Operator.RETREAT, S.RETREAT, Cause.OPERATOR_RETREAT),
])
def test_operator_requests(op, state, cause):
    sup = Supervisor()
    fly(sup, 7.0)
    d = sup.step(nominal(7.0, operator=op))
    assert d.state is state and d.command is COMMAND_OF[state] and d.entered and d.plate_hold
    assert len(causes(sup, cause)) == 1
    if state is S.RETREAT:
        np.testing.assert_allclose(d.setpoint_W, nominal(7.0).p_WB - CFG.standoff_m * PUSH_DIR)
    assert fly(sup, 20.0, t0=7.004)[-1].state is state  # latched, no timed landing


def test_operator_hold_cancels_the_timed_landing():
    sup = Supervisor()
    fly(sup, 3.0, lambda t: nominal(t, odom_new=False) if t >= 2.0 else nominal(t))
    assert sup.state is S.HOLD
    sup.step(nominal(3.0, odom_new=False, operator=Operator.HOLD))
    ds = fly(sup, 12.0, lambda t: nominal(t, odom_new=False), t0=3.004)
    assert ds[-1].state is S.HOLD and not causes(sup, Cause.LAND_AFTER_HOLD)


def test_operator_retreat_refused_without_odometry():
    sup = Supervisor()
    fly(sup, 3.0, lambda t: nominal(t, odom_new=False) if t >= 2.0 else nominal(t))
    d = sup.step(nominal(3.0, odom_new=False, operator=Operator.RETREAT))
    assert d.state is S.HOLD and causes(sup, Cause.OPERATOR_REFUSED)


def test_failsafe_latched_until_operator_clear():
    sup = Supervisor()
    ds = fly(sup, 6.0, lambda t: nominal(t, w_WB_B=np.array([5.0, 0, 0])) if 3.0 <= t < 3.1
             else nominal(t))
    assert ds[-1].state is S.HOLD  # the rate is back within limits, still HOLD
    # PX4 holds the vehicle: comshift never takes it back, whatever the operator says
    for op in (Operator.CLEAR, Operator.RETREAT):
        d = sup.step(nominal(6.0, operator=op))
        assert d.state is S.HOLD and sup.events[-1].cause is Cause.OPERATOR_REFUSED
        assert "does not take it back" in sup.events[-1].message


def test_retreat_cleared_by_the_operator_once_conditions_are_gone():
    sup = Supervisor()
    fly(sup, 6.0)
    d = sup.step(nominal(6.0, operator=Operator.RETREAT))
    assert d.state is S.RETREAT
    d = sup.step(nominal(6.004, R_WB=Rx(45.0), operator=Operator.CLEAR))
    assert d.state is S.HOLD  # the tilt fires first: HOLD is more severe, and latches
    sup = Supervisor()
    fly(sup, 6.0)
    sup.step(nominal(6.0, operator=Operator.RETREAT))
    d = sup.step(nominal(6.004, plate_fault=PlateFault.STALL, operator=Operator.CLEAR))
    assert d.state is S.RETREAT and sup.events[-1].cause is Cause.OPERATOR_REFUSED
    sup = Supervisor()
    fly(sup, 6.0)
    sup.step(nominal(6.0, operator=Operator.RETREAT))
    d = sup.step(nominal(6.004, operator=Operator.CLEAR))
    assert d.state is S.INTERACTION and d.entered and not d.plate_hold
    assert sup.events[-1].cause is Cause.OPERATOR_CLEAR


def test_operator_requests_refused_when_idle():
    sup = Supervisor()
    d = sup.step(nominal(0.0, operator=Operator.LAND))
    assert d.state is S.IDLE and causes(sup, Cause.OPERATOR_REFUSED)


# ---- PX4 --------------------------------------------------------------------------------------

def test_px4_leaving_offboard_hands_over():
    sup = Supervisor()
    ds = fly(sup, 8.0, lambda t: nominal(t, offboard=0.5 <= t < 6.0))
    assert first(ds, S.PX4) == 6.0 and ds[-1].command is Command.NONE
    assert len(causes(sup, Cause.PX4_OFFBOARD_LOST)) == 1


@pytest.mark.parametrize("when", [3.0, 6.5])  # navigation, then pushing
def test_a_disarm_comshift_did_not_command_latches_and_never_re_engages(when):
    # an RC kill switch or the ground station disarms; PX4 is re-armed and put in offboard by
    # another hand a little later: comshift stays out for good
    sup = Supervisor()
    ds = fly(sup, 10.0, lambda t: nominal(t, armed=not when <= t < when + 0.5))
    i = [d.t for d in ds].index(when)
    assert ds[i].state is S.DISARMED and ds[i].entered and ds[i].command is Command.NONE
    assert all(d.state is S.DISARMED and d.command is Command.NONE for d in ds[i:])
    assert [e.cause for e in sup.events].count(Cause.ENGAGED) == 1
    assert len(causes(sup, Cause.DISARMED)) == 1
    assert "will not re-arm" in causes(sup, Cause.DISARMED)[0].message
    for op in (Operator.CLEAR, Operator.HOLD, Operator.RETREAT):
        assert sup.step(nominal(10.0, operator=op)).state is S.DISARMED
    assert sup.step(nominal(10.004, operator=Operator.KILL)).state is S.KILLED


def test_px4_failsafe_flag_hands_over_and_latches():
    sup = Supervisor()
    ds = fly(sup, 8.0, lambda t: nominal(t, px4_failsafe=6.0 <= t < 6.2))
    assert first(ds, S.PX4) == 6.0 and ds[-1].state is S.PX4
    assert ds[-1].command is Command.NONE
    assert sup.step(nominal(8.0, operator=Operator.CLEAR)).state is S.PX4


def test_intrusion_holds_a_flying_vehicle_and_keeps_an_idle_one_out():
    who = "a second writer on rt/fmu/in/actuator_motors (participant 0110...)"
    sup = Supervisor()
    ds = fly(sup, 5.0, lambda t: nominal(t, intrusion=who if t >= 3.0 else None))
    assert first(ds, S.HOLD) == 3.0
    ev = causes(sup, Cause.INTRUSION)
    assert len(ev) == 1 and who in ev[0].message and ev[0].values["writer"] == who
    sup = Supervisor()
    ds = fly(sup, 3.0, lambda t: nominal(t, intrusion=who if t < 0.1 else None))
    assert all(d.state is S.IDLE and not d.ready for d in ds)


def _tracking(t: float, dz: float = 0.0, dy: float = 0.0, dx: float = 0.0) -> SupervisorInput:
    inp = nominal(t)
    return dataclasses.replace(inp, p_WD=inp.p_WB + np.array([dx, dy, dz]))


def test_altitude_and_position_error_hold_after_they_last():
    for kw, cause in (({"dz": 0.31}, Cause.ALTITUDE_ERROR), ({"dy": 0.51}, Cause.POSITION_ERROR)):
        sup = Supervisor()
        ds = fly(sup, 6.0, lambda t, kw=kw: _tracking(t, **kw) if t >= 3.0 else _tracking(t))
        t_hold = first(ds, S.HOLD)
        assert t_hold == pytest.approx(3.0 + CFG.tracking_error_s, abs=DT + 1e-9)
        assert [e.cause for e in sup.events if e.cause is cause] == [cause]
    # within the limits, or only during the phase's settling, or along the push: nothing
    sup = Supervisor()
    ds = fly(sup, 12.0, lambda t: _tracking(t, dz=0.29, dy=0.49, dx=-0.8 if t > T_PUSH else 0))
    assert ds[-1].state is S.INTERACTION
    sup = Supervisor()
    ds = fly(sup, 6.0, lambda t: _tracking(t, dz=0.6 if 5.0 <= t < T_PUSH + RAMP else 0.0))
    assert ds[-1].state is S.INTERACTION


def test_a_disabled_rule_is_logged_and_off():
    sup = Supervisor(SupervisorConfig(disable=("rate",)))
    ds = fly(sup, 5.0, lambda t: nominal(t, w_WB_B=np.array([5.0, 0, 0])) if t >= 3.0
             else nominal(t))
    assert ds[-1].state is S.INTERACTION
    ev = causes(sup, Cause.RULE_DISABLED)
    assert len(ev) == 1 and ev[0].t == 0.0 and "'rate'" in ev[0].message


def test_disarm_after_landing_ends_in_disarmed():
    sup = Supervisor()
    fly(sup, 3.0)
    sup.step(nominal(3.0, operator=Operator.LAND))
    ds = fly(sup, 5.0, lambda t: nominal(t, armed=t < 4.0, offboard=False), t0=3.004)
    assert ds[-1].state is S.DISARMED and "after landing" in causes(sup, Cause.DISARMED)[0].message


def test_saturation_is_a_warning_once_per_episode():
    sup = Supervisor()
    ds = fly(sup, 12.0, lambda t: nominal(t, saturated=6.0 <= t < 8.0 or 9.0 <= t < 11.0))
    ev = causes(sup, Cause.SATURATED)
    assert len(ev) == 2 and 7.0 < ev[0].t <= 7.0 + DT + 1e-9
    assert ds[-1].state is S.INTERACTION


# ---- the rotors -------------------------------------------------------------------------------

OMEGA = np.full(8, 600.0)  # commanded rotor speeds [rad/s]


def _rotors(t: float, t_lost: float, lost: int = 2, meas=True, cmd=OMEGA) -> SupervisorInput:
    """Rotor ``lost`` (0-based) spins down from ``t_lost`` (a 40 ms lag), the others follow."""
    m = 0.98 * cmd.copy()
    if t >= t_lost:
        m[lost] *= math.exp(-(t - t_lost) / 0.04)
    return nominal(t, rotor_cmd_rad_s=cmd, rotor_meas_rad_s=m if meas else None)


def test_a_lost_rotor_hands_back_to_px4_after_it_persists():
    t_lost = 6.0
    sup = Supervisor()
    ds = fly(sup, 8.0, lambda t: _rotors(t, t_lost))
    # below half its command from t_lost + 0.04 ln 2 (27.7 ms), then rotor_lost_s on
    t_below = t_lost + 0.04 * math.log(1.0 / (0.5 / 0.98))
    t_hold = first(ds, S.HOLD)
    assert t_below + CFG.rotor_lost_s < t_hold <= t_below + CFG.rotor_lost_s + 2 * DT
    (ev,) = causes(sup, Cause.ROTOR_LOST)
    assert ev.values["rotor"] == 3 and ev.values["rotor_cmd_rad_s"] == 600.0
    assert ev.values["rotor_meas_rad_s"] < 0.5 * 600.0
    assert "rotor 3 at" in ev.message and ds[-1].state is S.HOLD


@pytest.mark.parametrize("case", ["no_report", "navigation", "idle_command", "short_dip"])
def test_a_rotor_is_not_called_lost_without_grounds(case):
    sup = Supervisor()
    if case == "no_report":  # no ESC report: nothing to judge
        ds = fly(sup, 8.0, lambda t: _rotors(t, 6.0, meas=False))
    elif case == "navigation":  # PX4 commands the rotors, not the node
        ds = fly(sup, 3.9, lambda t: _rotors(t, 1.0))
    elif case == "idle_command":  # a command below rotor_lost_min_rad_s
        ds = fly(sup, 8.0, lambda t: _rotors(t, 6.0, cmd=np.full(8, 100.0)))
    else:  # below half its command for less than rotor_lost_s
        ds = fly(sup, 8.0, lambda t: _rotors(t, 6.0) if t < 6.0 + CFG.rotor_lost_s * 0.8
                 else nominal(t, rotor_cmd_rad_s=OMEGA, rotor_meas_rad_s=OMEGA))
    assert not causes(sup, Cause.ROTOR_LOST)
    assert ds[-1].state in (S.NAVIGATION, S.INTERACTION)


def test_plan_state_of_a_phase_plan():
    from comshift.sim.phases import plan_phases
    from conftest import push_scenario

    plans = plan_phases(push_scenario(), tip_x_m=0.5)
    ps = [PlanState.of_phase(p, push_dir_W=[1.0, 0.0, 0.0], t0_s=10.0) for p in plans]
    assert [(p.interaction, p.pushing) for p in ps] == [(False, False), (True, False),
                                                         (True, True)]
    assert ps[2].phase_start_s == 15.0 and ps[2].ramp_s == 1.5
    np.testing.assert_array_equal(ps[2].push_dir_W, [1.0, 0.0, 0.0])


# ---- config -----------------------------------------------------------------------------------

@pytest.mark.parametrize("name,value,rule", [
    ("odometry_timeout_s", 0.0, "must be >= 0.02 (PX4 sends odometry at 100 Hz)"),
    ("odometry_timeout_s", 1e9, "must be <= 0.5"),
    ("odometry_timeout_s", math.nan, "finite number"),
    ("hold_then_land_s", -1.0, "must be >= 0"),
    ("contact_lost_s", 1e300, "must be <= 5"),
    ("standoff_m", 0.0, "must be >= 0.1"),
    ("max_tilt_deg", 180.0, "must be <= 60"),
    ("max_rate_rad_s", math.inf, "finite number"),
    ("plate_tolerance_m", "5 mm", "must be a number, not str"),
    ("plate_stall_s", True, "must be a number, not bool"),
    ("plate_max_m", 0.0, "must be above plate_min_m"),
    ("disable", ["odometry_stale"], "Input should be 'attitude'"),
])
def test_config_validation_names_field_and_rule(name, value, rule):
    with pytest.raises(ComshiftInputError) as exc:
        SupervisorConfig.from_mapping({name: value})
    msg = str(exc.value)
    assert msg.startswith("supervisor: ") and name in msg and rule in msg, msg
    assert "\n" not in msg


def test_config_from_mapping():
    c = SupervisorConfig.from_mapping({"odometry_timeout_s": 0.05, "max_tilt_deg": 25})
    assert c.odometry_timeout_s == 0.05 and c.max_tilt_deg == 25 and c.standoff_m == 0.3
    with pytest.raises(ComshiftInputError, match=r"unknown key 'timeout_s'"):
        SupervisorConfig.from_mapping({"timeout_s": 0.1})
    with pytest.raises(ComshiftInputError, match="must be a mapping"):
        SupervisorConfig.from_mapping([1, 2])


def test_config_threshold_used():
    sup = Supervisor(SupervisorConfig(odometry_timeout_s=0.5, hold_then_land_s=1.0))
    ds = fly(sup, 5.0, lambda t: nominal(t, odom_new=False) if t >= 1.0 else nominal(t))
    t_hold = first(ds, S.HOLD)
    assert 1.0 - ODOM_DT - ODOM_LAT - DT + 0.5 < t_hold <= 1.0 + 0.5 + DT
    assert first(ds, S.LAND) == pytest.approx(t_hold + 1.0, abs=DT)


# ---- property: arbitrary sequences never raise, KILLED is absorbing ---------------------------

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
vec3 = st.one_of(st.lists(floats, min_size=3, max_size=3).map(np.array),
                 st.lists(floats, min_size=0, max_size=4).map(np.array),
                 st.just(np.zeros(3)))
rot = st.one_of(st.floats(-180, 180).map(Rx), st.lists(floats, min_size=9, max_size=9)
                .map(lambda x: np.array(x).reshape(3, 3)), st.just(np.eye(3)))
plans = st.builds(PlanState, interaction=st.booleans(), pushing=st.booleans(),
                  phase_start_s=floats, ramp_s=floats,
                  push_dir_W=st.one_of(st.none(), vec3))
steps = st.builds(
    SupervisorInput, t=floats, odom_stamp_s=floats, odom_new=st.booleans(), p_WB=vec3,
    R_WB=rot, w_WB_B=vec3, in_contact=st.booleans(), plan=plans, plate_cmd_m=floats,
    plate_meas_m=floats, plate_fault=st.one_of(st.none(), st.sampled_from(PlateFault)),
    saturated=st.booleans(), operator=st.one_of(st.none(), st.none(), st.none(),
                                                st.sampled_from(Operator)),
    armed=st.booleans(), offboard=st.booleans(), p_WD=st.one_of(st.none(), vec3),
    px4_failsafe=st.booleans(), intrusion=st.one_of(st.none(), st.none(), st.just("x")))


@settings(max_examples=150, deadline=None)
@given(st.lists(steps, min_size=1, max_size=60))
def test_arbitrary_sequences_never_raise_and_killed_absorbs(seq):
    sup = Supervisor()
    killed = disarmed = False
    n_events = 0
    t_prev = -math.inf
    for inp in seq:
        d = sup.step(inp)
        assert isinstance(d.state, SupervisorState) and d.command is COMMAND_OF[d.state]
        assert math.isfinite(d.t) and d.t >= t_prev
        t_prev = d.t
        assert all(e.t == d.t for e in d.events)
        n_events += len(d.events)
        if killed:
            assert d.state is S.KILLED and d.motors_off and not d.events
        if disarmed:  # a disarm comshift did not command: nothing but a kill leaves it
            assert d.state in (S.DISARMED, S.KILLED)
        killed = killed or d.state is S.KILLED
        disarmed = disarmed or d.state is S.DISARMED
        assert d.motors_off == (d.state is S.KILLED)
        assert (d.setpoint_W is not None) == (d.state is S.RETREAT)
        if d.setpoint_W is not None:
            assert d.setpoint_W.shape == (3,)
    assert n_events == len(sup.events)
    # a failsafe cause is never logged twice without an operator clear in between; a timed
    # landing follows an odometry failsafe at most once
    seen: set = set()
    n_odom = n_land = 0
    for e in sup.events:
        if e.cause is Cause.OPERATOR_CLEAR:
            seen.clear()
        key = (e.cause, e.values.get("code"))
        if e.cause in FAILSAFE_CAUSES - {Cause.SATURATED, Cause.LAND_AFTER_HOLD}:
            assert key not in seen
            seen.add(key)
        n_odom += e.cause in (Cause.ODOMETRY_STALE, Cause.ODOMETRY_NON_FINITE)
        n_land += e.cause is Cause.LAND_AFTER_HOLD
        assert n_land <= n_odom
