"""The external wrench observer: closed-form convergence, unbiased in steady contact."""

import numpy as np
import pandas as pd
import pytest

from comshift.estimation.observer import ObserverInput, attach_observer, estimate_wrench
from comshift.model.wrench import hover_speeds
from comshift.params import load_params

P = load_params()


def synthetic_push(F_ext, *, T=1.0, dt=0.004, plate=0.0):
    """Level vehicle at hover thrust plus a constant external force: v(t) = F t / m exactly."""
    t = np.arange(0.0, T, dt)
    n = len(t)
    om = hover_speeds(P, plate)
    v = np.outer(t, F_ext) / P.mass.total_kg
    return ObserverInput(t=t, R_WB=np.repeat(np.eye(3)[None], n, 0), v_WB_W=v,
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


def test_unbiased_in_steady_contact_on_the_reference_plant():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from comshift.sim.runner import resolve, run
    from test_closed_loop import push_scenario

    res = attach_observer(run(resolve(push_scenario(dp=0.6, hold=6.0), engine="reference")))
    ph = res.summary["phases"][-1]
    assert abs(ph["f_est_bias_N"]) < 0.02 * ph["f_contact_mean_N"]
    assert ph["f_est_mean_N"] == pytest.approx(ph["f_contact_mean_N"], rel=0.02)
    assert isinstance(res.log, pd.DataFrame) and "f_n_est_N" in res.log.columns
