"""Tests of comshift.control: closed forms, signs, invariants, cross-checks, determinism."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from pydantic import BaseModel
from scipy.linalg import expm

from comshift.control import (
    OUTPUT,
    Allocator,
    Controller,
    Estimate,
    Mode,
    Reference,
    plate_step,
    roll_and_body_force,
)
from comshift.control import thrust_direction_attitude as _tda
from comshift.control import tilt_command as _tilt
from comshift.control.law import NAV_MAX_TILT_RAD
from comshift.model import (
    BACK,
    FRONT,
    body_accelerations,
    com_offset,
    gravity_torque_B,
    inertia_diag,
    wrench_map,
)
from comshift.model.rotations import rpy_to_R, skew
from comshift.model.wrench import thrust_coefficients
from comshift.params import load_params, with_overrides

PARAMS = load_params()
#: Lower rotors at 80 % thrust: the allocation must not assume equal coefficients.
PARAMS_ETA = with_overrides(PARAMS, {"rotor.coaxial_efficiency": 0.8})
M = PARAMS.mass.total_kg
G = PARAMS.gravity_m_s2
L = PARAMS.geometry.arm_x_m
LAMBDA_MAX = PARAMS.rotor.omega_max_rad_s**2


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    return rpy_to_R(*rng.uniform(-0.6, 0.6, 2), rng.uniform(-math.pi, math.pi))


def make_est(
    p=(0.0, 0.0, 1.0), v=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), l=0.0, **kw
) -> Estimate:
    return Estimate(
        p_WB=np.array(p, float),
        v_WB_W=np.array(v, float),
        R_WB=rpy_to_R(*rpy),
        w_WB_B=np.array(w, float),
        tilt_rad=0.0,
        plate_l_m=l,
        **kw,
    )


def force_to_roll_and_body_force(F_W, pitch, yaw, max_roll=math.pi, min_vertical=-math.inf):
    """The kernel's roll law; without bounds it is the paper's unlimited formula."""
    return roll_and_body_force(*map(float, F_W), pitch, yaw, max_roll, min_vertical)


def tilt_command(F1, F3, G2, *, L, a_min, a_max, x_min=0.0):
    return _tilt(F1, F3, G2, L, a_min, a_max, x_min)


def tilt_from_wrench(F1, F3, G2, L):
    return tilt_command(F1, F3, G2, L=L, a_min=-math.pi, a_max=math.pi)[1]


def thrust_direction_attitude(F, yaw, max_tilt=NAV_MAX_TILT_RAD):
    return _tda(*map(float, F), yaw, max_tilt)


def impedance_force_W(e_p, e_v, a_D, *, m, g, K_p, D):
    """Eq. `impedance` written out (errata 1, 3): m a_D - D e_v - K e_p + m g e3."""
    a = np.zeros(3) if a_D is None else a_D
    return m * a - D * e_v - K_p * e_p + np.array([0.0, 0.0, m * g])


def thrusts(cmd, params=PARAMS) -> np.ndarray:
    return thrust_coefficients(params) * cmd.omega_rad_s**2


# ----------------------------------------------------------------------------- attitude
def _attitude_step(R, w, rpy_D, w_D=None, dw_D=None, l=0.1, ctrl=None):
    """One INTERACTION step whose desired attitude is ``rpy_D`` (no force demand but weight)."""
    ctrl = ctrl or Controller(PARAMS)
    _, pitch, yaw = rpy_D
    est = Estimate(np.zeros(3), np.zeros(3), R, np.asarray(w, float), 0.0, l)
    ctrl.reset(est, Mode.INTERACTION)
    # F_W* = m g e3 plus a lateral part that asks for the roll: at rest on the set point the
    # demand is the weight, so the roll is 0; the test sets pitch and yaw and checks e_R.
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.zeros(3), yaw_rad=yaw, pitch_rad=pitch,
                    w_WD_D=w_D, dw_WD_D=dw_D)
    return ctrl.step(0.0, est, ref)[1]


def test_attitude_errors_zero_at_desired_and_first_order_sign():
    rng = np.random.default_rng(1)
    for _ in range(20):
        pitch, yaw = rng.uniform(-0.6, 0.6), rng.uniform(-math.pi, math.pi)
        R_D = rpy_to_R(0.0, pitch, yaw)
        d = _attitude_step(R_D, np.zeros(3), (0.0, pitch, yaw))
        assert np.allclose(d.e_R, 0.0, atol=1e-12) and np.allclose(d.e_w, 0.0)
        assert d.rpy_des[0] == pytest.approx(0.0, abs=1e-12)
        # R = R_D exp(S(x)) gives e_R = x to first order: the sign the law -K_R e_R relies on.
        x = rng.normal(size=3) * 1e-4
        d = _attitude_step(R_D @ expm(skew(x)), np.zeros(3), (0.0, pitch, yaw))
        R_Dk = rpy_to_R(*d.rpy_des)
        M_ = R_Dk.T @ (R_D @ expm(skew(x)))
        assert np.allclose(d.e_R, 0.5 * np.array([M_[2, 1] - M_[1, 2], M_[0, 2] - M_[2, 0],
                                                  M_[1, 0] - M_[0, 1]]), atol=1e-15)
        # e_w = w - R^T R_D w_D, written out with the matrices.
        R = random_rotation(rng)
        w, w_D = rng.normal(size=3), rng.normal(size=3)
        d = _attitude_step(R, w, (0.0, pitch, yaw), w_D=w_D)
        R_Dk = rpy_to_R(*d.rpy_des)
        assert np.allclose(d.e_w, w - R.T @ R_Dk @ w_D)
    # First order: a small rotation about body y of the desired attitude gives e_R = x.
    x = np.array([0.0, 1e-4, 0.0])
    d = _attitude_step(rpy_to_R(0.0, 0.2, 0.0) @ expm(skew(x)), np.zeros(3), (0.0, 0.2, 0.0))
    assert np.allclose(d.e_R, x, rtol=1e-6, atol=1e-12)


def test_attitude_torque_terms_against_the_written_out_law():
    rng = np.random.default_rng(3)
    K_R, K_w, K_I = np.array([5.0, 5, 3]), np.array([1.0, 1.4, 0.25]), np.array([0.0, 3.25, 0.5])
    assert np.array_equal(PARAMS.control.K_R, K_R) and np.array_equal(PARAMS.control.K_I, K_I)
    ctrl = Controller(PARAMS)
    integrated = 0
    for _ in range(10):
        R = random_rotation(rng)
        w, w_D, dw_D = rng.normal(size=(3, 3))
        l = rng.uniform(0, 0.18)
        est = Estimate(np.zeros(3), np.zeros(3), R, w, 0.0, l)
        ctrl.reset(est, Mode.INTERACTION)
        ref = Reference(mode=Mode.INTERACTION, p_WD=np.zeros(3), yaw_rad=rng.uniform(-3, 3),
                        pitch_rad=rng.uniform(-0.5, 0.5), w_WD_D=w_D, dw_WD_D=dw_D)
        for _ in range(3):  # a non-zero attitude integral
            _, d = ctrl.step(0.0, est, ref)
        R_D = rpy_to_R(*d.rpy_des)
        I_m = np.diag(inertia_diag(l, PARAMS))
        tau_g = gravity_torque_B(R, float(com_offset(l, PARAMS)), M, G)
        R_BD = R.T @ R_D
        e_R = 0.5 * np.array([(R_D.T @ R - R.T @ R_D)[2, 1], (R_D.T @ R - R.T @ R_D)[0, 2],
                              (R_D.T @ R - R.T @ R_D)[1, 0]])
        e_w = w - R_BD @ w_D
        assert np.allclose(d.e_R, e_R, atol=1e-14) and np.allclose(d.e_w, e_w, atol=1e-14)
        integrated += np.abs(d.e_I).max() > 0.0
        expected = (
            -K_R * e_R
            - K_w * e_w
            - K_I * d.e_I
            + skew(w) @ I_m @ w
            - tau_g
            - I_m @ (skew(w) @ R_BD @ w_D - R_BD @ dw_D)
        )
        assert np.allclose(d.Gamma_des_B, expected, atol=1e-12)
    assert integrated >= 2


# ----------------------------------------------------------------------------- impedance
def test_impedance_force_closed_form():
    e_p, e_v, a_D = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.0, -1.0]), np.array([1, 2, 3.0])
    K, D = np.array([22.0, 22, 80]), np.array([10.0, 10, 45])
    F = impedance_force_W(e_p, e_v, a_D, m=M, g=G, K_p=K, D=D)
    assert np.allclose(F, M * a_D - D * e_v - K * e_p + np.array([0, 0, M * G]))
    # At rest on the set point the demand is the weight, upward (erratum 1).
    F0 = impedance_force_W(np.zeros(3), np.zeros(3), None, m=M, g=G, K_p=K, D=D)
    assert np.allclose(F0, [0.0, 0.0, M * G])


def test_roll_and_body_force_realise_the_world_demand():
    rng = np.random.default_rng(4)
    for _ in range(200):
        F_W = rng.normal(size=3) * [10, 10, 5] + [0, 0, M * G]
        pitch, yaw = rng.uniform(-0.8, 0.8), rng.uniform(-math.pi, math.pi)
        phi, F1, F3, limited = force_to_roll_and_body_force(F_W, pitch, yaw)
        assert F3 >= 0.0 and not limited
        assert np.allclose(rpy_to_R(phi, pitch, yaw) @ [F1, 0.0, F3], F_W, atol=1e-12)
        # The roll limit changes nothing inside it.
        if abs(phi) < 0.7:
            assert force_to_roll_and_body_force(F_W, pitch, yaw, 0.7, 3.0) == (phi, F1, F3, False)


def test_roll_sign_lateral_demand():
    # +y_W force at yaw 0: the body must roll about +x by a negative angle (right-hand rule).
    F_W = np.array([0.0, 5.0, M * G])
    phi, F1, F3, _ = force_to_roll_and_body_force(F_W, 0.0, 0.0)
    assert phi < -0.1
    assert math.isclose(F1, 0.0, abs_tol=1e-12)
    thrust_W = rpy_to_R(phi, 0.0, 0.0) @ [0.0, 0.0, F3]
    assert thrust_W[1] > 4.99


def test_roll_limit_keeps_the_vehicle_upright():
    lim = math.radians(45.0)
    # Downward demand: the paper's formula asks to fly upside down; the limit keeps level,
    # with the sign of the tiny lateral part and no thrust.
    for f2 in (1e-6, -1e-6, 0.0):
        F_W = np.array([0.0, f2, -5.0])
        phi, _, F3, _ = force_to_roll_and_body_force(F_W, 0.0, 0.0)
        assert abs(phi) > math.pi / 2 or f2 == 0.0
        phi, _, F3, limited = force_to_roll_and_body_force(F_W, 0.0, 0.0, lim, 3.0)
        assert limited and abs(phi) < 1e-6 and F3 == 0.0
    # Lateral demand beyond the limit: roll at the limit, F3 the projection on the thrust axis.
    F_W = np.array([0.0, 40.0, 20.0])
    phi, _, F3, limited = force_to_roll_and_body_force(F_W, 0.0, 0.0, lim, 3.0)
    assert limited and phi == pytest.approx(-lim)
    assert F3 == pytest.approx(F_W @ rpy_to_R(phi, 0.0, 0.0)[:, 2])
    # In the controller: 0.6 m above the set point, K_z = 80 N/m demands F_z < 0.
    ctrl = Controller(PARAMS)
    est = make_est(p=(0.0, 0.0, 1.6), v=(0.0, 0.01, 0.0))
    ctrl.reset(est, Mode.INTERACTION)
    _, diag = ctrl.step(0.0, est, Reference(mode=Mode.INTERACTION, p_WD=np.array([0, 0, 1.0])))
    assert diag.F_law_W[2] < 0.0 and diag.roll_limited
    assert abs(diag.rpy_des[0]) <= lim and diag.F_des_B[2] == 0.0


# ----------------------------------------------------------------------------- allocation
def test_tilt_formula_recovers_the_tilt():
    rng = np.random.default_rng(5)
    for params in (PARAMS, PARAMS_ETA):
        for _ in range(100):
            a = rng.uniform(-1.4, 1.4)
            lam = rng.uniform(0.05, 1.0, 8) * LAMBDA_MAX
            F1, _, F3, _, G2, _ = wrench_map(a, params) @ lam
            assert math.isclose(tilt_from_wrench(F1, F3, G2, L), a, abs_tol=1e-12)


def test_tilt_guard_and_clamp():
    lo, hi = math.radians(-30), math.radians(30)
    a, raw, sat = tilt_command(10.0, 30.0, 0.0, L=L, a_min=lo, a_max=hi)
    assert raw > hi and a == hi and sat
    # Non-positive denominator: needs negative back thrust; goes to +-90 deg, then clamped.
    a, raw, sat = tilt_command(-1.0, 1.0, -2.0 * L, L=L, a_min=-math.pi / 2, a_max=math.pi / 2)
    assert sat and a == -math.pi / 2 and raw < -math.pi / 2
    a, raw, sat = tilt_command(0.0, 0.0, -1.0, L=L, a_min=lo, a_max=hi)
    assert sat and a == 0.0
    # With a floor the guard is continuous: a tiny F1 gives a tiny tilt, of either sign.
    for f1 in (1e-6, -1e-6):
        a, raw, sat = tilt_command(f1, 1.0, -2.0 * L, L=L, a_min=-1.5, a_max=1.5, x_min=0.4)
        assert sat and abs(a) < 1e-5 and abs(raw) > math.pi / 2 and math.copysign(1, a) == f1 / 1e-6
    a, _, sat = tilt_command(20.0, 1.0, -2.0 * L, L=L, a_min=-1.5, a_max=1.5, x_min=0.4)
    assert sat and a == pytest.approx(math.atan2(2 * L * 20.0, 0.4))
    a, raw, sat = tilt_command(1.0, 30.0, 0.2, L=L, a_min=lo, a_max=hi)
    assert not sat and a == raw


@pytest.mark.parametrize("params", [PARAMS, PARAMS_ETA])
def test_allocator_wrench_map_and_pinv_match_numpy(params):
    alloc = Allocator(params)
    rng = np.random.default_rng(6)
    for _ in range(30):
        a = rng.uniform(-1.5, 1.5)
        w = rng.normal(size=6) * [5, 3, 30, 1, 1, 0.3]  # inconsistent in general (F_y != 0)
        H = wrench_map(a, params)
        assert np.allclose(alloc.wrench_map(a), H, rtol=0, atol=1e-20)
        ref = np.linalg.pinv(H, rcond=1e-10) @ w
        assert np.allclose(alloc.pinv_solution(a, w), ref, rtol=1e-9, atol=1e-9 * LAMBDA_MAX)
        assert np.allclose(alloc.achieved(a, ref), H @ ref, atol=1e-9)


def test_pinv_reproduces_wrench_consistent_with_the_tilt():
    rng = np.random.default_rng(7)
    a_min, a_max = PARAMS.tilt_range_rad
    for params in (PARAMS, PARAMS_ETA):
        alloc = Allocator(params)
        for _ in range(100):
            F1 = rng.uniform(-15, 15)
            F3 = rng.uniform(20, 60)
            Gamma = rng.normal(size=3) * [0.5, 1.0, 0.1]
            a, _, sat = tilt_command(F1, F3, Gamma[1], L=L, a_min=a_min, a_max=a_max)
            assert not sat
            w = np.array([F1, 0.0, F3, *Gamma])
            res = alloc.allocate(a, w)
            assert np.allclose(wrench_map(a, params) @ res.lambda_des, w, atol=1e-9)
            if not res.saturated:
                assert np.abs(res.residual).max() < 1e-9


def test_pinv_clips_and_reports_residual():
    alloc = Allocator(PARAMS)
    w = np.array([0.0, 0.0, 150.0, 0.0, 0.0, 0.0])  # 150 N > 8 x 12 N
    res = alloc.allocate(0.0, w)
    assert res.saturated
    assert np.all(res.lambda_cmd == LAMBDA_MAX)
    assert np.allclose(res.residual, w - wrench_map(0.0, PARAMS) @ res.lambda_cmd)
    assert res.residual[2] == pytest.approx(150.0 - 8 * PARAMS.thrust_max_n)
    assert np.allclose(res.omega, np.sqrt(res.lambda_cmd))


def test_bounded_allocator_stays_in_box_and_beats_clipping():
    pinv, bounded = Allocator(PARAMS, "pinv"), Allocator(PARAMS, "bounded")
    rng = np.random.default_rng(8)
    n_saturated = 0
    for _ in range(40):
        a = rng.uniform(-1.0, 1.0)
        w = rng.normal(size=6) * [10, 0, 40, 2, 2, 0.5] + [0, 0, 40, 0, 0, 0]
        rp, rb = pinv.allocate(a, w), bounded.allocate(a, w)
        assert rb.lambda_cmd.min() >= 0.0 and rb.lambda_cmd.max() <= LAMBDA_MAX
        assert np.allclose(rb.residual, w - wrench_map(a, PARAMS) @ rb.lambda_cmd, atol=1e-9)
        assert rb.saturated == rp.saturated
        if rp.saturated:
            n_saturated += 1
            assert np.linalg.norm(rb.residual) <= np.linalg.norm(rp.residual) + 1e-6
        else:
            assert np.array_equal(rb.lambda_cmd, rp.lambda_cmd)
    assert n_saturated >= 5
    infeasible = np.array([0.0, 0.0, 150.0, 0.0, 0.0, 0.0])
    rb = bounded.allocate(0.0, infeasible)
    assert rb.saturated and np.linalg.norm(rb.residual) > 50.0
    assert rb.lambda_cmd.min() >= 0.0 and rb.lambda_cmd.max() <= LAMBDA_MAX


def test_bounded_allocator_finds_feasible_speeds_pinv_misses():
    # Rotor 2 alone at full speed: the min-norm solution spreads this over the coaxial and
    # diagonal rotors and asks rotor 5 for negative lambda; the wrench is feasible (it is built
    # from speeds in the box) and the bounded allocator finds such speeds.
    lam0 = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]) * LAMBDA_MAX
    w = wrench_map(0.0, PARAMS) @ lam0
    rp = Allocator(PARAMS, "pinv").allocate(0.0, w)
    rb = Allocator(PARAMS, "bounded").allocate(0.0, w)
    assert rp.saturated and np.abs(rp.residual).max() > 1e-3
    assert np.abs(rb.residual).max() < 1e-4


# ----------------------------------------------------------------------------- controller
@pytest.mark.parametrize("mode", [Mode.INTERACTION, Mode.NAVIGATION])
@pytest.mark.parametrize("yaw", [0.0, 2.0])
def test_hover_at_l0_balances_weight_with_equal_split(mode, yaw):
    ctrl = Controller(PARAMS)
    est = make_est(rpy=(0, 0, yaw))
    ctrl.reset(est, mode)
    cmd, diag = ctrl.step(0.0, est, Reference(mode=mode, p_WD=est.p_WB.copy(), yaw_rad=yaw))
    T = thrusts(cmd)
    assert T.sum() == pytest.approx(M * G, rel=1e-12)
    assert T[FRONT].sum() == pytest.approx(T[BACK].sum(), rel=1e-12)
    assert cmd.tilt_rad == 0.0
    assert np.allclose(diag.Gamma_des_B, 0.0, atol=1e-12)
    assert np.allclose(wrench_map(0.0, PARAMS) @ cmd.omega_rad_s**2, [0, 0, M * G, 0, 0, 0])


@pytest.mark.parametrize("mode", [Mode.INTERACTION, Mode.NAVIGATION])
@pytest.mark.parametrize("params", [PARAMS, PARAMS_ETA])
def test_hover_with_plate_out_compensates_gravity_torque(mode, params):
    l = 0.18
    ctrl = Controller(params)
    est = make_est(l=l)
    ctrl.reset(est, mode)
    cmd, diag = ctrl.step(0.0, est, Reference(mode=mode, p_WD=est.p_WB.copy()))
    T = thrusts(cmd, params)
    d = float(com_offset(l, params))
    assert cmd.tilt_rad == 0.0
    assert T.sum() == pytest.approx(M * G, rel=1e-12)
    # Front rotors carry more: T_front - T_back cos a = m g d / L (erratum 2).
    assert T[FRONT].sum() - T[BACK].sum() == pytest.approx(M * G * d / L, rel=1e-9)
    assert diag.Gamma_des_B[1] == pytest.approx(-M * G * d)
    assert np.allclose(diag.I_diag, inertia_diag(l, params)) and diag.d == pytest.approx(d)
    # The model's equations of motion: the commanded wrench holds the vehicle still.
    wrench = wrench_map(cmd.tilt_rad, params) @ cmd.omega_rad_s**2
    v_dot, w_dot = body_accelerations(
        est.R_WB, np.zeros(3), np.zeros(3), wrench, m=M, I_diag=inertia_diag(l, params), d=d, g=G
    )
    assert np.allclose(v_dot, 0.0, atol=1e-12) and np.allclose(w_dot, 0.0, atol=1e-10)


def test_interaction_desired_attitude_realises_impedance_force():
    rng = np.random.default_rng(9)
    ctrl = Controller(PARAMS)
    for _ in range(20):
        yaw, pitch = rng.uniform(-3, 3), rng.uniform(-0.2, 0.2)
        est = make_est(
            p=rng.normal(size=3) * 0.05,
            v=rng.normal(size=3) * 0.1,
            rpy=rng.normal(size=3) * 0.02 + [0, pitch, yaw],
            w=rng.normal(size=3) * 0.1,
            l=0.1,
            in_contact=True,
        )
        ref = Reference(
            mode=Mode.INTERACTION,
            p_WD=np.zeros(3),
            yaw_rad=yaw,
            pitch_rad=pitch,
            v_WD=rng.normal(size=3) * 0.1,
            a_WD=rng.normal(size=3) * 0.1,
        )
        ctrl.reset(est, Mode.INTERACTION)
        _, diag = ctrl.step(0.0, est, ref)
        F = impedance_force_W(
            est.p_WB - ref.p_WD,
            est.v_WB_W - ref.v_WD,
            ref.a_WD,
            m=M,
            g=G,
            K_p=np.array(PARAMS.control.K_p),
            D=np.array(PARAMS.control.D),
        )
        assert np.allclose(diag.F_law_W, F) and np.allclose(diag.F_des_W, F, atol=1e-12)
        R_D = rpy_to_R(diag.rpy_des[0], diag.rpy_des[1], diag.rpy_des[2])
        assert np.allclose(R_D @ diag.F_des_B, F, atol=1e-12)
        assert diag.rpy_des[1] == ref.pitch_rad and diag.rpy_des[2] == ref.yaw_rad
        assert diag.F_des_B[1] == 0.0
        # The tilt is consistent, so the allocation realises the demanded wrench.
        assert not diag.rotor_saturated and np.abs(diag.wrench_residual_B).max() < 1e-9


def test_navigation_tilt_zero_and_attitude_follows_thrust():
    ctrl = Controller(PARAMS)
    # Vehicle 0.2 m behind (-x_W) and 0.1 m right (-y_W) of the set point: demand +x_W, +y_W.
    est = make_est(p=(-0.2, -0.1, 1.0), rpy=(0.05, -0.04, 0.0))
    ctrl.reset(est, Mode.NAVIGATION)
    ref = Reference(mode=Mode.NAVIGATION, p_WD=np.array([0.0, 0.0, 1.0]), pitch_rad=0.3)
    cmd, diag = ctrl.step(0.0, est, ref)
    assert cmd.tilt_rad == 0.0 and diag.F_des_B[0] == 0.0
    assert diag.F_law_W[0] > 0 and diag.F_law_W[1] > 0
    assert diag.rpy_des[1] > 0.0  # +x_W demand: nose down, positive pitch
    assert diag.rpy_des[0] < 0.0  # +y_W demand: negative roll
    b3 = rpy_to_R(diag.rpy_des[0], diag.rpy_des[1], 0.0)[:, 2]
    assert np.allclose(b3, diag.F_law_W / np.linalg.norm(diag.F_law_W), atol=1e-12)
    assert diag.F_des_B[2] == pytest.approx(diag.F_law_W @ est.R_WB[:, 2])
    assert np.allclose(wrench_map(0.0, PARAMS) @ cmd.omega_rad_s**2, diag.wrench_des_B)
    # Any yaw: z_D along the demand, and the ZYX yaw of R_D is the reference yaw.
    rng = np.random.default_rng(11)
    for _ in range(50):
        F = rng.normal(size=3) * [8, 8, 3] + [0, 0, M * G]
        yaw = rng.uniform(-3, 3)
        roll, pitch = thrust_direction_attitude(F, yaw)
        assert np.allclose(rpy_to_R(roll, pitch, yaw)[:, 2], F / np.linalg.norm(F), atol=1e-12)
    # Thrust direction limited to 45 deg for an absurd demand.
    roll, pitch = thrust_direction_attitude(np.array([100.0, 0.0, 1.0]), 0.0)
    assert pitch == pytest.approx(math.radians(45.0)) and roll == pytest.approx(0.0)


def test_integrators_anti_windup():
    ctrl = Controller(PARAMS)
    est = make_est(rpy=(0.05, -0.05, 0.0), w=(0.1, 0.1, 0.0))
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.array([0.0, 0.0, 1.0]))
    ctrl.reset(est, Mode.INTERACTION)
    _, d0 = ctrl.step(0.0, est, ref)
    _, d1 = ctrl.step(ctrl.dt, est, ref)
    assert not d0.integrators_frozen
    assert np.allclose(d1.e_I, ctrl.dt * (d0.e_w + PARAMS.control.c2 * d0.e_R))
    for k in range(2000):
        _, d = ctrl.step(k * ctrl.dt, est, ref)
    assert np.abs(d.e_I).max() == pytest.approx(PARAMS.control.integral_limit)
    # Saturated rotors (5 m below the set point: > 400 N demanded): no integration.
    low = make_est(p=(0.0, 0.0, -4.0), rpy=(0.05, -0.05, 0.0), w=(0.1, 0.1, 0.0))
    ctrl.reset(low, Mode.INTERACTION)
    for k in range(5):
        _, d = ctrl.step(k * ctrl.dt, low, ref)
        assert d.rotor_saturated and d.integrators_frozen
        assert np.array_equal(d.e_I, np.zeros(3))
    # Navigation position integral: clamped to 0.25 m g per axis.
    ctrl.reset(low, Mode.NAVIGATION)
    far = make_est(p=(1.0, 0.0, 1.0))
    for k in range(3000):
        _, d = ctrl.step(k * ctrl.dt, far, Reference(mode=Mode.NAVIGATION, p_WD=ref.p_WD))
    K_i = np.array(PARAMS.control.nav_K_i)
    assert K_i[0] * d.e_pI_W[0] == pytest.approx(0.25 * M * G)
    assert not d.rotor_saturated


def test_plate_rate_limit_clamp_and_gating():
    speed, dt, l_max = PARAMS.plate.speed_m_s, 1.0 / PARAMS.control.rate_hz, 0.18
    est = make_est(l=0.0, in_contact=True)
    ref = Reference(mode=Mode.INTERACTION, p_WD=est.p_WB.copy(), plate_goal_m=0.5)
    ctrl = Controller(PARAMS)
    ctrl.reset(est, Mode.INTERACTION)
    for k in range(100):
        cmd, diag = ctrl.step(k * dt, est, ref)
        assert not diag.plate_blocked
    assert cmd.plate_cmd_m == pytest.approx(100 * speed * dt)
    # Reference speed overrides the default; the target is clamped to the operational limit.
    ref.plate_speed_m_s = 0.1
    for k in range(1000):
        cmd, _ = ctrl.step(k * dt, est, ref)
    assert cmd.plate_cmd_m == pytest.approx(l_max)
    ref.plate_goal_m = -1.0
    for k in range(1000):
        cmd, _ = ctrl.step(k * dt, est, ref)
    assert cmd.plate_cmd_m == 0.0
    # No contact: held and flagged.
    est.in_contact = False
    ref.plate_goal_m = 0.1
    cmd, diag = ctrl.step(0.0, est, ref)
    assert cmd.plate_cmd_m == 0.0 and diag.plate_blocked
    # Contact not required: moves.
    free = Controller(PARAMS, plate_requires_contact=False)
    free.reset(est, Mode.INTERACTION)
    cmd, diag = free.step(0.0, est, ref)
    assert cmd.plate_cmd_m == pytest.approx(0.1 * dt) and not diag.plate_blocked
    # Navigation: held where it is, even in contact and without the contact requirement.
    est.in_contact = True
    nav = Reference(mode=Mode.NAVIGATION, p_WD=est.p_WB.copy(), plate_goal_m=0.1)
    for k in range(10):
        cmd, diag = free.step(k * dt, est, nav)
        assert cmd.plate_cmd_m == pytest.approx(0.1 * dt) and diag.plate_blocked
    # The plate command starts at the measured position.
    ctrl.reset(make_est(l=0.07), Mode.NAVIGATION)
    cmd, _ = ctrl.step(0.0, est, nav)
    assert cmd.plate_cmd_m == 0.07
    # plate_step: the d <= L limit is applied through l_max.
    assert plate_step(0.2, 1.0, 1.0, 0.48, True) == (0.48, False)


def _switch_pair(ctrl, est, ref_a, ref_b, n_before=50):
    for k in range(n_before):
        cmd0, diag0 = ctrl.step(k * ctrl.dt, est, ref_a)
    cmd1, diag1 = ctrl.step(n_before * ctrl.dt, est, ref_b)
    return cmd0, diag0, cmd1, diag1


@pytest.mark.parametrize("first", [Mode.NAVIGATION, Mode.INTERACTION])
def test_mode_switch_is_bumpless(first):
    second = Mode.INTERACTION if first is Mode.NAVIGATION else Mode.NAVIGATION
    # A few cm of position error, a small velocity and rate, a slightly tilted attitude.
    est = make_est(
        p=(-0.04, 0.03, 1.03),
        v=(0.05, -0.03, 0.02),
        rpy=(0.02, -0.03, 0.1),
        w=(0.02, -0.01, 0.03),
        l=0.05,
        in_contact=False,
    )
    p_D = np.array([0.0, 0.0, 1.0])
    ref = {m: Reference(mode=m, p_WD=p_D, yaw_rad=0.1, pitch_rad=0.0) for m in Mode}
    jumps = {}
    for blend in (0.25, 0.0):
        ctrl = Controller(PARAMS, blend_time_s=blend)
        ctrl.reset(est, first)
        cmd0, d0, cmd1, d1 = _switch_pair(ctrl, est, ref[first], ref[second])
        assert d1.mode is second
        jumps[blend] = (
            np.abs(cmd1.omega_rad_s - cmd0.omega_rad_s).max(),
            abs(cmd1.tilt_rad - cmd0.tilt_rad),
            abs(d1.rpy_des[1] - d0.rpy_des[1]) + abs(d1.rpy_des[0] - d0.rpy_des[0]),
            abs(d1.F_des_B[2] - d0.F_des_B[2]),
        )
    omega_jump, tilt_jump, att_jump, thrust_jump = jumps[0.25]
    assert omega_jump < 0.5 and tilt_jump < 1e-4 and att_jump < 1e-9 and thrust_jump < 1e-9
    hard = jumps[0.0]
    assert hard[0] > 5.0 and hard[2] > 1e-3  # the test can tell a hard switch
    # The offsets decay: long after the switch the output is the incoming law's own (the
    # integrals are off so that a fresh controller has the same law).
    params = with_overrides(
        PARAMS, {"control.nav_K_i": [0.0, 0.0, 0.0], "control.K_I": [0.0, 0.0, 0.0]}
    )
    ctrl = Controller(params)
    ctrl.reset(est, first)
    _, d0, _, d1 = _switch_pair(ctrl, est, ref[first], ref[second])
    assert np.allclose(d1.F_des_B, d0.F_des_B, atol=1e-12) and d1.blend == 1.0
    for k in range(2500):
        cmd, d = ctrl.step(k * ctrl.dt, est, ref[second])
    assert d.blend == 0.0
    fresh = Controller(params)
    fresh.reset(est, second)
    cmd_fresh, d_fresh = fresh.step(0.0, est, ref[second])
    assert np.allclose(d.F_des_B, d_fresh.F_des_B, atol=1e-9)
    assert d.rpy_des[1] == pytest.approx(d_fresh.rpy_des[1], abs=1e-10)
    assert d.rpy_des[0] == pytest.approx(d_fresh.rpy_des[0], abs=1e-10)
    assert cmd.tilt_rad == pytest.approx(cmd_fresh.tilt_rad, abs=1e-10)
    if second is Mode.NAVIGATION:
        assert cmd.tilt_rad == 0.0


def _rodrigues(x):
    """exp(S(x)) for a rotation vector x (3,)."""
    th = float(np.linalg.norm(x))
    K = skew(x)
    if th < 1e-12:
        return np.eye(3) + K
    return np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * (K @ K)


def test_switch_into_interaction_blends_pitch_and_keeps_the_impedance_force():
    # Same force demand in both modes (at rest on the set point) but a new pitch reference:
    # the pitch moves smoothly to it while roll and tilt keep realising the impedance force.
    est = make_est(l=0.05)
    p_D = est.p_WB.copy()
    ctrl = Controller(PARAMS)
    ctrl.reset(est, Mode.NAVIGATION)
    ctrl.step(0.0, est, Reference(mode=Mode.NAVIGATION, p_WD=p_D))
    ref = Reference(mode=Mode.INTERACTION, p_WD=p_D, pitch_rad=0.1)
    pitches = []
    for k in range(500):
        _, d = ctrl.step(k * ctrl.dt, est, ref)
        pitches.append(d.rpy_des[1])
        assert np.allclose(d.F_des_W, d.F_law_W, atol=1e-9)
    assert pitches[0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(pitches) > 0) and pitches[-1] == pytest.approx(0.1, abs=1e-3)


def _closed_loop(ctrl, params, est, ref, seconds, contact=False):
    """Ideal actuators + the model's equations of motion with ``params`` (semi-implicit Euler)."""
    dt = ctrl.dt
    m = params.mass.total_kg
    p, v, R, w = est.p_WB.copy(), est.v_WB_W.copy(), est.R_WB.copy(), est.w_WB_B.copy()
    a, l = 0.0, est.plate_l_m
    for k in range(int(seconds / dt)):
        cmd, diag = ctrl.step(k * dt, Estimate(p, v, R, w, a, l, contact), ref)
        a, l = cmd.tilt_rad, cmd.plate_cmd_m
        wrench = wrench_map(a, params) @ cmd.omega_rad_s**2
        v_B = R.T @ v
        v_dot, w_dot = body_accelerations(
            R,
            v_B,
            w,
            wrench,
            m=m,
            I_diag=inertia_diag(l, params),
            d=float(com_offset(l, params)),
            g=G,
        )
        v = v + dt * (R @ (v_dot + np.cross(w, v_B)))
        p = p + dt * v
        w = w + dt * w_dot
        R = R @ _rodrigues(w * dt)
    return p, v, R, w, l, diag


@pytest.mark.parametrize("mode", [Mode.INTERACTION, Mode.NAVIGATION])
def test_closed_loop_with_model_converges(mode):
    est = make_est(p=(0.05, -0.05, 0.95), rpy=(0.05, -0.05, 0.25), l=0.0)
    ref = Reference(
        mode=mode,
        p_WD=np.array([0.0, 0.0, 1.0]),
        yaw_rad=0.2,
        plate_goal_m=0.18,
        plate_speed_m_s=0.05,
    )
    ctrl = Controller(PARAMS, plate_requires_contact=False)
    ctrl.reset(est, mode)
    p, v, R, w, l, diag = _closed_loop(ctrl, PARAMS, est, ref, 10.0)
    # The slowest modes are the integrals (nav: ~K_p/K_i = 8 s; attitude: the paper's e_I
    # integrates e_w too, so it starts with a bias -K_I e_R(0) that c2 e_R unwinds).
    assert np.abs(p - ref.p_WD).max() < 0.012 and np.abs(v).max() < 0.01
    assert np.linalg.norm(diag.e_R) < 0.004 and np.abs(w).max() < 0.005
    assert np.allclose(R @ [1, 0, 0], [math.cos(0.2), math.sin(0.2), 0], atol=4e-3)
    assert l == pytest.approx(0.18 if mode is Mode.INTERACTION else 0.0)


def test_closed_loop_integrals_remove_model_error():
    # Plant 0.2 kg heavier than the controller believes, carried at the CoG, and a heavier
    # plate: a vertical force error and a gravity-torque error at l = 0.18 m.
    plant = with_overrides(PARAMS, {"mass.total_kg": M + 0.2, "mass.plate_kg": 1.0})
    p_D = np.array([0.0, 0.0, 1.0])
    est = make_est(p=p_D, l=0.18, in_contact=True)
    out = {}
    for mode in Mode:
        ctrl = Controller(PARAMS)
        ctrl.reset(est, mode)
        ref = Reference(mode=mode, p_WD=p_D, plate_goal_m=0.18)
        out[mode] = _closed_loop(ctrl, plant, est, ref, 12.0, contact=True)
    # Navigation: the position integral removes the height error (time constant about
    # K_p / K_i = 6 s; without it the sag would be dm g / K_p,z = 0.16 m).
    p, _, R, *_ = out[Mode.NAVIGATION]
    assert abs(p[2] - 1.0) < 0.2 * 0.2 * G / PARAMS.control.nav_K_p[2]
    # Interaction: no position integral by design (impedance): the sag is dm g / K_z.
    p, _, R, *_ = out[Mode.INTERACTION]
    assert p[2] - 1.0 == pytest.approx(-0.2 * G / PARAMS.control.K_p[2], rel=0.05)
    # Attitude integral (K_I[1] > 0) holds the pitch level despite the torque error.
    for _, _, R, *_ in out.values():
        assert abs(R_to_pitch(R)) < 0.01


def R_to_pitch(R):
    return -math.asin(R[2, 0])


def test_determinism():
    def run(allocator):
        rng = np.random.default_rng(10)
        ctrl = Controller(PARAMS, allocator=allocator)
        ctrl.reset(make_est(), Mode.NAVIGATION)
        out = []
        for k in range(300):
            mode = Mode.INTERACTION if 100 <= k < 200 else Mode.NAVIGATION
            est = make_est(
                p=rng.normal(size=3) * 0.3,
                v=rng.normal(size=3) * 0.3,
                rpy=rng.normal(size=3) * 0.2,
                w=rng.normal(size=3) * 0.5,
                l=rng.uniform(0, 0.18),
                in_contact=bool(rng.integers(2)),
            )
            ref = Reference(mode=mode, p_WD=np.zeros(3), plate_goal_m=0.18)
            cmd, diag = ctrl.step(k * ctrl.dt, est, ref)
            out.append((cmd.omega_rad_s, cmd.tilt_rad, cmd.plate_cmd_m, diag.flat()))
        return out

    for allocator in ("pinv", "bounded"):
        a, b = run(allocator), run(allocator)
        assert any(d["rotor_saturated"] for *_, d in a)
        for (o1, t1, l1, d1), (o2, t2, l2, d2) in zip(a, b, strict=True):
            assert np.array_equal(o1, o2) and t1 == t2 and l1 == l2 and d1 == d2


def test_outputs_are_owned_by_the_caller():
    ctrl = Controller(PARAMS)
    est = make_est(p=(0.1, 0, 1))
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.array([0.0, 0.0, 1.0]))
    cmd0, d0 = ctrl.step(0.0, est, ref)
    saved = {k: v.copy() for k, v in vars_of(d0).items() if isinstance(v, np.ndarray)}
    omega = cmd0.omega_rad_s.copy()
    ctrl.step(ctrl.dt, make_est(p=(-0.3, 0.2, 0.5), w=(1, 1, 1)), ref)
    assert np.array_equal(cmd0.omega_rad_s, omega)
    for k, v in saved.items():
        assert np.array_equal(getattr(d0, k), v), k
    flat = d0.flat()
    assert flat["mode"] == "interaction" and "lambda_cmd_8" in flat and "e_R_z" in flat


def vars_of(obj):
    return {f.name: getattr(obj, f.name) for f in OUTPUT.fields}


def test_step_reads_no_parameter_fields(monkeypatch):
    ctrl = Controller(PARAMS, allocator="bounded")
    est = make_est(p=(0.0, 0.0, -5.0), l=0.1, in_contact=True)  # saturates: bounded path runs
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.array([0.0, 0.0, 1.0]), plate_goal_m=0.2)
    ctrl.reset(est, Mode.NAVIGATION)

    def tripwire(self, name):
        raise AssertionError(f"per-step read of parameter field {name!r}")

    monkeypatch.setattr(BaseModel, "__getattribute__", tripwire)
    _, diag = ctrl.step(0.0, est, ref)  # includes a mode switch
    ctrl.step(ctrl.dt, est, ref)
    monkeypatch.undo()
    assert diag.rotor_saturated
    with pytest.raises(AssertionError):
        monkeypatch.setattr(BaseModel, "__getattribute__", tripwire)
        try:
            _ = PARAMS.control
        finally:
            monkeypatch.undo()


def test_control_imports_without_mujoco():
    code = (
        "import sys; sys.modules['mujoco'] = None\n"
        "import numpy as np\n"
        "import comshift.control as c\n"
        "from comshift.params import load_params\n"
        "ctrl = c.Controller(load_params(), allocator='bounded')\n"
        "est = c.Estimate(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), 0.0, 0.0)\n"
        "ctrl.step(0.0, est, c.Reference(mode=c.Mode.INTERACTION, p_WD=np.zeros(3)))\n"
        "assert sys.modules['mujoco'] is None\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)


@pytest.mark.parametrize("allocator", ["pinv", "bounded"])
def test_non_finite_estimate_gives_non_finite_command_without_raising(allocator):
    ctrl = Controller(PARAMS, allocator=allocator)
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.zeros(3))
    cmd, _ = ctrl.step(0.0, make_est(p=(math.nan, 0.0, 0.0)), ref)
    assert not np.isfinite(cmd.omega_rad_s).any()


def test_invalid_arguments():
    with pytest.raises(ValueError, match="allocator"):
        Controller(PARAMS, allocator="qp")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="blend_time_s"):
        Controller(PARAMS, blend_time_s=-1.0)
    ctrl = Controller(PARAMS)
    _, diag = ctrl.step(0.0, make_est(), Reference(mode="interaction", p_WD=np.zeros(3)))  # type: ignore[arg-type]
    assert diag.mode is Mode.INTERACTION
    with pytest.raises(ValueError):
        ctrl.step(0.0, make_est(), Reference(mode="hover", p_WD=np.zeros(3)))  # type: ignore[arg-type]


def test_force_projection_switch_measured_fixes_the_force_in_W():
    """``force_projection="measured"``: F* projected with the measured pitch and yaw (the
    paper's equation read literally), the desired attitude keeping theta*, psi*; the default
    projects with the desired angles."""
    from comshift.control import law

    assert law.config(PARAMS)[law.C.force_measured] == 0.0
    with pytest.raises(ValueError, match="force_projection"):
        law.config(PARAMS, force_projection="body")
    rng = np.random.default_rng(4)
    for projection in ("desired", "measured"):
        ctrl = Controller(PARAMS)
        ctrl.config[:] = law.config(PARAMS, force_projection=projection)
        for _ in range(10):
            rpy = rng.normal(size=3) * 0.05
            est = make_est(p=rng.normal(size=3) * 0.05, v=np.zeros(3), rpy=rpy,
                           w=np.zeros(3), l=0.0, in_contact=True)
            ref = Reference(mode=Mode.INTERACTION, p_WD=np.zeros(3), yaw_rad=0.02,
                            pitch_rad=-0.01)
            ctrl.reset(est, Mode.INTERACTION)
            _, diag = ctrl.step(0.0, est, ref)
            F = impedance_force_W(est.p_WB - ref.p_WD, est.v_WB_W, np.zeros(3), m=M, g=G,
                                  K_p=np.array(PARAMS.control.K_p), D=np.array(PARAMS.control.D))
            pitch, yaw = (rpy[1], rpy[2]) if projection == "measured" else (-0.01, 0.02)
            R_f = rpy_to_R(diag.rpy_des[0], pitch, yaw)
            assert np.allclose(R_f @ diag.F_des_B, F, atol=1e-9)
            assert diag.rpy_des[1] == -0.01 and diag.rpy_des[2] == 0.02
