"""One implementation, two ways to run it: compiled (default) and interpreted (COMSHIFT_JIT=0).

The controller, the plants, the sensors and the loop are written once (comshift.jit). These
tests hold the compiled run against the very same functions run by the Python interpreter, and
against golden logs of the previous implementation (tests/data/make_golden_logs.py), on both
engines; fleets against single runs; the bounded allocator's hand-over; MuJoCo's own clock and
contact forces against what the loop reads.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from make_golden_logs import EVERY, GOLDEN, golden_run, golden_scenario

from comshift.control import Allocator
from comshift.model.rotations import R_to_quat, rpy_to_R
from comshift.model.wrench import hover_speeds, wrench_map
from comshift.params import load_params
from comshift.sim.contact import Wall
from comshift.sim.fleet import Fleet, perturbed_setup, variations
from comshift.sim.log import COLUMNS
from comshift.sim.run import pack_vehicle, run
from comshift.sim.setup import resolve
from comshift.sim.state import InitialState
from conftest import DATA, push_scenario

PARAMS = load_params()
TOL = 1e-9


def assert_rows_close(a: np.ndarray, b: np.ndarray, cols: list[str], tol: float = TOL) -> None:
    """Same NaN pattern; every column equal to ``tol`` relative to its largest magnitude."""
    assert a.shape == b.shape
    assert np.array_equal(np.isnan(a), np.isnan(b))
    a0, b0 = np.nan_to_num(a), np.nan_to_num(b)
    scale = np.maximum(1.0, np.abs(b0).max(axis=0))
    err = np.abs(a0 - b0).max(axis=0) / scale
    assert np.all(err <= tol), {c: e for c, e in zip(cols, err, strict=True) if e > tol}


@pytest.mark.parametrize(("stem", "engine"), GOLDEN)
def test_golden_logs(stem, engine):
    d = np.load(DATA / f"{stem}.npz")
    rows, cols = golden_run(engine)
    assert cols == list(d["columns"]) == COLUMNS
    assert_rows_close(rows, d["rows"], cols, tol=1e-8)
    # the run is the golden one: contact, the push, the switch and the plate all happened
    c = {name: i for i, name in enumerate(cols)}
    assert rows[:, c["in_contact"]].mean() > 0.4 and rows[:, c["mode_interaction"]].any()
    assert rows[-1, c["f_n_N"]] == pytest.approx(13.0, abs=0.5)  # about K_x dp at dp = 0.6 m
    assert rows[-1, c["plate_l_m"]] == pytest.approx(0.02, abs=1e-4)


def test_regularised_friction_option_is_the_former_reference_plant():
    """``foam.friction_model: regularised`` reproduces the golden log of the reference plant as
    it was before stick-slip friction (kept in golden_push_reference_regularised.npz)."""
    d = np.load(DATA / "golden_push_reference_regularised.npz")
    log = run(resolve(golden_scenario(), engine="reference",
                      sets={"params.foam.friction_model": "regularised"}), observer=False).log
    assert_rows_close(log.to_numpy(dtype=float)[::EVERY], d["rows"], list(log.columns), tol=1e-8)


_INTERPRETED = """
import json, sys
import numpy as np
import comshift.jit
assert not comshift.jit.ENABLED
sys.path.insert(0, {data!r})
from make_golden_logs import golden_scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve
out = {{}}
for engine in ("reference", "mujoco"):
    scn = golden_scenario().model_copy(update={{"allocator": {allocator!r}}})
    res = run(resolve(scn, engine=engine, sets={sets!r}))
    np.save({out!r} + "_" + engine + ".npy", res.log.to_numpy(dtype=float))
    out[engine] = res.summary["outcome"]
print(json.dumps(out))
"""


@pytest.mark.parametrize(("allocator", "sets"), [
    ("pinv", {}),
    ("bounded", {"params.rotor.omega_max_rad_s": 600.0}),  # saturates: SciPy's steps run
])
def test_interpreted_equals_compiled_on_both_engines(tmp_path, allocator, sets):
    """The one compiled-vs-interpreted check: the closed loop (law, allocation, plants, sensors,
    contact, faults' hooks) and the wrench observer on its log, on both engines."""
    out = str(tmp_path / "log")
    code = _INTERPRETED.format(data=str(DATA), allocator=allocator, sets=sets, out=out)
    env = {**os.environ, "COMSHIFT_JIT": "0"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=600, check=True)
    outcomes = json.loads(proc.stdout.strip().splitlines()[-1])
    scn = golden_scenario().model_copy(update={"allocator": allocator})
    for engine in ("reference", "mujoco"):
        res = run(resolve(scn, engine=engine, sets=sets))
        assert res.summary["outcome"] == outcomes[engine]
        assert res.log.f_n_est_N.abs().max() > 1.0 and res.log.in_contact.any()
        assert_rows_close(np.load(f"{out}_{engine}.npy"), res.log.to_numpy(dtype=float),
                          list(res.log.columns))
        if allocator == "bounded":
            assert res.log.rotor_saturated.mean() > 0.05


def test_bounded_allocator_in_the_loop_hands_saturated_steps_to_scipy():
    sets = {"params.rotor.omega_max_rad_s": 600.0}
    scn = golden_scenario()
    runs = {a: run(resolve(scn.model_copy(update={"allocator": a}), engine="reference",
                           sets=sets), observer=False) for a in ("pinv", "bounded")}
    log = runs["bounded"].log
    sat = log.rotor_saturated.to_numpy()
    assert sat.mean() > 0.05
    omega = log[[f"omega_cmd_{i}_rad_s" for i in range(1, 9)]].to_numpy()
    assert omega.max() <= 600.0 + 1e-9 and omega.min() >= 0.0
    # a saturated step: the logged command is the bounded solver's answer for that wrench
    k = int(np.nonzero(sat)[0][len(np.nonzero(sat)[0]) // 2])
    params = runs["bounded"].setup.controller_params
    row = log.iloc[k]
    w = np.concatenate([row[[f"F_des_B_{a}_N" for a in "xyz"]].to_numpy(float),
                        row[[f"Gamma_des_B_{a}_Nm" for a in "xyz"]].to_numpy(float)])
    alloc = Allocator(params, "bounded").allocate(float(row.tilt_cmd_rad), w)
    np.testing.assert_allclose(omega[k], alloc.omega, rtol=1e-7, atol=1e-6)
    resid = np.concatenate([row[[f"F_residual_B_{a}_N" for a in "xyz"]].to_numpy(float),
                            row[[f"Gamma_residual_B_{a}_Nm" for a in "xyz"]].to_numpy(float)])
    np.testing.assert_allclose(resid, w - wrench_map(float(row.tilt_cmd_rad), params)
                               @ omega[k] ** 2, atol=1e-6)
    # and it is no worse than clipping the pseudo-inverse
    clip = Allocator(params, "pinv").allocate(float(row.tilt_cmd_rad), w)
    assert np.linalg.norm(resid) <= np.linalg.norm(clip.residual) + 1e-6


def short_push(**kw):
    return push_scenario(**kw)


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_fleet_vehicles_equal_single_runs(engine):
    setup = resolve(short_push(dp=0.6, hold=1.5, plate=0.01, plate_speed=0.02), engine=engine)
    n = 3
    res = Fleet.perturbed(setup, n, seed=5, record=True).run()
    var = variations(n, seed=5)
    for i in range(n):
        single = run(perturbed_setup(setup, i, var), observer=False)
        assert res.outcome[i] == single.summary["outcome"]
        assert res.sim_time_s[i] == pytest.approx(single.summary["sim_time_s"])
        assert_rows_close(res.logs[i][:len(single.log)], single.log.to_numpy(dtype=float),
                          COLUMNS)
    assert res.vehicle_steps == n * len(single.log) * 4
    again = Fleet.from_setups([perturbed_setup(setup, i, var) for i in range(n)],
                              record=True).run()
    np.testing.assert_allclose(np.nan_to_num(again.logs), np.nan_to_num(res.logs), atol=1e-9)


def test_fleet_stops_each_vehicle_at_its_own_event():
    base = resolve(short_push(dp=0.3, hold=3.0), engine="reference")
    weak = resolve(short_push(dp=0.3, hold=3.0), engine="reference",
                   sets={"params.rotor.omega_max_rad_s": 575.0})
    res = Fleet.from_setups([base, weak], record=True).run()
    for i, setup in enumerate((base, weak)):
        single = run(setup, observer=False)
        assert res.outcome[i] == single.summary["outcome"]
        assert_rows_close(res.logs[i][:len(single.log)], single.log.to_numpy(dtype=float),
                          COLUMNS)
    assert res.outcome == ["complete", "saturated"]


def test_fleet_rejects_mixed_setups():
    a = resolve(short_push(hold=2.0), engine="reference")
    b = resolve(short_push(hold=3.0), engine="reference")
    with pytest.raises(ValueError, match="phases"):
        Fleet.from_setups([a, b])
    with pytest.raises(ValueError, match="engine"):
        Fleet.from_setups([a, resolve(short_push(hold=2.0), engine="mujoco")])


def test_mujoco_clock_of_the_loop_is_mujocos():
    """The loop keeps MuJoCo's time sum itself; MjData.time (the bindings) agrees exactly."""
    setup = resolve(short_push(dp=0.3, hold=2.0), engine="mujoco")
    seen = []
    run(setup, observer=False, on_step=lambda plant, t: seen.append(
        (plant.data.time, plant.state.t)))
    assert len(seen) > 100
    assert all(a == b for a, b in seen)


def test_on_step_sees_the_state_of_each_control_step():
    for engine in ("reference", "mujoco"):
        setup = resolve(short_push(dp=0.3, hold=2.0), engine=engine)
        seen = []
        res = run(setup, observer=False,
                  on_step=lambda plant, t, s=seen: s.append((t, plant.state.p_WB.copy())))
        assert [t for t, _ in seen] == list(res.log.t_s)
        assert seen[-1][0] == pytest.approx(res.summary["sim_time_s"] - 1 / 250)


def test_vehicle_rows_are_built_from_parameters_only():
    setup = resolve(short_push(hold=2.0), engine="reference")
    a, b = pack_vehicle(setup), pack_vehicle(setup)
    assert np.array_equal(a.row, b.row) and a.row.size > 500


def test_remainder_kernel_is_math_remainder():
    from comshift.control.law import ieee_remainder

    xs = np.concatenate([np.linspace(-20, 20, 4001), [math.pi, -math.pi, 3 * math.pi, 0.0]])
    for x in xs:
        assert ieee_remainder(float(x), 2 * math.pi) == math.remainder(float(x), 2 * math.pi)


def test_mujoco_contact_sensor_equals_the_contact_list():
    """The sensor the loop reads is MujocoPlant.contact_force_W, at any wall yaw."""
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
            np.testing.assert_allclose(plant.state.f_C_W, f, atol=1e-9)
        assert seen > 20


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


def test_golden_scenario_is_what_the_file_says():
    assert golden_scenario().duration_s == pytest.approx(4.5) and EVERY >= 1


def test_lasting_conditions_stop_counting_at_their_limits():
    """contact_lost is recorded CONTACT_LOST_S after the tip left a wall that was removed mid-
    push (to one control period), in the push phase; and the run goes on to its end."""
    from comshift.scenarios.faults import FaultSpec
    from comshift.sim.loop import CONTACT_LOST_S

    scn = push_scenario(dp=0.4, hold=6.0).model_copy(update={"faults": [FaultSpec(
        kind="wall", action="remove", phase="push", after_s=3.0)]})
    res = run(resolve(scn, engine="reference"), observer=False)
    log, s = res.log, res.summary
    gone = (log.t_s > 8.0) & (log.in_contact == 0)  # the wall goes at 5 + 3 s
    t_off = log.t_s[gone].iloc[0]
    assert (log.in_contact[log.t_s >= t_off] == 0).all()  # it never comes back
    assert s["outcome"] == "contact_lost"
    dt = 1.0 / res.setup.controller_params.control.rate_hz
    assert s["outcome_time_s"] == pytest.approx(t_off + CONTACT_LOST_S, abs=dt)
    assert s["sim_time_s"] == pytest.approx(11.0)  # recorded, not stopped
