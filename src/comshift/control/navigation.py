"""Navigation (free-flight) mode: a geometric position controller in the style of Lee et al.

The paper flew PX4 in this mode; this is a stand-in with the same structure:

    F_W* = m a_D - K_p e_p - K_d e_v - K_i int(e_p) + m g e3
    b3_D = F_W* / |F_W*|  (tilted at most NAV_MAX_TILT_RAD from e3)
    R_D = Rz(psi*) Ry(theta*) Rx(phi*) with R_D e3 = b3_D        (heading from the yaw reference)
    F3* = F_W* . (R_WB e3),  F1* = 0,  back-rotor tilt 0

The heading is fixed by ZYX yaw rather than by Lee's projection of a b1 reference: both give the
same thrust axis, and the ZYX choice keeps yaw the same quantity in both modes, which makes the
mode switch exactly bumpless. The attitude law of :mod:`comshift.control.attitude` then gives
Gamma*.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

#: Largest angle between the desired thrust axis and e3 [rad] (PX4's MPC_TILTMAX_AIR default).
NAV_MAX_TILT_RAD = math.radians(45.0)
#: Anti-windup bound of the position integral as a force, per axis, in units of m g [-].
NAV_INTEGRAL_FORCE_FRACTION = 0.25


def navigation_force_W(
    e_p_W: F64,
    e_v_W: F64,
    e_pI_W: F64,
    a_WD_W: F64 | None,
    *,
    m: float,
    g: float,
    K_p: F64,
    K_d: F64,
    K_i: F64,
) -> F64:
    """F_W* = m a_D - K_p e_p - K_d e_v - K_i int(e_p) + m g e3.

    Args:
        e_p_W: (3,) position error p_WB - p_WD in W [m].
        e_v_W: (3,) velocity error in W [m/s].
        e_pI_W: (3,) integral of e_p_W [m s].
        a_WD_W: (3,) feed-forward acceleration in W [m/s^2]; None means zero.
        m: total mass [kg].
        g: gravity magnitude, positive [m/s^2].
        K_p: (3,) diagonal position gain [N/m].
        K_d: (3,) diagonal velocity gain [N s/m].
        K_i: (3,) diagonal integral gain [N/(m s)].

    Returns:
        (3,) desired actuation force in W [N].
    """
    F = -(K_p * e_p_W) - K_d * e_v_W - K_i * e_pI_W
    if a_WD_W is not None:
        F += m * a_WD_W
    F[2] += m * g
    return F


def thrust_direction_attitude(
    F_W: F64, yaw: float, max_tilt: float = NAV_MAX_TILT_RAD
) -> tuple[float, float]:
    """Roll and pitch that point z_B along a force demand, for a given yaw.

    Solves Rz(yaw) Ry(pitch) Rx(roll) e3 = b3 with b3 = F_W / |F_W|, after limiting the angle
    between b3 and e3 to ``max_tilt``. A zero demand gives level attitude.

    Args:
        F_W: (3,) force demand in W [N].
        yaw: psi* [rad].
        max_tilt: largest angle between b3 and e3 [rad], in (0, pi/2).

    Returns:
        (roll, pitch) [rad]; a +x_W demand at yaw 0 gives positive pitch, a +y_W demand
        negative roll.
    """
    f1, f2, f3 = F_W.tolist()
    sy, cy = math.sin(yaw), math.cos(yaw)
    # The demand in the yawed frame Rz(yaw)^T F_W.
    u1 = cy * f1 + sy * f2
    u2 = -sy * f1 + cy * f2
    u3 = f3
    h = math.hypot(u1, u2)
    if math.atan2(h, u3) > max_tilt:
        s = math.sin(max_tilt) / h
        u1, u2, u3 = u1 * s, u2 * s, math.cos(max_tilt)
    pitch = math.atan2(u1, u3)
    roll = math.atan2(-u2, math.hypot(u1, u3))
    return roll, pitch


def collective_thrust(F_W: F64, R_WB: F64) -> float:
    """F3* = F_W . (R_WB e3): the demand projected on the measured thrust axis [N].

    Args:
        F_W: (3,) force demand in W [N].
        R_WB: (3, 3) measured attitude.

    Returns:
        Body-z force demand [N].
    """
    return float(F_W[0] * R_WB[0, 2] + F_W[1] * R_WB[1, 2] + F_W[2] * R_WB[2, 2])
