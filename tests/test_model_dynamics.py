"""Invariants of the rigid-body model that catch missing terms and frame errors.

Torque-free motion conserves the world-frame angular momentum R I w and the kinetic energy; a
ballistic body's world velocity falls at g whatever it spins. Dropping w x I w, w x v, or
integrating the quaternion with world-frame rates breaks at least one of them.
"""

import numpy as np
import pytest

from comshift.model.dynamics import body_accelerations, gyroscopic_torque
from comshift.model.inertia import inertia_diag
from comshift.model.rotations import R_to_quat, quat_to_R, rpy_to_R
from comshift.params import load_params
from comshift.sim.reference import InitialState, ReferencePlant

P = load_params()


def test_gyroscopic_torque_is_w_cross_I_w():
    """The one w x I w of the plant, the controller and the observer (model.dynamics)."""
    I, w = np.array([0.04, 0.05, 0.08]), np.array([1.5, -2.0, 3.0])
    np.testing.assert_allclose(gyroscopic_torque(*I, *w), np.cross(w, I * w), rtol=1e-15)
    assert gyroscopic_torque(0.05, 0.05, 0.05, *w) == pytest.approx((0.0, 0.0, 0.0), abs=1e-17)


def spinning_plant(w0, v0=(0.0, 0.0, 0.0), rpy=(0.3, -0.2, 0.5)):
    q = R_to_quat(rpy_to_R(*rpy))
    return ReferencePlant(P, 1e-3, InitialState(q_WB=tuple(q), w_WB_B=tuple(w0),
                                               v_WB_W=tuple(v0)))


def test_torque_free_motion_conserves_momentum_and_energy():
    w0 = np.array([1.5, -2.0, 3.0])  # rad/s, far from any principal axis
    plant = spinning_plant(w0)
    I = inertia_diag(0.0, P)
    s = plant.state
    h0 = s.R_WB @ (I * s.w_WB_B)
    e0 = 0.5 * s.w_WB_B @ (I * s.w_WB_B)
    for _ in range(2000):
        s = plant.step(np.zeros(8), 0.0, 0.0)
    h = s.R_WB @ (I * s.w_WB_B)
    np.testing.assert_allclose(h, h0, atol=1e-8)
    assert 0.5 * s.w_WB_B @ (I * s.w_WB_B) == pytest.approx(e0, rel=1e-9)
    assert np.linalg.norm(s.w_WB_B - w0) > 0.1  # it did precess: the test is not trivial


def test_ballistic_world_velocity_ignores_the_spin():
    v0 = np.array([1.0, -0.5, 2.0])
    plant = spinning_plant([0.8, -1.2, 2.0], v0=v0)
    for _ in range(1000):
        s = plant.step(np.zeros(8), 0.0, 0.0)
    np.testing.assert_allclose(s.v_WB_W, v0 - [0, 0, P.gravity_m_s2 * 1.0], atol=1e-8)
    p_expected = np.array([0.0, 0.0, 1.0]) + v0 * 1.0 - [0, 0, 0.5 * P.gravity_m_s2]
    np.testing.assert_allclose(s.p_WB, p_expected, atol=1e-8)


def test_constant_body_rate_rotates_like_the_matrix_exponential():
    from scipy.linalg import expm

    from comshift.model.rotations import skew

    w = np.array([0.0, 0.0, 2.0])  # about a principal axis: stays constant
    plant = spinning_plant(w)
    R0 = plant.state.R_WB.copy()
    for _ in range(500):
        s = plant.step(np.zeros(8), 0.0, 0.0)
    np.testing.assert_allclose(s.R_WB, R0 @ expm(skew(w) * 0.5), atol=1e-9)


def test_body_accelerations_against_world_frame_newton_euler():
    rng = np.random.default_rng(5)
    m, g = P.mass.total_kg, P.gravity_m_s2
    I = inertia_diag(0.1, P)
    for _ in range(10):
        R = quat_to_R(R_to_quat(rpy_to_R(*rng.uniform(-1, 1, 3))))
        v, w, u = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6) * 5
        v_dot, w_dot = body_accelerations(R, v, w, u, m=m, I_diag=I, d=0.0, g=g)
        # world frame: d/dt (R v) = R (v' + w x v) = R F / m - g e3
        np.testing.assert_allclose(R @ (v_dot + np.cross(w, v)), R @ u[:3] / m - [0, 0, g],
                                   atol=1e-12)
        # world frame: d/dt (R I w) = R (I w' + w x I w) = R Gamma
        np.testing.assert_allclose(R @ (I * w_dot + np.cross(w, I * w)), R @ u[3:], atol=1e-12)
