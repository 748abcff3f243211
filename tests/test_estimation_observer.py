"""The external wrench observer: closed-form convergence, unbiased in steady contact, compiled
equal to interpreted."""


import numpy as np
import pandas as pd
import pytest
from scipy.spatial.transform import Rotation

from comshift.estimation.observer import (
    ObserverInput,
    add_estimates,
    estimate_wrench,
    input_from_log,
)
from comshift.model.inertia import com_offset, inertia_diag
from comshift.model.wrench import hover_speeds, wrench_map
from comshift.params import load_params

P = load_params()
M, G = P.mass.total_kg, P.gravity_m_s2


def synthetic_push(F_ext, *, T=1.0, dt=0.004, plate=0.0):
    """Level vehicle at hover thrust plus a constant external force: v(t) = F t / m exactly."""
    t = np.arange(0.0, T, dt)
    n = len(t)
    om = hover_speeds(P, plate)
    v = np.outer(t, F_ext) / M
    return ObserverInput(t=t, rpy_WB=np.zeros((n, 3)), v_WB_W=v,
                         w_WB_B=np.zeros((n, 3)), omega=np.repeat(om[None], n, 0),
                         tilt=np.zeros(n), plate=np.full(n, plate))


@pytest.mark.parametrize("plate", [0.0, 0.18])
def test_converges_to_a_constant_force_within_its_time_constant(plate):
    F = np.array([-12.0, 3.0, 1.5])
    K = 10.0
    w = estimate_wrench(synthetic_push(F, plate=plate), P, gain=K)
    t = np.arange(0.0, 1.0, 0.004)
    tau = 1.0 / K
    k = round(tau / 0.004)
    # first-order response: 1 - e^-1 of the step after one time constant (discrete: ~1 %)
    np.testing.assert_allclose(w[k, :3], (1 - np.exp(-1)) * F, rtol=0.03)
    np.testing.assert_allclose(w[-1, :3], F, rtol=1e-3)
    np.testing.assert_allclose(w[-1, 3:], 0.0, atol=1e-6)  # hover thrusts cancel tau_g exactly
    assert t[k] == pytest.approx(tau)


def test_ignores_gravity_and_thrust_in_free_hover():
    w = estimate_wrench(synthetic_push(np.zeros(3)), P)
    np.testing.assert_allclose(w, 0.0, atol=1e-9)


def test_sees_no_external_force_in_free_fall():
    """Rotors off, level, v = -g t e3: gravity is known, so the estimate stays zero."""
    t = np.arange(0.0, 1.0, 0.004)
    n = len(t)
    v = np.zeros((n, 3))
    v[:, 2] = -G * t
    inp = ObserverInput(t=t, rpy_WB=np.zeros((n, 3)), v_WB_W=v, w_WB_B=np.zeros((n, 3)),
                        omega=np.zeros((n, 8)), tilt=np.zeros(n), plate=np.zeros(n))
    np.testing.assert_allclose(estimate_wrench(inp, P), 0.0, atol=1e-9)


def manoeuvre(w_ext, *, n=400, dt=0.004, seed=1):
    """A tumbling, tilting, plate-shifting vehicle under a constant external wrench ``w_ext``.

    Built independently of the kernel: R_WB by SciPy, H(a) by :func:`wrench_map`, tau_g as the
    cross product (d e1) x (R^T (-m g e3)), w x I w by ``np.cross``. The momentum
    p = [m v_W; I(l) w_B] follows the observer's own discrete law p_{k+1} = p_k + (u_k + w_ext) dt,
    so the estimate has the closed form w_hat_k = w_ext (1 - (1 - K dt)^k).
    """
    rng = np.random.default_rng(seed)
    t = dt * np.arange(n)
    s = 2 * np.pi * t / t[-1]
    rpy = np.column_stack([0.3 * np.sin(s), -0.25 * np.sin(2 * s + 0.4), 1.0 + 2.0 * s])
    tilt = 0.35 * np.sin(1.5 * s)
    plate = 0.09 * (1 - np.cos(s))
    omega = hover_speeds(P, 0.05)[None] * (1 + 0.1 * rng.standard_normal((n, 8)))
    I_l = inertia_diag(plate, P)
    d_l = com_offset(plate, P)
    R = Rotation.from_euler("ZYX", rpy[:, ::-1]).as_matrix()
    p = np.empty((n, 6))
    p[0] = np.concatenate([M * np.array([0.2, -0.1, 0.3]), I_l[0] * np.array([0.5, -0.4, 0.8])])
    for k in range(n - 1):
        F_a, Gamma_a = np.split(wrench_map(tilt[k], P) @ omega[k] ** 2, 2)
        w_B = p[k, 3:] / I_l[k]
        tau_g = np.cross([d_l[k], 0.0, 0.0], R[k].T @ [0.0, 0.0, -M * G])
        u = np.concatenate([R[k] @ F_a - [0.0, 0.0, M * G],
                            Gamma_a + tau_g - np.cross(w_B, I_l[k] * w_B)])
        p[k + 1] = p[k] + (u + w_ext) * dt
    return ObserverInput(t=t, rpy_WB=rpy, v_WB_W=p[:, :3] / M, w_WB_B=p[:, 3:] / I_l,
                         omega=omega, tilt=tilt, plate=plate)


@pytest.mark.parametrize("K", [10.0, (5.0, 8.0, 12.0, 20.0, 15.0, 30.0)])
def test_recovers_a_constant_wrench_in_closed_form_while_manoeuvring(K):
    w_ext = np.array([-14.0, 2.5, 3.0, 0.04, -0.3, 0.12])
    dt = 0.004
    inp = manoeuvre(w_ext, dt=dt)
    w = estimate_wrench(inp, P, gain=K)
    k = np.arange(len(inp.t))[:, None]
    expected = w_ext * (1 - (1 - np.broadcast_to(K, (6,)) * dt) ** k)
    np.testing.assert_allclose(w, expected, rtol=1e-9, atol=1e-12)
    # and the continuous first-order response: 1 - e^-1 after one time constant 1/K_o
    kx = round(1.0 / np.broadcast_to(K, (6,))[0] / dt)
    assert w[kx, 0] == pytest.approx((1 - np.exp(-1)) * w_ext[0], rel=0.03)


def test_R_WB_of_the_input_is_the_zyx_attitude():
    inp = manoeuvre(np.zeros(6), n=20)
    R = Rotation.from_euler("ZYX", inp.rpy_WB[:, ::-1]).as_matrix()
    np.testing.assert_allclose(inp.R_WB, R, atol=1e-14)


def test_rejects_inputs_of_the_wrong_shape():
    inp = synthetic_push(np.zeros(3), T=0.1)
    bad = ObserverInput(**{**{f: getattr(inp, f) for f in inp.__slots__},
                           "omega": inp.omega[:, :6]})
    with pytest.raises(ValueError, match="omega"):
        estimate_wrench(bad, P)


def test_input_from_log_and_add_estimates_name_the_columns():
    inp = manoeuvre(np.array([-5.0, 0, 0, 0, 0, 0]), n=50)
    cols = {"t_s": inp.t, "meas_tilt_rad": inp.tilt, "meas_plate_l_m": inp.plate,
            "f_n_N": np.zeros(50)}
    for j, a in enumerate(("roll", "pitch", "yaw")):
        cols[f"est_rpy_WB_{a}_rad"] = inp.rpy_WB[:, j]
    for j, a in enumerate("xyz"):
        cols[f"est_v_WB_W_{a}_m_s"] = inp.v_WB_W[:, j]
        cols[f"est_w_WB_B_{a}_rad_s"] = inp.w_WB_B[:, j]
    for i in range(8):
        cols[f"meas_omega_{i + 1}_rad_s"] = inp.omega[:, i]
    log = pd.DataFrame(cols)
    back = input_from_log(log)
    for f in inp.__slots__:
        np.testing.assert_array_equal(getattr(back, f), getattr(inp, f))
    out = add_estimates(log, P, np.array([-1.0, 0.0, 0.0]))
    w = estimate_wrench(inp, P)
    np.testing.assert_array_equal(out.F_ext_W_x_N, w[:, 0])
    np.testing.assert_array_equal(out.Gamma_ext_B_z_Nm, w[:, 5])
    np.testing.assert_array_equal(out.f_n_est_N, -w[:, 0])
    assert list(log.columns) == list(cols)  # the input log is left alone
    assert add_estimates(log, P, None).f_n_est_N.isna().all()


def test_unbiased_in_steady_contact_on_the_reference_plant():
    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    res = run(resolve(push_scenario(dp=0.6, hold=6.0), engine="reference"))
    ph = res.summary["phases"][-1]
    assert abs(ph["f_est_bias_N"]) < 0.02 * ph["f_contact_mean_N"]
    assert ph["f_est_mean_N"] == pytest.approx(ph["f_contact_mean_N"], rel=0.02)
    assert isinstance(res.log, pd.DataFrame) and "f_n_est_N" in res.log.columns
    win = (res.log.t_s >= ph["stats_from_s"] - 1e-9) & (res.log.t_s < ph["t_end_s"] - 1e-9)
    err = res.log.f_n_est_N[win] - res.log.f_n_N[win]
    assert ph["f_est_rmse_N"] == pytest.approx(float(np.sqrt((err**2).mean())), rel=1e-12)


def test_observer_map_with_per_rotor_thrust_coefficients():
    """With eta = 1 the stand vector is the model's own (same map, bit for bit); a per-rotor
    vector k gives u = A(a) (k lambda) plus the model's drag torque, A the unit-thrust map."""
    from comshift.estimation.observer import observer_wrench_map, stand_coefficients
    from comshift.model.wrench import thrust_coefficients, thrust_wrench_map, wrench_apply_into

    np.testing.assert_array_equal(observer_wrench_map(P, stand_coefficients(P)),
                                  observer_wrench_map(P))
    g = P.geometry
    k = P.rotor.k_t * np.linspace(0.5, 1.2, 8)
    lam = np.linspace(1e5, 3e5, 8)
    a = 0.3
    A = thrust_wrench_map(a, g.arm_x_m, g.arm_y_m, 0.0)
    drag = wrench_map(a, P) @ lam - A @ (thrust_coefficients(P) * lam)
    u = np.empty(6)
    wrench_apply_into(observer_wrench_map(P, k), 0, a, lam, u)
    np.testing.assert_allclose(u, A @ (k * lam) + drag, rtol=1e-12, atol=1e-9)
    with pytest.raises(ValueError, match="thrust_coefficients"):
        observer_wrench_map(P, np.ones(7))


@pytest.mark.parametrize("eta", [0.85, 0.7])
def test_stand_coefficients_read_two_over_one_plus_eta_of_the_true_force(eta):
    """The paper's pipeline: lower rotors at eta on the plant, the controller and the observer
    with the stand's k_t on all eight (pairs spin alike). The stand estimate reads
    2 / (1 + eta) of the contact force (+8.1 % at 0.85); the plant's true model reads it right."""
    from comshift.estimation.observer import stand_bias, stand_coefficients
    from comshift.params import with_overrides
    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    scn = push_scenario(dp=0.6, hold=6.0).model_copy(
        update={"plant": {"rotor.coaxial_efficiency": eta}})
    res = run(resolve(scn, engine="reference"))
    log, ph = res.log, res.summary["phases"][-1]
    win = (log.t_s >= ph["stats_from_s"] - 1e-9) & (log.t_s < ph["t_end_s"] - 1e-9)
    cp = res.setup.controller_params
    assert cp.rotor.coaxial_efficiency == 1.0
    n_W = np.array([-1.0, 0.0, 0.0])
    stand = add_estimates(log, cp, n_W, thrust_coefficients=stand_coefficients(cp))
    truth_model = add_estimates(log, with_overrides(cp, {"rotor.coaxial_efficiency": eta}), n_W)
    f_true = float(log.f_n_N[win].mean())
    ratio = float(stand.f_n_est_N[win].mean()) / f_true
    assert stand_bias(eta) == pytest.approx(2.0 / (1.0 + eta))
    assert ratio == pytest.approx(2.0 / (1.0 + eta), rel=0.01)
    assert float(truth_model.f_n_est_N[win].mean()) == pytest.approx(f_true, rel=0.01)


@pytest.mark.parametrize("plate_step", [0.0, None])
def test_online_observer_steps_as_the_batch_recursion(plate_step):
    """fly's observer, one sample at a time: the batch estimate (exactly when I(l) is
    recomputed every sample; within 1e-3 with the default plate step)."""
    from comshift.estimation.observer import OnlineObserver

    w_ext = np.array([-14.0, 2.5, 3.0, 0.04, -0.3, 0.12])
    inp = manoeuvre(w_ext)
    batch = estimate_wrench(inp, P)
    n_W = np.array([-1.0, 0.0, 0.0])
    obs = OnlineObserver(P, n_W)
    if plate_step is not None:
        obs.PLATE_STEP_M = plate_step
    R = inp.R_WB
    online = np.empty_like(batch)
    f_n = np.empty(len(inp.t))
    for k in range(len(inp.t)):
        obs.update(inp.t[k], R[k], inp.v_WB_W[k], inp.w_WB_B[k], inp.omega[k], inp.tilt[k],
                   inp.plate[k])
        online[k], f_n[k] = obs.w_hat, obs.f_n
    tol = dict(rtol=1e-9, atol=1e-9) if plate_step == 0.0 else dict(rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(online, batch, **tol)
    np.testing.assert_allclose(f_n, batch[:, :3] @ n_W, **tol)
    assert OnlineObserver(P, None).f_n != OnlineObserver(P, None).f_n  # NaN without a wall


def _stand_reading(eta: float, controller_knows: bool) -> dict:
    """A 6 s push at dp 0.6 m, plant lower rotors at eta, read by the stand estimate."""
    from comshift.estimation.observer import body_lean_into_wall, stand_coefficients
    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from conftest import push_scenario

    scn = push_scenario(dp=0.6, hold=6.0).model_copy(
        update={"plant": {"rotor.coaxial_efficiency": eta}})
    sets = {"params.rotor.coaxial_efficiency": eta} if controller_knows else {}
    res = run(resolve(scn, engine="reference", sets=sets), observer=False)
    log, ph = res.log, res.summary["phases"][-1]
    win = ((log.t_s >= ph["stats_from_s"] - 1e-9) & (log.t_s < ph["t_end_s"] - 1e-9)).to_numpy()
    cp = res.setup.controller_params
    n_W = np.array([-1.0, 0.0, 0.0])
    est = add_estimates(log, cp, n_W, thrust_coefficients=stand_coefficients(cp))
    return {"cp": cp, "f_true": float(log.f_n_N[win].mean()),
            "f_est": float(est.f_n_est_N[win].mean()),
            "lean": float(body_lean_into_wall(log, n_W)[win].mean())}


@pytest.mark.parametrize("eta", [0.85, 0.7])
def test_a_shared_thrust_model_reads_the_impedance_force_whatever_eta(eta):
    """Controller and estimate on the stand's model, plant lower rotors at eta (issue 24): the
    settled estimate is what the impedance commands, K_x (dp - f / k) plus the lean's share of
    the weight, and within the model's band of K_x dp / (1 + K_x / k): K_x / k of it (the foam
    compressed by the true push, not the read one) and 2 / (1 + eta) m g |lean|. A controller
    that knows eta with an estimate that does not (a mixed model) reads outside the band."""
    from comshift.estimation.observer import shared_model_reading_n, stand_bias
    from comshift.model.push import static_push_force_n

    dp = 0.6
    r = _stand_reading(eta, controller_knows=False)
    cp = r["cp"]
    K, k = cp.control.K_p[0], cp.contact.stiffness_n_m
    m_g = cp.mass.total_kg * cp.gravity_m_s2
    closed = shared_model_reading_n(dp, r["f_true"], r["lean"], eta, K, k, m_g)
    assert r["f_est"] == pytest.approx(closed, rel=2e-3)
    f_c = static_push_force_n(dp, K, k)
    band = K / k * f_c + stand_bias(eta) * m_g * abs(r["lean"])
    assert abs(r["f_est"] - f_c) <= band + 2e-3 * f_c
    assert r["f_true"] == pytest.approx((1 + eta) / 2 * r["f_est"], rel=0.01)  # the push drops
    mixed = _stand_reading(eta, controller_knows=True)
    assert mixed["f_true"] == pytest.approx(f_c, rel=0.01)
    assert mixed["f_est"] - f_c > band + 0.05 * f_c  # the mixed model's reading is lifted
