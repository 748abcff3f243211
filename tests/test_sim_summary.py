"""Run summaries (:mod:`comshift.sim.summary`): creep metrics and the sweep verdict, impact
metrics per contact, provenance."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from comshift.control.types import Mode
from comshift.scenarios import Scenario
from comshift.scenarios.schema import PhaseSpec
from comshift.sim.phases import PhasePlan, plan_phases
from comshift.sim.run import run
from comshift.sim.setup import resolve, setup_from_provenance
from comshift.sim.summary import SETTLE_WINDOW_S, contact_events, creep_stats
from comshift.sweep.verdict import (
    PITCH_DRIFT_MAX_RAD,
    TIP_SLIP_MAX_M,
    YAW_DRIFT_MAX_RAD,
    creep_within_limits,
    verdict,
)
from conftest import push_scenario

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


RATE = 250.0


def _synthetic(contact, force):
    t = np.arange(len(contact)) / RATE
    return pd.DataFrame({"t_s": t, "in_contact": np.asarray(contact, float),
                         "f_n_N": np.asarray(force, float)})


def _plans():
    scn = Scenario.model_validate({"name": "s", "phases": [
        {"name": "a", "duration_s": 2.0}, {"name": "b", "duration_s": 100.0}]})
    return plan_phases(scn, 0.535)


def test_contact_events_count_bounces_peak_and_settling_on_a_known_log():
    n = round(10 * RATE)
    c, f = np.zeros(n), np.zeros(n)
    i0 = round(3 * RATE)  # touch at 3 s; off 3.2-3.3 s and 3.5-3.55 s (2 bounces); on to 9 s
    c[i0:round(9 * RATE)] = 1
    c[round(3.2 * RATE):round(3.3 * RATE)] = 0
    c[round(3.5 * RATE):round(3.55 * RATE)] = 0
    f[c > 0] = 20.0
    f[i0 + 5] = 64.0  # the impact spike
    f[round(4.0 * RATE):round(4.2 * RATE)] = 30.0  # a late transient: settled after it
    ev = contact_events(_synthetic(c, f), _plans())
    assert len(ev) == 1
    e = ev[0]
    assert e["t_touch_s"] == pytest.approx(3.0) and e["phase"] == "b"
    assert (e["peak_force_N"], e["t_peak_s"]) == (64.0, pytest.approx(3.0 + 5 / RATE))
    assert e["bounces"] == 2
    assert e["settle_time_s"] == pytest.approx(4.2 - 3.0, abs=1.5 / RATE)
    assert e["t_end_s"] == pytest.approx(9.0 - 1 / RATE)


def test_contact_events_split_on_long_gaps_and_never_settling_is_none():
    n = round(10 * RATE)
    c = np.zeros(n)
    c[round(1 * RATE):round(2 * RATE)] = 1  # episode 1
    c[round(5 * RATE):round(5 * RATE + SETTLE_WINDOW_S * RATE / 2)] = 1  # episode 2: too short
    f = np.where(c > 0, 10.0 + 5.0 * np.sin(np.arange(n)), 0.0)  # never steady
    ev = contact_events(_synthetic(c, f), _plans())
    assert [round(e["t_touch_s"], 6) for e in ev] == [1.0, 5.0]
    assert ev[0]["phase"] == "a" and ev[1]["phase"] == "b"
    assert all(e["settle_time_s"] is None and e["bounces"] == 0 for e in ev)


def test_impact_spike_is_in_the_summary_not_only_the_settled_window():
    res = run(resolve(push_scenario(dp=0.6, hold=3.0), engine="reference"), observer=False)
    s = res.summary
    push = next(p for p in s["phases"] if p["name"] == "push")
    log = res.log
    # the peak of the whole phase, from the log directly
    win = (log.t_s >= push["t_start_s"] - 1e-9) & (log.t_s < push["t_end_s"] - 1e-9)
    assert push["f_contact_peak_N"] == log.f_n_N[win].max()
    assert push["f_contact_peak_N"] >= push["f_contact_max_N"]
    assert s["contacts"] and s["contacts"][0]["peak_force_N"] == log.f_n_N.max()


def test_provenance_reruns_the_run_exactly(tmp_path):
    pfile = tmp_path / "plat.yaml"
    pfile.write_text("name: other\nmass: {total_kg: 3.4}\nrotor: {thrust_max_n: 11}\n")
    sets = {"controller.control.K_p.0": 30.0, "phases.push.dp_m": 0.5}
    setup = resolve(push_scenario(hold=2.0), params_file=pfile, sets=sets, engine="reference",
                    seed=3)
    res = run(setup, observer=False)
    prov = json.loads(json.dumps(res.summary["provenance"], allow_nan=False))  # via JSON
    assert prov["overrides"] == sets and prov["seed"] == 3 and prov["engine"] == "reference"
    assert prov["params_file"] == str(pfile.resolve()) and prov["params_file_sha1"]
    assert prov["controller_params"]["control"]["K_p"] == [30.0, 22.0, 80.0]
    assert prov["plant_params"]["control"]["K_p"] == [22.0, 22.0, 80.0]
    m, ms = 3.4, 0.8775  # another vehicle: the layout's parallel-axis slope
    assert prov["plant_params"]["inertia"]["iyy_slope_kg"] == pytest.approx(ms * (1 - ms / m))
    assert prov["plant_params_hash"] != prov["controller_params_hash"]
    pfile.write_text("name: changed\n")  # the record, not the file, makes the rerun
    again = run(setup_from_provenance(prov), observer=False)
    pd.testing.assert_frame_equal(res.log, again.log, check_exact=True)
