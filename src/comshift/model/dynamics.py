"""Gravity torque and the body-frame equations of motion (paper eq. `dyn_model`, errata 1-3).

Translational: m (v' + w x v) = F_a + F_C - m g R_WB^T e3, with v = v_WB_B (velocity of O_B in B).
Rotational about O_B: I w' + w x I w = Gamma_a + tau_g + Gamma_C, with the gravity torque of the
displaced CoM tau_g = (d e1) x (R_WB^T (-m g e3)) (erratum 2). As in the paper, the plate's own
dynamics and the coupling of the offset CoM into the translational equation are neglected.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.model.rotations import cross3

F64 = NDArray[np.float64]


def gravity_torque_B(R_WB: ArrayLike, d: float, m: float, g: float) -> F64:
    """tau_g_B: (3,) gravity torque about O_B in B [N m] for CoM offset d along x_B [m].

    Equal to (d e1) x (R_WB^T (-m g e3)) = m g d (0, R[2,2], -R[2,1]). Level hover with d > 0
    gives +m g d about y_B (nose down).
    """
    R = np.asarray(R_WB, dtype=float)
    mgd = m * g * d
    return np.array([0.0, mgd * R[2, 2], -mgd * R[2, 1]])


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

    Returns:
        v'_B (3,) [m/s^2] and w'_B (3,) [rad/s^2].
    """
    R = np.asarray(R_WB, dtype=float)
    v = np.asarray(v_B, dtype=float)
    w = np.asarray(w_B, dtype=float)
    u = np.asarray(wrench_B, dtype=float)
    I = np.asarray(I_diag, dtype=float)
    v_dot = u[:3] / m - cross3(w, v) - g * R[2, :]
    w_dot = (u[3:] + gravity_torque_B(R, d, m, g) - cross3(w, I * w)) / I
    return v_dot, w_dot
