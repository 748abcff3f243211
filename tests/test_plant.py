"""The reference plant against closed forms: free fall, hover, contact statics, actuators."""

import math

import numpy as np
import pytest

from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import load_params, with_overrides
from comshift.sim.actuators import MotorBank, PlateDrive, TiltServo
from comshift.sim.contact import Wall, WallContact
from comshift.sim.reference import InitialState, ReferencePlant

P = load_params()
DT = 1e-3


def test_free_fall_is_g():
    plant = ReferencePlant(P, DT, InitialState())
    for _ in range(500):
        s = plant.step(np.zeros(8), 0.0, 0.0)
    t = 0.5
    # motors start at zero: no thrust at all
    assert s.p_WB[2] == pytest.approx(1.0 - 0.5 * P.gravity_m_s2 * t**2, abs=1e-9)
    assert s.v_WB_W[2] == pytest.approx(-P.gravity_m_s2 * t, abs=1e-9)


@pytest.mark.parametrize("l", [0.0, 0.18])
def test_hover_holds_with_offset_com(l):
    om = hover_speeds(P, l)
    plant = ReferencePlant(P, DT, InitialState(omega=tuple(om), plate_l_m=l))
    for _ in range(2000):
        s = plant.step(om, 0.0, l)
    np.testing.assert_allclose(s.p_WB, [0, 0, 1], atol=1e-9)
    np.testing.assert_allclose(s.w_WB_B, 0, atol=1e-9)


def test_offset_com_without_compensation_pitches_nose_down():
    """Equal thrusts with the plate forward: gravity torque pitches the nose down (+pitch)."""
    om = hover_speeds(P, 0.0)
    plant = ReferencePlant(P, DT, InitialState(omega=tuple(om), plate_l_m=0.18))
    for _ in range(200):
        s = plant.step(om, 0.0, 0.18)
    assert s.w_WB_B[1] > 0.1
    d = P.com_ratio * 0.18
    # early angular acceleration matches m g d / I_yy(l)
    I_yy = 0.49 * 0.18**2 + 0.0538
    assert s.w_WB_B[1] == pytest.approx(P.mass.total_kg * P.gravity_m_s2 * d / I_yy * 0.2,
                                        rel=0.05)


def test_rotation_stays_orthonormal():
    om = hover_speeds(P, 0.0) * np.array([1.02, 0.99, 1.0, 1.01, 0.98, 1.0, 1.03, 0.97])
    q = R_to_quat(rpy_to_R(0.2, -0.1, 0.5))
    plant = ReferencePlant(P, DT, InitialState(omega=tuple(om), q_WB=tuple(q),
                                              w_WB_B=(0.5, -0.3, 1.0)))
    for _ in range(1000):
        s = plant.step(om, 0.3, 0.0)
    np.testing.assert_allclose(s.R_WB.T @ s.R_WB, np.eye(3), atol=1e-12)


def test_contact_force_closed_forms():
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    c = WallContact(wall, stiffness_n_m=3000.0, damping_ns_m=30.0, friction=0.4, v_eps_m_s=0.01)
    # tip 5 mm inside, at rest: f = k delta along -x_W (the wall pushes the vehicle back)
    f, fn = c.force_W(np.array([1.005, 0.0, 1.0]), np.zeros(3))
    assert fn == pytest.approx(15.0)
    np.testing.assert_allclose(f, [-15.0, 0, 0], atol=1e-12)
    # moving into the wall adds damping
    _, fn = c.force_W(np.array([1.005, 0.0, 1.0]), np.array([0.1, 0.0, 0.0]))
    assert fn == pytest.approx(15.0 + 3.0)
    # sliding up fast: friction mu f_n downward
    f, fn = c.force_W(np.array([1.005, 0.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    assert f[2] == pytest.approx(-0.4 * 15.0, rel=1e-4)
    # outside: nothing
    f, fn = c.force_W(np.array([0.99, 0.0, 1.0]), np.zeros(3))
    assert fn == 0.0 and not f.any()
    # rotated wall (yaw 90 deg faces -y_W)
    c2 = WallContact(Wall(p_W0=(0.0, 2.0, 0.0), yaw_rad=math.pi / 2), stiffness_n_m=1000.0,
                     damping_ns_m=0.0, friction=0.0)
    f, fn = c2.force_W(np.array([0.3, 2.01, 1.0]), np.zeros(3))
    np.testing.assert_allclose(f, [0, -10.0, 0], atol=1e-9)


def test_static_push_by_thrust_balances_foam():
    """Back rotors tilted give a forward force F_x; at rest against the wall f_n = F_x."""
    L0 = P.tip_x_m
    p = with_overrides(P, {"contact.friction": 0.0})
    contact = WallContact(Wall(p_W0=(1.0, 0.0, 0.0)), stiffness_n_m=3000.0, damping_ns_m=30.0,
                          friction=0.0)
    a = 0.4
    m, g = p.mass.total_kg, p.gravity_m_s2
    # thrust sums that balance weight and pitch at tilt a (d = 0): T_b cos a = T_f = m g / 2
    Tb, Tf = m * g / 2 / math.cos(a), m * g / 2
    lam = np.zeros(8)
    lam[[0, 1, 5, 6]] = Tf / 4 / p.rotor.k_t
    lam[[2, 3, 4, 7]] = Tb / 4 / p.rotor.k_t
    om = np.sqrt(lam)
    plant = ReferencePlant(p, DT, InitialState(p_WB=(1.0 - L0, 0.0, 1.0), omega=tuple(om),
                                              tilt_rad=a), contact)
    for _ in range(4000):
        s = plant.step(om, a, 0.0)
    assert s.f_n_N == pytest.approx(Tb * math.sin(a), rel=1e-3)
    assert s.p_WB[0] + L0 - 1.0 == pytest.approx(Tb * math.sin(a) / 3000.0, rel=1e-3)


def test_motor_lag_and_saturation():
    motors = MotorBank(P, DT, np.zeros(8))
    cmd = np.full(8, 500.0)
    cmd[0] = 5000.0  # beyond omega_max
    for _ in range(30):  # one time constant
        om = motors.step(cmd)
    assert om[1] == pytest.approx(500.0 * (1 - math.exp(-1)), rel=1e-9)
    assert om[0] == pytest.approx(P.rotor.omega_max_rad_s * (1 - math.exp(-1)), rel=1e-9)


def test_servo_rate_limit_and_range():
    servo = TiltServo(P, DT, 0.0)
    servo.step(1.0)
    assert servo.angle == pytest.approx(P.tilt.rate_limit_rad_s * DT)  # rate-limited first step
    for _ in range(5000):
        servo.step(3.0)
    assert servo.angle == pytest.approx(math.pi / 2)  # range end


def test_plate_rate_limit():
    plate = PlateDrive(P, DT, 0.0)
    for _ in range(1000):
        plate.step(0.18)
    assert plate.position == pytest.approx(P.plate.speed_m_s * 1.0)
    for _ in range(100):
        plate.step(0.18, speed_m_s=0.01, dt=DT)
    assert plate.position == pytest.approx(0.001 + 0.001)
