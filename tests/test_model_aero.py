"""Rotor aerodynamics (comshift.model.aero): coaxial pairs, battery sag, wake and wall effects.

Closed forms against the one implementation, the two plants against each other, and the plant's
and the controller's copies kept apart.
"""

import math

import numpy as np
import pytest

from comshift.control.law import allocation_factors
from comshift.model.aero import (
    LOWER_OF_PAIR,
    aero_config,
    drag_coefficients,
    rotor_factors_into,
    thrust_ceiling,
    thrust_coefficients,
)
from comshift.model.wrench import rotor_positions, wrench_map
from comshift.params import load_params, with_overrides
from comshift.sim.contact import Wall, WallContact
from comshift.sim.reference import PLANT_WORK, ReferencePlant
from comshift.sim.state import InitialState

P = load_params()
PAIRS = {"aero.pair_efficiency": [0.9, 0.8, 0.7, 0.6],
         "aero.pair_drag_factor": [1.1, 1.2, 1.3, 0.5]}


def test_lower_rotor_of_each_pair():
    # pairs (1,6), (2,7), (3,8), (4,5) share a position; the lower one is 6, 7, 8, 5
    pos = rotor_positions(P.geometry.arm_x_m, P.geometry.arm_y_m)
    for j, (upper, lower) in enumerate(((1, 6), (2, 7), (3, 8), (4, 5))):
        assert LOWER_OF_PAIR[j] == lower - 1
        np.testing.assert_array_equal(pos[upper - 1], pos[lower - 1])


def test_pair_coefficients_enter_the_wrench_map_column_by_column():
    p = with_overrides(P, {**PAIRS, "rotor.coaxial_efficiency": 0.95})
    k_t, k_b = p.rotor.k_t, p.rotor.k_b
    H = wrench_map(0.0, p)
    expect_t = np.full(8, k_t)
    expect_b = np.full(8, k_b)
    for j, lower in enumerate((6, 7, 8, 5)):
        expect_t[lower - 1] = k_t * 0.95 * PAIRS["aero.pair_efficiency"][j]
        expect_b[lower - 1] = k_b * PAIRS["aero.pair_drag_factor"][j]
    # at a = 0 every axis is z_B: F_z column = k_t,i, Gamma_z column = (-1)^i k_b,i
    np.testing.assert_allclose(H[2], expect_t, rtol=1e-15)
    np.testing.assert_allclose(H[5], [(-1) ** i * expect_b[i - 1] for i in range(1, 9)],
                               rtol=1e-12)
    np.testing.assert_allclose(thrust_coefficients(p), expect_t, rtol=1e-15)
    np.testing.assert_allclose(drag_coefficients(p), expect_b, rtol=1e-15)
    # the defaults are the ideal rotor
    np.testing.assert_array_equal(thrust_coefficients(P), np.full(8, P.rotor.k_t))
    np.testing.assert_array_equal(drag_coefficients(P), np.full(8, P.rotor.k_b))


def test_allocation_factors_hold_with_pair_factors():
    """The controller's P(a) N(a) factorisation is exact for any per-pair model it believes in."""
    p = with_overrides(P, PAIRS)
    allocation_factors(p)  # raises if H(a) != P(a) N(a) at any tilt


def test_plant_and_controller_copies_are_apart():
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    setup = resolve(push_scenario(), sets={"controller.aero.pair_efficiency": [0.8] * 4})
    np.testing.assert_array_equal(thrust_coefficients(setup.plant_params), np.full(8, P.rotor.k_t))
    assert thrust_coefficients(setup.controller_params)[LOWER_OF_PAIR] == pytest.approx(
        [0.8 * P.rotor.k_t] * 4)


def test_battery_sag_ceiling_closed_form():
    p = with_overrides(P, {"aero.battery_sag_per_s": 0.01, "aero.battery_sag_floor": 0.8})
    ac = aero_config(p, rotor_positions(0.135, 0.16))
    assert thrust_ceiling(ac, 0, 0.0) == 1.0
    assert thrust_ceiling(ac, 0, 10.0) == pytest.approx(0.9)
    assert thrust_ceiling(ac, 0, 100.0) == pytest.approx(0.8)


def _factors(p, tilt, p_WB, R, wall=None):
    ac = aero_config(p, rotor_positions(p.geometry.arm_x_m, p.geometry.arm_y_m),
                     None if wall is None else wall.n_W, None if wall is None else wall.p_W0)
    out = np.zeros(8)
    rotor_factors_into(ac, 0, tilt, np.asarray(p_WB, float), 0, np.asarray(R, float).ravel(), 0,
                       out, 0)
    return out


def test_wake_loss_on_the_back_rotors_only():
    p = with_overrides(P, {"aero.wake_loss": 0.2})
    f = _factors(p, 0.5, [0, 0, 1], np.eye(3))
    back = [2, 3, 4, 7]
    np.testing.assert_allclose(f[back], 1 - 0.2 * math.sin(0.5) ** 2, rtol=1e-15)
    np.testing.assert_array_equal(np.delete(f, back), 1.0)
    np.testing.assert_array_equal(_factors(p, 0.0, [0, 0, 1], np.eye(3)), 1.0)


def test_wall_effect_is_the_ground_effect_form_at_the_rotor_distance():
    g, R_prop = 0.7, P.aero.rotor_radius_m
    p = with_overrides(P, {"aero.wall_effect_gain": g})
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    L = P.geometry.arm_x_m
    x_B = 0.3  # O_B; front rotors at x = x_B + L, the wall at 1 m
    d = 1.0 - (x_B + L)
    f = _factors(p, 0.0, [x_B, 0.0, 1.0], np.eye(3), wall)
    front = [0, 1, 5, 6]
    np.testing.assert_allclose(f[front], 1.0 / (1.0 - g * (R_prop / (4 * d)) ** 2), rtol=1e-14)
    np.testing.assert_array_equal(np.delete(f, front), 1.0)
    # yawed by 90 deg the front rotors sit at y = +-W beside O_B: distance 1 - x_B - (-+)W...
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    f = _factors(p, 0.0, [x_B, 0.0, 1.0], Rz, wall)
    W = P.geometry.arm_y_m
    for i, y in zip((0, 1), (-W, W), strict=True):  # rotor (L, y) goes to (x_B - y, L)
        d_i = 1.0 - (x_B - y)
        assert f[i] == pytest.approx(1.0 / (1.0 - g * (R_prop / (4 * d_i)) ** 2), rel=1e-14)
    # no wall: no effect; a rotor closer than R / 2 is capped at R / 4 d = 1/2
    np.testing.assert_array_equal(_factors(p, 0.0, [x_B, 0, 1], np.eye(3)), 1.0)
    f = _factors(p, 0.0, [1.0 - L - 0.01, 0.0, 1.0], np.eye(3), wall)
    assert f[0] == pytest.approx(1.0 / (1.0 - g / 4))


def test_reference_plant_saturates_at_the_sagging_ceiling():
    p = with_overrides(P, {"aero.battery_sag_per_s": 0.1, "aero.battery_sag_floor": 0.5})
    dt = 1e-3
    plant = ReferencePlant(p, dt, InitialState(omega=(500.0,) * 8))
    omax = p.rotor.omega_max_rad_s
    for _ in range(2000):  # commands far above the ceiling; 2 s = 67 motor time constants
        s = plant.step(np.full(8, 2 * omax), 0.0, 0.0)
    ceiling = 1 - 0.1 * (s.t - dt)  # the last step's ceiling, at its start
    np.testing.assert_allclose(s.omega, omax * math.sqrt(ceiling), rtol=2e-3)
    assert s.thrust_ceiling == pytest.approx(1 - 0.1 * s.t)


@pytest.mark.parametrize("over", [
    {"aero.wake_loss": 0.3},
    {"aero.wall_effect_gain": 1.0},
    {"aero.battery_sag_per_s": 0.2, "aero.battery_sag_floor": 0.5, **PAIRS},
])
def test_both_plants_apply_the_same_rotor_factors(over):
    """The same commands and state on both plants: the same factors and thrusts reach the rotors.

    Statically (after the motor lags settle) the reference plant's thrust k_t,i f_i Omega_i^2
    equals MuJoCo's actuator force.
    """
    pytest.importorskip("mujoco")
    from comshift.sim.mujoco_plant import MujocoPlant

    p = with_overrides(P, over)
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    dt = 1e-3
    init = InitialState(p_WB=(0.9 - p.tip_x_m, 0.0, 1.0), tilt_rad=0.4, omega=(600.0,) * 8)
    ref = ReferencePlant(p, dt, init, WallContact(wall, stiffness_n_m=3000.0, damping_ns_m=30.0,
                                                  friction=0.4))
    mj = MujocoPlant(p, dt, init, wall)
    cmd = np.array([900.0, 950.0, 800.0, 850.0, 990.0, 700.0, 650.0, 1000.0])
    for _ in range(5):  # a few steps: the vehicle barely moves, the states stay the same
        s_r = ref.step(cmd, 0.4, 0.0)
        s_m = mj.step(cmd, 0.4, 0.0)
    # the two servos differ by a hair after 5 ms (the wake factor follows the tilt)
    np.testing.assert_allclose(s_r.rotor_factor, s_m.rotor_factor, rtol=1e-4)
    assert s_r.thrust_ceiling == pytest.approx(s_m.thrust_ceiling, rel=1e-12)
    # MuJoCo's thrust controls: f_i min(k_t,i Omega_cmd^2, s k_t,i Omega_max^2), s at the
    # step's start
    k_t = thrust_coefficients(p)
    s0 = 1.0 - p.aero.battery_sag_per_s * (s_m.t - dt)
    ceil = k_t * p.rotor.omega_max_rad_s**2 * s0
    np.testing.assert_allclose(mj.data.ctrl[:8], s_m.rotor_factor * np.minimum(k_t * cmd**2, ceil),
                               rtol=1e-6)
    # the reference plant's last wrench: H(a) (f Omega^2) at the step's tilt and speeds
    w = PLANT_WORK.ix
    u = ref.wk[w.u:w.u + 6]
    lam = ref.wk[w.fac:w.fac + 8] * s_r.omega**2
    np.testing.assert_allclose(u, wrench_map(s_r.tilt_rad, p) @ lam, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ref.wk[w.fac:w.fac + 8], s_r.rotor_factor, rtol=1e-6)
