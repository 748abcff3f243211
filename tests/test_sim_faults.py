"""Injected faults (comshift.scenarios.faults, comshift.sim.faults) on both engines.

Each effect is checked against what it must do physically: a lost rotor removes its thrust, a
force accelerates the vehicle by f/m, a moved wall changes the static push force by K dx, a
dropout freezes the estimate, a bias shifts the gyro, a stall holds the actuator, a sag lowers
the ceiling as its law says.
"""

from __future__ import annotations

import numpy as np
import pytest

import comshift
from comshift.errors import ComshiftInputError
from comshift.model.wrench import thrust_coefficients
from comshift.scenarios import Scenario
from comshift.scenarios.faults import FaultSpec
from comshift.sim.faults import active_mask, fault_metrics, schedule
from conftest import push_scenario

ENGINES = ["reference", "mujoco"]


def hover(faults: list[dict], duration: float = 3.0, sensors: str = "realistic") -> Scenario:
    """Hover at 1 m in navigation mode (no wall), with ``faults``."""
    return Scenario.model_validate({
        "name": "test_hover_faults", "wall": {"enabled": False}, "sensors": sensors,
        "phases": [{"name": "hover", "duration_s": duration, "position_m": [0.0, 0.0, 1.0]}],
        "faults": faults})


def with_faults(scn: Scenario, faults: list[dict]) -> Scenario:
    return scn.model_copy(update={"faults": [FaultSpec(**f) for f in faults]})


def run(scn: Scenario, engine: str, **sets):
    return comshift.run(comshift.resolve(scn, engine=engine, sets=sets or None))


# ----------------------------------------------------------------------------- schema
@pytest.mark.parametrize("fault, words", [
    ({"kind": "rotor", "at_s": 1.0}, "needs rotor"),
    ({"kind": "rotor", "rotor": 9, "at_s": 1.0}, "rotor"),
    ({"kind": "rotor", "rotor": 1}, "exactly one of at_s"),
    ({"kind": "rotor", "rotor": 1, "at_s": 1.0, "phase": "hover"}, "exactly one of at_s"),
    ({"kind": "gyro_bias", "at_s": 1.0, "extra_s": 0.1}, "needs bias_rad_s"),
    ({"kind": "mocap_dropout", "at_s": 1.0, "scale": 0.5}, "takes no scale"),
    ({"kind": "wall", "action": "move", "at_s": 1.0}, "needs dx_m"),
    ({"kind": "battery_sag", "at_s": 1.0, "per_s": -1.0}, "per_s"),
    ({"kind": "meteor", "at_s": 1.0}, "kind"),
])
def test_bad_faults_are_refused_naming_the_rule(fault, words):
    with pytest.raises(ValueError, match=words):
        FaultSpec(**fault)


def test_scenario_checks_fault_timing_and_phase_names(tmp_path):
    with pytest.raises(ValueError, match="unknown phase 'nosuch'"):
        hover([{"kind": "plate_stall", "phase": "nosuch"}])
    with pytest.raises(ValueError, match="after the run's end"):
        hover([{"kind": "plate_stall", "at_s": 5.0}])
    with pytest.raises(ValueError, match="sensor fault needs sensors: realistic"):
        hover([{"kind": "mocap_dropout", "at_s": 1.0}], sensors="ideal")
    with pytest.raises(ValueError, match=r"wall fault needs wall\.enabled"):
        hover([{"kind": "wall", "action": "remove", "at_s": 1.0}])
    f = tmp_path / "s.yaml"
    f.write_text("name: x\nwall: {enabled: false}\nphases: [{name: a, duration_s: 2.0}]\n"
                 "faults: [{kind: rotor, rotor: 12, at_s: 1.0}]\n")
    with pytest.raises(ComshiftInputError, match="faults"):
        comshift.load_scenario(str(f))


def test_schedule_resolves_phase_relative_times_and_the_mask():
    scn = push_scenario(dp=0.4, hold=4.0)
    scn = with_faults(scn, [{"kind": "plate_stall", "phase": "push", "after_s": 1.5,
                             "duration_s": 0.5}, {"kind": "tilt_stall", "at_s": 2.0}])
    ev = schedule(scn)
    assert ev[0].t_start_s == pytest.approx(4.0 + 1.0 + 1.5)
    assert ev[0].t_end_s == pytest.approx(7.0) and np.isinf(ev[1].t_end_s)
    t = np.arange(0, 9.0, 0.004)
    mask = active_mask(ev, t, 250.0)
    on0 = t[(mask & 1) != 0]
    assert on0[0] == pytest.approx(6.5) and on0[-1] == pytest.approx(7.0 - 0.004)
    assert t[(mask & 2) != 0][0] == pytest.approx(2.0)


def test_fault_metrics_against_a_hand_made_force_trace():
    t = np.arange(0.0, 10.0, 0.01)
    f = np.full_like(t, 12.0)
    dip = (t >= 5.0) & (t < 6.0)
    f[dip] = 4.0  # loses 8 N for a second, then back
    ev = schedule(with_faults(push_scenario(dp=0.4, hold=8.0),
                              [{"kind": "gyro_bias", "at_s": 5.0, "bias_rad_s": [0, 0, 0.1]}]))[0]
    m = fault_metrics(t, f, ev, None)
    assert m["f_before_N"] == pytest.approx(12.0)
    assert m["f_lost_N"] == pytest.approx(8.0)  # 0.5 s means of a 1 s dip
    # back within 10 % once the 0.5 s mean holds <= 15 % of the dip: 1 s + 0.25 s - 0.075 s
    assert m["recover_s"] == pytest.approx(1.175, abs=0.011)
    spike = np.where((t >= 7.0) & (t < 7.05), 40.0, 12.0)  # a 50 ms impact spike of the reference
    m = fault_metrics(t, np.full_like(t, 12.0), ev, None, spike)
    assert m["f_lost_N"] == pytest.approx(28.0 * 0.05 / 0.5, abs=0.1)  # counted by its mean
    m = fault_metrics(t, f, ev, 5.5)
    assert m["fail_s"] == pytest.approx(0.5) and m["recover_s"] is None


def test_fault_metrics_say_force_kept_push_lost_and_vehicle_lost():
    """Issue 24: what a reader needs: the push kept, when it was lost, when the vehicle was."""
    t = np.arange(0.0, 10.0, 0.01)
    ev = schedule(with_faults(push_scenario(dp=0.4, hold=8.0),
                              [{"kind": "gyro_bias", "at_s": 5.0, "bias_rad_s": [0, 0, 0.1]}]))[0]
    ref = np.full_like(t, 12.0)
    f = np.where(t >= 5.0, 2.0, 12.0)  # drops to 2 N for good
    m = fault_metrics(t, f, ev, None, ref)
    # the next second holds less than half the reference's force from the drop on: lost at once
    assert m["push_lost_s"] == pytest.approx(0.0, abs=0.011)
    # 2 N, plus the mean's ramp over the first 0.25 s: 0.65 N s over the 5 s left
    assert m["f_kept_N"] == pytest.approx(2.0 + 0.65 / 5.0, abs=0.03)
    assert m["f_kept_frac"] == pytest.approx(m["f_kept_N"] / 12.0)
    assert m["vehicle_lost_s"] is None and m["recover_s"] is None
    # intermittent contact (0.2 s touches every second at 12 N): lost, though never 1 s at 0
    h = np.where((t >= 5.0) & ((t - 5.0) % 1.0 > 0.2), 0.0, 12.0)
    m = fault_metrics(t, h, ev, None, ref)
    assert m["push_lost_s"] == pytest.approx(0.0, abs=0.011) and m["f_kept_frac"] < 0.3
    # a 0.4 s dip and back: the push is not lost, the force kept is near all of it
    g = np.where((t >= 5.0) & (t < 5.4), 4.0, 12.0)
    m = fault_metrics(t, g, ev, None, ref)
    assert m["push_lost_s"] is None and m["f_kept_frac"] > 0.9
    # a terminal stop at 7 s: the push is kept while the vehicle flies, lost with it
    n = int(np.searchsorted(t, 7.0))
    f7 = np.where(t[:n] >= 5.0, 9.0, 12.0)
    m = fault_metrics(t[:n], f7, ev, 7.0, ref[:n])
    assert m["vehicle_lost_s"] == pytest.approx(2.0) and m["fail_s"] == pytest.approx(2.0)
    assert m["push_lost_s"] == pytest.approx(2.0)
    assert m["f_kept_N"] == pytest.approx(9.0, abs=0.1) and m["f_kept_frac"] == pytest.approx(
        0.75, abs=0.01)


# ----------------------------------------------------------------------------- effects
def _window(log, t0, t1):
    t = log["t_s"].to_numpy()
    return (t >= t0) & (t < t1)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_lost_rotor_removes_its_thrust(engine):
    """The first 20 ms after rotor 1 stops: the vertical acceleration falls by about T_1 / m."""
    t0 = 2.0
    base = run(hover([]), engine)
    hit = run(hover([{"kind": "rotor", "rotor": 1, "scale": 0.0, "at_s": t0}]), engine)
    setup = comshift.resolve(hover([]), engine=engine)
    p = setup.plant_params
    k1 = round(t0 * 250)
    omega1 = float(base.log["omega_1_rad_s"].iloc[k1])
    thrust1 = thrust_coefficients(p)[0] * omega1**2
    dt = 0.02
    n = round(dt * 250)
    dvz = (hit.log["v_WB_W_z_m_s"].iloc[k1 + n] - base.log["v_WB_W_z_m_s"].iloc[k1 + n])
    assert dvz == pytest.approx(-thrust1 / p.mass.total_kg * dt, rel=0.15)
    assert hit.summary["faults"][0]["kind"] == "rotor"
    assert (hit.log["fault_mask"].to_numpy()[k1:] == 1).all()
    assert (hit.log["fault_mask"].to_numpy()[:k1] == 0).all()


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("at", ["origin", "tip"])
def test_an_external_force_accelerates_by_f_over_m(engine, at):
    t0, f = 2.0, np.array([0.0, 3.0, 0.0])
    base = run(hover([]), engine)
    hit = run(hover([{"kind": "force", "f_W_N": f.tolist(), "at": at, "at_s": t0,
                      "duration_s": 0.5}]), engine)
    m = comshift.resolve(hover([]), engine=engine).plant_params.mass.total_kg
    k0, n = round(t0 * 250), 5
    dvy = hit.log["v_WB_W_y_m_s"].iloc[k0 + n] - base.log["v_WB_W_y_m_s"].iloc[k0 + n]
    assert dvy == pytest.approx(f[1] / m * n / 250, rel=0.15)
    yaw = hit.log["w_WB_B_z_rad_s"].iloc[k0 + n] - base.log["w_WB_B_z_rad_s"].iloc[k0 + n]
    if at == "tip":  # a sideways pull at the tip yaws the vehicle toward the pull
        assert yaw > 1e-3
    else:
        assert abs(yaw) < 0.2 * 1e-3 * 10


@pytest.mark.parametrize("engine", ENGINES)
def test_a_moved_wall_changes_the_static_push_by_K_dx(engine):
    """Static push force = K (dp - dx) once the wall has moved dx away."""
    dx = 0.1
    scn = with_faults(push_scenario(dp=0.6, hold=14.0),
                      [{"kind": "wall", "action": "move", "dx_m": dx, "phase": "push",
                        "after_s": 6.0}])
    r = run(scn, engine)
    K = comshift.resolve(scn, engine=engine).controller_params.control.K_p[0]
    log = r.log
    before = log["f_n_N"][_window(log, 9.0, 11.0)].mean()
    after = log["f_n_N"][_window(log, 17.0, 19.0)].mean()
    assert before == pytest.approx(K * 0.6, rel=0.05)
    assert before - after == pytest.approx(K * dx, rel=0.1)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_removed_wall_loses_contact(engine):
    scn = with_faults(push_scenario(dp=0.4, hold=8.0),
                      [{"kind": "wall", "action": "remove", "phase": "push", "after_s": 4.0}])
    r = run(scn, engine)
    assert r.summary["outcome"] == "contact_lost"
    assert r.summary["faults"][0]["f_lost_N"] == pytest.approx(
        r.summary["faults"][0]["f_before_N"], rel=0.01)


def test_mocap_dropout_freezes_the_estimate_and_freeze_zeroes_its_velocity():
    fault = {"phase": "hover", "after_s": 1.0, "duration_s": 1.0}
    drop = run(hover([{"kind": "mocap_dropout", **fault},
                      {"kind": "force", "f_W_N": [2.0, 0, 0], **fault}]), "reference")
    frz = run(hover([{"kind": "mocap_freeze", **fault},
                     {"kind": "force", "f_W_N": [2.0, 0, 0], **fault}]), "reference")
    w = _window(drop.log, 1.1, 2.0)
    for r in (drop, frz):
        x = r.log["est_p_WB_W_x_m"][w].to_numpy()
        assert np.ptp(x) < 1e-12  # no new position while the vehicle moves
        assert np.ptp(r.log["p_WB_W_x_m"][w].to_numpy()) > 1e-3
    v_drop = drop.log["est_v_WB_W_x_m_s"][w].to_numpy()
    v_frz = frz.log["est_v_WB_W_x_m_s"][w].to_numpy()
    assert np.ptp(v_drop) < 1e-12  # held
    assert abs(v_frz[-1]) < 0.05 * max(abs(v_frz).max(), 1e-3)  # low-passed toward 0
    after = _window(drop.log, 2.5, 3.0)
    err = drop.log["est_p_WB_W_x_m"][after] - drop.log["p_WB_W_x_m"][after]
    assert np.abs(err).max() < 0.01  # it comes back


def test_mocap_latency_spike_delays_the_estimate():
    extra = 0.1
    r = run(hover([{"kind": "force", "f_W_N": [3.0, 0, 0], "at_s": 1.0, "duration_s": 1.0},
                   {"kind": "mocap_latency", "extra_s": extra, "at_s": 1.0}]), "reference")
    lat = comshift.resolve(hover([]), engine="reference").plant_params.sensors.mocap.latency_s
    t = r.log["t_s"].to_numpy()
    w = (t > 1.5) & (t < 2.0)
    est = r.log["est_p_WB_W_x_m"].to_numpy()[w]
    true_then = np.interp(t[w] - (lat + extra), t, r.log["p_WB_W_x_m"].to_numpy())
    true_now = r.log["p_WB_W_x_m"].to_numpy()[w]
    assert np.abs(est - true_then).max() < 0.3 * np.abs(est - true_now).max()


def test_gyro_bias_shifts_the_rate_reading():
    bias = np.array([0.0, 0.0, 0.2])
    r = run(hover([{"kind": "gyro_bias", "bias_rad_s": bias.tolist(), "at_s": 1.0,
                    "duration_s": 0.2}]), "reference")
    w = _window(r.log, 1.02, 1.2)
    d = (r.log["est_w_WB_B_z_rad_s"][w] - r.log["w_WB_B_z_rad_s"][w]).mean()
    assert d == pytest.approx(bias[2], abs=0.03)


@pytest.mark.parametrize("engine", ENGINES)
def test_stalled_plate_and_tilt_hold_while_commanded(engine):
    scn = with_faults(push_scenario(dp=0.4, hold=5.0, plate=0.1, plate_speed=0.05),
                      [{"kind": "plate_stall", "phase": "plate", "after_s": 0.5},
                       {"kind": "tilt_stall", "phase": "plate", "after_s": 0.5}])
    r = run(scn, engine)
    t_stall = schedule(scn)[0].t_start_s
    w = _window(r.log, t_stall + 0.1, scn.duration_s)
    plate = r.log["plate_l_m"][w].to_numpy()
    hold = 1e-6 if engine == "reference" else 2e-4  # MuJoCo: a stiff position servo, not rigid
    assert np.ptp(plate) < hold and r.log["plate_cmd_m"][w].max() > plate.max() + 0.05
    # MuJoCo: the servo settles onto the held command (a lag of its own)
    assert np.ptp(r.log["tilt_rad"][w].to_numpy()) < (1e-6 if engine == "reference" else 1e-2)


@pytest.mark.parametrize("engine", ENGINES)
def test_battery_sag_lowers_the_ceiling_from_its_start(engine):
    scn = hover([{"kind": "battery_sag", "per_s": 0.1, "floor": 0.85, "at_s": 1.0}], 4.0)
    setup = comshift.resolve(scn, engine=engine)
    from comshift.sim.faults import FaultInjector
    from comshift.sim.run import pack_vehicle

    veh = pack_vehicle(setup)
    inj = FaultInjector(veh)
    inj.apply(500)
    from comshift.model.aero import thrust_ceiling
    from comshift.sim import loop as lp
    from comshift.sim.mujoco_plant import MJ_CONFIG
    from comshift.sim.reference import PLANT_CONFIG

    off = (lp.V.pc + PLANT_CONFIG.ix.aero if engine == "reference"
           else lp.V.mc + MJ_CONFIG.ix.aero)
    for t, s in [(0.5, 1.0), (1.0, 1.0), (1.5, 0.95), (2.0, 0.9), (3.0, 0.85), (3.9, 0.85)]:
        assert thrust_ceiling(veh.row, off, t) == pytest.approx(s)
    inj.apply(0)  # before the fault: the parameters' (no) sag
    assert thrust_ceiling(veh.row, off, 3.0) == 1.0


def test_faults_by_set_on_the_command_line(tmp_path):
    from comshift.cli import main

    out = tmp_path / "run"
    rc = main(["simulate", "hover", "--engine", "reference", "--quiet", "--out", str(out),
               "--set", "faults=[{kind: rotor, rotor: 2, scale: 0.5, at_s: 2.0}]"])
    assert rc in (0, None)
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["faults"][0]["label"] == "rotor 2 x0.5"
    assert s["faults"][0]["t_start_s"] == 2.0


def test_fleets_refuse_faults():
    from comshift.sim.fleet import Fleet

    setup = comshift.resolve(hover([{"kind": "plate_stall", "at_s": 1.0}]), engine="reference")
    with pytest.raises(ComshiftInputError, match="not in fleets"):
        Fleet.perturbed(setup, 2)
    with pytest.raises(ComshiftInputError, match="not in fleets"):
        Fleet.from_setups([setup])


def test_fleets_refuse_plug_in_control():
    from dataclasses import replace

    from comshift.sim.fleet import Fleet

    setup = replace(comshift.resolve(hover([]), engine="reference"), allocator=object)
    with pytest.raises(ComshiftInputError, match="not in fleets"):
        Fleet.perturbed(setup, 2)
