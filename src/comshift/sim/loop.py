"""The closed loop, written once: set point, sensors, controller, log, plant, outcome monitor.

A vehicle is one float64 row (:data:`VEHICLE`) holding every packed row of the loop: the loop's
own configuration and state, the controller's (:mod:`comshift.control.law`), the estimate,
reference and output, the reference plant's or MuJoCo's rows, the true state and, last, the
sensors' configuration and state (whose length follows from the sensor latencies, so the
vehicle row is :data:`VEHICLE` ``.size`` plus the sensor rows). One control period does, in
order:

1. the set point of the active phase (:func:`comshift.sim.phases.reference_at`) and the
   sensors' estimate;
2. the controller step; where it asks for the bounded allocator the kernel returns
   :data:`ST_NEED_ALLOCATION` and resumes at step 3 when called again;
3. the log row (:data:`comshift.sim.log.LOG`);
4. ``n_sub`` physics steps, the sensors sampling after each;
5. the outcome monitor (non-finite, flipped, diverged: terminal; contact lost, saturated:
   recorded).

:func:`reference_vehicle` runs the reference plant; :mod:`comshift.sim.mujoco_loop` runs MuJoCo
with the same steps 1-3 and 5. :func:`run_reference` advances N vehicles in parallel (the
fleets of :mod:`comshift.sim.fleet`); ``comshift simulate`` runs one.
"""

from __future__ import annotations

import math

import numpy as np

from comshift.control.law import CONFIG, STATE, ctrl_step
from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE
from comshift.jit import ijit, jit, pjit, prange
from comshift.monitor import CONTACT_LOST_S, CONTACT_SETTLE_S, DIVERGE_M, FLIP_DEG, SATURATED_S
from comshift.rows import Field, concat, row
from comshift.sim import sensors as sn
from comshift.sim.action import ACTION, action_output, action_reference
from comshift.sim.log import LOG, write_log_row
from comshift.sim.mujoco_plant import MJ_CONFIG, MJ_STATE
from comshift.sim.outcomes import (
    OC_COMPLETE,
    OC_CONTACT_LOST,
    OC_DIVERGED,
    OC_FLIPPED,
    OC_NON_FINITE,
    OC_SATURATED,
)
from comshift.sim.phases import PLAN, phase_index, reference_at
from comshift.sim.reference import PLANT_CONFIG, PLANT_STATE, PLANT_WORK, plant_step, plant_truth
from comshift.sim.state import TRUTH

_E = ESTIMATE.ix

#: Status of a kernel call: reached the requested step (or the vehicle stopped); the noise
#: buffer cannot cover one more period; the controller asks for the bounded allocator (the
#: caller writes the allocation into the output row and calls again); MuJoCo raised a warning.
ST_OK, ST_NEED_NOISE, ST_NEED_ALLOCATION, ST_WARNING = 0, 1, 2, 3

_COS_FLIP = math.cos(math.radians(FLIP_DEG))

LOOP_CONFIG = row(
    "loop configuration",
    Field("rate", 1, "Hz", "", "control rate"),
    Field("n_sub", 1, "-", "", "physics steps per control step"),
    Field("n_ctrl", 1, "-", "", "control steps of the run"),
    Field("record", 1, "0/1", "", "write log rows"),
)
LOOP_STATE = row(
    "loop state",
    Field("k", 1, "-", "", "next control step"),
    Field("phase", 1, "-", "", "active phase"),
    Field("pending", 1, "0/1", "", "the controller ran; log, physics and monitor are due"),
    Field("has_lost", 1, "0/1", "", "out of contact while pushing"),
    Field("lost_since", 1, "s", "", "since when"),
    Field("has_sat", 1, "0/1", "", "rotors saturated"),
    Field("sat_since", 1, "s", "", "since when"),
    Field("outcome", 1, "-", "", "outcome code (comshift.sim.outcomes.OUTCOMES)"),
    Field("t_event", 1, "s", "", "time of the outcome event"),
    Field("event_phase", 1, "-", "", "phase of the outcome event"),
    Field("rows", 1, "-", "", "log rows written"),
    Field("done", 1, "0/1", "", "the vehicle stopped"),
    Field("tilt_stall", 1, "0/1", "", "injected fault: the tilt servo holds (comshift.sim.faults)"),
    Field("plate_stall", 1, "0/1", "", "injected fault: the screw holds (comshift.sim.faults)"),
)
SCRATCH = row("loop scratch", Field("R_D", 9, "-", "W<-D", "desired attitude of the log row"))

#: The fixed part of a vehicle row; the sensor configuration and state follow it.
VEHICLE = concat(
    "vehicle",
    ("lc", LOOP_CONFIG), ("ls", LOOP_STATE), ("cc", CONFIG), ("cs", STATE), ("est", ESTIMATE),
    ("ref", REFERENCE), ("co", OUTPUT), ("pc", PLANT_CONFIG), ("ps", PLANT_STATE),
    ("pw", PLANT_WORK), ("tr", TRUTH), ("mc", MJ_CONFIG), ("ms", MJ_STATE), ("wk", SCRATCH),
    ("act", ACTION),
)
#: Sizes of the vehicle row's blocks (``veh[V.cc:V.cc + VN.cc]`` is the controller's config).
VN = VEHICLE.n
V, LC, LS, O, RF, T, L = (VEHICLE.ix, LOOP_CONFIG.ix, LOOP_STATE.ix, OUTPUT.ix, REFERENCE.ix,
                          TRUTH.ix, LOG.ix)
P = PLAN.ix
_PS = PLANT_STATE.ix
#: Offset of the sensor configuration in a vehicle row; the sensor state follows it.
V_SC = VEHICLE.size
V_SS = VEHICLE.size + sn.SENSOR_CONFIG.size


def vehicle_size(sensor_state_size: int) -> int:
    """Length of a vehicle row whose sensor state has ``sensor_state_size`` slots."""
    return V_SS + sensor_state_size


def sensor_rows(veh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Views of the sensor configuration and state in a vehicle row."""
    return veh[V_SC:V_SS], veh[V_SS:]


# ------------------------------------------------------------------------------------------
# One control period, in pieces shared by the engines
# ------------------------------------------------------------------------------------------
@jit
def period_control(veh: np.ndarray, plans: np.ndarray) -> bool:
    """Steps 1-2 of a control period: set point, estimate, controller.

    An external action (the vehicle's ``act`` block, :mod:`comshift.sim.action`; none by
    default) changes the set point before the controller and its command after it.

    Args:
        veh: vehicle row; its output row holds the command afterwards.
        plans: (n_phases, PLAN.size) phase table.

    Returns:
        Whether the controller asks for the bounded allocator.
    """
    lc, ls = veh[V.lc:V.lc + VN.lc], veh[V.ls:V.ls + VN.ls]
    est, ref = veh[V.est:V.est + VN.est], veh[V.ref:V.ref + VN.ref]
    tr = veh[V.tr:V.tr + VN.tr]
    k = int(ls[LS.k])
    t = k / lc[LC.rate]
    kp = phase_index(plans, int(ls[LS.phase]), t)
    ls[LS.phase] = kp
    reference_at(plans[kp], t, ref)
    act = veh[V.act:V.act + VN.act]
    action_reference(act, plans[kp], ref)
    sn.sensors_estimate(veh[V_SC:V_SS], veh[V_SS:], tr, est)
    ls[LS.pending] = 1.0
    cc, co = veh[V.cc:V.cc + VN.cc], veh[V.co:V.co + VN.co]
    return action_output(act, cc, co, ctrl_step(cc, veh[V.cs:V.cs + VN.cs], est, ref, co))


@jit
def period_log(veh: np.ndarray, plans: np.ndarray, log: np.ndarray) -> None:
    """Step 3: the log row of the control step (when the loop records)."""
    lc, ls = veh[V.lc:V.lc + VN.lc], veh[V.ls:V.ls + VN.ls]
    k = int(ls[LS.k])
    ls[LS.pending] = 0.0
    ls[LS.rows] = k + 1
    if lc[LC.record] == 0.0:
        return
    est, ref = veh[V.est:V.est + VN.est], veh[V.ref:V.ref + VN.ref]
    co, tr = veh[V.co:V.co + VN.co], veh[V.tr:V.tr + VN.tr]
    r = log[k]
    kp = int(ls[LS.phase])
    write_log_row(r, k / lc[LC.rate], kp, plans[kp], est, ref, co, tr, veh[V.wk:V.wk + 9])
    sn.readings(veh[V_SC:V_SS], veh[V_SS:], tr, r, L.meas_omega)


@ijit
def _persisting(ls: np.ndarray, active: bool, i_has: int, i_since: int, limit_s: float,
                outcome: int, t: float, kp: int) -> None:
    """A condition that must last: record ``outcome`` once it has held for over ``limit_s``.

    :class:`comshift.monitor.Persisting` over the packed row: ``ls[i_has]`` says whether the
    condition held at the last period and ``ls[i_since]`` since when [s]; the first such outcome
    of a run that is still ``complete`` is kept with its time and phase ``kp`` (the run goes on:
    ``contact_lost``, ``saturated``).
    """
    if active:
        if ls[i_has] == 0.0:
            ls[i_has], ls[i_since] = 1.0, t
        if t - ls[i_since] > limit_s and ls[LS.outcome] == OC_COMPLETE:
            ls[LS.outcome], ls[LS.t_event], ls[LS.event_phase] = outcome, t, kp
    else:
        ls[i_has] = 0.0


@jit
def period_monitor(veh: np.ndarray, plans: np.ndarray) -> bool:
    """Step 5, after the physics steps: the outcome monitor; advances to the next period.

    Returns:
        True when the run stops here (non-finite state, flipped, diverged).
    """
    lc, ls = veh[V.lc:V.lc + VN.lc], veh[V.ls:V.ls + VN.ls]
    tr, ref, co = (veh[V.tr:V.tr + VN.tr], veh[V.ref:V.ref + VN.ref],
                   veh[V.co:V.co + VN.co])
    k = int(ls[LS.k])
    t = k / lc[LC.rate]
    ls[LS.k] = k + 1
    finite = True
    for i in range(3):
        finite = finite and math.isfinite(tr[T.p_WB + i]) and math.isfinite(tr[T.v_WB_W + i]) \
            and math.isfinite(tr[T.w_WB_B + i])
    for i in range(9):
        finite = finite and math.isfinite(tr[T.R_WB + i])
    event = -1
    if not finite:
        event = OC_NON_FINITE
    elif tr[T.R_WB + 8] < _COS_FLIP:
        event = OC_FLIPPED
    else:
        e0 = tr[T.p_WB] - ref[RF.p_WD]
        e1 = tr[T.p_WB + 1] - ref[RF.p_WD + 1]
        e2 = tr[T.p_WB + 2] - ref[RF.p_WD + 2]
        if math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) > DIVERGE_M:
            event = OC_DIVERGED
    if event >= 0:
        ls[LS.outcome], ls[LS.t_event], ls[LS.done] = event, tr[T.t], 1.0
        return True
    kp = int(ls[LS.phase])
    pl = plans[kp]
    ramp = pl[P.ramp]
    pushing = (pl[P.mode] != 0.0 and pl[P.has_dp] != 0.0 and pl[P.dp] > 0.0
               and t - pl[P.t_start] > (CONTACT_SETTLE_S if CONTACT_SETTLE_S > ramp else ramp))
    _persisting(ls, pushing and tr[T.in_contact] == 0.0, LS.has_lost, LS.lost_since,
                CONTACT_LOST_S, OC_CONTACT_LOST, t, kp)
    _persisting(ls, co[O.rotor_saturated] != 0.0, LS.has_sat, LS.sat_since, SATURATED_S,
                OC_SATURATED, t, kp)
    if k + 1 >= int(lc[LC.n_ctrl]):
        ls[LS.done] = 1.0
    return False


@jit
def period_start(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray) -> int:
    """Steps 1-3 of a control period, for any engine: set point, estimate, controller, log row.

    A period whose controller step already ran (pending, after a bounded-allocator hand-over)
    only logs.

    Returns:
        :data:`ST_OK` (go on with the physics steps), :data:`ST_NEED_NOISE` or
        :data:`ST_NEED_ALLOCATION` (return to the caller, then call again).
    """
    if veh[V.ls + LS.pending] == 0.0:
        if noise_short(veh, noise):
            return ST_NEED_NOISE
        if period_control(veh, plans):
            return ST_NEED_ALLOCATION
    period_log(veh, plans, log)
    return ST_OK


@jit
def noise_short(veh: np.ndarray, noise: np.ndarray) -> bool:
    """Whether ``noise`` cannot cover the sensor samples of one more control period."""
    sc = veh[V_SC:V_SS]
    need = int(veh[V.lc + LC.n_sub]) * sn.noise_per_step(sc)
    return sn.noise_cursor(veh[V_SS:]) + need > noise.shape[0]


# ------------------------------------------------------------------------------------------
# Reference plant
# ------------------------------------------------------------------------------------------
@jit
def reference_vehicle(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray,
                      k_end: int) -> int:
    """Advance one vehicle on the reference plant to control step ``k_end`` (or its stop).

    Args:
        veh: vehicle row.
        plans: (n_phases, PLAN.size) phase table.
        noise: (M,) standard normals of this vehicle, consumed from its sensor cursor.
        log: (n_ctrl, LOG.size) this vehicle's log (or (1, LOG.size) when not recording).
        k_end: first control step not to run.

    Returns:
        :data:`ST_OK`, :data:`ST_NEED_NOISE` or :data:`ST_NEED_ALLOCATION`.
    """
    ls = veh[V.ls:V.ls + VN.ls]
    pc, ps = veh[V.pc:V.pc + VN.pc], veh[V.ps:V.ps + VN.ps]
    pw, tr = veh[V.pw:V.pw + VN.pw], veh[V.tr:V.tr + VN.tr]
    ref, co = veh[V.ref:V.ref + VN.ref], veh[V.co:V.co + VN.co]
    sc, ss = veh[V_SC:V_SS], veh[V_SS:]
    n_sub = int(veh[V.lc + LC.n_sub])
    while ls[LS.done] == 0.0 and ls[LS.k] < k_end:
        status = period_start(veh, plans, noise, log)
        if status != ST_OK:
            return status
        has_speed = ref[RF.has_plate_speed] != 0.0
        omega = co[O.omega:O.omega + 8]
        for j in range(n_sub):
            # a stalled actuator is commanded to where it is (comshift.sim.faults)
            tilt_cmd = ps[_PS.tilt] if ls[LS.tilt_stall] != 0.0 else co[O.tilt_cmd]
            plate_cmd = ps[_PS.plate_l] if ls[LS.plate_stall] != 0.0 else co[O.plate_cmd]
            plant_step(pc, ps, omega, tilt_cmd, plate_cmd, has_speed, ref[RF.plate_speed], pw)
            plant_truth(pc, ps, tr, j == n_sub - 1, pw)
            sn.sensors_sample(sc, ss, tr, noise)
        period_monitor(veh, plans)
    return ST_OK


@pjit
def run_reference(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, logs: np.ndarray,
                  k_end: int, status: np.ndarray) -> None:
    """:func:`reference_vehicle` for N vehicles in parallel.

    Args:
        vehs: (N, vehicle size) vehicle rows.
        plans: (n_phases, PLAN.size) phase table, shared.
        noise: (N, M) standard normals, one row per vehicle.
        logs: (N, n_ctrl, LOG.size) logs, or (N, 1, LOG.size) when not recording.
        k_end: first control step not to run.
        status: (N,) int64, written: the status of each vehicle.
    """
    for i in prange(vehs.shape[0]):
        status[i] = reference_vehicle(vehs[i], plans, noise[i], logs[i], k_end)
