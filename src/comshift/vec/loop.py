"""The closed loop of :func:`comshift.sim.runner.run` as compiled kernels, one vehicle per row.

A vehicle is one float64 row (:data:`V_SIZE`,) holding every packed row of the loop: loop
configuration and state, controller (:mod:`comshift.vec.control`), plant
(:mod:`comshift.vec.plant`, or the MuJoCo ramps of :mod:`comshift.vec.mj`), true state and
sensors (:mod:`comshift.vec.sensors`). One control period does what the runner's Python loop
does, in its order:

1. set point of the active phase (:meth:`PhasePlan.reference`) and the sensors' estimate;
2. controller step; log row (same columns and values as ``runner._log_row`` and
   ``runner._log_measured``);
3. ``n_sub`` physics steps, the sensors sampling after each;
4. outcome monitor (non-finite, flipped, diverged: terminal; contact lost, saturated: recorded).

:func:`run_reference` advances N vehicles on the reference plant up to a control step,
in parallel over vehicles; the runner calls it with N = 1, :mod:`comshift.vec.batch` with many.
The phases ``plans`` (n_phases, :data:`PL_SIZE`) are shared by the vehicles of one call.
"""

from __future__ import annotations

import math

import numpy as np

from comshift.sim.runner import COL, CONTACT_LOST_S, DIVERGE_M, FLIP_DEG, SATURATED_S, Outcome
from comshift.vec._jit import jit, layout, pjit, prange
from comshift.vec.control import (
    CC_SIZE,
    CI_CONTACT,
    CI_HAS_AD,
    CI_HAS_SPEED,
    CI_HAS_VD,
    CI_MODE,
    CI_P,
    CI_PD,
    CI_PITCH,
    CI_PLATE_SPEED,
    CI_PLATE_TARGET,
    CI_R,
    CI_SIZE,
    CI_V,
    CI_W,
    CI_YAW,
    CO_BLOCKED,
    CO_ER,
    CO_FDB,
    CO_FDW,
    CO_GAMMA,
    CO_OMEGA,
    CO_PITCH,
    CO_PLATE,
    CO_RESID,
    CO_ROLL,
    CO_ROTOR_SAT,
    CO_SIZE,
    CO_TILT,
    CO_TILT_SAT,
    CO_YAW,
    CS_SIZE,
    ctrl_step,
    r_zyx,
)
from comshift.vec.plant import (
    PC_SIZE,
    PS_SIZE,
    TS_CONTACT,
    TS_FC,
    TS_FN,
    TS_OMEGA,
    TS_P,
    TS_PLATE,
    TS_R,
    TS_SIZE,
    TS_T,
    TS_TILT,
    TS_V,
    TS_W,
    WK_SIZE,
    plant_step,
    plant_truth,
)
from comshift.vec.sensors import (
    NOISE_PER_STEP,
    SC_IDEAL,
    SC_SIZE,
    SS_CURSOR,
    SS_SIZE,
    SS_WK,
    r_to_rpy,
    readings,
    sensors_estimate,
    sensors_sample,
)

#: Outcome codes of the kernels, in order; ``OUTCOMES[code]`` is the runner's Outcome.
OUTCOMES = (Outcome.COMPLETE, Outcome.DIVERGED, Outcome.NON_FINITE, Outcome.CONTACT_LOST,
            Outcome.SATURATED, Outcome.FLIPPED, Outcome.PHYSICS_WARNING)
OC_COMPLETE, OC_DIVERGED, OC_NON_FINITE, OC_CONTACT_LOST, OC_SATURATED, OC_FLIPPED, OC_WARNING = \
    range(7)
#: Status of a kernel call: reached the requested step (or the vehicle stopped), needs noise,
#: MuJoCo raised a warning (the true state is that of the step that raised it).
ST_OK, ST_NEED_NOISE, ST_WARNING = 0, 1, 2

_COS_FLIP = math.cos(math.radians(FLIP_DEG))

(LC_RATE, LC_NSUB, LC_NCTRL, LC_RECORD, LC_SIZE) = layout(
    ("control rate [Hz]", 1), ("physics steps per control step", 1), ("control steps", 1),
    ("write log rows (0/1)", 1),
)
(LS_K, LS_KPLAN, LS_HAS_LOST, LS_LOST, LS_HAS_SAT, LS_SAT, LS_OUTCOME, LS_T_EVENT, LS_EVENT_PLAN,
 LS_ROWS, LS_DONE, LS_SIZE) = layout(
    ("next control step", 1), ("phase index", 1), ("contact lost (0/1)", 1),
    ("lost since [s]", 1), ("saturated (0/1)", 1), ("saturated since [s]", 1),
    ("outcome code", 1), ("outcome time [s]", 1), ("outcome phase", 1), ("rows logged", 1),
    ("stopped (0/1)", 1),
)
#: MuJoCo plant rows (see comshift.vec.mj): configuration and ramp state.
(MC_KT, MC_TMAX, MC_TILT_LO, MC_TILT_HI, MC_TILT_STEP, MC_PLATE_HI, MC_PLATE_SPEED, MC_DT,
 MC_Q_TILT, MC_Q_PLATE, MC_SENSOR, MC_NW, MC_SIZE) = layout(
    ("k_t (8,)", 8), ("thrust max (8,) [N]", 8), ("tilt lo [rad]", 1), ("tilt hi [rad]", 1),
    ("tilt step [rad]", 1), ("plate hi [m]", 1), ("plate speed [m/s]", 1), ("dt [s]", 1),
    ("qpos index of tilt", 1), ("qpos index of plate", 1),
    ("sensordata index of the tip-wall force, -1 without a wall", 1), ("wall normal (3,)", 3),
)
MS_TILT, MS_PLATE, MS_SIZE = layout(("tilt command [rad]", 1), ("plate command [m]", 1))

(V_LC, V_LS, V_CC, V_CS, V_CI, V_CO, V_PC, V_PS, V_TR, V_SC, V_SS, V_MC, V_MS, V_WK,
 V_SIZE) = layout(
    ("loop config", LC_SIZE), ("loop state", LS_SIZE), ("controller config", CC_SIZE),
    ("controller state", CS_SIZE), ("controller input", CI_SIZE),
    ("controller output", CO_SIZE), ("plant config", PC_SIZE), ("plant state", PS_SIZE),
    ("true state", TS_SIZE), ("sensor config", SC_SIZE), ("sensor state", SS_SIZE),
    ("MuJoCo config", MC_SIZE), ("MuJoCo state", MS_SIZE), ("scratch", WK_SIZE),
)

(PL_T_START, PL_T_END, PL_MODE, PL_P0, PL_P1, PL_PITCH0, PL_PITCH1, PL_YAW0, PL_YAW1, PL_RAMP,
 PL_PLATE, PL_HAS_SPEED, PL_SPEED, PL_HAS_DP, PL_DP, PL_SIZE) = layout(
    ("t_start [s]", 1), ("t_end [s]", 1), ("mode (0/1)", 1), ("p_start (3,)", 3),
    ("p_end (3,)", 3), ("pitch start", 1), ("pitch end", 1), ("yaw start", 1), ("yaw end", 1),
    ("ramp [s]", 1), ("plate target [m]", 1), ("has plate speed", 1), ("plate speed [m/s]", 1),
    ("has dp", 1), ("dp [m]", 1),
)

# log columns (runner.log_columns), checked against runner.COLUMNS by the tests
L_T, L_PHASE, L_MODE = COL["t_s"], COL["phase_index"], COL["mode_interaction"]
L_P, L_V, L_RPY, L_W = COL["p_WB_W_x_m"], COL["v_WB_W_x_m_s"], COL["rpy_WB_roll_rad"], \
    COL["w_WB_B_x_rad_s"]
L_PD, L_RPYD, L_DP = COL["p_WD_W_x_m"], COL["rpy_WD_roll_rad"], COL["dp_m"]
L_TILT, L_TILT_CMD, L_PLATE, L_PLATE_CMD, L_PLATE_TGT = (
    COL["tilt_rad"], COL["tilt_cmd_rad"], COL["plate_l_m"], COL["plate_cmd_m"],
    COL["plate_target_m"])
L_OMEGA, L_OMEGA_CMD, L_FC, L_FN, L_CONTACT = (
    COL["omega_1_rad_s"], COL["omega_cmd_1_rad_s"], COL["f_C_W_x_N"], COL["f_n_N"],
    COL["in_contact"])
L_FDW, L_FDB, L_GAMMA, L_ER, L_RESID = (
    COL["F_des_W_x_N"], COL["F_des_B_x_N"], COL["Gamma_des_B_x_Nm"], COL["e_R_x_rad"],
    COL["wrench_residual_Fx_N"])
L_ROTOR_SAT, L_TILT_SAT, L_BLOCKED, L_ATT = (
    COL["rotor_saturated"], COL["tilt_saturated"], COL["plate_blocked"], COL["att_err_rad"])
L_EST_P, L_EST_V, L_EST_RPY, L_EST_W = (
    COL["est_p_WB_W_x_m"], COL["est_v_WB_W_x_m_s"], COL["est_rpy_WB_roll_rad"],
    COL["est_w_WB_B_x_rad_s"])
L_MEAS, L_EST_CONTACT = COL["meas_omega_1_rad_s"], COL["est_in_contact"]
N_COLUMNS = len(COL)


def pack_plans(plans: list) -> np.ndarray:
    """The phase table (n_phases, :data:`PL_SIZE`) of ``runner.plan_phases`` output."""
    out = np.zeros((len(plans), PL_SIZE))
    for i, p in enumerate(plans):
        r = out[i]
        r[PL_T_START], r[PL_T_END] = p.t_start, p.t_end
        r[PL_MODE] = 1.0 if p.mode.value == "interaction" else 0.0
        r[PL_P0:PL_P0 + 3], r[PL_P1:PL_P1 + 3] = p.p_start, p.p_end
        r[PL_PITCH0], r[PL_PITCH1], r[PL_YAW0], r[PL_YAW1] = (
            p.pitch_start, p.pitch_end, p.yaw_start, p.yaw_end)
        r[PL_RAMP], r[PL_PLATE] = p.spec.ramp_s, p.plate_target
        if p.plate_speed is not None:
            r[PL_HAS_SPEED], r[PL_SPEED] = 1.0, p.plate_speed
        if p.dp is not None:
            r[PL_HAS_DP], r[PL_DP] = 1.0, p.dp
    return out


# ------------------------------------------------------------------------------------------
# One control period, in pieces shared by the engines
# ------------------------------------------------------------------------------------------
@jit
def period_control(veh: np.ndarray, plans: np.ndarray, log: np.ndarray) -> None:
    """Steps 1-2 of a control period: set point, estimate, controller, log row.

    Args:
        veh: (V_SIZE,) vehicle row; its controller output row holds the command afterwards.
        plans: (n_phases, PL_SIZE) phase table.
        log: (n_rows, N_COLUMNS) log of this vehicle (written when ``LC_RECORD`` is set).
    """
    lc, ls = veh[V_LC:V_LC + LC_SIZE], veh[V_LS:V_LS + LS_SIZE]
    ci, co = veh[V_CI:V_CI + CI_SIZE], veh[V_CO:V_CO + CO_SIZE]
    tr = veh[V_TR:V_TR + TS_SIZE]
    sc, ss = veh[V_SC:V_SC + SC_SIZE], veh[V_SS:V_SS + SS_SIZE]
    k = int(ls[LS_K])
    t = k / lc[LC_RATE]
    kp = int(ls[LS_KPLAN])
    while kp < plans.shape[0] - 1 and t >= plans[kp, PL_T_END] - 1e-12:
        kp += 1
    ls[LS_KPLAN] = kp
    pl = plans[kp]
    ramp = pl[PL_RAMP]
    if ramp <= 0.0:
        s = 1.0
    else:
        s = (t - pl[PL_T_START]) / ramp
        s = 0.0 if 0.0 > s else s
        s = 1.0 if 1.0 < s else s
    for i in range(3):
        ci[CI_PD + i] = pl[PL_P0 + i] + s * (pl[PL_P1 + i] - pl[PL_P0 + i])
    ci[CI_YAW] = pl[PL_YAW0] + s * (pl[PL_YAW1] - pl[PL_YAW0])
    ci[CI_PITCH] = pl[PL_PITCH0] + s * (pl[PL_PITCH1] - pl[PL_PITCH0])
    ci[CI_HAS_VD] = 0.0
    ci[CI_HAS_AD] = 0.0
    ci[CI_PLATE_TARGET] = pl[PL_PLATE]
    ci[CI_HAS_SPEED] = pl[PL_HAS_SPEED]
    ci[CI_PLATE_SPEED] = pl[PL_SPEED]
    ci[CI_MODE] = pl[PL_MODE]
    sensors_estimate(sc, ss, tr, ci)
    ctrl_step(veh[V_CC:V_CC + CC_SIZE], veh[V_CS:V_CS + CS_SIZE], ci, co)
    if lc[LC_RECORD] != 0.0:
        _log_row(log[k], t, kp, pl, ci, co, tr, sc, ss)
    ls[LS_ROWS] = k + 1


@jit
def _log_row(row: np.ndarray, t: float, kp: int, pl: np.ndarray, ci: np.ndarray,
             co: np.ndarray, tr: np.ndarray, sc: np.ndarray, ss: np.ndarray) -> None:
    """runner._log_row and runner._log_measured for one control step."""
    row[L_T], row[L_PHASE], row[L_MODE] = t, kp, pl[PL_MODE]
    R = tr[TS_R:TS_R + 9]
    for i in range(3):
        row[L_P + i] = tr[TS_P + i]
        row[L_V + i] = tr[TS_V + i]
        row[L_W + i] = tr[TS_W + i]
        row[L_PD + i] = ci[CI_PD + i]
    r_to_rpy(R, row, L_RPY)
    row[L_RPYD], row[L_RPYD + 1], row[L_RPYD + 2] = co[CO_ROLL], co[CO_PITCH], co[CO_YAW]
    row[L_DP] = pl[PL_DP] if pl[PL_HAS_DP] != 0.0 else np.nan
    row[L_TILT], row[L_TILT_CMD] = tr[TS_TILT], co[CO_TILT]
    row[L_PLATE], row[L_PLATE_CMD], row[L_PLATE_TGT] = tr[TS_PLATE], co[CO_PLATE], pl[PL_PLATE]
    for i in range(8):
        row[L_OMEGA + i] = tr[TS_OMEGA + i]
        row[L_OMEGA_CMD + i] = co[CO_OMEGA + i]
    for i in range(3):
        row[L_FC + i] = tr[TS_FC + i]
        row[L_FDW + i] = co[CO_FDW + i]
        row[L_FDB + i] = co[CO_FDB + i]
        row[L_GAMMA + i] = co[CO_GAMMA + i]
        row[L_ER + i] = co[CO_ER + i]
    row[L_FN], row[L_CONTACT] = tr[TS_FN], tr[TS_CONTACT]
    for i in range(6):
        row[L_RESID + i] = co[CO_RESID + i]
    row[L_ROTOR_SAT], row[L_TILT_SAT], row[L_BLOCKED] = (
        co[CO_ROTOR_SAT], co[CO_TILT_SAT], co[CO_BLOCKED])
    R_D = ss[SS_WK:SS_WK + 9]  # scratch
    r_zyx(co[CO_ROLL], co[CO_PITCH], co[CO_YAW], R_D)
    tr_ = 0.0
    for j in range(3):
        tr_ += R_D[0 + j] * R[0 + j] + R_D[3 + j] * R[3 + j] + R_D[6 + j] * R[6 + j]
    c = 0.5 * (tr_ - 1.0)
    c = -1.0 if -1.0 > c else c
    c = 1.0 if 1.0 < c else c
    row[L_ATT] = math.acos(c)
    # what the vehicle measured
    for i in range(3):
        row[L_EST_P + i] = ci[CI_P + i]
        row[L_EST_V + i] = ci[CI_V + i]
        row[L_EST_W + i] = ci[CI_W + i]
    r_to_rpy(ci[CI_R:CI_R + 9], row, L_EST_RPY)
    readings(sc, ss, tr, row, L_MEAS)
    row[L_EST_CONTACT] = ci[CI_CONTACT]


@jit
def period_monitor(veh: np.ndarray, plans: np.ndarray) -> bool:
    """Step 4 of a control period, after the physics steps: the runner's outcome monitor.

    Returns:
        True when the run stops here (non-finite state, flipped, diverged).
    """
    lc, ls = veh[V_LC:V_LC + LC_SIZE], veh[V_LS:V_LS + LS_SIZE]
    tr, ci, co = veh[V_TR:V_TR + TS_SIZE], veh[V_CI:V_CI + CI_SIZE], veh[V_CO:V_CO + CO_SIZE]
    k = int(ls[LS_K])
    t = k / lc[LC_RATE]
    ls[LS_K] = k + 1
    finite = True
    for i in range(3):
        finite = finite and math.isfinite(tr[TS_P + i]) and math.isfinite(tr[TS_V + i]) \
            and math.isfinite(tr[TS_W + i])
    for i in range(9):
        finite = finite and math.isfinite(tr[TS_R + i])
    event = -1
    if not finite:
        event = OC_NON_FINITE
    elif tr[TS_R + 8] < _COS_FLIP:
        event = OC_FLIPPED
    else:
        e0 = tr[TS_P] - ci[CI_PD]
        e1 = tr[TS_P + 1] - ci[CI_PD + 1]
        e2 = tr[TS_P + 2] - ci[CI_PD + 2]
        if math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) > DIVERGE_M:
            event = OC_DIVERGED
    if event >= 0:
        ls[LS_OUTCOME], ls[LS_T_EVENT], ls[LS_DONE] = event, tr[TS_T], 1.0
        return True
    kp = int(ls[LS_KPLAN])
    pl = plans[kp]
    ramp = pl[PL_RAMP]
    pushing = (pl[PL_MODE] != 0.0 and pl[PL_HAS_DP] != 0.0 and pl[PL_DP] > 0.0
               and t - pl[PL_T_START] > (1.0 if 1.0 > ramp else ramp))
    if pushing and tr[TS_CONTACT] == 0.0:
        if ls[LS_HAS_LOST] == 0.0:
            ls[LS_HAS_LOST], ls[LS_LOST] = 1.0, t
        if t - ls[LS_LOST] > CONTACT_LOST_S and ls[LS_OUTCOME] == OC_COMPLETE:
            ls[LS_OUTCOME], ls[LS_T_EVENT], ls[LS_EVENT_PLAN] = OC_CONTACT_LOST, t, kp
    else:
        ls[LS_HAS_LOST] = 0.0
    if co[CO_ROTOR_SAT] != 0.0:
        if ls[LS_HAS_SAT] == 0.0:
            ls[LS_HAS_SAT], ls[LS_SAT] = 1.0, t
        if t - ls[LS_SAT] > SATURATED_S and ls[LS_OUTCOME] == OC_COMPLETE:
            ls[LS_OUTCOME], ls[LS_T_EVENT], ls[LS_EVENT_PLAN] = OC_SATURATED, t, kp
    else:
        ls[LS_HAS_SAT] = 0.0
    if k + 1 >= int(lc[LC_NCTRL]):
        ls[LS_DONE] = 1.0
    return False


# ------------------------------------------------------------------------------------------
# Reference plant
# ------------------------------------------------------------------------------------------
@jit
def reference_vehicle(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray,
                      k_end: int) -> int:
    """Advance one vehicle on the reference plant to control step ``k_end`` (or its stop).

    Args:
        veh: (V_SIZE,) vehicle row.
        plans: (n_phases, PL_SIZE) phase table.
        noise: (M,) standard normals of this vehicle, consumed from its cursor.
        log: (n_ctrl, N_COLUMNS) this vehicle's log (or a dummy when not recording).
        k_end: first control step not to run.

    Returns:
        ST_OK, or ST_NEED_NOISE when the noise buffer cannot cover one more period.
    """
    lc, ls = veh[V_LC:V_LC + LC_SIZE], veh[V_LS:V_LS + LS_SIZE]
    pc, ps, tr = veh[V_PC:V_PC + PC_SIZE], veh[V_PS:V_PS + PS_SIZE], veh[V_TR:V_TR + TS_SIZE]
    sc, ss, co = veh[V_SC:V_SC + SC_SIZE], veh[V_SS:V_SS + SS_SIZE], veh[V_CO:V_CO + CO_SIZE]
    ci, wk = veh[V_CI:V_CI + CI_SIZE], veh[V_WK:V_WK + WK_SIZE]
    n_sub = int(lc[LC_NSUB])
    need = 0 if sc[SC_IDEAL] != 0.0 else n_sub * NOISE_PER_STEP
    while ls[LS_DONE] == 0.0 and ls[LS_K] < k_end:
        if ss[SS_CURSOR] + need > noise.shape[0]:
            return ST_NEED_NOISE
        period_control(veh, plans, log)
        has_speed = ci[CI_HAS_SPEED] != 0.0
        omega = co[CO_OMEGA:CO_OMEGA + 8]
        for j in range(n_sub):
            plant_step(pc, ps, omega, co[CO_TILT], co[CO_PLATE], has_speed, ci[CI_PLATE_SPEED],
                       wk)
            plant_truth(pc, ps, tr, j == n_sub - 1, wk)
            sensors_sample(sc, ss, tr, noise)
        period_monitor(veh, plans)
    return ST_OK


@jit
def run_reference_one(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray,
                      k_end: int) -> int:
    """:func:`reference_vehicle` for one vehicle (the runner's fast path)."""
    return reference_vehicle(veh, plans, noise, log, k_end)


@pjit
def run_reference(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, logs: np.ndarray,
                  k_end: int, status: np.ndarray) -> None:
    """:func:`reference_vehicle` for N vehicles in parallel.

    Args:
        vehs: (N, V_SIZE) vehicle rows.
        plans: (n_phases, PL_SIZE) phase table, shared.
        noise: (N, M) standard normals, one row per vehicle.
        logs: (N, n_ctrl, N_COLUMNS) logs, or (N, 1, N_COLUMNS) when not recording.
        k_end: first control step not to run.
        status: (N,) int64, written: ST_OK or ST_NEED_NOISE per vehicle.
    """
    for i in prange(vehs.shape[0]):
        status[i] = reference_vehicle(vehs[i], plans, noise[i], logs[i], k_end)
