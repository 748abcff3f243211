"""The reference plant (:class:`comshift.sim.reference.ReferencePlant`) as a compiled kernel.

One physics step: the motors, the tilt servo and the plate drive advance with their exact
discretisations (:mod:`comshift.sim.actuators`), then the rigid body of eq. `dyn_model` (errata
1-3) takes one RK4 step with the wall contact evaluated in every stage. Every expression is the
plain implementation's (:func:`comshift.model.body_accelerations`, :class:`WallContact`,
:func:`comshift.model.rotations.quat_to_R`) in the same order; tests hold the two equal.

Packed rows (float64):

* ``pc`` (:data:`PC_SIZE`,) configuration, from :func:`pack_config`;
* ``ps`` (:data:`PS_SIZE`,) state: x = [p_WB (3), q_WB (4, scalar first), v_WB_B (3),
  w_WB_B (3)], rotor speeds (8), tilt, plate position and time;
* ``tr`` (:data:`TS_SIZE`,) the true state as :class:`comshift.sim.reference.TrueState` holds it
  (also written by the MuJoCo loop), read by the sensors, the log and the outcome monitor.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from comshift.vec._jit import ijit, jit, layout

if TYPE_CHECKING:
    from comshift.sim.reference import ReferencePlant

(PC_M, PC_G, PC_XT, PC_H0, PC_HS, PC_HC, PC_OMAX, PC_MOTOR_DECAY, PC_TILT_LO, PC_TILT_HI,
 PC_TILT_GAIN, PC_TILT_STEP, PC_PLATE_HI, PC_PLATE_STEP, PC_IXX, PC_IYY0, PC_IZZ0, PC_SY, PC_SZ,
 PC_COM_RATIO, PC_DT, PC_HAS_CONTACT, PC_N, PC_P0, PC_K, PC_C, PC_MU, PC_EPS2, PC_SIZE) = layout(
    ("m [kg]", 1), ("g [m/s^2]", 1), ("tip x [m]", 1), ("H_0 (6, 8)", 48), ("H_s (6, 8)", 48),
    ("H_c (6, 8)", 48), ("omega max [rad/s]", 1), ("motor decay [-]", 1), ("tilt lo [rad]", 1),
    ("tilt hi [rad]", 1), ("tilt gain [-]", 1), ("tilt max step [rad]", 1),
    ("plate hi [m]", 1), ("plate max step [m]", 1), ("I_xx [kg m^2]", 1), ("I_yy0", 1),
    ("I_zz0", 1), ("I_yy slope [kg]", 1), ("I_zz slope [kg]", 1), ("m_S/m [-]", 1),
    ("dt [s]", 1), ("has contact (0/1)", 1), ("wall normal n_W (3,)", 3), ("wall point (3,)", 3),
    ("stiffness [N/m]", 1), ("damping [N s/m]", 1), ("friction [-]", 1), ("v_eps^2", 1),
)

PS_X, PS_OMEGA, PS_TILT, PS_PLATE, PS_T, PS_SIZE = layout(
    ("x (13,)", 13), ("omega (8,) [rad/s]", 8), ("tilt [rad]", 1), ("plate [m]", 1),
    ("t [s]", 1),
)

(TS_T, TS_P, TS_R, TS_V, TS_W, TS_OMEGA, TS_TILT, TS_PLATE, TS_FC, TS_FN, TS_CONTACT,
 TS_SIZE) = layout(
    ("t [s]", 1), ("p_WB (3,)", 3), ("R_WB (3, 3) row-major", 9), ("v_WB_W (3,)", 3),
    ("w_WB_B (3,)", 3), ("omega (8,)", 8), ("tilt [rad]", 1), ("plate l [m]", 1),
    ("f_C_W (3,) [N]", 3), ("f_n [N]", 1), ("in contact (0/1)", 1),
)


def pack_config(plant: ReferencePlant) -> np.ndarray:
    """The configuration row ``pc`` (:data:`PC_SIZE`,) of a reference plant.

    Args:
        plant: a constructed :class:`~comshift.sim.reference.ReferencePlant`.

    Returns:
        (PC_SIZE,) float64 row.
    """
    from comshift.model.inertia import inertia_slopes

    p = plant.params
    pc = np.zeros(PC_SIZE)
    pc[PC_M], pc[PC_G], pc[PC_XT] = plant.m, plant.g, plant.x_T
    pc[PC_H0:PC_H0 + 48] = plant.H.H_0.ravel()
    pc[PC_HS:PC_HS + 48] = plant.H.H_s.ravel()
    pc[PC_HC:PC_HC + 48] = plant.H.H_c.ravel()
    pc[PC_OMAX], pc[PC_MOTOR_DECAY] = plant.motors.omega_max, plant.motors._decay
    s = plant.servo
    pc[PC_TILT_LO], pc[PC_TILT_HI], pc[PC_TILT_GAIN], pc[PC_TILT_STEP] = (
        s.lo, s.hi, s._gain, s._max_step)
    pc[PC_PLATE_HI], pc[PC_PLATE_STEP] = plant.plate.hi, plant.plate._max_step
    i = p.inertia
    pc[PC_IXX], pc[PC_IYY0], pc[PC_IZZ0] = i.ixx_kgm2, i.iyy0_kgm2, i.izz0_kgm2
    pc[PC_SY], pc[PC_SZ] = inertia_slopes(p)
    pc[PC_COM_RATIO], pc[PC_DT] = p.com_ratio, plant.dt
    c = plant.contact
    if c is not None:
        pc[PC_HAS_CONTACT] = 1.0
        pc[PC_N:PC_N + 3], pc[PC_P0:PC_P0 + 3] = c.n, c.p0
        pc[PC_K], pc[PC_C], pc[PC_MU], pc[PC_EPS2] = c.k, c.c, c.mu, c.eps2
    return pc


def pack_state(plant: ReferencePlant) -> np.ndarray:
    """The state row ``ps`` (:data:`PS_SIZE`,) of a reference plant (a copy)."""
    ps = np.zeros(PS_SIZE)
    ps[PS_X:PS_X + 13] = plant.x
    ps[PS_OMEGA:PS_OMEGA + 8] = plant.motors.omega
    ps[PS_TILT], ps[PS_PLATE], ps[PS_T] = plant.servo.angle, plant.plate.position, plant.state.t
    return ps


@ijit
def quat_to_R(q0: float, q1: float, q2: float, q3: float, R: np.ndarray) -> None:
    """Rotation matrix of a unit quaternion (w, x, y, z) into ``R`` (9,), row-major."""
    w, x, y, z = q0, q1, q2, q3
    R[0] = 1 - 2 * (y * y + z * z)
    R[1] = 2 * (x * y - w * z)
    R[2] = 2 * (x * z + w * y)
    R[3] = 2 * (x * y + w * z)
    R[4] = 1 - 2 * (x * x + z * z)
    R[5] = 2 * (y * z - w * x)
    R[6] = 2 * (x * z - w * y)
    R[7] = 2 * (y * z + w * x)
    R[8] = 1 - 2 * (x * x + y * y)


@ijit
def tip_force(pc: np.ndarray, R: np.ndarray, x: np.ndarray, f: np.ndarray) -> float:
    """Wall force on the vehicle at the tip, in W, into ``f`` (3,); returns f_n [N].

    ReferencePlant._tip_force and WallContact.force_W for the state x (13,).
    """
    f[0] = f[1] = f[2] = 0.0
    if pc[PC_HAS_CONTACT] == 0.0:
        return 0.0
    xT = pc[PC_XT]
    pT0 = x[0] + xT * R[0]
    pT1 = x[1] + xT * R[3]
    pT2 = x[2] + xT * R[6]
    n0, n1, n2 = pc[PC_N], pc[PC_N + 1], pc[PC_N + 2]
    delta = (n0 * (pc[PC_P0] - pT0) + n1 * (pc[PC_P0 + 1] - pT1)
             + n2 * (pc[PC_P0 + 2] - pT2))
    if delta <= 0.0:
        return 0.0
    # tip velocity in B, then in W
    b0 = x[7]
    b1 = x[8] + x[12] * xT
    b2 = x[9] - x[11] * xT
    v0 = R[0] * b0 + R[1] * b1 + R[2] * b2
    v1 = R[3] * b0 + R[4] * b1 + R[5] * b2
    v2 = R[6] * b0 + R[7] * b1 + R[8] * b2
    vn = n0 * v0 + n1 * v1 + n2 * v2
    f_n = pc[PC_K] * delta - pc[PC_C] * vn
    if f_n <= 0.0:
        return 0.0
    t0, t1, t2 = v0 - vn * n0, v1 - vn * n1, v2 - vn * n2
    scale = -pc[PC_MU] * f_n / math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + pc[PC_EPS2])
    f[0] = f_n * n0 + scale * t0
    f[1] = f_n * n1 + scale * t1
    f[2] = f_n * n2 + scale * t2
    return f_n


@ijit
def _deriv(pc: np.ndarray, x: np.ndarray, u: np.ndarray, I: np.ndarray, d: float,
           R: np.ndarray, f: np.ndarray, out: np.ndarray) -> None:
    """dx/dt (13,) into ``out`` for actuation wrench u (6,) about O_B in B (ReferencePlant._deriv).

    ``R`` (9,) and ``f`` (3,) are scratch.
    """
    m, g, xT = pc[PC_M], pc[PC_G], pc[PC_XT]
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    quat_to_R(qw, qx, qy, qz, R)
    tip_force(pc, R, x, f)
    fb0 = R[0] * f[0] + R[3] * f[1] + R[6] * f[2]
    fb1 = R[1] * f[0] + R[4] * f[1] + R[7] * f[2]
    fb2 = R[2] * f[0] + R[5] * f[1] + R[8] * f[2]
    u0, u1, u2 = u[0] + fb0, u[1] + fb1, u[2] + fb2
    u3, u4, u5 = u[3] + 0.0, u[4] + -xT * fb2, u[5] + xT * fb1
    v0, v1, v2 = x[7], x[8], x[9]
    w0, w1, w2 = x[10], x[11], x[12]
    out[0] = R[0] * v0 + R[1] * v1 + R[2] * v2
    out[1] = R[3] * v0 + R[4] * v1 + R[5] * v2
    out[2] = R[6] * v0 + R[7] * v1 + R[8] * v2
    out[3] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    out[4] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    out[5] = 0.5 * (qw * w1 - qx * w2 + qz * w0)
    out[6] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    # body_accelerations
    out[7] = u0 / m - (w1 * v2 - w2 * v1) - g * R[6]
    out[8] = u1 / m - (w2 * v0 - w0 * v2) - g * R[7]
    out[9] = u2 / m - (w0 * v1 - w1 * v0) - g * R[8]
    mgd = m * g * d
    Iw0, Iw1, Iw2 = I[0] * w0, I[1] * w1, I[2] * w2
    out[10] = (u3 + 0.0 - (w1 * Iw2 - w2 * Iw1)) / I[0]
    out[11] = (u4 + mgd * R[8] - (w2 * Iw0 - w0 * Iw2)) / I[1]
    out[12] = (u5 + -mgd * R[7] - (w0 * Iw1 - w1 * Iw0)) / I[2]


#: Length of the scratch row of :func:`plant_step` (no allocation per step).
WK_SIZE = 8 + 6 + 3 + 9 + 3 + 5 * 13


@jit
def plant_step(pc: np.ndarray, ps: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
               plate_cmd: float, has_speed: bool, speed: float, wk: np.ndarray) -> None:
    """One physics step of the reference plant (ReferencePlant.step), in place on ``ps``.

    Args:
        pc: (PC_SIZE,) configuration.
        ps: (PS_SIZE,) state, advanced by dt.
        omega_cmd: (8,) rotor speed commands [rad/s].
        tilt_cmd: tilt command [rad].
        plate_cmd: plate position command [m].
        has_speed: a lead-screw speed is given for this step (else the parameter value).
        speed: that speed [m/s].
        wk: (WK_SIZE,) scratch.
    """
    dt = pc[PC_DT]
    lam, u, I = wk[0:8], wk[8:14], wk[14:17]
    R, f = wk[17:26], wk[26:29]
    k1, k2, k3, k4, xs = wk[29:42], wk[42:55], wk[55:68], wk[68:81], wk[81:94]
    # MotorBank.step
    omax, decay = pc[PC_OMAX], pc[PC_MOTOR_DECAY]
    for i in range(8):
        c = omega_cmd[i]  # np.clip(cmd, 0, omega_max), NaN propagating
        if c < 0.0:
            c = 0.0
        if c > omax:
            c = omax
        o = ps[PS_OMEGA + i]
        o -= c
        o *= decay
        o += c
        ps[PS_OMEGA + i] = o
        lam[i] = o * o
    # TiltServo.step
    target = _pclamp(tilt_cmd, pc[PC_TILT_LO], pc[PC_TILT_HI])
    ms = pc[PC_TILT_STEP]
    delta = _pclamp((target - ps[PS_TILT]) * pc[PC_TILT_GAIN], -ms, ms)
    ps[PS_TILT] += delta
    tilt = ps[PS_TILT]
    # PlateDrive.step
    max_step = speed * dt if has_speed else pc[PC_PLATE_STEP]
    target = _pclamp(plate_cmd, 0.0, pc[PC_PLATE_HI])
    ps[PS_PLATE] += _pclamp(target - ps[PS_PLATE], -max_step, max_step)
    l = ps[PS_PLATE]
    # WrenchMap.apply: H_0 lam + sin(a) (H_s lam) + cos(a) (H_c lam)
    sa, ca = math.sin(tilt), math.cos(tilt)
    for r in range(6):
        h0 = hs = hc = 0.0
        for j in range(8):
            h0 += pc[PC_H0 + 8 * r + j] * lam[j]
            hs += pc[PC_HS + 8 * r + j] * lam[j]
            hc += pc[PC_HC + 8 * r + j] * lam[j]
        u[r] = h0 + sa * hs + ca * hc
    l2 = l * l
    I[0] = pc[PC_IXX] + 0.0 * l2
    I[1] = pc[PC_IYY0] + pc[PC_SY] * l2
    I[2] = pc[PC_IZZ0] + pc[PC_SZ] * l2
    d = pc[PC_COM_RATIO] * l
    x = ps[PS_X:PS_X + 13]
    _deriv(pc, x, u, I, d, R, f, k1)
    h = 0.5 * dt
    for i in range(13):
        xs[i] = x[i] + h * k1[i]
    _deriv(pc, xs, u, I, d, R, f, k2)
    for i in range(13):
        xs[i] = x[i] + h * k2[i]
    _deriv(pc, xs, u, I, d, R, f, k3)
    for i in range(13):
        xs[i] = x[i] + dt * k3[i]
    _deriv(pc, xs, u, I, d, R, f, k4)
    c6 = dt / 6.0
    for i in range(13):
        x[i] += c6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    nq = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] /= nq
    ps[PS_T] += dt


@ijit
def _pclamp(x: float, lo: float, hi: float) -> float:
    """Python's ``min(max(x, lo), hi)`` (NaN passes through)."""
    y = lo if lo > x else x
    return hi if hi < y else y


@jit
def plant_truth(pc: np.ndarray, ps: np.ndarray, tr: np.ndarray, contact: bool,
                wk: np.ndarray) -> None:
    """The true state row ``tr`` (:data:`TS_SIZE`,) of ``ps`` (ReferencePlant._update_state).

    Args:
        pc: (PC_SIZE,) configuration.
        ps: (PS_SIZE,) state.
        tr: (TS_SIZE,) true state, written.
        contact: evaluate the contact force too (else its fields keep their values: the loop
            reads them after a control period's last step only).
        wk: (WK_SIZE,) scratch.
    """
    x = ps[PS_X:PS_X + 13]
    R, f = wk[17:26], wk[26:29]
    quat_to_R(x[3], x[4], x[5], x[6], R)
    tr[TS_T] = ps[PS_T]
    for i in range(3):
        tr[TS_P + i] = x[i]
        tr[TS_W + i] = x[10 + i]
        tr[TS_V + i] = R[3 * i + 0] * x[7] + R[3 * i + 1] * x[8] + R[3 * i + 2] * x[9]
        for j in range(3):
            tr[TS_R + 3 * i + j] = R[3 * i + j]
    for i in range(8):
        tr[TS_OMEGA + i] = ps[PS_OMEGA + i]
    tr[TS_TILT] = ps[PS_TILT]
    tr[TS_PLATE] = ps[PS_PLATE]
    if contact:
        f_n = tip_force(pc, R, x, f)
        for i in range(3):
            tr[TS_FC + i] = f[i]
        tr[TS_FN] = f_n
        tr[TS_CONTACT] = 1.0 if f_n > 0.0 else 0.0


@jit
def plant_step_entry(pc: np.ndarray, ps: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
                     plate_cmd: float, has_speed: bool, speed: float, tr: np.ndarray) -> None:
    """:func:`plant_step` then :func:`plant_truth`, for Python callers."""
    wk = np.empty(WK_SIZE)
    plant_step(pc, ps, omega_cmd, tilt_cmd, plate_cmd, has_speed, speed, wk)
    plant_truth(pc, ps, tr, True, wk)
