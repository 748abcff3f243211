"""The controller of :mod:`comshift.control` as a compiled kernel over packed float64 rows.

:func:`ctrl_step` is :meth:`comshift.control.Controller.step` for the ``"pinv"`` allocator with
the structured pseudo-inverse, written as one Numba function over four flat arrays:

* ``cc`` (:data:`CC_SIZE`,) configuration, packed once from a controller by :func:`pack_config`;
* ``cs`` (:data:`CS_SIZE`,) the controller's state (mode, integrators, switch blend, plate);
* ``ci`` (:data:`CI_SIZE`,) one step's estimate and reference;
* ``co`` (:data:`CO_SIZE`,) the step's command and diagnostics, in the order of
  :class:`comshift.control.types.Diagnostics`.

Each function below mirrors one function of the plain implementation and evaluates the same
expressions in the same order, so the two agree to round-off (the plain path's 3 x 3 and 4 x 8
products go through NumPy, which may sum in another order: ~1e-16 relative). The plain path stays
the reference; ``tests/test_fast_paths.py`` holds this kernel against it on random states,
parameters and mode sequences. :func:`ctrl_step_batch` runs the kernel over (N, ...) rows, one
vehicle per row, each with its own configuration.

Frames and units are those of :mod:`comshift.control`: W world (z up), B body (FLU), SI, radians.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from comshift.control.types import Command, Diagnostics
from comshift.vec._jit import ijit, jit, layout, pjit, prange

if TYPE_CHECKING:
    from comshift.control.controller import Controller

# ------------------------------------------------------------------------------------------
# Packed layouts. Each name is the offset of a field; sizes are given beside it.
# ------------------------------------------------------------------------------------------
(CC_M, CC_G, CC_KP, CC_D, CC_KR, CC_KW, CC_KI, CC_C2, CC_EI_LIM, CC_NKP, CC_NKD, CC_NKI,
 CC_EPI_LIM, CC_NAV_TILT, CC_MIN_VERT, CC_ROLL_MAX, CC_I0, CC_I2, CC_COM_RATIO, CC_L, CC_A_MIN,
 CC_A_MAX, CC_TILT_XMIN, CC_PLATE_MAX, CC_PLATE_SPEED, CC_DECAY, CC_DT, CC_PLATE_CONTACT,
 CC_LAM_MAX, CC_BOX_TOL, CC_NTOP, CC_N0, CC_NC, CC_NS, CC_SIZE) = layout(
    ("m [kg]", 1), ("g [m/s^2]", 1), ("K_p (3,) [N/m]", 3), ("D (3,) [N s/m]", 3),
    ("K_R (3,) [N m]", 3), ("K_w (3,) [N m s]", 3), ("K_I (3,) [N m]", 3), ("c2 [1/s]", 1),
    ("e_I limit [rad]", 1), ("nav K_p (3,)", 3), ("nav K_d (3,)", 3), ("nav K_i (3,)", 3),
    ("e_pI limit (3,) [m s], may be inf", 3), ("nav max tilt [rad]", 1),
    ("min vertical [N]", 1), ("roll max [rad]", 1), ("I0 (3,) [kg m^2]", 3),
    ("I2 (3,) [kg]", 3), ("m_S/m [-]", 1), ("L [m]", 1), ("a_min [rad]", 1), ("a_max [rad]", 1),
    ("tilt x_min [N m]", 1), ("plate max [m]", 1), ("plate speed [m/s]", 1),
    ("blend decay [-]", 1), ("dt [s]", 1), ("plate requires contact (0/1)", 1),
    ("lambda max [(rad/s)^2]", 1), ("box tolerance [(rad/s)^2]", 1),
    ("N rows 0, 1 (2, 8)", 16), ("N0 rows 2, 3 (2, 8)", 16), ("Nc (2, 8)", 16), ("Ns (2, 8)", 16),
)

(CS_MODE, CS_EI, CS_EPI, CS_HAS_PREV, CS_PREV, CS_BLEND, CS_PRE, CS_POST, CS_HAS_PLATE,
 CS_PLATE, CS_WK, CS_SIZE) = layout(
    ("mode (0 navigation, 1 interaction)", 1), ("e_I (3,) [rad]", 3), ("e_pI (3,) [m s]", 3),
    ("has previous output (0/1)", 1), ("previous phi, theta, psi, F1, F3", 5), ("blend [-]", 1),
    ("pre offsets pitch, yaw [rad]", 2), ("post offsets phi, theta, psi, F1, F3", 5),
    ("plate command set (0/1)", 1), ("plate command [m]", 1),
    ("scratch of one step, not state (no allocation per step)", 6 + 8 + 18 + 32 + 16 + 4),
)
#: Offsets inside the scratch block: errors (6), law (8), R_D and M (18), N (32), G (16), y (4).
_W_E, _W_LAW, _W_R, _W_N, _W_G, _W_Y = 0, 6, 14, 32, 64, 80

(CI_P, CI_V, CI_R, CI_W, CI_L, CI_CONTACT, CI_PD, CI_HAS_VD, CI_VD, CI_HAS_AD, CI_AD, CI_YAW,
 CI_PITCH, CI_PLATE_TARGET, CI_HAS_SPEED, CI_PLATE_SPEED, CI_MODE, CI_SIZE) = layout(
    ("p_WB (3,) [m]", 3), ("v_WB_W (3,) [m/s]", 3), ("R_WB (3, 3) row-major", 9),
    ("w_WB_B (3,) [rad/s]", 3), ("plate l [m]", 1), ("in contact (0/1)", 1),
    ("p_WD (3,) [m]", 3), ("has v_WD (0/1)", 1), ("v_WD (3,) [m/s]", 3), ("has a_WD (0/1)", 1),
    ("a_WD (3,) [m/s^2]", 3), ("yaw* [rad]", 1), ("pitch* [rad]", 1), ("plate target [m]", 1),
    ("has plate speed (0/1)", 1), ("plate speed [m/s]", 1), ("mode (0/1)", 1),
)

(CO_OMEGA, CO_TILT, CO_PLATE, CO_EP, CO_EV, CO_ER, CO_EW, CO_EI, CO_EPI, CO_FLAW, CO_FDW,
 CO_FDB, CO_GAMMA, CO_ROLL, CO_PITCH, CO_YAW, CO_TILT_RAW, CO_LAM, CO_LAM_CMD, CO_WRENCH,
 CO_RESID, CO_ROTOR_SAT, CO_TILT_SAT, CO_BLOCKED, CO_ROLL_LIM, CO_FROZEN, CO_BLEND, CO_D, CO_I,
 CO_SIZE) = layout(
    ("omega (8,) [rad/s]", 8), ("tilt command [rad]", 1), ("plate command [m]", 1),
    ("e_p_W (3,)", 3), ("e_v_W (3,)", 3), ("e_R (3,)", 3), ("e_w (3,)", 3), ("e_I (3,)", 3),
    ("e_pI_W (3,)", 3), ("F_law_W (3,)", 3), ("F_des_W (3,)", 3), ("F_des_B (3,)", 3),
    ("Gamma_des_B (3,)", 3), ("roll*", 1), ("pitch*", 1), ("yaw*", 1), ("tilt raw", 1),
    ("lambda_des (8,)", 8), ("lambda_cmd (8,)", 8), ("wrench_des_B (6,)", 6),
    ("wrench_residual_B (6,)", 6), ("rotor saturated", 1), ("tilt saturated", 1),
    ("plate blocked", 1), ("roll limited", 1), ("integrators frozen", 1), ("blend", 1),
    ("d [m]", 1), ("I_diag (3,)", 3),
)

_TWO_PI = 2.0 * math.pi
_BLEND_EPS = 1e-12
_PLATE_TOL_M = 1e-9


def pack_config(ctrl: Controller) -> np.ndarray:
    """The configuration row ``cc`` (:data:`CC_SIZE`,) of a constructed controller.

    Args:
        ctrl: a :class:`~comshift.control.Controller` (its private copies of the parameters are
            read; the parameter object is not).

    Returns:
        (CC_SIZE,) float64 configuration row.

    Raises:
        ValueError: if the controller's allocator does not use the structured pseudo-inverse
            (the kernel implements that one only).
    """
    from comshift.control.impedance import ROLL_MAX_RAD

    c = ctrl
    a = c._alloc
    if not a.structured:
        raise ValueError("the allocator's rank factorisation failed; no kernel for it")
    cc = np.zeros(CC_SIZE)
    cc[CC_M], cc[CC_G] = c._m, c._g
    cc[CC_KP:CC_KP + 3], cc[CC_D:CC_D + 3] = c._K_p, c._D
    cc[CC_KR:CC_KR + 3], cc[CC_KW:CC_KW + 3], cc[CC_KI:CC_KI + 3] = c._K_R, c._K_w, c._K_I
    cc[CC_C2], cc[CC_EI_LIM] = c._c2, c._e_I_limit
    cc[CC_NKP:CC_NKP + 3], cc[CC_NKD:CC_NKD + 3] = c._nav_K_p, c._nav_K_d
    cc[CC_NKI:CC_NKI + 3], cc[CC_EPI_LIM:CC_EPI_LIM + 3] = c._nav_K_i, c._e_pI_limit
    cc[CC_NAV_TILT], cc[CC_MIN_VERT], cc[CC_ROLL_MAX] = c._nav_max_tilt, c._min_vertical, \
        ROLL_MAX_RAD
    cc[CC_I0:CC_I0 + 3], cc[CC_I2:CC_I2 + 3] = c._I0, c._I2
    cc[CC_COM_RATIO], cc[CC_L] = c._com_ratio, c._L
    cc[CC_A_MIN], cc[CC_A_MAX], cc[CC_TILT_XMIN] = c._a_min, c._a_max, c._tilt_x_min
    cc[CC_PLATE_MAX], cc[CC_PLATE_SPEED] = c._plate_max, c._plate_speed
    cc[CC_DECAY], cc[CC_DT] = c._decay, c.dt
    cc[CC_PLATE_CONTACT] = float(c.plate_requires_contact)
    from comshift.control.allocation import BOX_TOL

    cc[CC_LAM_MAX], cc[CC_BOX_TOL] = a.lambda_max, BOX_TOL * a.lambda_max
    cc[CC_NTOP:CC_NTOP + 16] = a._N[:2].ravel()
    cc[CC_N0:CC_N0 + 16] = a._N0.ravel()
    cc[CC_NC:CC_NC + 16] = a._Nc.ravel()
    cc[CC_NS:CC_NS + 16] = a._Ns.ravel()
    return cc


def new_state() -> np.ndarray:
    """A controller state row ``cs`` (:data:`CS_SIZE`,) after ``reset(None, NAVIGATION)``."""
    return np.zeros(CS_SIZE)


def reset_state(cs: np.ndarray, mode: float, plate_l_m: float | None, plate_max: float) -> None:
    """Reset ``cs`` in place as :meth:`Controller.reset` does.

    Args:
        cs: (CS_SIZE,) state row.
        mode: 0 navigation, 1 interaction.
        plate_l_m: measured plate position [m], or None to defer to the first step.
        plate_max: upper plate limit [m].
    """
    cs[:] = 0.0
    cs[CS_MODE] = mode
    if plate_l_m is not None:
        cs[CS_HAS_PLATE] = 1.0
        cs[CS_PLATE] = min(max(plate_l_m, 0.0), plate_max)


# ------------------------------------------------------------------------------------------
# Scalar helpers with Python's min/max semantics (NaN handling included)
# ------------------------------------------------------------------------------------------
@ijit
def _pmax(a: float, b: float) -> float:
    """Python's ``max(a, b)``."""
    return b if b > a else a


@ijit
def _pmin(a: float, b: float) -> float:
    """Python's ``min(a, b)``."""
    return b if b < a else a


@ijit
def _clamp(x: float, lo: float, hi: float) -> float:
    """Python's ``min(max(x, lo), hi)``."""
    return _pmin(_pmax(x, lo), hi)


@jit
def ieee_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` for finite y > 0 (CPython's algorithm, exact)."""
    if not math.isfinite(x):
        return math.nan
    absx = abs(x)
    m = np.fmod(absx, y)
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * np.fmod(0.5 * (absx - m), y)
    return math.copysign(1.0, x) * r


@ijit
def _wrap(x: float) -> float:
    return ieee_remainder(x, _TWO_PI)


@ijit
def r_zyx(roll: float, pitch: float, yaw: float, R: np.ndarray) -> None:
    """R = Rz(yaw) Ry(pitch) Rx(roll) into ``R`` (9,), row-major (control.R_zyx)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    R[0] = cy * cp
    R[1] = cy * sp * sr - sy * cr
    R[2] = cy * sp * cr + sy * sr
    R[3] = sy * cp
    R[4] = sy * sp * sr + cy * cr
    R[5] = sy * sp * cr - cy * sr
    R[6] = -sp
    R[7] = cp * sr
    R[8] = cp * cr


@ijit
def _solve_spd4(G: np.ndarray, z0: float, z1: float, z2: float, z3: float,
                y: np.ndarray) -> None:
    """Cholesky solve of G y = z for SPD (4, 4) G (allocation._solve_spd4)."""
    g00 = G[0]
    g10, g11 = G[4], G[5]
    g20, g21, g22 = G[8], G[9], G[10]
    g30, g31, g32, g33 = G[12], G[13], G[14], G[15]
    l00 = math.sqrt(g00)
    l10 = g10 / l00
    l20 = g20 / l00
    l30 = g30 / l00
    l11 = math.sqrt(g11 - l10 * l10)
    l21 = (g21 - l20 * l10) / l11
    l31 = (g31 - l30 * l10) / l11
    l22 = math.sqrt(g22 - l20 * l20 - l21 * l21)
    l32 = (g32 - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(g33 - l30 * l30 - l31 * l31 - l32 * l32)
    y0 = z0 / l00
    y1 = (z1 - l10 * y0) / l11
    y2 = (z2 - l20 * y0 - l21 * y1) / l22
    y3 = (z3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    y[0], y[1], y[2], y[3] = x0, x1, x2, x3


@ijit
def _fill_N(cc: np.ndarray, c: float, s: float, N: np.ndarray) -> None:
    """N(a) (4, 8): back thrust, front thrust, Gamma_x, Gamma_z rows (Allocator._fill_N)."""
    for j in range(8):
        N[0 + j] = cc[CC_NTOP + j]
        N[8 + j] = cc[CC_NTOP + 8 + j]
        for r in range(2):
            k = 8 * r + j
            N[8 * (2 + r) + j] = (cc[CC_NC + k] * c + cc[CC_N0 + k]) + cc[CC_NS + k] * s


@jit
def allocate(cc: np.ndarray, a: float, wrench: np.ndarray, co: np.ndarray,
             wk: np.ndarray) -> bool:
    """Structured pseudo-inverse allocation, clipped (Allocator.allocate, ``"pinv"``).

    Writes lambda_des, lambda_cmd, omega and the residual into ``co``.

    Args:
        cc: (CC_SIZE,) configuration.
        a: commanded tilt [rad].
        wrench: (6,) demanded [F*; Gamma*] in B [N, N m].
        co: (CO_SIZE,) output row.
        wk: the controller state's scratch block.

    Returns:
        Whether the pseudo-inverse solution left [0, omega_max^2] (beyond the tolerance).
    """
    L = cc[CC_L]
    lam_max = cc[CC_LAM_MAX]
    c, s = math.cos(a), math.sin(a)
    N = wk[_W_N:_W_N + 32]
    _fill_N(cc, c, s, N)
    fx, fz, g1, g2, g3 = wrench[0], wrench[2], wrench[3], wrench[4], wrench[5]
    b0 = s * fx + c * fz + L * c * g2
    b1 = fz - L * g2
    m00 = 1.0 + L * L * c * c
    m01 = c * (1.0 - L * L)
    m11 = 1.0 + L * L
    det = m00 * m11 - m01 * m01
    z0 = (m11 * b0 - m01 * b1) / det
    z1 = (m00 * b1 - m01 * b0) / det
    G = wk[_W_G:_W_G + 16]
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(8):
                acc += N[8 * i + k] * N[8 * j + k]
            G[4 * i + j] = acc
    y = wk[_W_Y:_W_Y + 4]
    _solve_spd4(G, z0, z1, g1, g3, y)
    lo = math.inf
    hi = -math.inf
    for j in range(8):
        lam = ((y[0] * N[0 + j] + y[1] * N[8 + j]) + y[2] * N[16 + j]) + y[3] * N[24 + j]
        co[CO_LAM + j] = lam
        if j == 0:
            lo = lam
            hi = lam
        else:
            if lam < lo:
                lo = lam
            if lam > hi:
                hi = lam
    tol = cc[CC_BOX_TOL]
    saturated = lo < -tol or hi > lam_max + tol
    inside = lo >= 0.0 and hi <= lam_max
    for j in range(8):
        lam = co[CO_LAM + j]
        if not inside:  # np.minimum(np.maximum(lam, 0), lam_max), NaN propagating
            if lam < 0.0:
                lam = 0.0
            if lam > lam_max:
                lam = lam_max
        co[CO_LAM_CMD + j] = lam
        co[CO_OMEGA + j] = math.sqrt(lam)
    q0 = q1 = q2 = q3 = 0.0
    for j in range(8):
        lj = co[CO_LAM_CMD + j]
        q0 += N[0 + j] * lj
        q1 += N[8 + j] * lj
        q2 += N[16 + j] * lj
        q3 += N[24 + j] * lj
    co[CO_RESID + 0] = wrench[0] - s * q0
    co[CO_RESID + 1] = wrench[1] - 0.0
    co[CO_RESID + 2] = wrench[2] - (c * q0 + q1)
    co[CO_RESID + 3] = wrench[3] - q2
    co[CO_RESID + 4] = wrench[4] - L * (c * q0 - q1)
    co[CO_RESID + 5] = wrench[5] - q3
    return saturated


@jit
def _law(cc: np.ndarray, cs: np.ndarray, ci: np.ndarray, interaction: bool, e_p: np.ndarray,
         e_v: np.ndarray, out: np.ndarray) -> bool:
    """The mode's force law (Controller._law): writes F_law (3), phi, theta, psi, F1, F3 to out.

    Returns:
        Whether the roll limit acted (INTERACTION) or False (NAVIGATION).
    """
    m, g = cc[CC_M], cc[CC_G]
    has_a = ci[CI_HAS_AD] != 0.0
    if interaction:
        for i in range(3):
            F = -(cc[CC_D + i] * e_v[i]) - cc[CC_KP + i] * e_p[i]
            if has_a:
                F += m * ci[CI_AD + i]
            out[i] = F
        out[2] += m * g
        b = cs[CS_BLEND]
        theta = ci[CI_PITCH] + cs[CS_PRE] * b
        psi = ci[CI_YAW] + cs[CS_PRE + 1] * b
        # force_to_roll_and_body_force with the roll limit
        f1, f2, f3 = out[0], out[1], out[2]
        sp, cp = math.sin(theta), math.cos(theta)
        sy, cy = math.sin(psi), math.cos(psi)
        num = sy * f1 - cy * f2
        den = sp * cy * f1 + sp * sy * f2 + cp * f3
        F1 = cp * cy * f1 + cp * sy * f2 - sp * f3
        max_roll, min_vertical = cc[CC_ROLL_MAX], cc[CC_MIN_VERT]
        phi = math.atan2(num, _pmax(den, min_vertical))
        limited = False
        if den < min_vertical or abs(phi) > max_roll:
            phi = _clamp(phi, -max_roll, max_roll)
            F3 = _pmax(num * math.sin(phi) + den * math.cos(phi), 0.0)
            limited = True
        else:
            phi = math.atan2(num, den)
            F3 = math.hypot(num, den)
        out[3], out[4], out[5], out[6], out[7] = phi, theta, psi, F1, F3
        return limited
    for i in range(3):
        F = -(cc[CC_NKP + i] * e_p[i]) - cc[CC_NKD + i] * e_v[i] - cc[CC_NKI + i] * cs[CS_EPI + i]
        if has_a:
            F += m * ci[CI_AD + i]
        out[i] = F
    out[2] += m * g
    psi = ci[CI_YAW]
    # thrust_direction_attitude
    f1, f2, f3 = out[0], out[1], out[2]
    sy, cy = math.sin(psi), math.cos(psi)
    u1 = cy * f1 + sy * f2
    u2 = -sy * f1 + cy * f2
    u3 = f3
    h = math.hypot(u1, u2)
    max_tilt = cc[CC_NAV_TILT]
    if math.atan2(h, u3) > max_tilt:
        sc = math.sin(max_tilt) / h
        u1, u2, u3 = u1 * sc, u2 * sc, math.cos(max_tilt)
    theta = math.atan2(u1, u3)
    phi = math.atan2(-u2, math.hypot(u1, u3))
    R = ci[CI_R:CI_R + 9]
    F3 = out[0] * R[2] + out[1] * R[5] + out[2] * R[8]  # collective_thrust
    out[3], out[4], out[5], out[6], out[7] = phi, theta, psi, 0.0, F3
    return False


@jit
def ctrl_step(cc: np.ndarray, cs: np.ndarray, ci: np.ndarray, co: np.ndarray) -> None:
    """One control step (Controller.step, ``"pinv"`` allocator): updates ``cs``, fills ``co``.

    Args:
        cc: (CC_SIZE,) configuration from :func:`pack_config`.
        cs: (CS_SIZE,) controller state, updated in place.
        ci: (CI_SIZE,) estimate and reference of this step.
        co: (CO_SIZE,) command and diagnostics, written.
    """
    interaction = ci[CI_MODE] != 0.0
    R = ci[CI_R:CI_R + 9]
    wk = cs[CS_WK:CS_SIZE]
    e_p = wk[_W_E:_W_E + 3]
    e_v = wk[_W_E + 3:_W_E + 6]
    for i in range(3):
        e_p[i] = ci[CI_P + i] - ci[CI_PD + i]
        e_v[i] = ci[CI_V + i] - ci[CI_VD + i] if ci[CI_HAS_VD] != 0.0 else ci[CI_V + i]
    l = ci[CI_L]
    d = cc[CC_COM_RATIO] * l
    I0 = cc[CC_I0] + (l * l) * cc[CC_I2]
    I1 = cc[CC_I0 + 1] + (l * l) * cc[CC_I2 + 1]
    I2 = cc[CC_I0 + 2] + (l * l) * cc[CC_I2 + 2]
    mgd = cc[CC_M] * cc[CC_G] * d
    tg1, tg2 = mgd * R[8], -mgd * R[7]  # gravity_torque_B (x component 0)

    law = wk[_W_LAW:_W_LAW + 8]
    if (cs[CS_MODE] != 0.0) == interaction:
        roll_limited = _law(cc, cs, ci, interaction, e_p, e_v, law)
    else:  # Controller._switch
        cs[CS_MODE] = 1.0 if interaction else 0.0
        for i in range(3):
            cs[CS_EPI + i] = 0.0
        for i in range(2):
            cs[CS_PRE + i] = 0.0
        for i in range(5):
            cs[CS_POST + i] = 0.0
        cs[CS_BLEND] = 0.0
        if cs[CS_HAS_PREV] == 0.0 or cc[CC_DECAY] == 0.0:
            roll_limited = _law(cc, cs, ci, interaction, e_p, e_v, law)
        else:
            cs[CS_BLEND] = 1.0
            prev = cs[CS_PREV:CS_PREV + 5]
            if interaction:
                cs[CS_PRE] = prev[1] - ci[CI_PITCH]
                cs[CS_PRE + 1] = _wrap(prev[2] - ci[CI_YAW])
            roll_limited = _law(cc, cs, ci, interaction, e_p, e_v, law)
            cs[CS_POST] = _wrap(prev[0] - law[3])
            cs[CS_POST + 1] = prev[1] - law[4]
            cs[CS_POST + 2] = _wrap(prev[2] - law[5])
            cs[CS_POST + 3] = prev[3] - law[6]
            cs[CS_POST + 4] = prev[4] - law[7]
    phi, theta, psi, F1, F3 = law[3], law[4], law[5], law[6], law[7]
    b = cs[CS_BLEND]
    if b != 0.0:
        phi += cs[CS_POST] * b
        theta += cs[CS_POST + 1] * b
        psi += cs[CS_POST + 2] * b
        F1 += cs[CS_POST + 3] * b
        F3 += cs[CS_POST + 4] * b

    R_D = wk[_W_R:_W_R + 9]
    r_zyx(phi, theta, psi, R_D)
    # attitude_errors: M = R_D^T R
    M = wk[_W_R + 9:_W_R + 18]
    for i in range(3):
        for j in range(3):
            M[3 * i + j] = R_D[0 + i] * R[0 + j] + R_D[3 + i] * R[3 + j] + R_D[6 + i] * R[6 + j]
    eR0 = 0.5 * (M[7] - M[5])
    eR1 = 0.5 * (M[2] - M[6])
    eR2 = 0.5 * (M[3] - M[1])
    w0, w1, w2 = ci[CI_W], ci[CI_W + 1], ci[CI_W + 2]
    eI0, eI1, eI2 = cs[CS_EI], cs[CS_EI + 1], cs[CS_EI + 2]
    # attitude_torque
    g0 = ((I2 - I1) * w1 * w2 - 0.0) - cc[CC_KR] * eR0 - cc[CC_KW] * w0 - cc[CC_KI] * eI0
    g1 = ((I0 - I2) * w2 * w0 - tg1) - cc[CC_KR + 1] * eR1 - cc[CC_KW + 1] * w1 \
        - cc[CC_KI + 1] * eI1
    g2 = ((I1 - I0) * w0 * w1 - tg2) - cc[CC_KR + 2] * eR2 - cc[CC_KW + 2] * w2 \
        - cc[CC_KI + 2] * eI2

    if not interaction and b == 0.0:
        a_cmd = a_raw = 0.0
        tilt_sat = False
    else:  # tilt_command
        L = cc[CC_L]
        x_min = cc[CC_TILT_XMIN]
        yy = 2.0 * L * F1
        xx = F3 * L + g1
        a_raw = math.atan2(yy, xx)
        if xx > x_min and xx > 0.0:
            a = a_raw
            tilt_sat = a < cc[CC_A_MIN] or a > cc[CC_A_MAX]
        else:
            a = math.atan2(yy, x_min) if x_min > 0.0 else math.atan2(yy, 0.0)
            tilt_sat = True
        a_cmd = _clamp(a, cc[CC_A_MIN], cc[CC_A_MAX])
    wrench = co[CO_WRENCH:CO_WRENCH + 6]
    wrench[0], wrench[1], wrench[2] = F1, 0.0, F3
    wrench[3], wrench[4], wrench[5] = g0, g1, g2
    rotor_sat = allocate(cc, a_cmd, wrench, co, wk)

    # diagnostics of the errors and integrals used this step
    for i in range(3):
        co[CO_EP + i] = e_p[i]
        co[CO_EV + i] = e_v[i]
        co[CO_EI + i] = cs[CS_EI + i]
        co[CO_EPI + i] = cs[CS_EPI + i]
        co[CO_EW + i] = ci[CI_W + i]
    co[CO_ER], co[CO_ER + 1], co[CO_ER + 2] = eR0, eR1, eR2
    frozen = rotor_sat or tilt_sat
    if not frozen:  # integrate_error
        dt, c2, lim = cc[CC_DT], cc[CC_C2], cc[CC_EI_LIM]
        cs[CS_EI] = _clamp(eI0 + dt * (w0 + c2 * eR0), -lim, lim)
        cs[CS_EI + 1] = _clamp(eI1 + dt * (w1 + c2 * eR1), -lim, lim)
        cs[CS_EI + 2] = _clamp(eI2 + dt * (w2 + c2 * eR2), -lim, lim)
        if not interaction:
            for i in range(3):
                lim_i = cc[CC_EPI_LIM + i]
                x = cs[CS_EPI + i] + dt * e_p[i]
                # np.minimum(np.maximum(x, -lim), lim), NaN propagating
                if x < -lim_i:
                    x = -lim_i
                if x > lim_i:
                    x = lim_i
                cs[CS_EPI + i] = x

    # plate command (plate_step)
    plate_max = cc[CC_PLATE_MAX]
    if cs[CS_HAS_PLATE] == 0.0:
        plate_cmd = _clamp(l, 0.0, plate_max)
    else:
        plate_cmd = cs[CS_PLATE]
    allowed = interaction and (ci[CI_CONTACT] != 0.0 or cc[CC_PLATE_CONTACT] == 0.0)
    speed = ci[CI_PLATE_SPEED] if ci[CI_HAS_SPEED] != 0.0 else cc[CC_PLATE_SPEED]
    max_step = speed * cc[CC_DT]
    goal = _clamp(ci[CI_PLATE_TARGET], 0.0, plate_max)
    delta = goal - plate_cmd
    blocked = False
    if abs(delta) <= _PLATE_TOL_M:
        if allowed:
            plate_cmd = goal
    elif not allowed:
        blocked = True
    else:
        st = _pmax(max_step, 0.0)
        plate_cmd = plate_cmd + _clamp(delta, -st, st)
    cs[CS_HAS_PLATE] = 1.0
    cs[CS_PLATE] = plate_cmd

    cs[CS_HAS_PREV] = 1.0
    cs[CS_PREV], cs[CS_PREV + 1], cs[CS_PREV + 2] = phi, theta, psi
    cs[CS_PREV + 3], cs[CS_PREV + 4] = F1, F3
    if b != 0.0:
        b_next = b * cc[CC_DECAY]
        if b_next < _BLEND_EPS:
            b_next = 0.0
            for i in range(2):
                cs[CS_PRE + i] = 0.0
            for i in range(5):
                cs[CS_POST + i] = 0.0
        cs[CS_BLEND] = b_next

    co[CO_TILT] = a_cmd
    co[CO_PLATE] = plate_cmd
    for i in range(3):
        co[CO_FLAW + i] = law[i]
    co[CO_FDB], co[CO_FDB + 1], co[CO_FDB + 2] = F1, 0.0, F3
    for i in range(3):  # R_D @ F_B
        co[CO_FDW + i] = R_D[3 * i + 0] * F1 + R_D[3 * i + 1] * 0.0 + R_D[3 * i + 2] * F3
    co[CO_GAMMA], co[CO_GAMMA + 1], co[CO_GAMMA + 2] = g0, g1, g2
    co[CO_ROLL], co[CO_PITCH], co[CO_YAW] = phi, theta, psi
    co[CO_TILT_RAW] = a_raw
    co[CO_ROTOR_SAT] = rotor_sat
    co[CO_TILT_SAT] = tilt_sat
    co[CO_BLOCKED] = blocked
    co[CO_ROLL_LIM] = roll_limited
    co[CO_FROZEN] = frozen
    co[CO_BLEND] = b
    co[CO_D] = d
    co[CO_I], co[CO_I + 1], co[CO_I + 2] = I0, I1, I2


#: Offsets of the rows in the one buffer of :func:`ctrl_step_packed`: [cc | cs | ci].
PACK_CS, PACK_CI, PACK_SIZE = CC_SIZE, CC_SIZE + CS_SIZE, CC_SIZE + CS_SIZE + CI_SIZE


@jit
def ctrl_step_packed(buf: np.ndarray) -> np.ndarray:
    """:func:`ctrl_step` for Python callers: one argument, a fresh output row returned.

    Args:
        buf: (PACK_SIZE,) the rows cc, cs and ci one after the other; cs is updated in place.

    Returns:
        (CO_SIZE,) a new output row.
    """
    co = np.empty(CO_SIZE)
    ctrl_step(buf[:PACK_CS], buf[PACK_CS:PACK_CI], buf[PACK_CI:], co)
    return co


@pjit
def ctrl_step_batch(cc: np.ndarray, cs: np.ndarray, ci: np.ndarray, co: np.ndarray) -> None:
    """:func:`ctrl_step` for N vehicles, one per row, on all cores.

    Args:
        cc: (N, CC_SIZE) configurations (one per vehicle).
        cs: (N, CS_SIZE) states, updated in place.
        ci: (N, CI_SIZE) estimates and references.
        co: (N, CO_SIZE) outputs, written.
    """
    for i in prange(cc.shape[0]):
        ctrl_step(cc[i], cs[i], ci[i], co[i])


# ------------------------------------------------------------------------------------------
# Python side of one step: pack the inputs, unpack the outputs (Controller's fast path)
# ------------------------------------------------------------------------------------------
_S_P, _S_V, _S_W = slice(CI_P, CI_P + 3), slice(CI_V, CI_V + 3), slice(CI_W, CI_W + 3)
_S_PD, _S_VD, _S_AD = slice(CI_PD, CI_PD + 3), slice(CI_VD, CI_VD + 3), slice(CI_AD, CI_AD + 3)
_O = {name: slice(off, off + n) for name, off, n in (
    ("omega", CO_OMEGA, 8), ("ep", CO_EP, 3), ("ev", CO_EV, 3), ("er", CO_ER, 3),
    ("ew", CO_EW, 3), ("ei", CO_EI, 3), ("epi", CO_EPI, 3), ("flaw", CO_FLAW, 3),
    ("fdw", CO_FDW, 3), ("fdb", CO_FDB, 3), ("gamma", CO_GAMMA, 3), ("lam", CO_LAM, 8),
    ("lamc", CO_LAM_CMD, 8), ("wrench", CO_WRENCH, 6), ("resid", CO_RESID, 6), ("I", CO_I, 3))}
_S_OMEGA, _S_EP, _S_EV, _S_ER, _S_EW, _S_EI, _S_EPI, _S_FLAW = (
    _O[k] for k in ("omega", "ep", "ev", "er", "ew", "ei", "epi", "flaw"))
_S_FDW, _S_FDB, _S_GAMMA, _S_LAM, _S_LAMC, _S_WRENCH, _S_RESID, _S_I = (
    _O[k] for k in ("fdw", "fdb", "gamma", "lam", "lamc", "wrench", "resid", "I"))


def pack_inputs(ci: np.ndarray, R_view: np.ndarray, est: object, ref: object,
                interaction: bool) -> None:
    """Write an :class:`~comshift.control.types.Estimate` and a ``Reference`` into ``ci``.

    Args:
        ci: (CI_SIZE,) input row, overwritten.
        R_view: (3, 3) view of ``ci``'s attitude block.
        est: the estimate.
        ref: the reference.
        interaction: the reference's mode is INTERACTION.
    """
    ci[_S_P] = est.p_WB  # type: ignore[attr-defined]
    ci[_S_V] = est.v_WB_W  # type: ignore[attr-defined]
    R_view[:] = est.R_WB  # type: ignore[attr-defined]
    ci[_S_W] = est.w_WB_B  # type: ignore[attr-defined]
    ci[CI_L] = est.plate_l_m  # type: ignore[attr-defined]
    ci[CI_CONTACT] = 1.0 if est.in_contact else 0.0  # type: ignore[attr-defined]
    ci[_S_PD] = ref.p_WD  # type: ignore[attr-defined]
    v, a, speed = ref.v_WD, ref.a_WD, ref.plate_speed_m_s  # type: ignore[attr-defined]
    if v is None:
        ci[CI_HAS_VD] = 0.0
    else:
        ci[CI_HAS_VD] = 1.0
        ci[_S_VD] = v
    if a is None:
        ci[CI_HAS_AD] = 0.0
    else:
        ci[CI_HAS_AD] = 1.0
        ci[_S_AD] = a
    ci[CI_YAW] = ref.yaw_rad  # type: ignore[attr-defined]
    ci[CI_PITCH] = ref.pitch_rad  # type: ignore[attr-defined]
    ci[CI_PLATE_TARGET] = ref.plate_target_m  # type: ignore[attr-defined]
    if speed is None:
        ci[CI_HAS_SPEED] = 0.0
    else:
        ci[CI_HAS_SPEED] = 1.0
        ci[CI_PLATE_SPEED] = speed
    ci[CI_MODE] = 1.0 if interaction else 0.0


def unpack(co: np.ndarray, x: list[float], t: float, mode: object) -> tuple[Command, Diagnostics]:
    """(Command, Diagnostics) of one output row; their arrays are views of ``co``.

    Args:
        co: (CO_SIZE,) output row (fresh per step: the views are the caller's).
        x: ``co.tolist()``.
        t: time of the step [s].
        mode: the :class:`~comshift.control.types.Mode` that ran.

    Returns:
        (command, diagnostics).
    """
    return Command(co[_S_OMEGA], x[CO_TILT], x[CO_PLATE]), Diagnostics(
        t, mode, co[_S_EP], co[_S_EV], co[_S_ER], co[_S_EW], co[_S_EI], co[_S_EPI],
        co[_S_FLAW], co[_S_FDW], co[_S_FDB], co[_S_GAMMA], x[CO_ROLL], x[CO_PITCH], x[CO_YAW],
        x[CO_TILT_RAW], x[CO_TILT], co[_S_LAM], co[_S_LAMC], co[_S_WRENCH], co[_S_RESID],
        x[CO_ROTOR_SAT] != 0.0, x[CO_TILT_SAT] != 0.0, x[CO_BLOCKED] != 0.0,
        x[CO_ROLL_LIM] != 0.0, x[CO_FROZEN] != 0.0, x[CO_BLEND], x[CO_D], co[_S_I],
    )
