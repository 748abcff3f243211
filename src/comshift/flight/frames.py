r"""PX4's frames <-> comshift's frames.

PX4 (``VehicleOdometry``, ``TrajectorySetpoint``): world frame **NED** (x north, y east, z down;
with ``POSE_FRAME_FRD`` the local frame has an arbitrary constant heading instead of north, z still
down), body frame **FRD** (x forward, y right, z down), attitude quaternion q = (w, x, y, z)
rotating FRD into NED (Hamilton, v_NED = R(q) v_FRD), body rates in FRD.

comshift (``docs/conventions.md``): world **W** z up, body **B** FLU (x forward, y left, z up),
v_W = R_WB v_B, quaternions (w, x, y, z).

The convention chosen: W = **NWU** (x_W = north, y_W = west, z_W = up) and B = FLU. Both are
PX4's frames turned by 180 deg about their x axis::

    T = diag(1, -1, -1)            (T = T^T = T^-1, det T = +1: the rotation by pi about x)
    p_W = T p_NED                  (north, west, up) = (x_N, -y_E, -z_D)
    v_B = T v_FRD                  (forward, left, up) = (x_F, -y_R, -z_D)
    R_WB = T R_NED_FRD T           [R_WB]_ij = s_i s_j [R_NED_FRD]_ij with s = (1, -1, -1)
    q_WB = q_T (x) q (x) q_T^-1 = (w, x, -y, -z)        with q_T = (0, 1, 0, 0)
    w_B = T w_FRD                  (p, -q, -r)
    (roll, pitch, yaw)_W = (roll, -pitch, -yaw)_NED     for R = Rz(yaw) Ry(pitch) Rx(roll)

so x_W is PX4's local x axis (north, or the FRD local frame's heading) and comshift's yaw is the
negative of PX4's: PX4 yaw +90 deg (nose east) is comshift yaw -90 deg (nose along -y_W, which is
east). Pitch nose-up is positive in PX4 and negative in comshift (Ry about a left axis). The same
T maps world vectors W <-> NED (positions, velocities, accelerations, forces) and body vectors
B <-> FRD (velocities, rates, forces, torques: T is a proper rotation, so pseudo-vectors map like
vectors). Every map is its own inverse, and NaN (PX4's "not set") passes through.

Derivative check: PX4's q' = 1/2 q (x) (0, w_FRD). Conjugating by the constant q_T gives
q_WB' = 1/2 q_WB (x) (0, T w_FRD), i.e. w_B = T w_FRD, the same map as for vectors.

All functions take arrays with any leading shape (``(..., 3)``, ``(..., 4)``, ``(..., 3, 3)``) and
return float64 arrays. Angles in radians, lengths in metres.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import jit
from comshift.model.rotations import quat_to_R_into

F64 = NDArray[np.float64]

#: T = diag(1, -1, -1): NED <-> W (NWU) and FRD <-> B (FLU), its own inverse.
T = np.diag([1.0, -1.0, -1.0])
_S = np.array([1.0, -1.0, -1.0])  # diagonal of T
_SS = np.outer(_S, _S)  # T R T = R * _SS elementwise
_QS = np.array([1.0, 1.0, -1.0, -1.0])  # (w, x, y, z) -> (w, x, -y, -z)

# VehicleOdometry.msg's velocity_frame values (equal to comshift.flight.px4_msgs's, tested there;
# repeated here so this module needs no cyclonedds).
_VELOCITY_FRAME_NED = 1
_VELOCITY_FRAME_FRD = 2
_VELOCITY_FRAME_BODY_FRD = 3


def _vec(v: ArrayLike) -> F64:
    a = np.asarray(v, dtype=float)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected shape (..., 3), got {a.shape}")
    return a


# ---- vectors ---------------------------------------------------------------------------------


def ned_to_world(v_ned: ArrayLike) -> F64:
    """World vector NED -> W (NWU): T v = (x, -y, -z).

    Args:
        v_ned: (..., 3) position [m], velocity [m/s], acceleration [m/s^2] or force [N] in NED.

    Returns:
        (..., 3) the same quantity in W.
    """
    return _vec(v_ned) * _S


def world_to_ned(v_w: ArrayLike) -> F64:
    """World vector W (NWU) -> NED: T v = (x, -y, -z) (the inverse of :func:`ned_to_world`).

    Args:
        v_w: (..., 3) position [m], velocity [m/s], acceleration [m/s^2] or force [N] in W.

    Returns:
        (..., 3) the same quantity in NED.
    """
    return _vec(v_w) * _S


def frd_to_flu(v_frd: ArrayLike) -> F64:
    """Body vector FRD -> B (FLU): T v = (x, -y, -z).

    Args:
        v_frd: (..., 3) body velocity [m/s], angular velocity [rad/s], force [N] or torque [N m]
            in FRD.

    Returns:
        (..., 3) the same quantity in B.
    """
    return _vec(v_frd) * _S


def flu_to_frd(v_flu: ArrayLike) -> F64:
    """Body vector B (FLU) -> FRD: T v = (x, -y, -z) (the inverse of :func:`frd_to_flu`).

    Args:
        v_flu: (..., 3) body velocity, angular velocity, force or torque in B.

    Returns:
        (..., 3) the same quantity in FRD.
    """
    return _vec(v_flu) * _S


# ---- attitude --------------------------------------------------------------------------------


def quat_ned_frd_to_world_body(q_ned_frd: ArrayLike) -> F64:
    """Attitude quaternion FRD-in-NED -> q_WB (B in W): (w, x, y, z) -> (w, x, -y, -z).

    q_WB = q_T (x) q (x) q_T^-1 with q_T = (0, 1, 0, 0), so R(q_WB) = T R(q) T.

    Args:
        q_ned_frd: (..., 4) scalar-first quaternion (PX4's ``q``).

    Returns:
        (..., 4) scalar-first q_WB (same norm and sign convention as the input).
    """
    q = np.asarray(q_ned_frd, dtype=float)
    if q.shape[-1:] != (4,):
        raise ValueError(f"expected shape (..., 4), got {q.shape}")
    return q * _QS


def quat_world_body_to_ned_frd(q_wb: ArrayLike) -> F64:
    """q_WB -> attitude quaternion FRD-in-NED: (w, x, y, z) -> (w, x, -y, -z) (self-inverse).

    Args:
        q_wb: (..., 4) scalar-first quaternion of B in W.

    Returns:
        (..., 4) scalar-first quaternion for PX4 (e.g. a mocap ``VehicleOdometry``).
    """
    return quat_ned_frd_to_world_body(q_wb)


def rotmat_ned_frd_to_world_body(R_ned_frd: ArrayLike) -> F64:
    """R_NED_FRD -> R_WB = T R_NED_FRD T, i.e. [R_WB]_ij = s_i s_j R_ij with s = (1, -1, -1).

    Args:
        R_ned_frd: (..., 3, 3) rotation, v_NED = R v_FRD.

    Returns:
        (..., 3, 3) R_WB, v_W = R_WB v_B.
    """
    R = np.asarray(R_ned_frd, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected shape (..., 3, 3), got {R.shape}")
    return R * _SS


def rotmat_world_body_to_ned_frd(R_wb: ArrayLike) -> F64:
    """R_WB -> R_NED_FRD = T R_WB T (the inverse of :func:`rotmat_ned_frd_to_world_body`).

    Args:
        R_wb: (..., 3, 3) rotation, v_W = R v_B.

    Returns:
        (..., 3, 3) R_NED_FRD.
    """
    return rotmat_ned_frd_to_world_body(R_wb)


def yaw_ned_to_world(yaw_ned: ArrayLike) -> F64:
    """PX4 yaw (about z down, from north toward east) -> comshift yaw: -yaw, wrapped to [-pi, pi).

    Args:
        yaw_ned: (...) [rad]; NaN stays NaN.

    Returns:
        (...) yaw about z_W [rad].
    """
    y = -np.asarray(yaw_ned, dtype=float)
    return (y + np.pi) % (2 * np.pi) - np.pi


def yaw_world_to_ned(yaw_w: ArrayLike) -> F64:
    """Comshift yaw (about z_W up) -> PX4 yaw (``TrajectorySetpoint.yaw``): -yaw, wrapped.

    Args:
        yaw_w: (...) [rad]; NaN stays NaN.

    Returns:
        (...) PX4 yaw [rad] in [-pi, pi).
    """
    return yaw_ned_to_world(yaw_w)


# ---- messages --------------------------------------------------------------------------------


class WorldState(NamedTuple):
    """Odometry in comshift's frames; arrays with the input's leading shape.

    Attributes:
        p_W: (..., 3) position of O_B in W [m].
        v_W: (..., 3) velocity in W [m/s].
        R_WB: (..., 3, 3) attitude, v_W = R_WB v_B.
        q_WB: (..., 4) attitude quaternion (w, x, y, z), normalised, w >= 0.
        w_B: (..., 3) body angular velocity in B [rad/s].
    """

    p_W: F64
    v_W: F64
    R_WB: F64
    q_WB: F64
    w_B: F64


def odometry_to_world(position: ArrayLike, q: ArrayLike, velocity: ArrayLike,
                      angular_velocity: ArrayLike, velocity_frame: int = _VELOCITY_FRAME_NED
                      ) -> WorldState:
    """``VehicleOdometry`` fields (NED / FRD) -> comshift's state in W and B.

    p_W = T position; R_WB = T R(q) T; w_B = T angular_velocity; v_W = T velocity for a world
    velocity frame (NED or world FRD), v_W = R_WB T velocity for ``VELOCITY_FRAME_BODY_FRD``, NaN
    for an unknown frame. Each sample through :func:`odometry_row_into` (the flight node's path).

    Args:
        position: (..., 3) [m] in the pose frame (NED or world FRD).
        q: (..., 4) FRD-in-pose-frame quaternion (w, x, y, z).
        velocity: (..., 3) [m/s] in ``velocity_frame``.
        angular_velocity: (..., 3) [rad/s] in body FRD.
        velocity_frame: ``VehicleOdometry.velocity_frame`` (one value for all samples).

    Returns:
        The :class:`WorldState`.
    """
    p, v, w = _vec(position), _vec(velocity), _vec(angular_velocity)
    qq = np.asarray(q, dtype=float)
    if qq.shape[-1:] != (4,):
        raise ValueError(f"expected shape (..., 4), got {qq.shape}")
    lead = np.broadcast_shapes(p.shape[:-1], qq.shape[:-1], v.shape[:-1], w.shape[:-1])
    rows = [np.broadcast_to(x, (*lead, x.shape[-1])).reshape(-1, x.shape[-1])
            for x in (p, qq, v, w)]
    out = np.empty((rows[0].shape[0], ODOMETRY_ROW))
    for k in range(out.shape[0]):
        odometry_row_into(rows[0][k], rows[1][k], rows[2][k], rows[3][k], int(velocity_frame),
                          out[k])
    out = out.reshape((*lead, ODOMETRY_ROW))
    return WorldState(out[..., 0:3], out[..., 3:6], out[..., 6:15].reshape((*lead, 3, 3)),
                      out[..., 15:19], out[..., 19:22])


#: Length of :func:`odometry_row_into`'s row: p_W, v_W, R_WB (row-major), q_WB, w_B.
ODOMETRY_ROW = 22


@jit
def odometry_row_into(position: np.ndarray, q: np.ndarray, velocity: np.ndarray,
                      angular_velocity: np.ndarray, velocity_frame: int,
                      out: np.ndarray) -> None:
    """One odometry sample (:func:`odometry_to_world`) into ``out`` (22,), compiled.

    ``out`` = p_W [0:3] m, v_W [3:6] m/s, R_WB [6:15] row-major, q_WB [15:19] (normalised,
    w >= 0), w_B [19:22] rad/s; the inputs are PX4's fields (float32 or float64 arrays).
    """
    qw, qx, qy, qz = float(q[0]), float(q[1]), -float(q[2]), -float(q[3])
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    s = 1.0 / n if qw >= 0.0 else -1.0 / n
    qw, qx, qy, qz = qw * s, qx * s, qy * s, qz * s
    out[15], out[16], out[17], out[18] = qw, qx, qy, qz
    quat_to_R_into(qw, qx, qy, qz, out[6:15])
    out[0], out[1], out[2] = position[0], -position[1], -position[2]
    vx, vy, vz = float(velocity[0]), -float(velocity[1]), -float(velocity[2])
    if velocity_frame == _VELOCITY_FRAME_BODY_FRD:
        for i in range(3):
            out[3 + i] = out[6 + 3 * i] * vx + out[7 + 3 * i] * vy + out[8 + 3 * i] * vz
    elif velocity_frame == _VELOCITY_FRAME_NED or velocity_frame == _VELOCITY_FRAME_FRD:
        out[3], out[4], out[5] = vx, vy, vz
    else:
        out[3] = out[4] = out[5] = math.nan
    out[19], out[20], out[21] = angular_velocity[0], -angular_velocity[1], -angular_velocity[2]


def _or_nan(v: ArrayLike | None, shape: tuple[int, ...]) -> F64:
    return np.full(shape, np.nan) if v is None else np.asarray(v, dtype=float)


def trajectory_setpoint_from_world(p_W: ArrayLike | None = None, v_W: ArrayLike | None = None,
                                   a_W: ArrayLike | None = None, yaw_W: ArrayLike | None = None,
                                   yawspeed_W: ArrayLike | None = None) -> dict[str, F64]:
    """A comshift set point (W, yaw about z up) -> ``TrajectorySetpoint`` fields (NED).

    position/velocity/acceleration = T (.)_W; yaw = -yaw_W (wrapped); yawspeed = -yawspeed_W.
    A quantity left None is NaN, PX4's "not controlled".

    Args:
        p_W: (3,) position [m] in W.
        v_W: (3,) velocity [m/s] in W.
        a_W: (3,) acceleration [m/s^2] in W (a feed-forward, gravity not included).
        yaw_W: Yaw about z_W [rad].
        yawspeed_W: Yaw rate about z_W [rad/s].

    Returns:
        ``position``, ``velocity``, ``acceleration``, ``jerk`` ((3,), jerk always NaN: PX4 logs it
        only), ``yaw`` and ``yawspeed`` (0-d), all NED, float64.
    """
    return {
        "position": world_to_ned(_or_nan(p_W, (3,))),
        "velocity": world_to_ned(_or_nan(v_W, (3,))),
        "acceleration": world_to_ned(_or_nan(a_W, (3,))),
        "jerk": np.full(3, np.nan),
        "yaw": yaw_world_to_ned(_or_nan(yaw_W, ())),
        "yawspeed": -_or_nan(yawspeed_W, ()),
    }
