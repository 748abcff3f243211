"""Fast paths against the plain implementations: same outputs to round-off, no timing.

The plain implementations are the reference: the controller built from comshift.control's
functions (``Controller(fast=False)``) and the closed-loop runner's Python loop
(``run(fast=False)``). The reference plant and the sensors have one implementation
(comshift.sim.reference, comshift.sim.sensors), checked in tests/test_plant.py and
tests/test_sensors.py.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from comshift.control import Controller, Estimate, Mode, Reference
from comshift.control.types import Diagnostics
from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import load_params, with_overrides
from comshift.scenarios import load_scenario
from comshift.sim.contact import Wall
from comshift.sim.reference import InitialState
from comshift.sim.runner import COLUMNS, resolve, run

PARAMS = load_params()
TOL = 1e-9


def random_params(rng: np.random.Generator):
    """A valid parameter set with every controller-relevant value perturbed."""
    s = lambda lo, hi: float(rng.uniform(lo, hi))  # noqa: E731
    return with_overrides(PARAMS, {
        "mass.total_kg": s(2.6, 3.6),
        "mass.plate_kg": s(0.6, 1.0),
        "control.K_p": [s(10, 30), s(10, 30), s(50, 100)],
        "control.D": [s(5, 15), s(5, 15), s(30, 60)],
        "control.K_R": [s(3, 7), s(3, 7), s(2, 4)],
        "control.K_w": [s(0.5, 1.5), s(0.8, 2.0), s(0.1, 0.4)],
        "control.K_I": [s(0, 1), s(2, 4), s(0.2, 0.8)],
        "control.c2": s(0.5, 1.0),
        "rotor.coaxial_efficiency": s(0.75, 1.0),
        "rotor.omega_max_rad_s": s(700, 1000),
        "tilt.max_deg": s(30, 90),
        "tilt.min_deg": -s(30, 90),
    })


def random_est(rng: np.random.Generator, scale: float = 1.0) -> Estimate:
    return Estimate(
        p_WB=rng.normal(size=3) * 0.3 * scale + np.array([0.0, 0.0, 1.0]),
        v_WB_W=rng.normal(size=3) * 0.3 * scale,
        R_WB=rpy_to_R(*(rng.normal(size=2) * 0.25 * scale), rng.uniform(-math.pi, math.pi)),
        w_WB_B=rng.normal(size=3) * 0.5 * scale,
        tilt_rad=float(rng.uniform(-0.5, 0.5)),
        plate_l_m=float(rng.uniform(-0.02, 0.25)),
        in_contact=bool(rng.integers(2)),
    )


def random_ref(rng: np.random.Generator, mode: Mode) -> Reference:
    return Reference(
        mode=mode,
        p_WD=rng.normal(size=3) * 0.3 + np.array([0.0, 0.0, 1.0]),
        yaw_rad=float(rng.uniform(-math.pi, math.pi)),
        pitch_rad=float(rng.normal() * 0.1),
        v_WD=rng.normal(size=3) * 0.2 if rng.random() < 0.5 else None,
        a_WD=rng.normal(size=3) * 0.5 if rng.random() < 0.5 else None,
        plate_target_m=float(rng.uniform(-0.05, 0.3)),
        plate_speed_m_s=float(rng.uniform(0.0, 0.05)) if rng.random() < 0.5 else None,
    )


def assert_diag_close(d1: Diagnostics, d2: Diagnostics, tol: float = TOL) -> None:
    f1, f2 = d1.flat(), d2.flat()
    assert f1.keys() == f2.keys()
    for k, v in f1.items():
        w = f2[k]
        if isinstance(v, bool | str) or isinstance(w, bool | str):
            assert v == w, k
        else:
            assert math.isclose(v, w, rel_tol=tol, abs_tol=tol * 1e3) or (
                math.isnan(v) and math.isnan(w)), (k, v, w)


@pytest.mark.parametrize("allocator", ["pinv", "bounded"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_controller_fast_equals_plain_on_random_states_and_parameters(allocator, seed):
    rng = np.random.default_rng(seed)
    params = PARAMS if seed == 0 else random_params(rng)
    kw = {"allocator": allocator, "plate_requires_contact": bool(seed % 2)}
    fast, plain = Controller(params, **kw), Controller(params, fast=False, **kw)
    assert fast.fast and not plain.fast
    est0 = random_est(rng)
    for c in (fast, plain):
        c.reset(est0 if seed != 1 else None, Mode.NAVIGATION)
    n_sat = 0
    for k in range(400):
        # modes switch every few steps, sometimes every step (blend restarts)
        mode = Mode.INTERACTION if (k // int(rng.integers(1, 40))) % 2 else Mode.NAVIGATION
        est = random_est(rng, scale=3.0 if k % 50 == 7 else 1.0)  # some saturate
        ref = random_ref(rng, mode)
        cmd1, d1 = fast.step(k * fast.dt, est, ref)
        cmd2, d2 = plain.step(k * plain.dt, est, ref)
        # compared as lambda = omega^2: sqrt magnifies the bounded solver's round-off at 0
        lam_max = params.rotor.omega_max_rad_s**2
        np.testing.assert_allclose(cmd1.omega_rad_s**2, cmd2.omega_rad_s**2, rtol=TOL,
                                   atol=TOL * lam_max)
        assert cmd1.tilt_rad == pytest.approx(cmd2.tilt_rad, abs=TOL)
        assert cmd1.plate_target_m == pytest.approx(cmd2.plate_target_m, abs=TOL)
        assert_diag_close(d1, d2)
        assert fast.mode is plain.mode
        n_sat += d1.rotor_saturated
    assert n_sat > 0  # the clipping (and bounded solver) paths ran


def test_controller_fast_non_finite_and_string_mode():
    fast, plain = Controller(PARAMS), Controller(PARAMS, fast=False)
    est = random_est(np.random.default_rng(3))
    est.p_WB[0] = math.nan
    ref = Reference(mode="interaction", p_WD=np.zeros(3))  # type: ignore[arg-type]
    (c1, d1), (c2, d2) = fast.step(0.0, est, ref), plain.step(0.0, est, ref)
    assert not np.isfinite(c1.omega_rad_s).any() and not np.isfinite(c2.omega_rad_s).any()
    assert d1.mode is Mode.INTERACTION
    assert_diag_close(d1, d2)
    with pytest.raises(ValueError):
        fast.step(0.0, est, Reference(mode="hover", p_WD=np.zeros(3)))  # type: ignore[arg-type]


def test_remainder_kernel_is_math_remainder():
    from comshift.vec.control import ieee_remainder

    xs = np.concatenate([np.linspace(-20, 20, 4001), [math.pi, -math.pi, 3 * math.pi, 0.0]])
    for x in xs:
        assert ieee_remainder(float(x), 2 * math.pi) == math.remainder(float(x), 2 * math.pi)


# ----------------------------------------------------------------------------- closed loop
def short_push(**kw):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_closed_loop import push_scenario

    return push_scenario(**kw)


def assert_runs_equal(a, b, tol: float = TOL) -> None:
    assert list(a.log.columns) == list(b.log.columns) == COLUMNS
    assert len(a.log) == len(b.log)
    A, B = a.log.to_numpy(dtype=float), b.log.to_numpy(dtype=float)
    assert np.array_equal(np.isnan(A), np.isnan(B))
    A0, B0 = np.nan_to_num(A), np.nan_to_num(B)  # NaN where both are (dp_m in free flight)
    scale = np.maximum(1.0, np.abs(B0).max(axis=0)) if len(A) else 1.0
    err = np.abs(A0 - B0).max(axis=0) / scale if len(A) else np.zeros(0)
    assert np.all(err <= tol), dict(zip(COLUMNS, err, strict=True))
    for c in ("phase_index", "mode_interaction", "in_contact", "rotor_saturated",
              "tilt_saturated", "plate_blocked", "est_in_contact"):
        assert a.log[c].dtype == b.log[c].dtype
    sa, sb = dict(a.summary), dict(b.summary)
    for k in ("wall_time_s", "real_time_factor"):
        sa.pop(k), sb.pop(k)
    pa, pb = sa.pop("phases"), sb.pop("phases")
    assert sa == sb
    for x, y in zip(pa, pb, strict=True):
        assert x.keys() == y.keys()
        for k, v in x.items():
            if isinstance(v, float):
                assert v == pytest.approx(y[k], rel=1e-7, abs=1e-9), k
            else:
                assert v == y[k], k


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
@pytest.mark.parametrize("sensors", ["realistic", "ideal"])
def test_fast_runner_gives_the_plain_runners_log_summary_and_outcome(engine, sensors):
    scn = short_push(dp=0.6, hold=2.0, plate=0.02, plate_speed=0.02, sensors=sensors, seed=3)
    setup = resolve(scn, engine=engine)
    assert_runs_equal(run(setup), run(setup, fast=False))


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_fast_runner_free_flight_and_on_step(engine):
    setup = resolve(load_scenario("hover", {"phases.0.duration_s": 1.0,
                                            "phases.1.duration_s": 1.0}), engine=engine)
    seen = {True: [], False: []}
    for fast in (True, False):
        res = run(setup, fast=fast,
                  on_step=lambda plant, t, f=fast: seen[f].append((t, plant.state.p_WB.copy())))
        seen[fast].append(res)
    assert_runs_equal(seen[True].pop(), seen[False].pop())
    assert [t for t, _ in seen[True]] == [t for t, _ in seen[False]]
    for (_, p1), (_, p2) in zip(seen[True], seen[False], strict=True):
        np.testing.assert_allclose(p1, p2, atol=1e-9)


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
@pytest.mark.parametrize(("sets", "outcome"), [
    ({"params.rotor.omega_max_rad_s": 575.0}, "saturated"),  # too weak rotors
    ({"controller.control.K_p": [0.3, 22.0, 80.0]}, "contact_lost"),  # too soft to reach
])
def test_fast_runner_outcomes_match(engine, sets, outcome):
    setup = resolve(short_push(dp=0.3, hold=3.0), engine=engine, param_sets=sets)
    a, b = run(setup), run(setup, fast=False)
    assert a.summary["outcome"] == b.summary["outcome"]
    assert a.summary["outcome_message"] == b.summary["outcome_message"]
    assert a.summary["outcome_time_s"] == b.summary["outcome_time_s"]
    if engine == "reference":
        assert a.summary["outcome"] == outcome
    assert_runs_equal(a, b)


def test_fast_runner_mujoco_warning_matches():
    scn = short_push(dp=0.6, hold=3.0)
    scn = scn.model_copy(update={"wall": scn.wall.model_copy(update={"stiffness_n_m": 1e10})})
    setup = resolve(scn, engine="mujoco")
    a, b = run(setup), run(setup, fast=False)
    assert a.summary["outcome"] == b.summary["outcome"]
    assert a.summary["outcome_time_s"] == pytest.approx(b.summary["outcome_time_s"])
    assert len(a.log) == len(b.log)


def test_mujoco_contact_sensor_equals_the_contact_list():
    """The sensor the compiled loop reads is MujocoPlant.contact_force_W, at any wall yaw."""
    import mujoco

    from comshift.sim.mujoco_plant import CONTACT_SENSOR, MujocoPlant

    for yaw in (0.0, 0.4):
        wall = Wall(p_W0=(1.0, 0.2, 0.0), yaw_rad=yaw)
        tip = PARAMS.tip_x_m
        p0 = np.array([1.0, 0.2, 1.0]) - (tip - 0.01) * np.array([np.cos(yaw), np.sin(yaw), 0])
        R = rpy_to_R(0.0, 0.0, yaw)
        init = InitialState(p_WB=tuple(p0), q_WB=tuple(R_to_quat(R)),
                            omega=tuple(hover_speeds(PARAMS)))
        plant = MujocoPlant(PARAMS, 0.001, init, wall)
        adr = plant.model.sensor_adr[plant.model.sensor(CONTACT_SENSOR).id]
        seen = 0
        for k in range(300):
            plant.step(hover_speeds(PARAMS) * (1.02 if k % 50 < 25 else 0.99), 0.2, 0.0)
            f = plant.contact_force_W()
            seen += np.abs(f).max() > 0
            np.testing.assert_allclose(plant.data.sensordata[adr:adr + 3], f, atol=1e-9)
        assert seen > 20
        assert mujoco.mj_stateSize(plant.model, mujoco.mjtState.mjSTATE_QPOS) == plant.model.nq


def test_mujoco_plant_with_sensor_steps_like_the_model_without():
    import mujoco

    from comshift.sim.mujoco_plant import MujocoPlant

    wall = Wall(p_W0=(1.0, 0.0, 0.0))
    init = InitialState(p_WB=(1.0 - PARAMS.tip_x_m + 0.01, 0.0, 1.0),
                        omega=tuple(hover_speeds(PARAMS)))
    plant = MujocoPlant(PARAMS, 0.001, init, wall)
    bare = mujoco.MjModel.from_xml_string(plant.xml)  # the exported MJCF: no extra sensor
    d = mujoco.MjData(bare)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    st = np.empty(mujoco.mj_stateSize(bare, spec))
    mujoco.mj_getState(plant.model, plant.data, st, spec)
    mujoco.mj_setState(bare, d, st, spec)
    for _ in range(200):
        plant.step(hover_speeds(PARAMS) * 1.01, 0.1, 0.0)
        d.ctrl[:] = plant.data.ctrl
        mujoco.mj_step(bare, d)
        assert np.array_equal(d.qpos, plant.data.qpos)
