"""Lateral CoM offset (``mass.com_y_m``, issue 24): closed forms on the model, both plants and
the controller; the default (0) is the paper's symmetric model exactly (the golden logs of
``tests/test_sim_loop.py`` hold it bit for bit)."""

import math

import numpy as np
import pytest

from comshift.errors import ComshiftInputError
from comshift.model.dynamics import body_accelerations, gravity_torque_B
from comshift.model.inertia import com_B, com_offset, inertia_diag
from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds, wrench_map
from comshift.params import load_params, with_overrides

P = load_params()
YC = 0.012  # 12 mm to the left (+y_B)
PY = with_overrides(P, {"mass.com_y_m": YC})
M, G = P.mass.total_kg, P.gravity_m_s2


def test_gravity_torque_is_the_cross_product_of_the_com_with_the_weight():
    rng = np.random.default_rng(4)
    for _ in range(10):
        R = rpy_to_R(*rng.uniform(-0.6, 0.6, 3))
        d, y, z = rng.uniform(-0.05, 0.05, 3)
        expect = np.cross([d, y, z], R.T @ [0.0, 0.0, -M * G])
        np.testing.assert_allclose(gravity_torque_B(R, d, M, G, z, y), expect, atol=1e-12)
    # level: a CoM to the left rolls the vehicle left side down, -m g y_c about x_B, nothing else
    np.testing.assert_allclose(gravity_torque_B(np.eye(3), 0.0, M, G, 0.0, YC),
                               [-M * G * YC, 0.0, 0.0], atol=1e-15)
    assert -M * G * YC == pytest.approx(-0.36729, abs=1e-5)  # 0.31 N m per centimetre
    # y_c = 0: exactly the planar torque
    R = rpy_to_R(0.2, -0.1, 0.4)
    np.testing.assert_array_equal(gravity_torque_B(R, 0.03, M, G, -0.02, 0.0),
                                  gravity_torque_B(R, 0.03, M, G, -0.02))


def test_body_accelerations_roll_at_g_y_c_over_i_xx():
    I = inertia_diag(0.0, P)
    _, w_dot = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(6), m=M,
                                  I_diag=I, d=0.0, g=G, y_c=YC)
    np.testing.assert_allclose(w_dot, [-M * G * YC / I[0], 0.0, 0.0], rtol=1e-12, atol=1e-15)


def test_schema_bounds_and_com():
    assert P.mass.com_y_m == 0.0
    np.testing.assert_allclose(com_B(0.18, PY), [float(com_offset(0.18, P)), YC, 0.0])
    for bad in (0.16, -0.2, 0.6):  # |y_c| < W = 0.16 m, and within 0.5 m
        with pytest.raises(ComshiftInputError, match=r"mass\.com_y_m"):
            with_overrides(P, {"mass.com_y_m": bad})
    with pytest.raises(ComshiftInputError, match=r"mass\.com_y_m"):
        with_overrides(P, {"mass.com_y_m": float("nan")})


def test_hover_speeds_hold_the_roll_moment():
    om = hover_speeds(PY, 0.0)
    w = wrench_map(0.0, PY) @ om**2
    np.testing.assert_allclose(w, [0, 0, M * G, M * G * YC, 0, 0], atol=1e-9)
    # the left rotors (2, 7 at +W; 3, 8 at +W) carry more: the roll moment over 2 W
    left = om[[1, 6, 2, 7]] ** 2 * P.rotor.k_t
    right = om[[0, 5, 3, 4]] ** 2 * P.rotor.k_t
    assert left.sum() - right.sum() == pytest.approx(M * G * YC / P.geometry.arm_y_m, rel=1e-9)


def test_reference_plant_rolls_at_m_g_y_c_over_i_xx_and_hover_speeds_hold_it():
    from comshift.sim.reference import ReferencePlant
    from comshift.sim.state import InitialState

    dt = 1e-3
    sym = hover_speeds(P, 0.0)
    plant = ReferencePlant(PY, dt, InitialState(omega=tuple(sym)))
    s = plant.step(sym, 0.0, 0.0)
    I_xx = P.inertia.ixx_kgm2
    assert s.w_WB_B[0] / dt == pytest.approx(-M * G * YC / I_xx, rel=1e-3)
    assert abs(s.w_WB_B[1]) < 1e-12 and abs(s.w_WB_B[2]) < 1e-12
    # the offset's own hover speeds hold it level
    om = hover_speeds(PY, 0.0)
    plant = ReferencePlant(PY, dt, InitialState(omega=tuple(om)))
    for _ in range(200):
        s = plant.step(om, 0.0, 0.0)
    assert np.abs(s.w_WB_B).max() < 1e-9
    # zero offset: the symmetric speeds hold it level
    plant = ReferencePlant(P, dt, InitialState(omega=tuple(sym)))
    for _ in range(200):
        s = plant.step(sym, 0.0, 0.0)
    assert np.abs(s.w_WB_B).max() < 1e-12


def test_mujoco_com_keyframe_and_roll_moment():
    mujoco = pytest.importorskip("mujoco")
    from comshift.model.rotations import quat_to_R
    from comshift.model.wrench import thrust_coefficients
    from comshift.sim.mujoco_model import build_mjcf

    m = mujoco.MjModel.from_xml_string(build_mjcf(PY))
    d = mujoco.MjData(m)
    body = m.body("airframe").id
    assert m.body_subtreemass[body] == pytest.approx(M)
    q = R_to_quat(rpy_to_R(0.1, -0.2, 0.3))
    for l in (0.0, 0.18):
        d.qpos[:] = 0
        d.qpos[0:3] = (0.2, -0.1, 1.0)
        d.qpos[3:7] = q
        d.qpos[m.jnt_qposadr[m.joint("plate").id]] = l
        mujoco.mj_forward(m, d)
        com = quat_to_R(d.qpos[3:7]).T @ (d.subtree_com[body] - d.qpos[0:3])
        np.testing.assert_allclose(com, com_B(l, PY), atol=1e-12)
    # the hover keyframe holds the roll moment
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc[:6]).max() < 1e-8
    # the symmetric thrusts leave -m g y_c about x_B: roll acceleration -m g y_c / I_xx (to the
    # uncompensated products of inertia)
    d.act[0:8] = thrust_coefficients(P) * hover_speeds(P, 0.0) ** 2
    mujoco.mj_forward(m, d)
    assert d.qacc[3] == pytest.approx(-M * G * YC / P.inertia.ixx_kgm2, rel=0.02)
    assert abs(d.qacc[4]) < 0.02 * abs(d.qacc[3])


@pytest.mark.parametrize("l", [0.0, 0.18])
def test_controller_cancels_the_offset_it_knows(l):
    from comshift.control import Controller, Mode, Reference
    from comshift.control.types import Estimate

    est = Estimate(p_WB=np.array([0.0, 0.0, 1.0]), R_WB=np.eye(3), v_WB_W=np.zeros(3),
                   w_WB_B=np.zeros(3), tilt_rad=0.0, plate_l_m=l)
    for params, expect in ((PY, M * G * YC), (P, 0.0)):
        ctrl = Controller(params)
        ctrl.reset(est, Mode.INTERACTION)
        cmd, diag = ctrl.step(0.0, est, Reference(mode=Mode.INTERACTION, p_WD=est.p_WB.copy()))
        assert diag.Gamma_des_B[0] == pytest.approx(expect, abs=1e-12)
        # the commanded wrench holds the model it knows still
        wrench = wrench_map(cmd.tilt_rad, params) @ cmd.omega_rad_s**2
        _, w_dot = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), wrench, m=M,
                                      I_diag=inertia_diag(l, params),
                                      d=float(com_offset(l, params)), g=G,
                                      y_c=params.mass.com_y_m)
        np.testing.assert_allclose(w_dot, 0.0, atol=1e-9)


def test_steady_roll_error_of_an_unknown_offset_is_m_g_y_c_over_k_r():
    """K_I,x = 0: the law's roll torque K_R,x e_R,x must hold m g y_c (level, at rest)."""
    k_r = P.control.K_R[0]
    e = M * G * YC / k_r
    assert math.degrees(e) == pytest.approx(4.21, abs=0.01)  # 3.5 deg per centimetre
