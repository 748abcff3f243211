"""The analytic model against the paper's equations written out term by term."""

import numpy as np
import pytest

from comshift.model import (
    body_accelerations,
    com_offset,
    gravity_torque_B,
    inertia_diag,
    rotor_positions,
    wrench_map,
)
from comshift.model.rotations import R_to_quat, R_to_rpy, quat_to_R, rpy_to_R, skew, vee
from comshift.params import load_params, with_overrides

P = load_params()
RNG = np.random.default_rng(7)


def paper_wrench(alpha, omega, p):
    """Eqs. f_a and t_a of the paper, spelled out with 1-based rotor numbers."""
    k_t, k_b = p.rotor.k_t, p.rotor.k_b
    L, W = p.geometry.arm_x_m, p.geometry.arm_y_m
    T = {i: k_t * omega[i - 1] ** 2 for i in range(1, 9)}
    tau = {i: (-1) ** i * k_b * omega[i - 1] ** 2 for i in range(1, 9)}

    def s(d, *ids):
        return sum(d[i] for i in ids)

    Sa, Ca = np.sin(alpha), np.cos(alpha)
    F1 = s(T, 3, 4, 5, 8) * Sa
    F3 = s(T, 3, 4, 5, 8) * Ca + s(T, 1, 2, 6, 7)
    G1 = (s(T, 2, 7) - s(T, 1, 6) + (s(T, 3, 8) - s(T, 4, 5)) * Ca) * W + s(tau, 3, 4, 5, 8) * Sa
    G2 = s(T, 3, 4, 5, 8) * Ca * L - s(T, 1, 2, 6, 7) * L
    G3 = (s(T, 4, 5) - s(T, 3, 8)) * Sa * W + s(tau, 3, 4, 5, 8) * Ca + s(tau, 1, 2, 6, 7)
    return np.array([F1, 0.0, F3, G1, G2, G3])


@pytest.mark.parametrize("seed", range(20))
def test_wrench_map_equals_paper_term_by_term(seed):
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(-np.pi / 2, np.pi / 2)
    omega = rng.uniform(0, 1000, 8)
    np.testing.assert_allclose(wrench_map(alpha, P) @ omega**2, paper_wrench(alpha, omega, P),
                               rtol=1e-12, atol=1e-12)


def test_wrench_map_other_geometry():
    p = with_overrides(P, {"geometry.arm_x_m": 0.2, "geometry.arm_y_m": 0.3, "rotor.k_b": 5e-7})
    omega = RNG.uniform(0, 1000, 8)
    np.testing.assert_allclose(wrench_map(0.4, p) @ omega**2, paper_wrench(0.4, omega, p),
                               rtol=1e-12)


def test_coaxial_efficiency_scales_lower_thrust_only():
    p = with_overrides(P, {"rotor.coaxial_efficiency": 0.8})
    lam = np.zeros(8)
    lam[5] = 1e5  # rotor 6: lower rotor of the front-right pair (1, 6)
    w = wrench_map(0.0, p) @ lam
    assert w[2] == pytest.approx(0.8 * P.rotor.k_t * 1e5)
    assert w[5] == pytest.approx(P.rotor.k_b * 1e5)  # drag unchanged, (-1)^6 > 0
    lam = np.zeros(8)
    lam[0] = 1e5
    assert (wrench_map(0.0, p) @ lam)[2] == pytest.approx(P.rotor.k_t * 1e5)


def test_batched_wrench_map():
    alphas = RNG.uniform(-1, 1, 5)
    Hb = wrench_map(alphas, P)
    assert Hb.shape == (5, 6, 8)
    for a, H in zip(alphas, Hb, strict=True):
        np.testing.assert_array_equal(H, wrench_map(a, P))


def test_rank_and_zero_lateral_force():
    """H(a) alone has rank 4 (F_x, F_z, Gamma_y depend on two thrust sums); the tilt adds the
    fifth direction: the Jacobian of (a, lambda) -> wrench has rank 5."""
    for a in RNG.uniform(-1.4, 1.4, 10):
        H = wrench_map(a, P)
        assert np.all(H[1] == 0.0)
        assert np.linalg.matrix_rank(H) == 4
        lam = RNG.uniform(1e4, 1e6, 8)
        eps = 1e-6
        dH = (wrench_map(a + eps, P) - wrench_map(a - eps, P)) / (2 * eps) @ lam
        J = np.column_stack([dH, H])
        assert np.linalg.matrix_rank(J, tol=1e-9 * np.abs(J).max()) == 5


def test_layout_and_yaw_balance_of_coaxial_pairs():
    r = rotor_positions(0.135, 0.16)
    for i, j in [(0, 5), (1, 6), (2, 7), (3, 4)]:  # pairs (1,6), (2,7), (3,8), (4,5)
        np.testing.assert_array_equal(r[i], r[j])
    assert np.all(r[[0, 1, 5, 6], 0] > 0) and np.all(r[[2, 3, 4, 7], 0] < 0)
    assert r[1, 1] > 0 and r[0, 1] < 0 and r[2, 1] > 0 and r[3, 1] < 0
    for a in (0.0, 0.7):
        H = wrench_map(a, P)
        for i, j in [(0, 5), (1, 6), (2, 7), (3, 4)]:
            lam = np.zeros(8)
            lam[[i, j]] = 4e5  # the two rotors of a pair at equal speed
            w = H @ lam
            # equal speeds: the pair's drag torques cancel, only the thrust moment remains
            np.testing.assert_allclose(w[3:], 2 * 4e5 * np.cross(r[i], H[:3, i]), atol=1e-12)
            # the two columns differ only by opposite drag torques along the thrust axis
            sign = (-1.0) ** (i + 1)
            np.testing.assert_allclose(H[3:, i] - H[3:, j],
                                       2 * sign * P.rotor.k_b * H[:3, i] / P.rotor.k_t,
                                       atol=1e-15)
        # all eight equal: no yaw torque
        assert (H @ np.full(8, 4e5))[5] == pytest.approx(0.0, abs=1e-12)


def test_hover_balance():
    """Level hover at l = 0, a = 0: eight equal speeds with total thrust m g."""
    m, g = P.mass.total_kg, P.gravity_m_s2
    lam = np.full(8, m * g / (8 * P.rotor.k_t))
    w = wrench_map(0.0, P) @ lam
    np.testing.assert_allclose(w, [0, 0, m * g, 0, 0, 0], atol=1e-12)
    v_dot, w_dot = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), w, m=m,
                                      I_diag=inertia_diag(0.0, P), d=0.0, g=g)
    np.testing.assert_allclose(v_dot, 0, atol=1e-12)
    np.testing.assert_allclose(w_dot, 0, atol=1e-12)


def test_free_fall_and_offset_hover():
    m, g = P.mass.total_kg, P.gravity_m_s2
    v_dot, _ = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), np.zeros(6), m=m,
                                  I_diag=inertia_diag(0.0, P), d=0.0, g=g)
    np.testing.assert_allclose(v_dot, [0, 0, -g])
    # CoM forward: hover needs T_front - T_back = m g d / L (erratum 2 static check)
    l = 0.18
    d = float(com_offset(l, P))
    L = P.geometry.arm_x_m
    Tf = (m * g + m * g * d / L) / 2
    Tb = (m * g - m * g * d / L) / 2
    lam = np.zeros(8)
    lam[[0, 1, 5, 6]] = Tf / 4 / P.rotor.k_t
    lam[[2, 3, 4, 7]] = Tb / 4 / P.rotor.k_t
    w = wrench_map(0.0, P) @ lam
    _, w_dot = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), w, m=m,
                                  I_diag=inertia_diag(l, P), d=d, g=g)
    np.testing.assert_allclose(w_dot, 0, atol=1e-12)


def test_gravity_torque_sign_and_attitude():
    m, g, d = 3.12, 9.81, 0.05
    # level: nose-down (+y_B) torque when the CoM is forward
    np.testing.assert_allclose(gravity_torque_B(np.eye(3), d, m, g), [0, m * g * d, 0])
    for _ in range(10):
        R = rpy_to_R(*RNG.uniform(-1, 1, 3))
        expected = np.cross([d, 0, 0], R.T @ np.array([0, 0, -m * g]))
        np.testing.assert_allclose(gravity_torque_B(R, d, m, g), expected, atol=1e-12)


def test_com_offset_and_inertia():
    l = np.array([0.0, 0.1, 0.18])
    np.testing.assert_allclose(com_offset(l, P), 0.8775 / 3.12 * l)
    I_l = inertia_diag(l, P)
    np.testing.assert_allclose(I_l[:, 0], 0.0444)
    np.testing.assert_allclose(I_l[:, 1], 0.49 * l**2 + 0.0538)
    np.testing.assert_allclose(I_l[:, 2], 0.52 * l**2 + 0.0795)
    rb = with_overrides(P, {"inertia.model": "rigid_body"})
    s = 0.8775 * (1 - 0.8775 / 3.12)
    np.testing.assert_allclose(inertia_diag(l, rb)[:, 1], 0.0538 + s * l**2)
    # parallel-axis value about the system CoM, computed from two point masses
    mS, m, x = 0.8775, 3.12, 0.18
    dcom = mS / m * x
    assert s * x**2 == pytest.approx(mS * (x - dcom) ** 2 + (m - mS) * dcom**2)


def test_rotation_helpers():
    for _ in range(20):
        rpy = RNG.uniform([-1.5, -1.5, -3], [1.5, 1.5, 3])
        R = rpy_to_R(*rpy)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R_to_rpy(R), rpy, atol=1e-12)
        np.testing.assert_allclose(quat_to_R(R_to_quat(R)), R, atol=1e-12)
        a, b = RNG.normal(size=3), RNG.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b))
        np.testing.assert_allclose(vee(skew(a)), a)
    # ZYX: a pure pitch maps x_B toward -z_W for positive pitch (nose down)
    assert rpy_to_R(0, 0.3, 0)[2, 0] == pytest.approx(-np.sin(0.3))


def test_rotating_one_body_vector_at_many_attitudes_matches_scipy():
    from scipy.spatial.transform import Rotation

    from comshift.model.rotations import rotate_rpy_rows_into

    rpy = RNG.uniform([-1.5, -1.5, -3], [1.5, 1.5, 3], size=(50, 3))
    v_B = np.array([0.62, -0.05, 0.11])
    out = np.empty((50, 3))
    rotate_rpy_rows_into(rpy, v_B, out)
    # independent: SciPy's intrinsic Z-Y-X Euler angles (yaw, pitch, roll)
    want = Rotation.from_euler("ZYX", rpy[:, ::-1]).apply(v_B)
    np.testing.assert_allclose(out, want, atol=1e-12)


def test_fast_wrench_map_equals_reference():
    from comshift.model.wrench import WrenchMap

    for p in (P, with_overrides(P, {"rotor.coaxial_efficiency": 0.8, "geometry.arm_y_m": 0.2})):
        fast = WrenchMap(p)
        for a in RNG.uniform(-np.pi / 2, np.pi / 2, 10):
            lam = RNG.uniform(0, 1e6, 8)
            np.testing.assert_allclose(fast.matrix(a), wrench_map(a, p), rtol=1e-13, atol=1e-13)
            np.testing.assert_allclose(fast.apply(a, lam), wrench_map(a, p) @ lam, rtol=1e-12)


def test_hover_speeds_balance_weight_and_gravity_torque():
    from comshift.model.wrench import hover_speeds

    for l in (0.0, 0.1, 0.18):
        for eta in (1.0, 0.8):
            p = with_overrides(P, {"rotor.coaxial_efficiency": eta})
            om = hover_speeds(p, l)
            d = float(com_offset(l, p))
            w = wrench_map(0.0, p) @ om**2
            _, w_dot = body_accelerations(np.eye(3), np.zeros(3), np.zeros(3), w,
                                          m=p.mass.total_kg, I_diag=inertia_diag(l, p), d=d,
                                          g=p.gravity_m_s2)
            assert w[2] == pytest.approx(p.mass.total_kg * p.gravity_m_s2)
            np.testing.assert_allclose(w_dot, 0, atol=1e-10)
