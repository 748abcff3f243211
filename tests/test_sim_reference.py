"""The reference plant against closed forms: free fall, hover, contact statics, actuators.

Every check runs the one implementation (the kernels of comshift.sim.reference, through
ReferencePlant or called directly), compiled or interpreted as COMSHIFT_JIT says.
"""

import math

import numpy as np
import pytest

from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import load_params, with_overrides
from comshift.sim.contact import Wall, WallContact
from comshift.sim.reference import (
    BODY,
    PLANT_CONFIG,
    PLANT_STATE,
    InitialState,
    ReferencePlant,
    contact_point,
    contact_wrench,
    reference_config,
    update_anchors,
)

P = load_params()
#: The former regularised Coulomb friction (the option foam.friction_model: regularised).
P_REG = with_overrides(P, {"foam.friction_model": "regularised"})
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


def wall_force(pc, p_WT, v_WT, ps=None):
    """contact_wrench for a level vehicle at rest in rotation whose tip is at p_WT, moving at
    v_WT; ``ps`` holds the anchors (none by default)."""
    x = BODY.zeros()
    BODY.pack(x, p_WB=np.asarray(p_WT) - pc[PLANT_CONFIG.ix.x_T] * np.array([1.0, 0.0, 0.0]),
              q_WB=(1.0, 0.0, 0.0, 0.0), v_WB_B=v_WT)
    f, tau = np.zeros(3), np.zeros(3)
    fn = contact_wrench(pc, PLANT_STATE.zeros() if ps is None else ps, np.eye(3).ravel(), x, f,
                        tau)
    # the torque about O_B of the force at the tip (x_T, 0, 0)
    np.testing.assert_allclose(tau, np.cross([pc[PLANT_CONFIG.ix.x_T], 0, 0], f), atol=1e-12)
    return f, fn


def test_contact_force_closed_forms():
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    c = reference_config(P_REG, DT, wall, stiffness_n_m=3000.0, damping_ns_m=30.0, friction=0.4,
                         v_eps_m_s=0.01)
    # tip 5 mm inside, at rest: f = k delta along -x_W (the wall pushes the vehicle back)
    f, fn = wall_force(c, [1.005, 0.0, 1.0], np.zeros(3))
    assert fn == pytest.approx(15.0)
    np.testing.assert_allclose(f, [-15.0, 0, 0], atol=1e-12)
    # moving into the wall adds damping
    _, fn = wall_force(c, [1.005, 0.0, 1.0], [0.1, 0.0, 0.0])
    assert fn == pytest.approx(15.0 + 3.0)
    # sliding up fast: friction mu f_n downward
    f, fn = wall_force(c, [1.005, 0.0, 1.0], [0.0, 0.0, 1.0])
    assert f[2] == pytest.approx(-0.4 * 15.0, rel=1e-4)
    # pulling out faster than the foam relaxes: no adhesion
    f, fn = wall_force(c, [1.005, 0.0, 1.0], [-1.0, 0.0, 0.0])
    assert fn == 0.0 and not f.any()
    # outside: nothing
    f, fn = wall_force(c, [0.99, 0.0, 1.0], np.zeros(3))
    assert fn == 0.0 and not f.any()
    # rotated wall (yaw 90 deg faces -y_W)
    c2 = reference_config(P, DT, Wall(p_W0=(0.0, 2.0, 0.0), yaw_rad=math.pi / 2),
                          stiffness_n_m=1000.0, damping_ns_m=0.0, friction=0.0)
    f, fn = wall_force(c2, [0.3, 2.01, 1.0], np.zeros(3))
    np.testing.assert_allclose(f, [0, -10.0, 0], atol=1e-9)
    # free flight: no force even inside the plane of another configuration's wall
    f, fn = wall_force(reference_config(P, DT), [1.005, 0.0, 1.0], np.zeros(3))
    assert fn == 0.0 and not f.any()


def test_tip_velocity_includes_the_rotation():
    """A yaw rate moves the tip sideways (v_T = v + w x p_BT): friction opposes it."""
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    pc = reference_config(P_REG, DT, wall, stiffness_n_m=1000.0, damping_ns_m=0.0,
                          friction=0.5, v_eps_m_s=1e-6)
    x = BODY.zeros()
    BODY.pack(x, p_WB=(1.01 - P.tip_x_m, 0.0, 1.0), q_WB=(1.0, 0.0, 0.0, 0.0),
              w_WB_B=(0.0, 0.0, 1.0))
    f, tau = np.zeros(3), np.zeros(3)
    fn = contact_wrench(pc, PLANT_STATE.zeros(), np.eye(3).ravel(), x, f, tau)
    assert fn == pytest.approx(10.0)
    np.testing.assert_allclose(f, [-10.0, -5.0, 0.0], rtol=1e-9)  # tip moves +y_W


TIP0 = np.array([1.005, 0.0, 1.0])  # a tip 5 mm inside the wall at x = 1 m


def test_stick_slip_spring_holds_then_slips_at_mu_fn():
    """A stuck tip pulled from its anchor: -k_s e up to mu f_n, then mu f_n against e."""
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    ks, mu = P.foam.shear_stiffness_n_m, 0.4
    pc = reference_config(P, DT, wall, stiffness_n_m=3000.0, damping_ns_m=30.0, friction=mu)
    ps = PLANT_STATE.zeros()
    S = PLANT_STATE.ix
    ps[S.anchor:S.anchor + 3] = TIP0
    ps[S.stuck] = 1.0
    # 1 mm up and 0.5 mm sideways of the anchor, 5 mm deep: f_n = 15 N, mu f_n = 6 N
    e = np.array([0.0, 0.0005, 0.001])
    f, fn = wall_force(pc, TIP0 + e, np.zeros(3), ps)
    assert fn == pytest.approx(15.0)
    np.testing.assert_allclose(f, [-15.0, -ks * e[1], -ks * e[2]], rtol=1e-12)
    # 5 mm away: k_s |e| = 15 N > 6 N: slips, |f_t| = mu f_n, against e
    e = np.array([0.0, 0.003, 0.004])
    f, fn = wall_force(pc, TIP0 + e, np.zeros(3), ps)
    np.testing.assert_allclose(f[1:], -mu * 15.0 * e[1:] / np.linalg.norm(e), rtol=1e-12)
    # the depth offset of the anchor does not count (tangential part only)
    ps[S.anchor] = 1.002
    f2, _ = wall_force(pc, TIP0 + e, np.zeros(3), ps)
    np.testing.assert_allclose(f2, f, rtol=1e-12)
    # no anchor yet (first touch): only the shear damping acts
    ps[S.stuck] = 0.0
    f, _ = wall_force(pc, [1.005, 0.0, 1.0], [0.0, 0.01, 0.0], ps)
    assert f[1] == pytest.approx(-P.foam.shear_damping_ns_m * 0.01)


def test_anchor_set_on_touch_dragged_at_slip_and_dropped_off_the_wall():
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    ks, mu = P.foam.shear_stiffness_n_m, 0.4
    pc = reference_config(P, DT, wall, stiffness_n_m=3000.0, damping_ns_m=0.0, friction=mu)
    S = PLANT_STATE.ix
    ps = PLANT_STATE.zeros()
    x_T = P.tip_x_m

    def put(p_WT):
        ps[S.x:S.x + 3] = np.asarray(p_WT) - (x_T, 0.0, 0.0)
        ps[S.x + 3:S.x + 7] = (1.0, 0.0, 0.0, 0.0)
        update_anchors(pc, ps, np.zeros(9))

    put([1.005, 0.0, 1.0])  # touches: anchored where it is
    assert ps[S.stuck] == 1.0
    np.testing.assert_allclose(ps[S.anchor:S.anchor + 3], [1.005, 0.0, 1.0])
    put([1.005, 0.001, 1.0])  # 1 mm: 3 N < mu f_n = 6 N, stays
    np.testing.assert_allclose(ps[S.anchor:S.anchor + 3], [1.005, 0.0, 1.0])
    put([1.005, 0.010, 1.0])  # 10 mm: slipped; the anchor trails by mu f_n / k_s = 2 mm
    np.testing.assert_allclose(ps[S.anchor:S.anchor + 3], [1.005, 0.010 - mu * 15.0 / ks, 1.0])
    put([0.99, 0.0, 1.0])  # off the wall: the anchor is dropped
    assert ps[S.stuck] == 0.0


def _tilted_patch_against_the_wall(w_WB_B, v_WB_B=(0.01, -0.02, 0.03)):
    """A 4-corner patch (s = 4 cm) on a yawed, pitched vehicle, its tip 2 mm inside the wall."""
    from comshift.sim.contact import contact_points

    p = with_overrides(P, {"foam.patch_span_m": 0.04})
    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    pc = reference_config(p, DT, wall, stiffness_n_m=3000.0, damping_ns_m=30.0, friction=0.4)
    R = rpy_to_R(0.03, -0.05, 0.08)
    p_WB = np.array([1.002, 0.1, 1.0]) - R @ np.array([p.tip_x_m, 0.0, 0.0])
    v_B = np.array(v_WB_B, dtype=float)
    x = BODY.zeros()
    BODY.pack(x, p_WB=p_WB, q_WB=R_to_quat(R), v_WB_B=v_B, w_WB_B=w_WB_B)
    return pc, x, R, p_WB, v_B, contact_points(p)


def test_contact_point_closed_forms():
    """Each corner: p_WC = p_WB + R p_BC, delta = n . (p_W0 - p_WC), v_WC = R (v_B + w x p_BC),
    f_n = (k delta - c n . v_WC) / 4, computed here with NumPy."""
    w_B = np.array([0.2, -0.4, 0.6])
    pc, x, R, p_WB, v_B, pts = _tilted_patch_against_the_wall(w_B)
    n_W = np.array([-1.0, 0.0, 0.0])
    touching = 0
    for j, p_BC in enumerate(pts):
        got = np.array(contact_point(pc, x, R.ravel(), j, 0.25))
        p_WC = p_WB + R @ p_BC
        v_WC = R @ (v_B + np.cross(w_B, p_BC))
        delta = n_W @ (np.array([1.0, 0.0, 0.0]) - p_WC)
        np.testing.assert_allclose(got[:3], p_WC, rtol=0, atol=1e-14)
        np.testing.assert_allclose(got[3:6], v_WC, rtol=0, atol=1e-14)
        assert got[6] == pytest.approx(n_W @ v_WC, abs=1e-14)
        assert got[7] == pytest.approx(delta, abs=1e-14)
        assert got[8] == pytest.approx((3000.0 * delta - 30.0 * (n_W @ v_WC)) / 4, abs=1e-11)
        touching += delta > 0
    assert 0 < touching < 4  # the pose puts some corners in and some out


def test_wrench_and_anchors_agree_on_which_corners_touch():
    """contact_wrench and update_anchors share one penetration test: a corner pushes exactly
    when it keeps an anchor: a corner inside the wall but pulled out faster than the foam
    relaxes (f_n < 0) does neither, nor does one outside whose f_n would be positive."""
    kinds = set()
    for w_B, v_B in (([0.0, 0.0, 0.0], [0.01, 0.0, 0.0]), ([0.0, 3.0, 0.0], [0.0, 0.0, 0.0]),
                     ([0.0, -3.0, 0.0], [0.0, 0.1, 0.0]), ([0.0, 0.0, 0.0], [-0.2, 0.0, 0.0]),
                     ([4.0, 0.0, 0.0], [-0.05, 0.0, 0.0])):
        pc, x, R, *_ = _tilted_patch_against_the_wall(np.array(w_B), v_B)
        for j in range(4):
            *_, delta, f_n = contact_point(pc, x, R.ravel(), j, 0.25)
            kinds.add((bool(delta > 0), bool(f_n > 0)))
        ps = PLANT_STATE.zeros()
        S = PLANT_STATE.ix
        ps[S.x:S.x + 13] = x
        update_anchors(pc, ps, np.zeros(9))
        stuck = ps[S.stuck:S.stuck + 4].copy()
        pushing = []
        for j in range(4):  # one corner at a time: the others moved far out of the wall
            one = pc.copy()
            one[PLANT_CONFIG.ix.n_pts] = 1.0
            one[PLANT_CONFIG.ix.p_BC:PLANT_CONFIG.ix.p_BC + 3] = \
                pc[PLANT_CONFIG.ix.p_BC + 3 * j:PLANT_CONFIG.ix.p_BC + 3 * j + 3]
            one[PLANT_CONFIG.ix.k] *= 0.25
            one[PLANT_CONFIG.ix.c] *= 0.25
            fn = contact_wrench(one, PLANT_STATE.zeros(), R.ravel(), x, np.zeros(3), np.zeros(3))
            pushing.append(fn > 0.0)
        assert list(stuck == 1.0) == pushing, (w_B, v_B)
    assert kinds == {(True, True), (True, False), (False, True), (False, False)}


def test_wall_contact_holds_the_values_the_plant_uses():
    wall = Wall(p_W0=(1.0, 0.2, 0.0), yaw_rad=0.3)
    wc = WallContact(wall, stiffness_n_m=2000.0, damping_ns_m=20.0, friction=0.3, v_eps_m_s=0.02)
    plant = ReferencePlant(P, DT, InitialState(), wc)
    np.testing.assert_array_equal(
        plant.pc, reference_config(P, DT, wall, stiffness_n_m=2000.0, damping_ns_m=20.0,
                                   friction=0.3, v_eps_m_s=0.02))
    cfg = PLANT_CONFIG
    assert cfg.get(plant.pc, "has_wall") == 1.0 and cfg.get(plant.pc, "k") == 2000.0
    np.testing.assert_array_equal(cfg.get(plant.pc, "n_W"), wall.n_W)
    assert cfg.get(ReferencePlant(P, DT, InitialState()).pc, "has_wall") == 0.0
    # defaults come from the parameters
    d = reference_config(P, DT, wall)
    assert cfg.get(d, "k") == P.contact.stiffness_n_m and cfg.get(d, "mu") == P.contact.friction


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
    plant = ReferencePlant(P, DT, InitialState())
    cmd = np.full(8, 500.0)
    cmd[0] = 5000.0  # beyond omega_max
    cmd[2] = -100.0  # below zero
    for _ in range(30):  # one time constant
        s = plant.step(cmd, 0.0, 0.0)
    om = s.omega
    assert om[1] == pytest.approx(500.0 * (1 - math.exp(-1)), rel=1e-9)
    assert om[0] == pytest.approx(P.rotor.omega_max_rad_s * (1 - math.exp(-1)), rel=1e-9)
    assert om[2] == 0.0


def test_servo_rate_limit_and_range():
    plant = ReferencePlant(P, DT, InitialState())
    s = plant.step(np.zeros(8), 1.0, 0.0)
    assert s.tilt_rad == pytest.approx(P.tilt.rate_limit_rad_s * DT)  # rate-limited first step
    for _ in range(5000):
        s = plant.step(np.zeros(8), 3.0, 0.0)
    assert s.tilt_rad == pytest.approx(math.pi / 2)  # range end
    # far from the rate limit: the first-order lag, a <- a + (a* - a)(1 - e^{-dt/tau})
    a0 = s.tilt_rad
    s = plant.step(np.zeros(8), a0 - 1e-4, 0.0)
    gain = 1.0 - math.exp(-DT / P.tilt.time_constant_s)
    assert s.tilt_rad == pytest.approx(a0 - 1e-4 * gain, abs=1e-15)


def test_initial_actuators_are_clamped_to_their_ranges():
    plant = ReferencePlant(P, DT, InitialState(tilt_rad=5.0, plate_l_m=-1.0))
    assert plant.state.tilt_rad == pytest.approx(P.tilt_range_rad[1])
    assert plant.state.plate_l_m == 0.0


def test_plate_rate_limit():
    plant = ReferencePlant(P, DT, InitialState())
    for _ in range(1000):
        s = plant.step(np.zeros(8), 0.0, 0.18)
    assert s.plate_l_m == pytest.approx(P.plate.speed_m_s * 1.0)
    for _ in range(100):
        s = plant.step(np.zeros(8), 0.0, 0.18, plate_speed_m_s=0.01)
    assert s.plate_l_m == pytest.approx(0.001 + 0.001)
