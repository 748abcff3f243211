"""Creep metrics of the run summary (comshift.sim.summary.creep_stats) and the sweep verdict."""

import math

import numpy as np
import pandas as pd
import pytest

from comshift.control.types import Mode
from comshift.scenarios.schema import PhaseSpec
from comshift.sim.phases import PhasePlan
from comshift.sim.summary import creep_stats
from comshift.sweep.verdict import (
    PITCH_DRIFT_MAX_RAD,
    TIP_SLIP_MAX_M,
    YAW_DRIFT_MAX_RAD,
    creep_within_limits,
    verdict,
)

X_T = 0.535


def _log(t, p_WB, rpy, contact=1.0):
    return pd.DataFrame({
        "t_s": t, "p_WB_W_x_m": p_WB[:, 0], "p_WB_W_y_m": p_WB[:, 1], "p_WB_W_z_m": p_WB[:, 2],
        "rpy_WB_roll_rad": rpy[:, 0], "rpy_WB_pitch_rad": rpy[:, 1], "rpy_WB_yaw_rad": rpy[:, 2],
        "in_contact": np.full(len(t), contact)})


def _plan(t0=0.0, t1=10.0, ramp=2.0):
    spec = PhaseSpec.model_validate({"name": "push", "duration_s": t1 - t0,
                                     "mode": "interaction", "dp_m": 0.6, "ramp_s": ramp})
    z = np.zeros(3)
    return PhasePlan(spec, t0, t1, Mode.INTERACTION, z, z, 0.0, 0.0, 0.0, 0.0, 0.0, None, 0.6)


def test_tip_slip_is_the_tangential_tip_motion_after_the_ramp():
    t = np.arange(0.0, 10.0, 0.01)
    n = len(t)
    p = np.zeros((n, 3))
    p[:, 1] = np.where(t < 2.0, 0.5, 0.0) + 0.004 * t / 10.0  # 0.5 m jump inside the ramp
    p[:, 0] = 0.01 * t  # along the normal: not slip
    yaw = 0.002 * np.sin(t)  # a yaw swing moves the tip sideways by x_T sin(yaw) too
    rpy = np.column_stack([np.zeros(n), 0.001 * t / 10, yaw])
    s = creep_stats(_log(t, p, rpy), _plan(), np.array([-1.0, 0.0, 0.0]),
                    np.array([X_T, 0.0, 0.0]))
    k = t >= 2.0 - 1e-9
    th = rpy[k, 1]
    tip_y = p[k, 1] + X_T * np.sin(yaw[k]) * np.cos(th)  # R_WB e1 = (c psi c th, s psi c th, -s th)
    tip_z = -X_T * np.sin(th)
    expect = np.hypot(tip_y - tip_y[0], tip_z - tip_z[0]).max()
    assert s["tip_slip_m"] == pytest.approx(expect, rel=1e-9)
    assert s["yaw_drift_rad"] == pytest.approx(np.abs(yaw[k] - yaw[k][0]).max(), rel=1e-12)
    assert s["pitch_drift_rad"] == pytest.approx(0.001 * (t[-1] - 2.0) / 10, rel=1e-9)
    assert s["drift_from_s"] == 2.0
    # no wall, or never touching: no tip slip, the attitude drifts still reported
    assert creep_stats(_log(t, p, rpy), _plan(), None, None)["tip_slip_m"] is None
    assert creep_stats(_log(t, p, rpy, 0.0), _plan(), np.array([-1.0, 0, 0]),
                       np.array([X_T, 0, 0]))["tip_slip_m"] is None


def test_yaw_drift_wraps_at_pi():
    t = np.arange(0.0, 1.0, 0.01)
    rpy = np.zeros((len(t), 3))
    rpy[:, 2] = np.where(t < 0.5, math.pi - 0.001, -math.pi + 0.001)
    s = creep_stats(_log(t, np.zeros((len(t), 3)), rpy), _plan(0.0, 1.0, 0.0), None, None)
    assert s["yaw_drift_rad"] == pytest.approx(0.002, rel=1e-6)


def test_creep_limits_make_a_steady_push_creeping():
    ok = {"outcome": "complete", "p.contact_fraction": 1.0, "p.f_contact_mean_N": 20.0,
          "p.f_contact_std_N": 0.2, "p.tip_slip_m": 0.001, "p.yaw_drift_rad": 0.001,
          "p.pitch_drift_rad": 0.001}
    assert verdict(ok, "p") == "stable"
    for key, limit in (("p.tip_slip_m", TIP_SLIP_MAX_M), ("p.yaw_drift_rad", YAW_DRIFT_MAX_RAD),
                       ("p.pitch_drift_rad", PITCH_DRIFT_MAX_RAD)):
        assert verdict({**ok, key: 1.01 * limit}, "p") == "creeping"
        assert verdict({**ok, key: 0.99 * limit}, "p") == "stable"
    # the case: 42 mm and 1.5 deg while the force was steady
    assert verdict({**ok, "p.tip_slip_m": 0.042, "p.yaw_drift_rad": math.radians(1.5)},
                   "p") == "creeping"
    # rows without the metrics (older sweeps) and None pass; unsteady stays unsteady
    assert verdict({k: v for k, v in ok.items() if "drift" not in k and "slip" not in k},
                   "p") == "stable"
    assert creep_within_limits({"tip_slip_m": None})
    assert verdict({**ok, "p.f_contact_std_N": 5.0, "p.tip_slip_m": 1.0}, "p") == "unsteady"
