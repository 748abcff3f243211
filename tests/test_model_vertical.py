"""Vertical geometry (params.vertical): heights of the CoM, rotors, plate and tip along z_B.

Closed forms on the analytic model (moment arms of the wrench map, gravity torque, the CoM),
the reference plant and MuJoCo; the defaults (0) are the paper's planar model exactly.
"""

import math

import numpy as np
import pytest

from comshift.model.dynamics import body_accelerations, gravity_torque_B
from comshift.model.inertia import com_B
from comshift.model.rotations import rpy_to_R
from comshift.model.wrench import (
    IS_BACK,
    params_rotor_positions,
    rotor_axes,
    thrust_coefficients,
    wrench_map,
)
from comshift.params import load_params, with_overrides

P = load_params()
V = {"vertical.com_z_m": -0.05, "vertical.rotor_front_z_m": 0.03,
     "vertical.rotor_back_z_m": 0.06, "vertical.plate_z_m": -0.04, "vertical.tip_z_m": -0.02}
PV = with_overrides(P, V)


def test_defaults_are_planar():
    for a in (0.0, 0.4, -1.0):
        np.testing.assert_array_equal(wrench_map(a, P, vertical=True), wrench_map(a, P))
    assert not params_rotor_positions(P)[:, 2].any()
    np.testing.assert_array_equal(com_B(0.1, P), [P.com_ratio * 0.1, 0.0, 0.0])


def test_wrench_map_moment_arms_include_the_heights():
    """Each column: k_t,i (u_i; r_i x u_i) + drag, r_i with its height (independent cross)."""
    r = params_rotor_positions(PV)
    assert r[IS_BACK, 2] == pytest.approx(0.06) and r[~IS_BACK, 2] == pytest.approx(0.03)
    k_t = thrust_coefficients(PV)
    for a in (0.0, 0.5, -0.8):
        u = rotor_axes(a)
        H = wrench_map(a, PV, vertical=True)
        drag = (PV.rotor.k_b * np.array([(-1.0) ** i for i in range(1, 9)]))[:, None] * u
        expect = np.vstack([(k_t[:, None] * u).T, (k_t[:, None] * np.cross(r, u) + drag).T])
        np.testing.assert_allclose(H, expect, rtol=1e-12, atol=1e-18)
        # the planar map differs only in Gamma_y, by z_back F_x of the back rotors
        dH = H - wrench_map(a, PV)
        np.testing.assert_allclose(dH[[0, 1, 2, 3, 5]], 0.0, atol=1e-18)
        np.testing.assert_allclose(dH[4], 0.06 * H[0] * IS_BACK, rtol=1e-12, atol=1e-18)


def test_gravity_torque_of_a_high_or_low_com():
    m, g = PV.mass.total_kg, PV.gravity_m_s2
    for rpy in ((0.1, -0.2, 0.3), (0.0, 0.05, 0.0), (-0.3, 0.0, 1.0)):
        R = rpy_to_R(*rpy)
        c = np.array([0.04, 0.0, -0.05])
        np.testing.assert_allclose(gravity_torque_B(R, 0.04, m, g, -0.05),
                                   np.cross(c, R.T @ [0.0, 0.0, -m * g]), atol=1e-12)
    # pendulum: a CoM 5 cm below O_B restores pitch with stiffness m g |z_c|
    th = 1e-3
    tau = gravity_torque_B(rpy_to_R(0.0, th, 0.0), 0.0, m, g, -0.05)
    assert tau[1] / th == pytest.approx(-m * g * 0.05, rel=1e-6)
    _, w_dot = body_accelerations(rpy_to_R(0.0, th, 0.0), np.zeros(3), np.zeros(3), np.zeros(6),
                                  m=m, I_diag=(0.0444, 0.0538, 0.0795), d=0.0, g=g, z_c=-0.05)
    assert w_dot[1] == pytest.approx(-m * g * 0.05 * math.sin(th) / 0.0538, rel=1e-9)


def test_push_above_the_contact_gives_the_static_torque_f_dz():
    """Back rotors z_b above O_B push with F1 = f; the tip at z_T takes f back: the net pitch
    torque of the pair about O_B is f (z_b - z_T), nothing else in it."""
    from comshift.sim.contact import Wall
    from comshift.sim.reference import BODY, PLANT_STATE, contact_wrench, reference_config

    z_b, z_T = PV.vertical.rotor_back_z_m, PV.vertical.tip_z_m
    a = 0.5
    lam = np.zeros(8)
    lam[IS_BACK] = 7.0 / (4 * np.sin(a) * PV.rotor.k_t)  # F1 = 7 N from the back rotors
    u = wrench_map(a, PV, vertical=True) @ lam
    f = u[0]
    assert f == pytest.approx(7.0)
    # the tip pressed into the wall with the same force (level vehicle, no anchors)
    k = PV.contact.stiffness_n_m
    x = BODY.zeros()
    BODY.pack(x, p_WB=(1.0 + f / k - PV.tip_x_m, 0.0, 1.0 - z_T), q_WB=(1.0, 0.0, 0.0, 0.0))
    fc, tau = np.zeros(3), np.zeros(3)
    fn = contact_wrench(reference_config(PV, 1e-3, Wall(p_W0=(1.0, 0.0, 0.0))),
                        PLANT_STATE.zeros(), np.eye(3).ravel(), x, fc, tau)
    assert fn == pytest.approx(f, rel=1e-9)
    # torques about O_B: thrust's pitch part from F1 (z_b f) plus the tip's (-z_T f); the rest of
    # the rotor torque (L (T_b cos a - T_f)) is the planar one
    planar = wrench_map(a, PV) @ lam
    assert u[4] - planar[4] + tau[1] == pytest.approx(f * (z_b - z_T), rel=1e-9)
    assert 7.0 * (z_b - z_T) == pytest.approx(0.56)


def test_reference_plant_free_pendulum_period():
    """Rotors off, gravity off in effect (free fall): nothing; with a CoM below O_B and thrust
    along z_B equal to the weight, a small pitch oscillates at sqrt(m g |z_c| / I_yy)."""
    from comshift.model.rotations import R_to_quat
    from comshift.model.wrench import hover_speeds
    from comshift.sim.reference import ReferencePlant
    from comshift.sim.state import InitialState

    p = with_overrides(P, {"vertical.com_z_m": -0.05})
    om = hover_speeds(p, 0.0)
    th0 = 0.01
    plant = ReferencePlant(p, 1e-3, InitialState(q_WB=tuple(R_to_quat(rpy_to_R(0, th0, 0))),
                                                  omega=tuple(om)))
    w = math.sqrt(p.mass.total_kg * p.gravity_m_s2 * 0.05 / p.inertia.iyy0_kgm2)
    T = 2 * math.pi / w
    n = round(T / 2 / 1e-3)  # half a period: the pitch has swung to -th0
    for _ in range(n):
        s = plant.step(om, 0.0, 0.0)
    pitch = -math.asin(s.R_WB[2, 0])
    assert pitch == pytest.approx(-th0, rel=0.02)


def test_mujoco_vertical_layout_com_and_wrench():
    mujoco = pytest.importorskip("mujoco")
    from comshift.model.rotations import quat_to_R
    from comshift.sim.mujoco_model import build_mjcf

    m = mujoco.MjModel.from_xml_string(build_mjcf(PV))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    k_t = thrust_coefficients(PV)
    body = m.body("airframe").id
    for _ in range(5):
        a = rng.uniform(-1.2, 1.2)
        thrust = rng.uniform(0, 10, 8)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        d.qpos[:] = 0
        d.qpos[0:3] = (0.2, -0.1, 1.0)
        d.qpos[3:7] = q
        d.qpos[m.jnt_qposadr[m.joint("tilt").id]] = a
        d.act[0:8] = thrust
        mujoco.mj_forward(m, d)
        R = quat_to_R(q)
        w_B = wrench_map(a, PV, vertical=True) @ (thrust / k_t)
        np.testing.assert_allclose(d.qfrc_actuator[0:3], R @ w_B[:3], atol=1e-9)
        np.testing.assert_allclose(d.qfrc_actuator[3:6], w_B[3:], atol=1e-9)
        # the CoM at (0, 0, z_c) in B at l = 0
        com = R.T @ (d.subtree_com[body] - d.qpos[0:3])
        np.testing.assert_allclose(com, com_B(0.0, PV), atol=1e-12)
    # the tip geom sits at the tip's height
    tip = m.body("tip").id
    d.qpos[3:7] = (1, 0, 0, 0)
    mujoco.mj_forward(m, d)
    assert d.xpos[tip][2] - d.qpos[2] == pytest.approx(PV.vertical.tip_z_m)
