"""High-level selective impedance control (paper sec. "High-level Selective Impedance Control").

Eq. `impedance` with errata 1 and 3 (g is a positive number, the world-frame Coriolis term is
dropped):

    F_W* = m a_D - D e_v - K e_p + m g e3,     e_p = p_WB - p_WD,  e_v = v_WB_W - v_WD

which gives the closed loop m e_v' + D e_v + K e_p = F_C_W of eq. `close_loop`. The vehicle has no
body-y force, so the demand is realised by the roll angle: with theta*, psi* the pitch and yaw
references, eq. `desired_roll` and the two equations after it give phi*, F1* and F3* such that

    Rz(psi*) Ry(theta*) Rx(phi*) [F1*, 0, F3*]^T = F_W*.

The controller limits the roll to ROLL_MAX_RAD (the paper states its angles in (-90, 90) deg)
and computes it from a vertical demand of at least MIN_VERTICAL_FRACTION m g: a demand with a
negative vertical part, e.g. after a large downward step with K_z = 80 N/m, would otherwise make
the paper's formula command phi* = +-180 deg.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

#: Roll limit of the interaction law [rad] (as the navigation tilt limit).
ROLL_MAX_RAD = math.radians(45.0)
#: Floor of the vertical demand used for the roll, as a fraction of m g [-].
MIN_VERTICAL_FRACTION = 0.1


def impedance_force_W(
    e_p_W: F64,
    e_v_W: F64,
    a_WD_W: F64 | None,
    *,
    m: float,
    g: float,
    K_p: F64,
    D: F64,
) -> F64:
    """F_W* = m a_D - D e_v - K e_p + m g e3 (paper eq. `impedance`, errata 1 and 3).

    Args:
        e_p_W: (3,) position error p_WB - p_WD in W [m].
        e_v_W: (3,) velocity error v_WB_W - v_WD in W [m/s].
        a_WD_W: (3,) feed-forward acceleration in W [m/s^2]; None means zero.
        m: total mass [kg].
        g: gravity magnitude, positive [m/s^2].
        K_p: (3,) diagonal stiffness K in W [N/m].
        D: (3,) diagonal damping in W [N s/m].

    Returns:
        (3,) desired actuation force in W [N].
    """
    F = -(D * e_v_W) - K_p * e_p_W
    if a_WD_W is not None:
        F += m * a_WD_W
    F[2] += m * g
    return F


def force_to_roll_and_body_force(
    F_W: F64,
    pitch: float,
    yaw: float,
    max_roll: float | None = None,
    min_vertical: float = 0.0,
) -> tuple[float, float, float, bool]:
    """Desired roll and body force for a world-force demand (eq. `desired_roll` and after).

    With the paper's formula phi* = atan2(num, den), where den is the demand's component along
    the pitched vertical. Without ``max_roll`` this is exact for any demand; a demand with
    den < 0 then gives |phi*| > pi/2, a command to fly upside down. With ``max_roll`` the roll
    is phi* = clamp(atan2(num, max(den, min_vertical)), +-max_roll), continuous in the demand
    for ``min_vertical`` > 0, and F3* is the projection of the demand on the resulting thrust
    axis, clipped at 0: the closest force the vehicle can produce upright. Where neither bound
    acts both forms agree exactly.

    Args:
        F_W: (3,) desired actuation force in W [N].
        pitch: theta* [rad] (the pitch reference).
        yaw: psi* [rad] (the yaw reference).
        max_roll: roll limit in (0, pi/2) [rad]; None for the unlimited paper formula.
        min_vertical: floor of den used for the roll when ``max_roll`` is given [N].

    Returns:
        (phi*, F1*, F3*, limited): roll [rad], body-x force [N], body-z force [N] >= 0, and
        whether a bound acted. Unlimited, Rz(yaw) Ry(pitch) Rx(phi*) [F1*, 0, F3*] = F_W.
    """
    f1, f2, f3 = F_W.tolist()
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    num = sy * f1 - cy * f2
    den = sp * cy * f1 + sp * sy * f2 + cp * f3
    F1 = cp * cy * f1 + cp * sy * f2 - sp * f3
    if max_roll is not None:
        phi = math.atan2(num, max(den, min_vertical))
        if den < min_vertical or abs(phi) > max_roll:
            phi = min(max(phi, -max_roll), max_roll)
            return phi, F1, max(num * math.sin(phi) + den * math.cos(phi), 0.0), True
    return math.atan2(num, den), F1, math.hypot(num, den), False
