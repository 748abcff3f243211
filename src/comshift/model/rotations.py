"""Rotation helpers: skew/vee, ZYX roll-pitch-yaw, scalar-first quaternions (w, x, y, z).

Angles in radians. ``R_WB`` maps vectors expressed in B to W: ``v_W = R_WB @ v_B``.

The ``*_into`` functions are the one implementation of each formula, written for the hot code
(:mod:`comshift.jit`: compiled, or interpreted under ``COMSHIFT_JIT=0``): scalars in, a flat
row-major (9,) matrix or a slice of a row out. The array functions below them wrap them for
Python callers.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import ijit, jit

F64 = NDArray[np.float64]


@ijit
def rpy_to_R_into(roll: float, pitch: float, yaw: float, R: np.ndarray) -> None:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll) into ``R`` (9,), row-major (paper eq. `f_a_w`)."""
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


@jit
def rotate_rpy_rows_into(rpy: np.ndarray, v_B: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = R_WB(rpy[i]) v_B`` for every row: one vector of B seen at n attitudes.

    Args:
        rpy: (n, 3) roll, pitch, yaw [rad] (Z-Y-X, :func:`rpy_to_R_into`).
        v_B: (3,) the vector in B.
        out: (n, 3) the vector in W, written.
    """
    R = np.empty(9)
    for i in range(rpy.shape[0]):
        rpy_to_R_into(rpy[i, 0], rpy[i, 1], rpy[i, 2], R)
        for a in range(3):
            out[i, a] = R[3 * a] * v_B[0] + R[3 * a + 1] * v_B[1] + R[3 * a + 2] * v_B[2]


@ijit
def R_to_rpy_into(R: np.ndarray, out: np.ndarray, k: int) -> None:
    """(roll, pitch, yaw) [rad] of R (9,), row-major, into ``out[k:k + 3]``; pitch in [-pi/2, pi/2].

    Inverse of :func:`rpy_to_R_into` (R = Rz Ry Rx).
    """
    m20 = R[6]
    if m20 < -1.0:
        m20 = -1.0
    if m20 > 1.0:
        m20 = 1.0
    out[k + 1] = -math.asin(m20)
    out[k] = math.atan2(R[7], R[8])
    out[k + 2] = math.atan2(R[3], R[0])


@ijit
def quat_to_R_into(w: float, x: float, y: float, z: float, R: np.ndarray) -> None:
    """Rotation matrix of the unit quaternion (w, x, y, z) into ``R`` (9,), row-major."""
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
def geodesic_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle [rad] of the rotation between Ra and Rb, both (9,) row-major: the attitude error.

    acos((trace(Ra^T Rb) - 1) / 2), the argument clamped to [-1, 1].
    """
    tr = 0.0
    for j in range(3):
        tr += Ra[j] * Rb[j] + Ra[3 + j] * Rb[3 + j] + Ra[6 + j] * Rb[6 + j]
    c = 0.5 * (tr - 1.0)
    c = -1.0 if -1.0 > c else c
    c = 1.0 if 1.0 < c else c
    return math.acos(c)


@ijit
def quat_rate_into(qw: float, qx: float, qy: float, qz: float, w0: float, w1: float, w2: float,
                   out: np.ndarray, k: int) -> None:
    """dq/dt = 0.5 q (x) (0, w_B) into ``out[k:k + 4]`` for q = (w, x, y, z), w_B [rad/s]."""
    out[k] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    out[k + 1] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    out[k + 2] = 0.5 * (qw * w1 - qx * w2 + qz * w0)
    out[k + 3] = 0.5 * (qw * w2 + qx * w1 - qy * w0)


def skew(a: ArrayLike) -> F64:
    """S(a): (3,) -> (3, 3) with S(a) b = a x b."""
    x, y, z = np.asarray(a, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(S: ArrayLike) -> F64:
    """Inverse of :func:`skew` for a (3, 3) matrix: returns (S[2,1], S[0,2], S[1,0])."""
    M = np.asarray(S, dtype=float)
    return np.array([M[2, 1], M[0, 2], M[1, 0]])


def rpy_to_R(roll: float, pitch: float, yaw: float) -> F64:
    """R_WB = Rz(yaw) Ry(pitch) Rx(roll), (3, 3) (paper eq. `f_a_w`)."""
    R = np.empty(9)
    rpy_to_R_into(float(roll), float(pitch), float(yaw), R)
    return R.reshape(3, 3)


def R_to_rpy(R: ArrayLike) -> F64:
    """(roll, pitch, yaw) [rad] of R_WB = Rz Ry Rx, (3, 3); pitch in [-pi/2, pi/2]."""
    out = np.empty(3)
    R_to_rpy_into(np.ascontiguousarray(R, dtype=float).reshape(9), out, 0)
    return out


def quat_to_R(q: ArrayLike) -> F64:
    """Rotation matrices of scalar-first quaternions, normalised first (PX4 sends float32).

    Args:
        q: (4,) or (..., 4) (w, x, y, z), non-zero.

    Returns:
        (3, 3) or (..., 3, 3) R with v_parent = R v_child (Hamilton convention, as PX4).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"expected shape (..., 4), got {q.shape}")
    rows = (q / np.linalg.norm(q, axis=-1, keepdims=True)).reshape(-1, 4)
    R = np.empty((len(rows), 9))
    for k, (w, x, y, z) in enumerate(rows.tolist()):
        quat_to_R_into(w, x, y, z, R[k])
    return R.reshape((*q.shape[:-1], 3, 3))


def R_to_quat(R: ArrayLike) -> F64:
    """Scalar-first unit quaternions (w >= 0) of rotation matrices (Shepperd's method).

    Args:
        R: (3, 3) or (..., 3, 3) rotation matrices.

    Returns:
        (4,) or (..., 4) (w, x, y, z) with w >= 0.
    """
    M = np.asarray(R, dtype=float)
    if M.shape[-2:] != (3, 3):
        raise ValueError(f"expected shape (..., 3, 3), got {M.shape}")
    tr = M[..., 0, 0] + M[..., 1, 1] + M[..., 2, 2]
    # 4 w^2, 4 x^2, 4 y^2, 4 z^2: the root of the largest is the well-conditioned one.
    cand = np.stack([1 + tr, 1 + 2 * M[..., 0, 0] - tr, 1 + 2 * M[..., 1, 1] - tr,
                     1 + 2 * M[..., 2, 2] - tr], -1)
    i = np.argmax(cand, axis=-1)[..., None]
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, i, -1)[..., 0], 1e-300))
    d = M - np.swapaxes(M, -1, -2)  # antisymmetric part: 4 w (x, y, z) at (2,1), (0,2), (1,0)
    a = M + np.swapaxes(M, -1, -2)  # symmetric part: 4 (xy, xz, yz) off the diagonal
    d21, d02, d10 = d[..., 2, 1], d[..., 0, 2], d[..., 1, 0]
    a01, a02, a12 = a[..., 0, 1], a[..., 0, 2], a[..., 1, 2]
    options = np.stack([
        np.stack([0.25 * s, d21 / s, d02 / s, d10 / s], -1),
        np.stack([d21 / s, 0.25 * s, a01 / s, a02 / s], -1),
        np.stack([d02 / s, a01 / s, 0.25 * s, a12 / s], -1),
        np.stack([d10 / s, a02 / s, a12 / s, 0.25 * s], -1),
    ], -2)
    q = np.take_along_axis(options, i[..., None], -2)[..., 0, :]
    return np.where(q[..., :1] < 0, -q, q)
