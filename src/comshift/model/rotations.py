"""Rotation helpers: skew/vee, ZYX roll-pitch-yaw, scalar-first quaternions (w, x, y, z).

All functions take and return NumPy arrays; angles in radians. ``R_WB`` maps vectors expressed in
B to W: ``v_W = R_WB @ v_B``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def skew(a: ArrayLike) -> F64:
    """S(a): (3,) -> (3, 3) with S(a) b = a x b."""
    x, y, z = np.asarray(a, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def cross3(a: F64, b: F64) -> F64:
    """A x b for two (3,) arrays, written out (np.cross costs ~15x more on 3-vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def vee(S: ArrayLike) -> F64:
    """Inverse of :func:`skew` for a (3, 3) matrix: returns (S[2,1], S[0,2], S[1,0])."""
    M = np.asarray(S, dtype=float)
    return np.array([M[2, 1], M[0, 2], M[1, 0]])


def rpy_to_R(roll: float, pitch: float, yaw: float) -> F64:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll), (3, 3) (paper eq. `f_a_w`)."""
    # math on floats: ~10x cheaper than NumPy ufuncs on scalars (per-step path)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def R_to_rpy(R: ArrayLike) -> F64:
    """(roll, pitch, yaw) [rad] of R_WB = Rz Ry Rx; pitch in [-pi/2, pi/2]."""
    M = np.asarray(R, dtype=float)
    pitch = -np.arcsin(np.clip(M[2, 0], -1.0, 1.0))
    roll = np.arctan2(M[2, 1], M[2, 2])
    yaw = np.arctan2(M[1, 0], M[0, 0])
    return np.array([roll, pitch, yaw])


def quat_to_R(q: ArrayLike) -> F64:
    """Rotation matrix (3, 3) of a unit quaternion q = (w, x, y, z)."""
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def R_to_quat(R: ArrayLike) -> F64:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (3, 3) (Shepperd's method)."""
    M = np.asarray(R, dtype=float)
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    i = int(np.argmax([tr, M[0, 0], M[1, 1], M[2, 2]]))
    if i == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
    elif i == 1:
        s = 2.0 * np.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
        q = [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
    elif i == 2:
        s = 2.0 * np.sqrt(1.0 - M[0, 0] + M[1, 1] - M[2, 2])
        q = [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - M[0, 0] - M[1, 1] + M[2, 2])
        q = [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
    out = np.array(q)
    return out if out[0] >= 0 else -out


def quat_derivative(q: ArrayLike, w_B: ArrayLike) -> F64:
    """dq/dt (4,) for body angular velocity w_B (3,) [rad/s]: q' = 0.5 q (x) (0, w_B)."""
    qw, qx, qy, qz = np.asarray(q, dtype=float)
    wx, wy, wz = np.asarray(w_B, dtype=float)
    return 0.5 * np.array(
        [
            -qx * wx - qy * wy - qz * wz,
            qw * wx + qy * wz - qz * wy,
            qw * wy - qx * wz + qz * wx,
            qw * wz + qx * wy - qy * wx,
        ]
    )
