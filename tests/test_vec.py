"""Batched kernels against single runs: each vehicle of a batch is the runner's run alone."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from comshift.control import Controller, Mode
from comshift.params import load_params
from comshift.sim.runner import COL, COLUMNS, resolve, run
from comshift.vec import control as vc
from comshift.vec import loop as vl
from comshift.vec.batch import BatchRun, perturbed_setup, variations

sys.path.insert(0, str(Path(__file__).parent))
from test_fast_paths import TOL, random_est, random_params, random_ref

PARAMS = load_params()


def short_push(**kw):
    from test_closed_loop import push_scenario

    return push_scenario(**kw)


def test_kernel_log_layout_is_the_runners():
    assert vl.N_COLUMNS == len(COLUMNS)
    assert (vl.L_T, vl.L_EST_CONTACT, vl.L_MEAS) == (
        COL["t_s"], COL["est_in_contact"], COL["meas_omega_1_rad_s"])
    assert vl.OUTCOMES[vl.OC_WARNING].value == "physics_warning"


def test_controller_batch_kernel_equals_one_controller_per_row():
    rng = np.random.default_rng(7)
    n = 5
    ctrls = [Controller(PARAMS if i == 0 else random_params(rng), fast=False) for i in range(n)]
    fast = [Controller(c.params) for c in ctrls]
    cc = np.stack([vc.pack_config(f) for f in fast])
    cs = np.zeros((n, vc.CS_SIZE))
    for c in ctrls:
        c.reset(None, Mode.NAVIGATION)
    ci, co = np.zeros((n, vc.CI_SIZE)), np.zeros((n, vc.CO_SIZE))
    for k in range(60):
        mode = Mode.INTERACTION if k >= 20 else Mode.NAVIGATION
        pairs = [(random_est(rng), random_ref(rng, mode)) for _ in range(n)]
        for i, (est, ref) in enumerate(pairs):
            vc.pack_inputs(ci[i], ci[i, vc.CI_R:vc.CI_R + 9].reshape(3, 3), est, ref,
                           mode is Mode.INTERACTION)
        vc.ctrl_step_batch(cc, cs, ci, co)
        for i, (est, ref) in enumerate(pairs):
            cmd, diag = ctrls[i].step(k * 0.004, est, ref)
            np.testing.assert_allclose(co[i, vc.CO_OMEGA:vc.CO_OMEGA + 8] ** 2,
                                       cmd.omega_rad_s ** 2, rtol=TOL, atol=TOL * 1e6)
            assert co[i, vc.CO_TILT] == pytest.approx(cmd.tilt_rad, abs=TOL)
            np.testing.assert_allclose(co[i, vc.CO_GAMMA:vc.CO_GAMMA + 3], diag.Gamma_des_B,
                                       atol=TOL)


def assert_logs_close(batch_log: np.ndarray, single_log: np.ndarray) -> None:
    A = single_log
    B = batch_log[:len(A)]
    assert np.array_equal(np.isnan(A), np.isnan(B))
    A0, B0 = np.nan_to_num(A), np.nan_to_num(B)
    scale = np.maximum(1.0, np.abs(A0).max(axis=0))
    assert (np.abs(A0 - B0).max(axis=0) / scale).max() <= TOL


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
def test_batch_vehicles_equal_single_runs(engine):
    setup = resolve(short_push(dp=0.6, hold=1.5, plate=0.01, plate_speed=0.02), engine=engine)
    n = 3
    batch = BatchRun.perturbed(setup, n, seed=5, record=True)
    res = batch.run()
    var = variations(n, seed=5)
    for i in range(n):
        single = run(perturbed_setup(setup, i, var))
        assert res.outcome[i] == single.summary["outcome"]
        assert res.sim_time_s[i] == pytest.approx(single.summary["sim_time_s"])
        assert_logs_close(res.logs[i], single.log.to_numpy(dtype=float))
    assert res.vehicle_steps == n * len(single.log) * 4
    # the same vehicles built from full setups run identically
    again = BatchRun.from_setups([perturbed_setup(setup, i, var) for i in range(n)],
                                 record=True).run()
    np.testing.assert_allclose(np.nan_to_num(again.logs), np.nan_to_num(res.logs), atol=1e-9)


def test_batch_stops_each_vehicle_at_its_own_event():
    base = resolve(short_push(dp=0.3, hold=3.0), engine="reference")
    weak = resolve(short_push(dp=0.3, hold=3.0), engine="reference",
                   param_sets={"params.rotor.omega_max_rad_s": 575.0})
    res = BatchRun.from_setups([base, weak], record=True).run()
    for i, setup in enumerate((base, weak)):
        single = run(setup)
        assert res.outcome[i] == single.summary["outcome"]
        assert_logs_close(res.logs[i], single.log.to_numpy(dtype=float))
    assert res.outcome == ["complete", "saturated"]


def test_batch_rejects_mixed_setups():
    a = resolve(short_push(hold=2.0), engine="reference")
    b = resolve(short_push(hold=3.0), engine="reference")
    with pytest.raises(ValueError, match="phases"):
        BatchRun.from_setups([a, b])
    with pytest.raises(ValueError, match="engine"):
        BatchRun.from_setups([a, resolve(short_push(hold=2.0), engine="mujoco")])
