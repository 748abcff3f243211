"""Gravity torque and the body-frame equations of motion (paper eq. `dyn_model`, errata 1-3).

Translational: m (v' + w x v) = F_a + F_C - m g R_WB^T e3, with v = v_WB_B (velocity of O_B in B).
Rotational about O_B: I w' + w x I w = Gamma_a + tau_g + Gamma_C, with the gravity torque of the
displaced CoM tau_g = (d e1) x (R_WB^T (-m g e3)) = m g d (0, R[2,2], -R[2,1]) (erratum 2), plus
the terms of the CoM's height z_c (``vertical.com_z_m``) and of its lateral offset y_c
(``mass.com_y_m``, the paper's "not symmetric" mass distribution; :func:`gravity_torque_xyz`).
A lateral offset adds -m g y_c R[2,2] about x_B (level: a roll moment -m g y_c) and
+m g y_c R[2,0] about z_B. As in
the paper, the plate's own dynamics and the coupling of the offset CoM into the translational
equation are neglected.

:func:`gravity_torque_xyz` and :func:`gyroscopic_torque` are the one implementation of tau_g and
w x I w (hot code, see :mod:`comshift.jit`): the reference plant (:func:`body_accel_into`), the
controller and the wrench observer call them, and :func:`gravity_torque_B` and
:func:`body_accelerations` wrap them for Python callers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import ijit

F64 = NDArray[np.float64]


@ijit
def gyroscopic_torque(I0: float, I1: float, I2: float, w0: float, w1: float,
                      w2: float) -> tuple[float, float, float]:
    """The gyroscopic term w x I w [N m] of a principal inertia diag(I0, I1, I2) and a rate w."""
    Iw0, Iw1, Iw2 = I0 * w0, I1 * w1, I2 * w2
    return w1 * Iw2 - w2 * Iw1, w2 * Iw0 - w0 * Iw2, w0 * Iw1 - w1 * Iw0


@ijit
def gravity_torque_xyz(mgd: float, mgz: float, R: np.ndarray,
                       mgy: float = 0.0) -> tuple[float, float, float]:
    """tau_g (x, y, z) [N m] about O_B in B of the weight at the CoM (d, y_c, z_c).

    tau_g = (d e1 + y_c e2 + z_c e3) x (R_WB^T (-m g e3)) (erratum 2, with the CoM's height and
    lateral offset). With y_c = 0 the lateral terms are not formed, so the result is bit for bit
    the planar one.

    Args:
        mgd: m g d [N m].
        mgz: m g z_c, weight times the CoM's height along z_B [N m].
        R: (9,) R_WB, row-major.
        mgy: m g y_c, weight times the CoM's lateral offset along y_B [N m] (``mass.com_y_m``).
    """
    tx, ty, tz = mgz * R[7], mgd * R[8] - mgz * R[6], -mgd * R[7]
    if mgy != 0.0:
        tx -= mgy * R[8]
        tz += mgy * R[6]
    return tx, ty, tz


@ijit
def body_accel_into(R: np.ndarray, x: np.ndarray, u0: float, u1: float, u2: float, u3: float,
                    u4: float, u5: float, m: float, I: np.ndarray, d: float, zc: float,
                    g: float, out: np.ndarray, k: int, yc: float = 0.0) -> None:
    """(v'_B, w'_B) into ``out[k:k + 6]`` (eq. `dyn_model` with errata 1-3).

    Args:
        R: (9,) R_WB, row-major.
        x: rigid-body state (13,): p_WB (3), q_WB (4), v_WB_B (3) [m/s], w_WB_B (3) [rad/s].
        u0: total non-gravity force along x_B [N] (actuation plus contact); u1, u2 along y_B,
            z_B; u3..u5 the torque about O_B in B [N m].
        u1: see u0.
        u2: see u0.
        u3: see u0.
        u4: see u0.
        u5: see u0.
        m: total mass [kg].
        I: (3,) principal inertia [kg m^2].
        d: CoM offset along x_B [m].
        zc: CoM height along z_B [m] (``vertical.com_z_m``; 0 in the paper).
        g: gravity magnitude [m/s^2].
        out: written at ``k..k+5``: v'_B [m/s^2], w'_B [rad/s^2].
        k: offset in ``out``.
        yc: CoM lateral offset along y_B [m] (``mass.com_y_m``; 0 in the paper).
    """
    v0, v1, v2 = x[7], x[8], x[9]
    w0, w1, w2 = x[10], x[11], x[12]
    out[k] = u0 / m - (w1 * v2 - w2 * v1) - g * R[6]
    out[k + 1] = u1 / m - (w2 * v0 - w0 * v2) - g * R[7]
    out[k + 2] = u2 / m - (w0 * v1 - w1 * v0) - g * R[8]
    tgx, tgy, tgz = gravity_torque_xyz(m * g * d, m * g * zc, R, m * g * yc)
    gy0, gy1, gy2 = gyroscopic_torque(I[0], I[1], I[2], w0, w1, w2)
    out[k + 3] = (u3 + tgx - gy0) / I[0]
    out[k + 4] = (u4 + tgy - gy1) / I[1]
    out[k + 5] = (u5 + tgz - gy2) / I[2]


def gravity_torque_B(R_WB: ArrayLike, d: float, m: float, g: float, z_c: float = 0.0,
                     y_c: float = 0.0) -> F64:
    """tau_g_B: (3,) gravity torque about O_B in B [N m] for the CoM at (d, y_c, z_c) in B [m].

    Equal to (d e1 + y_c e2 + z_c e3) x (R_WB^T (-m g e3)). Level hover with d > 0 gives +m g d
    about y_B (nose down); a CoM below O_B (z_c < 0) gives m g z_c sin(theta) about y_B at pitch
    theta, restoring (a pendulum of stiffness m g |z_c|); a CoM to the left (y_c > 0) gives
    -m g y_c about x_B when level (negative roll: the heavy left side goes down).
    """
    R = np.ascontiguousarray(R_WB, dtype=float).reshape(9)
    return np.array(gravity_torque_xyz(m * g * d, m * g * z_c, R, m * g * y_c))


def body_accelerations(
    R_WB: ArrayLike,
    v_B: ArrayLike,
    w_B: ArrayLike,
    wrench_B: ArrayLike,
    *,
    m: float,
    I_diag: ArrayLike,
    d: float,
    g: float,
    z_c: float = 0.0,
    y_c: float = 0.0,
) -> tuple[F64, F64]:
    """(v'_B, w'_B) from eq. `dyn_model` with errata.

    Args:
        R_WB: (3, 3) attitude.
        v_B: (3,) velocity of O_B expressed in B [m/s].
        w_B: (3,) angular velocity of B relative to W, in B [rad/s].
        wrench_B: (6,) total non-gravity wrench on the vehicle [F; Gamma] in B, torque about O_B
            (actuation plus contact) [N, N m].
        m: total mass [kg].
        I_diag: (3,) principal inertia [kg m^2].
        d: CoM offset along x_B [m].
        g: gravity magnitude [m/s^2].
        z_c: CoM height along z_B [m].
        y_c: CoM lateral offset along y_B [m].

    Returns:
        v'_B (3,) [m/s^2] and w'_B (3,) [rad/s^2].
    """
    x = np.zeros(13)
    x[7:10] = v_B
    x[10:13] = w_B
    out = np.empty(6)
    u = np.asarray(wrench_B, dtype=float).tolist()
    body_accel_into(np.ascontiguousarray(R_WB, dtype=float).reshape(9), x, *u, float(m),
                    np.asarray(I_diag, dtype=float), float(d), float(z_c), float(g), out, 0,
                    float(y_c))
    return out[:3], out[3:]
