"""Low-level geometric attitude control (paper sec. "Low-level Geometric Attitude Control").

Lee et al. (2013) errors on SO(3) and the paper's eq. `torque` with erratum 2: the law cancels the
gravity torque of the displaced CoM, tau_g_B = (d e1) x (R_WB^T (-m g e3)), so Gamma_a* contains
-tau_g (the paper's "+G_ang" has the opposite sign convention and omits the mass).

    e_R = 0.5 vee(R_D^T R - R^T R_D)
    e_w = w - R^T R_D w_D
    e_I = int (e_w + c2 e_R) dt           (clamped component-wise; frozen while saturated)
    Gamma* = -K_R e_R - K_w e_w - K_I e_I + w x I(l) w - tau_g(l)
             - I(l) (S(w) R^T R_D w_D - R^T R_D w_D')

The controller tracks set-point attitudes: it passes w_D = 0 and w_D' = 0 (the desired attitude
comes from a force demand that is not differentiated, to keep measurement noise out of the torque).
The feed-forward terms are implemented and tested for callers that have a smooth R_D(t).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


def attitude_errors(
    R_WB: F64, R_WD: F64, w_WB_B: F64, w_WD_D: F64 | None = None
) -> tuple[F64, F64]:
    """Attitude and angular-velocity errors of Lee et al. (2013).

    Args:
        R_WB: (3, 3) measured attitude.
        R_WD: (3, 3) desired attitude.
        w_WB_B: (3,) measured angular velocity in B [rad/s].
        w_WD_D: (3,) desired angular velocity in D [rad/s]; None means zero.

    Returns:
        e_R: (3,) 0.5 vee(R_D^T R - R^T R_D) [-], zero at R = R_D; for a small rotation R = R_D
        exp(S(x)) it is x.
        e_w: (3,) w - R^T R_D w_D in B [rad/s].
    """
    M = R_WD.T @ R_WB  # R_D^T R; its transpose is R^T R_D
    (_, m01, m02), (m10, _, m12), (m20, m21, _) = M.tolist()
    e_R = np.array([0.5 * (m21 - m12), 0.5 * (m02 - m20), 0.5 * (m10 - m01)])
    if w_WD_D is None:
        e_w = np.array(w_WB_B, dtype=float)
    else:
        e_w = w_WB_B - M.T @ w_WD_D
    return e_R, e_w


def integrate_error(e_I: F64, e_w: F64, e_R: F64, *, c2: float, dt: float, limit: float) -> F64:
    """One forward-Euler step of e_I' = e_w + c2 e_R, clamped to [-limit, limit] per component.

    Args:
        e_I: (3,) integral error [rad].
        e_w: (3,) angular-velocity error [rad/s].
        e_R: (3,) attitude error [-].
        c2: weight of e_R [1/s].
        dt: step [s].
        limit: anti-windup bound on each component [rad].

    Returns:
        (3,) the new integral error (a new array).
    """
    i0, i1, i2 = e_I.tolist()
    w0, w1, w2 = e_w.tolist()
    r0, r1, r2 = e_R.tolist()
    lo = -limit
    return np.array(
        [
            min(max(i0 + dt * (w0 + c2 * r0), lo), limit),
            min(max(i1 + dt * (w1 + c2 * r1), lo), limit),
            min(max(i2 + dt * (w2 + c2 * r2), lo), limit),
        ]
    )


def attitude_torque(
    e_R: F64,
    e_w: F64,
    e_I: F64,
    w_WB_B: F64,
    I_diag: F64,
    tau_g_B: F64,
    *,
    K_R: F64,
    K_w: F64,
    K_I: F64,
    R_BD: F64 | None = None,
    w_WD_D: F64 | None = None,
    dw_WD_D: F64 | None = None,
) -> F64:
    """Desired actuation torque Gamma_a* about O_B in B (paper eq. `torque`, erratum 2).

    Args:
        e_R: (3,) attitude error [-].
        e_w: (3,) angular-velocity error in B [rad/s].
        e_I: (3,) integral error [rad].
        w_WB_B: (3,) measured angular velocity in B [rad/s].
        I_diag: (3,) principal inertia I(l) at the measured plate position [kg m^2].
        tau_g_B: (3,) gravity torque about O_B in B at the measured plate position [N m].
        K_R: (3,) diagonal attitude gain [N m].
        K_w: (3,) diagonal rate gain [N m s/rad].
        K_I: (3,) diagonal integral gain [N m/rad].
        R_BD: (3, 3) R_WB^T R_WD; needed only with a desired angular velocity.
        w_WD_D: (3,) desired angular velocity in D [rad/s]; None means zero.
        dw_WD_D: (3,) desired angular acceleration in D [rad/s^2]; None means zero.

    Returns:
        (3,) Gamma_a* in B [N m].
    """
    w0, w1, w2 = w_WB_B.tolist()
    i0, i1, i2 = I_diag.tolist()
    # w x (I w) for diagonal I, written out.
    gyro = np.array([(i2 - i1) * w1 * w2, (i0 - i2) * w2 * w0, (i1 - i0) * w0 * w1])
    gamma = gyro - tau_g_B - K_R * e_R - K_w * e_w - K_I * e_I
    if w_WD_D is not None or dw_WD_D is not None:
        if R_BD is None:
            raise ValueError("R_BD = R_WB^T R_WD is needed with a desired angular velocity")
        ff = np.zeros(3)
        if w_WD_D is not None:
            u0, u1, u2 = (R_BD @ w_WD_D).tolist()
            ff += np.array([w1 * u2 - w2 * u1, w2 * u0 - w0 * u2, w0 * u1 - w1 * u0])
        if dw_WD_D is not None:
            ff -= R_BD @ dw_WD_D
        gamma -= I_diag * ff
    return gamma
