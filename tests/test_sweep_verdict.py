"""Verdicts that see impacts and margins (issue 26): the rotor-thrust margin, the saturating and
violent_impact classes, their limits (overridable, stored in sweep.json) and the table columns."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from comshift.cli import main
from comshift.control.types import Mode
from comshift.errors import ComshiftInputError
from comshift.scenarios.load import load_scenario
from comshift.scenarios.schema import PhaseSpec
from comshift.sim.phases import PhasePlan
from comshift.sim.run import run
from comshift.sim.setup import resolve
from comshift.sim.summary import phase_stats
from comshift.sweep import SweepDir, make_sweep
from comshift.sweep.driver import table_of
from comshift.sweep.verdict import LIMITS, add_derived, cell_table, check_limits, verdict

OK = {"outcome": "complete", "p.contact_fraction": 1.0, "p.f_contact_mean_N": 20.0,
      "p.f_contact_std_N": 0.2, "p.saturated_fraction": 0.0, "p.thrust_margin": 0.3,
      "impact.peak_force_N": 22.0, "impact.peak_g": 0.7, "impact.bounces": 2,
      "impact.phase": "p"}


def _plan(t0=0.0, t1=10.0):
    spec = PhaseSpec.model_validate({"name": "p", "duration_s": t1 - t0, "mode": "interaction",
                                     "dp_m": 0.6, "ramp_s": 2.0})
    z = np.zeros(3)
    return PhasePlan(spec, t0, t1, Mode.INTERACTION, z, z, 0.0, 0.0, 0.0, 0.0, 0.0, None, 0.6)


def _log(t, omega):
    n = len(t)
    cols = {"t_s": t, "f_n_N": np.full(n, 10.0), "in_contact": np.ones(n),
            "plate_l_m": np.zeros(n), "att_err_rad": np.zeros(n), "rotor_saturated": np.zeros(n)}
    for ax in "xyz":
        cols[f"p_WB_W_{ax}_m"] = np.zeros(n)
        cols[f"p_WD_W_{ax}_m"] = np.zeros(n)
    for a in ("roll", "pitch", "yaw"):
        cols[f"rpy_WB_{a}_rad"] = np.zeros(n)
    for i in range(8):
        cols[f"omega_{i + 1}_rad_s"] = omega[:, i]
    return pd.DataFrame(cols)


def test_thrust_margin_is_the_least_share_of_a_rotor_limit_left_in_the_window():
    t = np.arange(0.0, 10.0, 0.01)
    om_max = 1000.0
    omega = np.full((len(t), 8), 500.0)
    omega[t < 4.0, 0] = 990.0  # before the window (from 5 s, half the phase): not counted
    omega[np.argmin(abs(t - 7.0)), 2] = 900.0  # one step of rotor 3 at 0.9 of its speed limit
    s = phase_stats(_log(t, omega), _plan(), None, None, om_max)
    assert s["thrust_margin"] == pytest.approx(1.0 - 0.9 ** 2, rel=1e-12)  # thrust ~ Omega^2
    assert phase_stats(_log(t, omega), _plan(), None, None, None)["thrust_margin"] is None


def test_a_run_reports_margin_and_impact_deceleration_that_its_log_gives():
    setup = resolve(load_scenario("push_map_fast"), engine="reference")
    res = run(setup)
    df, summ = res.log, res.summary
    pp = setup.plant_params
    ph = summ["phases"][-1]
    t = df.t_s.to_numpy()
    win = df[(t >= ph["stats_from_s"] - 1e-9) & (t < ph["t_end_s"] - 1e-9)]
    om = win[[f"omega_{i}_rad_s" for i in range(1, 9)]].to_numpy()
    expect = 1.0 - (om / pp.rotor.omega_max_rad_s).max() ** 2
    assert ph["thrust_margin"] == pytest.approx(expect, rel=1e-9)
    assert 0.0 < ph["thrust_margin"] < 1.0
    ev = summ["contacts"][0]
    assert ev["peak_g"] == pytest.approx(
        ev["peak_force_N"] / (pp.mass.total_kg * pp.gravity_m_s2), rel=1e-12)


def test_saturating_bounds_the_burst_share_and_the_thrust_margin():
    assert verdict(OK, "p") == "stable"
    assert verdict({**OK, "p.saturated_fraction": 0.011}, "p") == "saturating"
    assert verdict({**OK, "p.saturated_fraction": 0.009}, "p") == "stable"
    assert verdict({**OK, "p.thrust_margin": 0.009}, "p") == "saturating"
    assert verdict({**OK, "p.thrust_margin": 0.011}, "p") == "stable"
    assert verdict({**OK, "p.thrust_margin": None, "p.saturated_fraction": None}, "p") == "stable"


def test_violent_impact_needs_a_peak_above_the_push_and_the_weight_or_many_bounces():
    f = 20.0
    top = max(1.5 * f, f + 5.0)  # 30 N
    assert verdict({**OK, "impact.peak_force_N": top * 1.01, "impact.peak_g": 1.3},
                   "p") == "violent_impact"
    assert verdict({**OK, "impact.peak_force_N": top * 0.99, "impact.peak_g": 1.3}, "p") == "stable"
    # hard relative to the push, but below 1.2 g: a light tap of a heavy vehicle
    assert verdict({**OK, "impact.peak_force_N": 3 * f, "impact.peak_g": 1.19}, "p") == "stable"
    assert verdict({**OK, "impact.bounces": 11}, "p") == "violent_impact"
    assert verdict({**OK, "impact.bounces": 10}, "p") == "stable"
    # at a small force the 5 N floor binds: f = 4 N allows 9 N
    small = {**OK, "p.f_contact_mean_N": 4.0, "impact.peak_g": 2.0}
    assert verdict({**small, "impact.peak_force_N": 8.9}, "p") == "stable"
    assert verdict({**small, "impact.peak_force_N": 9.1}, "p") == "violent_impact"
    # f is the larger of the steady force and that of the phase the tip touched in
    touched = {**small, "impact.peak_force_N": 20.0, "impact.phase": "c",
               "c.f_contact_mean_N": 15.0}
    assert verdict(touched, "p") == "stable"  # 20 <= max(22.5, 20)
    # issue 26: a 5 kg vehicle hitting 64 N at a 30 N push, 13 bounces
    g = 64.0 / (5.0 * 9.81)
    issue = {**OK, "p.f_contact_mean_N": 30.0, "impact.peak_force_N": 64.0, "impact.peak_g": g}
    assert verdict(issue, "p") == "violent_impact"
    assert verdict({**issue, "impact.peak_force_N": 40.0, "impact.bounces": 13},
                   "p") == "violent_impact"
    # the bundled push_map on the paper's platform: 29.8 N (0.97 g) and 8 bounces at 26.2 N
    paper = {**OK, "p.f_contact_mean_N": 26.19, "impact.peak_force_N": 29.84,
             "impact.peak_g": 29.84 / (3.12 * 9.81), "impact.bounces": 8}
    assert verdict(paper, "p") == "stable"
    assert verdict({**paper, "p.f_contact_mean_N": 4.37}, "p") == "stable"  # a shallow cell


def test_the_first_failing_test_names_the_verdict():
    bad = {**OK, "p.f_contact_std_N": 5.0, "p.thrust_margin": 0.0, "impact.bounces": 50,
           "p.tip_slip_m": 1.0}
    assert verdict(bad, "p") == "unsteady"
    assert verdict({**bad, "p.f_contact_std_N": 0.2}, "p") == "saturating"
    assert verdict({**bad, "p.f_contact_std_N": 0.2, "p.thrust_margin": 0.5},
                   "p") == "violent_impact"
    assert verdict({**bad, "p.f_contact_std_N": 0.2, "p.thrust_margin": 0.5,
                    "impact.bounces": 0}, "p") == "creeping"
    assert verdict({**bad, "outcome": "saturated"}, "p") == "saturated"


def test_limits_can_be_changed_and_bad_ones_are_one_line():
    lim = check_limits({"bounces_max": 60, "thrust_margin_min": 0})
    assert lim["bounces_max"] == 60.0 and lim["std_rel"] == LIMITS["std_rel"]
    many = {**OK, "impact.bounces": 50, "p.thrust_margin": 0.0}
    assert verdict(many, "p") == "saturating"
    assert verdict(many, "p", lim) == "stable"
    with pytest.raises(ComshiftInputError, match="bounce_max: unknown verdict limit"):
        check_limits({"bounce_max": 1})
    for v in (-1.0, math.nan, math.inf, "3", True):
        with pytest.raises(ComshiftInputError, match="must be a finite number >= 0"):
            check_limits({"bounces_max": v})


def test_table_columns_cells_and_limits_from_the_definition(tmp_path):
    defn = make_sweep("push_map_fast", ["dp=0.2,1.2"], limits=["bounces_max=20"])
    assert defn.limits == {"bounces_max": 20.0}
    rows = []
    for run_i, (b, m) in enumerate(((15, 0.4), (25, 0.2))):
        rows.append({"run": run_i, "cell": run_i, "replicate": 0, "seed": 0, "dp": 0.2,
                     "key": str(run_i),
                     **{k.replace("p.", "hold."): v for k, v in OK.items()},
                     "impact.phase": "hold", "impact.bounces": b, "hold.thrust_margin": m,
                     "hold.tip_slip_m": 0.001 * (run_i + 1)})
    table = table_of(rows, defn)
    assert list(table.verdict) == ["stable", "violent_impact"]  # 15 <= 20 < 25
    assert list(table.impact_bounces) == [15, 25]
    assert list(table.thrust_margin) == [0.4, 0.2] and list(table.tip_slip_m) == [0.001, 0.002]
    assert list(table.impact_peak_N) == [22.0, 22.0]
    cols = list(table.columns)
    assert cols.index("f_steady_N") < cols.index("impact_peak_N") < cols.index("thrust_margin")
    both = add_derived(pd.DataFrame(rows).assign(cell=0), "hold")
    cells = cell_table(both, [])
    assert cells.thrust_margin_min[0] == 0.2 and cells.impact_peak_max_N[0] == 22.0
    # stored in sweep.json and read back; a tampered value stops the resume in one line
    store = SweepDir(tmp_path / "s")
    store.create(defn)
    assert store.load().limits == {"bounces_max": 20.0}
    data = json.loads((tmp_path / "s" / "sweep.json").read_text())
    data["limits"] = {"bounces_max": -3}
    (tmp_path / "s" / "sweep.json").write_text(json.dumps(data))
    with pytest.raises(ComshiftInputError, match=r"sweep.json: limits bounces_max=-3: must be"):
        store.load()


@pytest.mark.parametrize(("text", "needle"), [
    ("bounces", "--limit bounces: expected NAME=VALUE"),
    ("bounce_max=3", "--limit bounce_max: unknown verdict limit"),
    ("bounces_max=x", "VALUE 'x' is not a number"),
    ("bounces_max=-1", "must be a finite number >= 0"),
])
def test_bad_limit_on_the_command_line_is_one_line_and_exit_2(tmp_path, capsys, text, needle):
    out = tmp_path / "s"
    assert main(["sweep", "push_map_fast", "--vary", "dp=0.2,0.4", "--limit", text, "--out",
                 str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert not out.exists()


def test_help_lists_every_limit_and_verdict(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    text = capsys.readouterr().out
    for name in LIMITS:
        assert name in text
    for v in ("creeping", "saturating", "violent_impact"):
        assert v in text


def test_progress_prints_at_the_first_run_then_every_15_s(monkeypatch):
    import io

    from comshift.sweep import driver

    clock = [100.0]
    monkeypatch.setattr(driver.time, "monotonic", lambda: clock[0])
    out = io.StringIO()
    p = driver.Progress(10, 0, 0, "t", enabled=True, stream=out)
    clock[0] += 2.0
    p.update({"outcome": "complete"})
    assert out.getvalue().count("\n") == 1 and "1/10 runs" in out.getvalue()  # at 2 s, not 15
    clock[0] += 10.0
    p.update({"outcome": "complete"})
    assert out.getvalue().count("\n") == 1
    clock[0] += 6.0
    p.update({"outcome": "complete"})
    assert out.getvalue().count("\n") == 2


def test_ray_note_points_to_the_dashboard_or_says_how_to_get_one():
    from comshift.sweep.backends import ray_note

    assert ray_note("127.0.0.1:8265", "auto", 64.0) == (
        "Ray at auto with 64 CPUs; its dashboard (tasks, workers, logs): http://127.0.0.1:8265")
    note = ray_note(None, None, 4.0)
    assert note.startswith("a local Ray instance with 4 CPUs; no dashboard")
    assert "ray start --head" in note and "--address auto" in note


def test_the_issue_vehicle_with_scaled_gains_holds_the_series_force_and_hits_hard(tmp_path):
    """Issue 26's 5 kg vehicle, gains scaled: the push holds K_x dp / (1 + K_x / k) with the
    scaled K_x, and its approach (about 1.9 m g) is a violent impact unless the limit is raised."""
    from comshift.model.push import static_push_force_n
    from comshift.sim.pool import flatten_summary

    f = tmp_path / "v5.yaml"
    f.write_text("name: v5\nmass: {total_kg: 5.0, plate_kg: 1.5}\nrotor: {thrust_max_n: 10.0}\n"
                 "geometry: {arm_x_m: 0.162, arm_y_m: 0.192, frame_length_m: 0.48}\n"
                 "contact: {stiffness_n_m: 12000.0}\ncontrol: {gains: scaled}\n")
    setup = resolve(load_scenario("sensitivity-v1"), params_file=str(f),
                    sets={"initial.plate_l_m": 0.0})
    k_x = setup.controller_params.control.K_p[0]
    assert k_x == pytest.approx(22.0 * 5.0 / 3.12, rel=1e-9)  # w = sqrt(K / m) kept
    summ = run(setup).summary
    assert summ["outcome"] == "complete"
    push = next(p for p in summ["phases"] if p["name"] == "push")
    assert push["f_contact_mean_N"] == pytest.approx(static_push_force_n(0.8, k_x, 12000.0),
                                                     rel=0.005)
    row = flatten_summary(summ)
    assert row["impact.peak_g"] > 1.2 and verdict(row, "push") == "violent_impact"
    assert verdict(row, "push", check_limits({"impact_g_max": 3.0, "bounces_max": 50})) == \
        "stable"
