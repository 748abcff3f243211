"""The generated MuJoCo model against the analytic model (cross-implementation checks)."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from comshift.model.inertia import com_offset  # noqa: E402
from comshift.model.rotations import quat_to_R  # noqa: E402
from comshift.model.wrench import thrust_coefficients, wrench_map  # noqa: E402
from comshift.params import load_params, with_overrides  # noqa: E402
from comshift.sim.contact import Wall  # noqa: E402
from comshift.sim.mujoco_model import build_mjcf  # noqa: E402

P = load_params()


def compile_model(p=P, **kw):
    m = mujoco.MjModel.from_xml_string(build_mjcf(p, **kw))
    return m, mujoco.MjData(m)


def set_state(m, d, *, tilt=0.0, plate=0.0, thrust=None, rpy_quat=(1, 0, 0, 0)):
    d.qpos[:] = 0
    d.qpos[0:3] = (0.2, -0.1, 1.0)
    d.qpos[3:7] = rpy_quat
    d.qpos[m.jnt_qposadr[m.joint("tilt").id]] = tilt
    d.qpos[m.jnt_qposadr[m.joint("plate").id]] = plate
    if thrust is not None:
        d.act[0:8] = thrust
    mujoco.mj_forward(m, d)


@pytest.mark.parametrize("over", [
    {"rotor.coaxial_efficiency": 1.0}, {"rotor.coaxial_efficiency": 0.8},
    {"rotor.coaxial_efficiency": 0.9, "aero.pair_efficiency": [0.95, 0.9, 0.85, 0.8],
     "aero.pair_drag_factor": [1.2, 0.9, 1.1, 1.3]}])
def test_actuator_wrench_equals_analytic_map(over):
    p = with_overrides(P, over)
    m, d = compile_model(p)
    rng = np.random.default_rng(1)
    k_t = thrust_coefficients(p)
    for _ in range(10):
        a = rng.uniform(-1.5, 1.5)
        thrust = rng.uniform(0, 10, 8)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        set_state(m, d, tilt=a, thrust=thrust, rpy_quat=q)
        R = quat_to_R(q)
        w_B = wrench_map(a, p) @ (thrust / k_t)  # lambda = T / k_t,i
        f = d.qfrc_actuator
        # free joint: force in W, torque about the body origin O_B in B
        np.testing.assert_allclose(f[0:3], R @ w_B[:3], atol=1e-9)
        np.testing.assert_allclose(f[3:6], w_B[3:], atol=1e-9)


def test_total_mass_and_com_shift():
    m, d = compile_model()
    assert m.body_subtreemass[m.body("airframe").id] == pytest.approx(P.mass.total_kg)
    assert m.body_mass[m.body("plate").id] == pytest.approx(P.mass.plate_kg)
    for l in (0.0, 0.05, 0.18, 0.4):
        set_state(m, d, plate=l)
        com_B = quat_to_R(d.qpos[3:7]).T @ (d.subtree_com[m.body("airframe").id] - d.qpos[0:3])
        np.testing.assert_allclose(com_B, [float(com_offset(l, P)), 0, 0], atol=1e-12)


def composite_inertia_about_com(m, d):
    """Whole-vehicle inertia (3, 3) about its CoM, in B, summed body by body."""
    root = m.body("airframe").id
    R_WB = d.xmat[root].reshape(3, 3)
    c = d.subtree_com[root]
    J = np.zeros((3, 3))
    for b in range(1, m.nbody):
        R = R_WB.T @ d.ximat[b].reshape(3, 3)
        r = R_WB.T @ (d.xipos[b] - c)
        J += R @ np.diag(m.body_inertia[b]) @ R.T
        J += m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    return J


def test_inertia_at_plate_zero_is_the_papers_and_grows_by_parallel_axis():
    m, d = compile_model()
    set_state(m, d, plate=0.0)
    J0 = composite_inertia_about_com(m, d)
    np.testing.assert_allclose(np.diag(J0), [0.0444, 0.0538, 0.0795], rtol=1e-9)
    np.testing.assert_allclose(J0 - np.diag(np.diag(J0)), 0, atol=1e-12)
    s = P.mass.plate_kg * (1 - P.com_ratio)  # 0.631 kg, erratum 7
    for l in (0.09, 0.18):
        set_state(m, d, plate=l)
        J = composite_inertia_about_com(m, d)
        np.testing.assert_allclose(np.diag(J) - np.diag(J0), [0, s * l**2, s * l**2], atol=1e-12)


def test_hover_keyframe_is_at_rest():
    m, d = compile_model()
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() < 1e-8
    for _ in range(1000):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos[0:3], [0, 0, 1], atol=1e-6)


def test_actuator_count_and_ranges():
    m, _ = compile_model()
    assert m.nu == 10
    t_max = thrust_coefficients(P) * P.rotor.omega_max_rad_s**2
    np.testing.assert_allclose(m.actuator_ctrlrange[:8], np.column_stack([np.zeros(8), t_max]))
    np.testing.assert_allclose(m.actuator_ctrlrange[8], np.radians([-90, 90]))
    # reaction torque per newton: (-1)^i k_b / k_t about the thrust axis
    np.testing.assert_allclose(m.actuator_gear[:8, 5], [(-1) ** i * 0.017 for i in range(1, 9)])
    assert (m.actuator_dyntype[:8] == mujoco.mjtDyn.mjDYN_FILTEREXACT).all()
    np.testing.assert_allclose(m.actuator_dynprm[:8, 0], P.rotor.time_constant_s)


def random_params(rng):
    m = rng.uniform(1.5, 6.0)
    L = rng.uniform(0.1, 0.3)
    over = {
        "mass.total_kg": m,
        "mass.plate_kg": rng.uniform(0.15, 0.4) * m,
        "geometry.arm_x_m": L,
        "geometry.arm_y_m": rng.uniform(0.1, 0.3),
        "geometry.frame_length_m": rng.uniform(0.3, 0.6),
        "rotor.k_t": rng.uniform(0.8e-5, 2e-5),
        "rotor.coaxial_efficiency": rng.uniform(0.7, 1.0),
        "contact.stiffness_n_m": rng.uniform(1000, 8000),
        "contact.friction": rng.uniform(0, 1),
        "plate.operational_max_m": 0.1,
        "inertia.ixx_kgm2": 0.015 * m * (1 + 4 * L),
        "inertia.iyy0_kgm2": 0.02 * m * (1 + 4 * L),
        "inertia.izz0_kgm2": 0.03 * m * (1 + 4 * L),
    }
    return with_overrides(P, over)


@pytest.mark.parametrize("seed", range(5))
def test_random_valid_params_compile_and_step_without_warnings(seed):
    p = random_params(np.random.default_rng(seed))
    m, d = compile_model(p, wall=Wall((0.8, 0.0, 0.0)))
    mujoco.mj_resetDataKeyframe(m, d, m.key("hover").id)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc[:6]).max() < 1e-6  # hover keyframe balances this vehicle too
    for _ in range(1000):
        mujoco.mj_step(m, d)
    assert d.warning.number.sum() == 0
    assert np.isfinite(d.qpos).all()


@pytest.mark.parametrize("sets", [{}, {"params.foam.patch_span_m": 0.2}])
def test_push_on_both_engines_gives_the_same_steady_force(sets):
    """Same scenario, two plants: steady contact forces agree within 1 % and match K dp (with a
    contact patch too: its four corners share the foam's stiffness)."""

    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    forces = {}
    for engine in ("reference", "mujoco"):
        res = run(resolve(push_scenario(dp=0.6, hold=6.0), engine=engine, sets=sets))
        assert res.summary["outcome"] == "complete", (engine, res.summary["outcome_message"])
        ph = res.summary["phases"][-1]
        assert ph["contact_fraction"] == 1.0
        forces[engine] = ph["f_contact_mean_N"]
    K, k = P.control.K_p[0], P.contact.stiffness_n_m
    assert forces["mujoco"] == pytest.approx(K * 0.6 / (1 + K / k), rel=0.02)
    assert forces["mujoco"] == pytest.approx(forces["reference"], rel=0.01)


def creep_scenario(hold=60.0, dp=1.2, plate=0.18):
    """Scenario-1 style: plate at 0.18 m, a push at dp = 1.2 m held ``hold`` s."""
    from comshift.scenarios import Scenario

    return Scenario.model_validate({
        "name": "creep", "seed": 3, "wall": {"enabled": True, "x_m": 1.0},
        "initial": {"p_WB_m": [0.3, 0.0, 1.0], "plate_l_m": plate},
        "phases": [
            {"name": "approach", "duration_s": 4.0, "mode": "navigation", "dp_m": -0.1,
             "position_m": [0.3, 0.0, 1.0], "ramp_s": 2.0},
            {"name": "handover", "duration_s": 1.0, "mode": "interaction"},
            {"name": "push", "duration_s": hold, "mode": "interaction", "dp_m": dp,
             "ramp_s": 3.0, "settle_s": 10.0}]})


def tip_track(res):
    """(t, p_WT (n, 3), rpy (n, 3)) of the alignment-frame tip from a run's log."""
    from comshift.model.rotations import rpy_to_R

    log = res.log
    p = log[["p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m"]].to_numpy()
    rpy = log[["rpy_WB_roll_rad", "rpy_WB_pitch_rad", "rpy_WB_yaw_rad"]].to_numpy()
    x_T = res.setup.plant_params.tip_x_m
    tip = p + np.array([rpy_to_R(*r)[:, 0] * x_T for r in rpy])
    return log.t_s.to_numpy(), tip, rpy


def test_both_plants_hold_the_tip_over_a_long_push():
    """60 s at dp = 1.2 m (about 26 N): neither plant lets the tip creep along the wall.

    From 10 s into the push to its end the tangential tip drift stays below 3 mm and yaw and
    pitch below 0.3 deg on both plants, and they agree within those bounds. The former
    regularised friction of the reference plant (a damper, no stick) slid 13 mm and yawed
    0.84 deg here while MuJoCo drifted 1.5 mm and 0.17 deg.
    """
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    drift = {}
    for engine in ("reference", "mujoco"):
        res = run(resolve(creep_scenario(), engine=engine), observer=False)
        assert res.summary["outcome"] == "complete", (engine, res.summary["outcome_message"])
        t, tip, rpy = tip_track(res)
        k0 = np.searchsorted(t, 15.0)
        d = tip[k0:] - tip[k0]
        drift[engine] = (np.abs(d[:, 1:]).max(), abs(rpy[-1, 2] - rpy[k0, 2]),
                         abs(rpy[-1, 1] - rpy[k0, 1]))
        assert res.log.f_n_N.to_numpy()[-1] == pytest.approx(26.2, abs=1.0)
    for engine, (slip, yaw, pitch) in drift.items():
        assert slip < 3e-3, (engine, slip)
        assert yaw < np.radians(0.3) and pitch < np.radians(0.3), (engine, yaw, pitch)
    ref, mj = drift["reference"], drift["mujoco"]
    assert abs(ref[0] - mj[0]) < 3e-3 and abs(ref[1] - mj[1]) < np.radians(0.3)


def test_the_verdict_sees_the_former_friction_creep():
    """The summary's creep metrics and the sweep verdict: the reference plant's stick-slip push
    is stable; with the former regularised friction the same steady push creeps."""
    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from comshift.sweep.verdict import TIP_SLIP_MAX_M, creep_within_limits, verdict

    labels = {}
    for model in ("stick_slip", "regularised"):
        res = run(resolve(creep_scenario(), engine="reference",
                          sets={"params.foam.friction_model": model}), observer=False)
        ph = res.summary["phases"][-1]
        t, tip, _ = tip_track(res)
        k = t >= ph["drift_from_s"] - 1e-9
        d = tip[k] - tip[k][0]
        # the summary's slip is the tip's tangential excursion (the wall faces -x_W)
        assert ph["tip_slip_m"] == pytest.approx(np.hypot(d[:, 1], d[:, 2]).max(), rel=1e-6)
        row = {"outcome": res.summary["outcome"], **{f"push.{k}": v for k, v in ph.items()}}
        labels[model] = (verdict(row, "push"), creep_within_limits(ph), ph["tip_slip_m"])
    assert labels["stick_slip"][:2] == ("stable", True)
    assert labels["regularised"][:2] == ("creeping", False)
    assert labels["regularised"][2] > 2 * TIP_SLIP_MAX_M


def test_mujoco_warning_ends_the_run_and_keeps_the_log():

    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    scn = push_scenario(dp=0.6, hold=3.0)
    scn = scn.model_copy(update={"wall": scn.wall.model_copy(update={"stiffness_n_m": 1e10})})
    res = run(resolve(scn, engine="mujoco"))
    assert res.summary["outcome"] in ("physics_warning", "non_finite_state")
    assert 0 < len(res.log) < 250 * scn.duration_s
    assert res.summary["outcome_time_s"] is not None


def _patch_torque_mujoco(p, angle, axis, depth=0.005):
    """MuJoCo: the airframe held at a small yaw or pitch ``angle`` about the tip, its tip ``depth``
    inside the wall; the carriers settle; the wall's torque about the tip centre T [N m] (3,)."""
    from comshift.model.rotations import R_to_quat, rpy_to_R
    from comshift.sim.mujoco_plant import MujocoPlant
    from comshift.sim.state import InitialState

    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    R = rpy_to_R(0.0, angle if axis == "pitch" else 0.0, angle if axis == "yaw" else 0.0)
    p_WT = np.array([1.0 + depth, 0.0, 1.0])
    p_WB = p_WT - R @ np.array([p.tip_x_m, 0.0, 0.0])
    plant = MujocoPlant(p, 1e-3, InitialState(p_WB=tuple(p_WB), q_WB=tuple(R_to_quat(R))), wall)
    m, d = plant.model, plant.data
    m.opt.gravity[:] = 0.0
    from comshift.sim.contact import contact_points
    from comshift.sim.mujoco_model import tip_names

    for name, p_BC in zip(tip_names(len(contact_points(p))), contact_points(p), strict=True):
        joint = m.joint("foam" if name == "tip" else f"foam_{name[4:]}")
        d.qpos[m.jnt_qposadr[joint.id]] = -((p_WB + R @ p_BC)[0] - 1.0)  # start compressed
    q0 = d.qpos[:7].copy()
    for _ in range(400):  # hold the airframe, let the foam carriers settle on the wall
        d.qpos[:7], d.qvel[:6] = q0, 0.0
        mujoco.mj_step(m, d)
    d.qpos[:7], d.qvel[:6] = q0, 0.0
    mujoco.mj_forward(m, d)
    tau = np.zeros(3)
    force6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, force6)
        f_W = c.frame.reshape(3, 3).T @ force6[:3]
        f_W = f_W if c.geom1 == plant._wall_geom else -f_W  # the force on the carrier (geom2)
        tau += np.cross(c.pos - p_WT, f_W)
    return tau


def _patch_torque_reference(p, angle, axis, depth=0.005):
    """Reference plant: the same pose; the wall's torque about T [N m] (3,).

    ``axis`` ``yaw`` or ``pitch`` (no anchors yet: the normal springs only), or ``twist``: a
    roll about x_B, the wall normal, with every point stuck where it was at angle 0 (the shear
    springs).
    """
    from comshift.model.rotations import R_to_quat, rpy_to_R
    from comshift.sim.contact import contact_points
    from comshift.sim.reference import BODY, PLANT_STATE, contact_wrench, reference_config

    R = rpy_to_R(angle if axis == "twist" else 0.0, angle if axis == "pitch" else 0.0,
                 angle if axis == "yaw" else 0.0)
    p_WT = np.array([1.0 + depth, 0.0, 1.0])
    p_BT = np.array([p.tip_x_m, 0.0, 0.0])
    x = BODY.zeros()
    BODY.pack(x, p_WB=p_WT - R @ p_BT, q_WB=R_to_quat(R))
    ps = PLANT_STATE.zeros()
    if axis == "twist":  # anchored where the points were before the twist
        S = PLANT_STATE.ix
        for j, p_BC in enumerate(contact_points(p)):
            ps[S.anchor + 3 * j:S.anchor + 3 * j + 3] = p_WT + (p_BC - p_BT)
            ps[S.stuck + j] = 1.0
    f, tau_B = np.zeros(3), np.zeros(3)
    contact_wrench(reference_config(p, 1e-3, Wall(p_W0=(1.0, 0.0, 0.0))), ps, R.ravel(), x, f,
                   tau_B)
    # about T instead of O_B: tau_T = tau_O - p_BT x f_B, in W
    return R @ (tau_B - np.cross(p_BT, R.T @ f))


def _stiffness(torque, params, axis, col, depth=0.005, h=0.01):
    """-d tau / d angle [N m/rad] about ``axis`` by a central difference of +-h [rad]."""
    return -(torque(params, h, axis, depth)[col] - torque(params, -h, axis, depth)[col]) / (2 * h)


#: Tilt (about y_B, z_B) and twist (about x_B) stiffness of a patch of side s over k s^2 and
#: k_s s^2: four corners at +-s/2 (1/4, 1/2) and a uniform pad, its Gauss points (1/12, 1/6).
PATCH_FACTORS = {"corners": (1 / 4, 1 / 2), "uniform": (1 / 12, 1 / 6)}


@pytest.mark.parametrize("model", ["corners", "uniform"])
@pytest.mark.parametrize("span", [0.1, 0.2])
def test_contact_patch_rotational_stiffness_closed_forms(span, model):
    """A square patch of side s: -d tau / d angle = k s^2 / 4 about z (yaw) and y (pitch) with
    four corners, k s^2 / 12 with ``foam.patch_model: uniform`` (a uniform pad, its 2-point Gauss
    rule), on both engines.

    Reference plant: exactly (its contact points are body points). MuJoCo: its spheres of radius
    r touch the wall on their surface, r + delta behind the body point along x_B, which adds the
    normal force's lever f (r + delta) (f = k delta, delta the compression): the closed form there
    is k s^2 / 4 (or / 12) + k delta (r + delta), also for the point tip (s = 0).
    """
    from comshift.sim.mujoco_model import TIP_RADIUS_M

    p = with_overrides(P, {"foam.patch_span_m": span, "foam.patch_model": model})
    k, depth = p.contact.stiffness_n_m, 0.005
    sphere = k * depth * (TIP_RADIUS_M + depth)
    # h = 0.01 rad: below 2 delta / s, every point stays pressed
    for params, patch in ((p, PATCH_FACTORS[model][0] * k * span**2), (P, 0.0)):
        for axis, col in (("yaw", 2), ("pitch", 1)):
            for torque, extra, rel in ((_patch_torque_reference, 0.0, 1e-3),
                                       (_patch_torque_mujoco, sphere, 0.03)):
                stiff = _stiffness(torque, params, axis, col, depth)
                # the point tip: MuJoCo's soft friction keeps a trace of the settling (0.04)
                assert stiff == pytest.approx(patch + extra, rel=rel, abs=0.05), (
                    axis, torque.__name__, params.foam.patch_span_m)


@pytest.mark.parametrize("model", ["corners", "uniform"])
@pytest.mark.parametrize("span", [0.1, 0.2])
def test_contact_patch_twist_stiffness_closed_forms(span, model):
    """The stuck points' shear springs resist a twist about the wall normal: k_s s^2 / 2 for the
    corners (at s / sqrt 2 from the centre), k_s s^2 / 6 for a uniform pad (its Gauss points, at
    s / sqrt 6), on the reference plant, whose stick-slip foam is a spring (MuJoCo's friction is a
    velocity-level constraint without one: docs/conventions.md).
    """
    p = with_overrides(P, {"foam.patch_span_m": span, "foam.patch_model": model})
    expect = PATCH_FACTORS[model][1] * p.foam.shear_stiffness_n_m * span**2
    h = 0.002  # rad: the springs stay below the slip limit mu f_n at every point
    assert _stiffness(_patch_torque_reference, p, "twist", 0, h=h) == pytest.approx(expect,
                                                                                   rel=1e-4)
    # the point tip has no lever: no twist stiffness
    assert _stiffness(_patch_torque_reference, P, "twist", 0, h=h) == pytest.approx(0.0, abs=1e-9)
