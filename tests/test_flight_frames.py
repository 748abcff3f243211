"""comshift.flight.frames: PX4's NED/FRD <-> comshift's W (NWU) / B (FLU).

Known poses have their expected W/B values written out by hand; random rotations check the
round trips and the formulas; the body rates are checked against the quaternion derivative.
"""

from __future__ import annotations

import numpy as np
import pytest

from comshift.flight import frames as fr
from comshift.model.rotations import R_to_quat, quat_to_R, rpy_to_R

C30, S30 = np.cos(np.pi / 6), np.sin(np.pi / 6)
C20, S20 = np.cos(np.pi / 9), np.sin(np.pi / 9)
H = np.sqrt(0.5)

# (name, PX4 quaternion FRD-in-NED, expected R_WB written out, expected q_WB, comshift yaw)
POSES = [
    ("level, nose north", [1, 0, 0, 0], np.eye(3), [1, 0, 0, 0], 0.0),
    # PX4 yaw +90 deg: nose east. In W (y = west) the nose x_B is (0, -1, 0), the left wing
    # y_B points north (1, 0, 0); comshift yaw is -90 deg.
    ("yaw 90 deg, nose east", [H, 0, 0, H],
     [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], [H, 0, 0, -H], -np.pi / 2),
    # PX4 yaw -90 deg: nose west = +y_W; left wing south (-1, 0, 0); comshift yaw +90 deg.
    ("yaw -90 deg, nose west", [H, 0, 0, -H],
     [[0, -1, 0], [1, 0, 0], [0, 0, 1]], [H, 0, 0, H], np.pi / 2),
    # PX4 pitch +30 deg (nose up): nose x_B = (cos 30, 0, +sin 30) in W (z up), z_B tilts back
    # to (-sin 30, 0, cos 30): R_WB = Ry(-30 deg).
    ("pitch 30 deg nose up", [np.cos(np.pi / 12), 0, np.sin(np.pi / 12), 0],
     [[C30, 0, -S30], [0, 1, 0], [S30, 0, C30]], [np.cos(np.pi / 12), 0, -np.sin(np.pi / 12), 0],
     0.0),
    # PX4 pitch -30 deg (nose down): nose (cos 30, 0, -sin 30) in W: R_WB = Ry(+30 deg).
    ("pitch 30 deg nose down", [np.cos(np.pi / 12), 0, -np.sin(np.pi / 12), 0],
     [[C30, 0, S30], [0, 1, 0], [-S30, 0, C30]], [np.cos(np.pi / 12), 0, np.sin(np.pi / 12), 0],
     0.0),
    # PX4 roll +20 deg (right wing down): left wing y_B = (0, cos 20, +sin 20) in W (up), z_B
    # (thrust) leans right, to the east = -y_W: (0, -sin 20, cos 20). R_WB = Rx(+20 deg).
    ("roll 20 deg right", [np.cos(np.pi / 18), np.sin(np.pi / 18), 0, 0],
     [[1, 0, 0], [0, C20, -S20], [0, S20, C20]], [np.cos(np.pi / 18), np.sin(np.pi / 18), 0, 0],
     0.0),
]


@pytest.mark.parametrize(("name", "q_px4", "R_expected", "q_expected", "yaw_w"), POSES,
                         ids=[p[0] for p in POSES])
def test_known_poses(name, q_px4, R_expected, q_expected, yaw_w):
    q_wb = fr.quat_ned_frd_to_world_body(q_px4)
    np.testing.assert_allclose(q_wb, q_expected, atol=1e-12)
    R_wb = quat_to_R(q_wb)
    np.testing.assert_allclose(R_wb, R_expected, atol=1e-12)
    np.testing.assert_allclose(fr.rotmat_ned_frd_to_world_body(quat_to_R(q_px4)),
                               R_expected, atol=1e-12)
    # comshift's yaw of R_WB = Rz Ry Rx and back to PX4.
    np.testing.assert_allclose(np.arctan2(R_wb[1, 0], R_wb[0, 0]), yaw_w, atol=1e-12)
    np.testing.assert_allclose(fr.quat_world_body_to_ned_frd(q_wb), q_px4, atol=1e-12)
    np.testing.assert_allclose(fr.rotmat_world_body_to_ned_frd(R_wb), quat_to_R(q_px4),
                               atol=1e-12)


def test_vectors_by_hand():
    # 1 m north, 2 m east, 3 m up -> (north, west, up) = (1, -2, 3)
    np.testing.assert_array_equal(fr.ned_to_world([1.0, 2.0, -3.0]), [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(fr.world_to_ned([1.0, -2.0, 3.0]), [1.0, 2.0, -3.0])
    # body rates p, q, r (roll right, pitch up, yaw clockwise seen from above) -> (p, -q, -r)
    np.testing.assert_array_equal(fr.frd_to_flu([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])
    # thrust up in FLU is -z in FRD
    np.testing.assert_array_equal(fr.flu_to_frd([0.0, 0.0, 30.6]), [0.0, 0.0, -30.6])
    # any leading shape, no loop
    v = np.arange(24.0).reshape(2, 4, 3)
    np.testing.assert_array_equal(fr.ned_to_world(v)[1, 2], v[1, 2] * [1, -1, -1])
    with pytest.raises(ValueError):
        fr.ned_to_world([1.0, 2.0])


def test_yaw_maps():
    np.testing.assert_allclose(fr.yaw_ned_to_world([0.0, np.pi / 2, -np.pi / 2, 3.0]),
                               [0.0, -np.pi / 2, np.pi / 2, -3.0])
    np.testing.assert_allclose(fr.yaw_world_to_ned(-np.pi / 2 - 2 * np.pi), np.pi / 2)
    assert np.isnan(fr.yaw_world_to_ned(np.nan))


def test_odometry_to_world_by_hand():
    # PX4: nose east, 1 m north, 2 m east, 3 m up, flying forward 1 m/s (body FRD), yawing right.
    s = fr.odometry_to_world([1.0, 2.0, -3.0], [H, 0, 0, H], [1.0, 0.0, 0.0], [0.0, 0.0, 0.5],
                             velocity_frame=3)
    np.testing.assert_allclose(s.p_W, [1.0, -2.0, 3.0])
    np.testing.assert_allclose(s.v_W, [0.0, -1.0, 0.0], atol=1e-12)  # east = -y_W
    np.testing.assert_allclose(s.R_WB, [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(s.q_WB, [H, 0, 0, -H], atol=1e-12)
    np.testing.assert_allclose(s.w_B, [0.0, 0.0, -0.5])  # clockwise from above: negative about z up
    # same velocity given in NED
    s2 = fr.odometry_to_world([1.0, 2.0, -3.0], [H, 0, 0, H], [0.0, 1.0, 0.0], [0.0, 0.0, 0.5],
                              velocity_frame=1)
    np.testing.assert_allclose(s2.v_W, s.v_W, atol=1e-12)
    s3 = fr.odometry_to_world([0.0, 0.0, 0.0], [1, 0, 0, 0], [1.0, 0.0, 0.0], [0.0] * 3,
                              velocity_frame=0)
    assert np.isnan(s3.v_W).all()


def test_trajectory_setpoint_from_world_by_hand():
    sp = fr.trajectory_setpoint_from_world(p_W=[1.0, -2.0, 3.0], v_W=[0.5, 0.0, 0.0],
                                           yaw_W=-np.pi / 2)
    np.testing.assert_array_equal(sp["position"], [1.0, 2.0, -3.0])
    np.testing.assert_array_equal(sp["velocity"], [0.5, 0.0, 0.0])
    np.testing.assert_allclose(sp["yaw"], np.pi / 2)
    assert np.isnan(sp["acceleration"]).all() and np.isnan(sp["jerk"]).all()
    assert np.isnan(sp["yawspeed"])
    assert fr.trajectory_setpoint_from_world(yawspeed_W=0.3)["yawspeed"] == -0.3


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_random_rotations_formulas_and_round_trips():
    q = _random_quats(2000)
    R = quat_to_R(q)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    R_wb = fr.rotmat_ned_frd_to_world_body(R)
    np.testing.assert_allclose(R_wb, fr.T @ R @ fr.T, atol=1e-15)  # R_WB = T R_NED_FRD T
    np.testing.assert_allclose(quat_to_R(fr.quat_ned_frd_to_world_body(q)), R_wb,
                               atol=1e-12)
    np.testing.assert_allclose(fr.rotmat_world_body_to_ned_frd(R_wb), R, atol=1e-15)
    np.testing.assert_array_equal(fr.quat_world_body_to_ned_frd(fr.quat_ned_frd_to_world_body(q)),
                                  q)
    # R_to_quat inverts quat_to_R up to the sign of q
    q2 = R_to_quat(R)
    np.testing.assert_allclose(np.abs(np.sum(q2 * q, axis=1)), 1.0, atol=1e-12)
    assert (q2[:, 0] >= 0).all()
    # a vector: mapping then rotating equals rotating then mapping
    v = np.random.default_rng(1).normal(size=(2000, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", R_wb, fr.frd_to_flu(v)),
                               fr.ned_to_world(np.einsum("nij,nj->ni", R, v)), atol=1e-12)
    # odometry and back
    p = np.random.default_rng(2).normal(size=(2000, 3))
    s = fr.odometry_to_world(p, q, v, v)
    np.testing.assert_allclose(fr.world_to_ned(s.p_W), p, atol=1e-15)
    np.testing.assert_allclose(fr.flu_to_frd(s.w_B), v, atol=1e-15)
    np.testing.assert_allclose(np.abs(np.sum(fr.quat_world_body_to_ned_frd(s.q_WB) * q, axis=1)),
                               1.0, atol=1e-12)


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_euler_angles_roll_kept_pitch_and_yaw_negated():
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi], (50, 3)):
        R_px4 = _rz(yaw) @ _ry(pitch) @ _rx(roll)  # PX4's Euler convention (ZYX, NED/FRD)
        np.testing.assert_allclose(fr.rotmat_ned_frd_to_world_body(R_px4),
                                   rpy_to_R(roll, -pitch, -yaw), atol=1e-12)


def _qmul(a, b):
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)


def _qexp(w, dt):  # quaternion of the rotation w * dt (body frame increment)
    a = np.linalg.norm(w, axis=-1, keepdims=True) * dt
    axis = w / np.linalg.norm(w, axis=-1, keepdims=True)
    return np.concatenate([np.cos(a / 2), axis * np.sin(a / 2)], -1)


def test_angular_velocity_matches_quaternion_derivative():
    """PX4 attitude integrated with its body rate w_FRD, converted to R_WB(t): the rate that
    R_WB^T dR_WB/dt shows is frd_to_flu(w_FRD)."""
    q = _random_quats(500, seed=4)
    w_frd = np.random.default_rng(5).normal(size=(500, 3))
    dt = 1e-5
    q_plus = _qmul(q, _qexp(w_frd, dt))
    q_minus = _qmul(q, _qexp(w_frd, -dt))
    R = quat_to_R(fr.quat_ned_frd_to_world_body(q))
    dR = (quat_to_R(fr.quat_ned_frd_to_world_body(q_plus))
          - quat_to_R(fr.quat_ned_frd_to_world_body(q_minus))) / (2 * dt)
    S = np.swapaxes(R, -1, -2) @ dR  # = skew(w_B)
    w_b = np.stack([S[:, 2, 1], S[:, 0, 2], S[:, 1, 0]], -1)
    np.testing.assert_allclose(w_b, fr.frd_to_flu(w_frd), atol=1e-6)
    # and the analytic form: q_WB' = 1/2 q_WB (x) (0, w_B)
    dq = (fr.quat_ned_frd_to_world_body(q_plus) - fr.quat_ned_frd_to_world_body(q_minus)) / (2 * dt)
    zero_w = np.concatenate([np.zeros((500, 1)), fr.frd_to_flu(w_frd)], -1)
    np.testing.assert_allclose(dq, 0.5 * _qmul(fr.quat_ned_frd_to_world_body(q), zero_w),
                               atol=1e-6)
