"""The sensor suite and the reference plant's kernels: delay lines, noise order, golden values,
(compiled against interpreted: tests/test_sim_loop.py, on the closed loop)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from comshift.control.types import ESTIMATE
from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import load_params, with_overrides
from comshift.sim.contact import Wall, WallContact
from comshift.sim.reference import InitialState, ReferencePlant
from comshift.sim.sensors import (
    NOISE_PER_STEP,
    SENSOR_CONFIG,
    SENSOR_STATE,
    SensorSuite,
    sensor_config,
    sensor_state,
    sensors_estimate,
    sensors_sample,
)
from comshift.sim.state import TRUTH, TrueState

HERE = Path(__file__).parent
P = load_params()
#: Long delay lines (12 mocap samples, 10 gyro samples in flight).
LAGGY = with_overrides(P, {"sensors.mocap.latency_s": 0.1, "sensors.gyro.latency_s": 0.01})


def _inputs(rng: np.random.Generator, k: int):
    omega = hover_speeds(P) * rng.uniform(0.9, 1.1, 8)
    if k % 37 == 0:
        omega[k % 8] = -5.0 if k % 2 else 2e3  # clipped by the motors
    tilt, plate = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.1, 0.4))
    speed = float(rng.uniform(0, 0.05)) if k % 3 else None
    return omega, tilt, plate, speed


def trajectory(n: int, contact: bool = True) -> dict[str, np.ndarray]:
    """Random commands near the wall (yawed 0.3 rad), three sensor suites read every step.

    Returns:
        truth (n + 1, TRUTH.size), est (n, 3, ESTIMATE.size) and read (n, 3, 10) for the suites
        (default, LAGGY, ideal), each read before the step.
    """
    wall = Wall(p_W0=(1.0, 0.1, 0.0), yaw_rad=0.3)
    c = P.contact
    wc = WallContact(wall, stiffness_n_m=c.stiffness_n_m, damping_ns_m=c.damping_ns_m,
                     friction=c.friction) if contact else None
    R0 = rpy_to_R(0.05, -0.03, 0.3)
    x0 = np.array([1.0, 0.1, 1.0]) - (P.tip_x_m - 0.005) * R0[:, 0]
    init = InitialState(p_WB=tuple(x0), q_WB=tuple(R_to_quat(R0)), v_WB_W=(0.1, -0.05, 0.02),
                        w_WB_B=(0.2, -0.1, 0.3), tilt_rad=0.1, plate_l_m=0.05,
                        omega=tuple(hover_speeds(P)))
    # the golden values predate stick-slip friction (issue 12): the plant keeps the former law
    plant = ReferencePlant(with_overrides(P, {"foam.friction_model": "regularised"}), 0.001,
                           init, wc)
    suites = [SensorSuite(P, 7), SensorSuite(LAGGY, 7), SensorSuite(P, 7, ideal=True)]
    rng = np.random.default_rng(11)
    truth, est, read = [plant.state.row.copy()], [], []
    for k in range(n):
        e_k, r_k = [], []
        for su in suites:
            e = su.estimate(plant.state)
            r = su.readings(plant.state)
            e_k.append(ESTIMATE.pack(ESTIMATE.zeros(), p_WB=e.p_WB, v_WB_W=e.v_WB_W,
                                     R_WB=e.R_WB, w_WB_B=e.w_WB_B, plate_l=e.plate_l_m,
                                     in_contact=e.in_contact, tilt=e.tilt_rad))
            r_k.append(np.concatenate([r.omega_rad_s, [r.tilt_rad, r.plate_l_m]]))
        est.append(e_k)
        read.append(r_k)
        s = plant.step(*_inputs(rng, k))
        for su in suites:
            su.sample(s)
        truth.append(s.row.copy())
    return {"truth": np.array(truth), "est": np.array(est), "read": np.array(read)}


@pytest.mark.parametrize("contact", [False, True])
def test_plant_and_sensors_match_the_golden_values(contact):
    """Values of the previous compiled kernels (comshift.vec, before the one implementation).

    Every 10th step of a 400-step trajectory; regenerate only for a deliberate change.
    """
    gold = np.load(HERE / "data" / "reference_sensors_golden.npz")
    key = "contact" if contact else "free"
    got = trajectory(400, contact)
    n_tr = gold[f"{key}_truth"].shape[-1]  # fields added since (rotor factors, ceiling) follow
    np.testing.assert_allclose(got["truth"][::10, :n_tr], gold[f"{key}_truth"], rtol=1e-12,
                               atol=1e-12)
    assert np.all(got["truth"][:, n_tr:] == 1.0)  # no aerodynamic factor, no sag by default
    n_est = gold[f"{key}_est"].shape[-1]  # the old rows had no tilt slot
    np.testing.assert_allclose(got["est"][::10, :, :n_est], gold[f"{key}_est"], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(got["read"][::10], gold[f"{key}_read"], rtol=1e-12, atol=1e-12)
    in_contact = got["truth"][:, TRUTH.ix.in_contact]
    assert (in_contact.sum() > 50) == contact


def _moving_truth(t: float, tr: TrueState) -> TrueState:
    tr.t = t
    tr.p_WB = (t, 0.0, 1.0)
    tr.v_WB_W = (1.0, 0.0, 0.0)
    return tr


def test_long_mocap_latency_delivers_the_sample_late():
    """0.5 s at 120 Hz: 62 samples in flight (the old fixed 16-sample lines refused it)."""
    params = with_overrides(P, {"sensors.mocap.latency_s": 0.5, "sensors.mocap.pos_noise_m": 0.0,
                                "sensors.mocap.att_noise_deg": 0.0})
    sensors = SensorSuite(params, 0)
    cap = sensors.config[SENSOR_CONFIG.slice("capacity")]
    assert cap[0] == math.ceil(0.5 * 120) + 2 > 16
    assert sensors.ss.size == int(sensors.config[SENSOR_CONFIG.ix.state_size])
    tr = _moving_truth(0.0, TrueState())
    assert sensors.estimate(tr).p_WB[0] == 0.0  # primed from the truth
    period = 1.0 / 120.0
    lag, values = [], set()
    for k in range(1, 1501):  # 1.5 s at 1 kHz
        t = k * 1e-3
        sensors.sample(_moving_truth(t, tr))
        x = sensors.estimate(tr).p_WB[0]  # = the time the delivered sample was taken
        if t < 0.5 - 1e-9:
            assert x == 0.0, t  # nothing arrived yet: still the primed value
            continue
        assert 0.5 - 1e-9 <= t - x < 0.5 + period, t  # the newest sample at least 0.5 s old
        if x > 0.0:  # a sample (not the primed value)
            lag.append(t - x)
            values.add(x)
    assert min(lag) == pytest.approx(0.5, abs=1e-9)
    steps = np.diff(sorted(values))
    assert len(values) == pytest.approx(1.0 * 120, abs=2)  # each 120 Hz sample of 1 s
    assert steps.min() > period - 1e-3 - 1e-9 and steps.max() < period + 1e-3 + 1e-9


def test_long_latency_runs_in_closed_loop():
    """A run with delay lines longer than the old limit goes through without error."""
    from comshift.scenarios import load_scenario
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    setup = resolve(load_scenario("hover", {"phases.0.duration_s": 0.5,
                                            "phases.1.duration_s": 0.5}),
                    engine="reference", sets={"params.sensors.gyro.latency_s": 0.03})
    res = run(setup)
    assert res.summary["outcome"] == "complete"
    assert len(res.log) > 0


def test_noise_is_consumed_in_the_documented_order():
    """Buffer of standard normals: mocap attitude 3, position 3, gyro 3, rotors 8, tilt, plate."""
    sc = sensor_config(P)
    ss = sensor_state(sc)
    tr = TrueState()
    tr.omega = np.full(8, 500.0)
    noise = np.arange(1, NOISE_PER_STEP + 1, dtype=float) * 1e-3
    tr.t = 0.0
    sensors_sample(sc, ss, tr.row, noise)  # every channel is due at t = 0
    assert ss[SENSOR_STATE.ix.cursor] == NOISE_PER_STEP
    # deliver everything (no new samples due at the same instant)
    s = P.sensors
    tr.t = max(ch.latency_s for ch in (s.mocap, s.gyro, s.rotor_speed, s.tilt_encoder,
                                       s.plate_encoder)) + 1e-6
    sensors_sample(sc, ss, tr.row, np.zeros(NOISE_PER_STEP))
    est = ESTIMATE.zeros()
    sensors_estimate(sc, ss, tr.row, est)
    sig = SENSOR_CONFIG
    np.testing.assert_allclose(ESTIMATE.get(est, "p_WB"),
                               np.array([0.0, 0.0, 0.0]) + sig.get(sc, "sig_pos") * noise[3:6])
    np.testing.assert_allclose(ESTIMATE.get(est, "w_WB_B"), sig.get(sc, "sig_gyro") * noise[6:9])
    R = ESTIMATE.get(est, "R_WB").reshape(3, 3)
    np.testing.assert_allclose(R, rpy_to_R(*(sig.get(sc, "sig_att") * noise[0:3])), atol=1e-15)
    assert ESTIMATE.get(est, "tilt") == pytest.approx(sig.get(sc, "sig_tilt") * noise[17])
    assert ESTIMATE.get(est, "plate_l") == pytest.approx(sig.get(sc, "sig_plate") * noise[18])


def test_ideal_suite_passes_the_truth_and_draws_nothing():
    sensors = SensorSuite(P, 3, ideal=True)
    tr = TrueState(t=0.2, p_WB=(1.0, 2.0, 3.0), v_WB_W=(0.1, 0.2, 0.3), w_WB_B=(0.4, 0.5, 0.6),
                   omega=np.arange(8.0), tilt_rad=0.3, plate_l_m=0.1, in_contact=True)
    sensors.sample(tr)
    e, r = sensors.estimate(tr), sensors.readings(tr)
    np.testing.assert_array_equal(e.p_WB, tr.p_WB)
    np.testing.assert_array_equal(e.R_WB, np.eye(3))
    assert (e.tilt_rad, e.plate_l_m, e.in_contact) == (0.3, 0.1, True)
    np.testing.assert_array_equal(r.omega_rad_s, np.arange(8.0))
    # the generator is untouched: a compiled loop drawing from it sees the seed's first numbers
    assert sensors.rng.standard_normal() == np.random.default_rng(3).standard_normal()


def test_true_state_views_its_row():
    tr = TrueState()
    np.testing.assert_array_equal(tr.R_WB, np.eye(3))
    tr.p_WB[:] = (1.0, 2.0, 3.0)
    tr.R_WB[0, 1] = 5.0
    tr.in_contact = True
    tr.f_n_N = 4.0
    assert tr.row[TRUTH.ix.p_WB + 2] == 3.0 and tr.row[TRUTH.ix.R_WB + 1] == 5.0
    assert tr.row[TRUTH.ix.in_contact] == 1.0 and tr.in_contact is True
    assert tr.row[TRUTH.ix.f_n] == 4.0
    c = tr.copy()
    c.p_WB[0] = -1.0
    assert tr.p_WB[0] == 1.0
    with pytest.raises(TypeError):
        TrueState(speed=1.0)
    with pytest.raises(ValueError):
        TrueState(np.zeros(3))
