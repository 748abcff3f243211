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


def test_push_on_both_engines_gives_the_same_steady_force():
    """Same scenario, two plants: steady contact forces agree within 1 % and match K dp."""

    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    forces = {}
    for engine in ("reference", "mujoco"):
        res = run(resolve(push_scenario(dp=0.6, hold=6.0), engine=engine))
        assert res.summary["outcome"] == "complete", (engine, res.summary["outcome_message"])
        ph = res.summary["phases"][-1]
        assert ph["contact_fraction"] == 1.0
        forces[engine] = ph["f_contact_mean_N"]
    K, k = P.control.K_p[0], P.contact.stiffness_n_m
    assert forces["mujoco"] == pytest.approx(K * 0.6 / (1 + K / k), rel=0.02)
    assert forces["mujoco"] == pytest.approx(forces["reference"], rel=0.01)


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
