"""Rotor aerodynamics (comshift.model.aero): coaxial pairs and battery sag; the removed options.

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
    ac = aero_config(p)
    assert thrust_ceiling(ac, 0, 0.0) == 1.0
    assert thrust_ceiling(ac, 0, 10.0) == pytest.approx(0.9)
    assert thrust_ceiling(ac, 0, 100.0) == pytest.approx(0.8)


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
    {},
    {"aero.battery_sag_per_s": 0.2, "aero.battery_sag_floor": 0.5, **PAIRS},
])
def test_both_plants_apply_the_same_thrusts(over):
    """The same commands and state on both plants: the same thrusts reach the rotors.

    MuJoCo's thrust controls are min(k_t,i Omega_cmd^2, s k_t,i Omega_max^2); the reference
    plant's wrench is H(a) Omega^2 at its own (lagged) speeds.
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
    assert s_r.thrust_ceiling == pytest.approx(s_m.thrust_ceiling, rel=1e-12)
    # MuJoCo's thrust controls: min(k_t,i Omega_cmd^2, s k_t,i Omega_max^2), s at the step's start
    k_t = thrust_coefficients(p)
    s0 = 1.0 - p.aero.battery_sag_per_s * (s_m.t - dt)
    ceil = k_t * p.rotor.omega_max_rad_s**2 * s0
    np.testing.assert_allclose(mj.data.ctrl[:8], np.minimum(k_t * cmd**2, ceil), rtol=1e-6)
    # the reference plant's last wrench: H(a) Omega^2 at the step's tilt and speeds
    u = ref.wk[PLANT_WORK.ix.u:PLANT_WORK.ix.u + 6]
    np.testing.assert_allclose(u, wrench_map(s_r.tilt_rad, p) @ s_r.omega**2, rtol=1e-9,
                               atol=1e-9)


@pytest.mark.parametrize(("key", "words"), [
    ("aero.wake_loss", "even in the tilt"),
    ("aero.wall_effect_gain", "parallel to the axis"),
    ("aero.rotor_radius_m", "wall_effect_gain"),
])
def test_removed_options_are_refused_in_one_line_that_says_why(tmp_path, key, words):
    """The wake loss and the wall effect are gone (issue 24: their physics pointed the wrong
    way): a parameter file, a ``--set`` or a scenario key that still names one gets one line
    naming the key and why, exit 2 on the command line."""
    from comshift.cli import main
    from comshift.errors import ComshiftInputError
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    section, leaf = key.split(".")
    assert leaf not in type(P.aero).model_fields
    f = tmp_path / "p.yaml"
    f.write_text(f"{section}:\n  {leaf}: 0.0\n")
    with pytest.raises(ComshiftInputError) as e:
        load_params(f)
    msg = str(e.value)
    assert "\n" not in msg and f"unknown key '{key}': removed (issue 24)" in msg and words in msg
    with pytest.raises(ComshiftInputError, match=f"unknown key '{key}': removed"):
        with_overrides(P, {key: 0.0})
    with pytest.raises(ComshiftInputError, match="removed \\(issue 24\\)"):
        resolve(push_scenario(), sets={f"plant.{key}": 0.0})
    assert main(["params", "check", str(f)]) == 2
