import json

import pytest

from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.scenarios import library_names, load_scenario
from comshift.sim.phases import plan_phases
from comshift.sim.setup import resolve


def test_library_scenarios_load():
    assert {"hover", "steps", "push"} <= set(library_names())
    for name in library_names():
        scn = load_scenario(name)
        assert scn.duration_s > 0


def test_push_depth_is_measured_at_the_tip():
    scn = load_scenario("push")
    plans = plan_phases(scn, tip_x_m=0.535)
    dp = {p.spec.name: p for p in plans}
    # CONVENTIONS: p*_x = x_wall - (L + L0) + dp
    assert dp["dp_0.6"].p_end[0] == pytest.approx(1.0 - 0.535 + 0.6)
    assert dp["approach"].p_end[0] == pytest.approx(1.0 - 0.535 - 0.15)
    assert dp["approach"].p_end[2] == pytest.approx(1.0)


def test_sets_override_scenario_and_params():
    scn = load_scenario("push", {"phases.2.dp_m": 0.3, "wall.x_m": 2.0})
    assert scn.phases[2].dp_m == 0.3 and scn.wall.x_m == 2.0
    setup = resolve(scn, sets={"controller.mass.total_kg": 3.3,
                                     "params.contact.friction": 0.1})
    assert setup.controller_params.mass.total_kg == 3.3
    assert setup.plant_params.mass.total_kg == 3.12  # model error: controller copy only
    assert setup.plant_params.contact.friction == 0.1
    assert setup.controller_params.contact.friction == 0.1


BAD = [
    ("name: x\nphases: []\n", "phases"),
    ("name: x\nphases:\n  - {name: a, duration_s: -1}\n", "phases.0.duration_s = -1"),
    ("name: x\nphases:\n  - {name: a, duration_s: 1, mode: flying}\n", "phases.0.mode"),
    ("name: x\nphases:\n  - {name: a, duration_s: 1, ramp_s: 2}\n", "ramp_s = 2.0 exceeds"),
    ("name: x\nphasez: []\n", "unknown key 'phasez'"),
    ("name: x\nwall: {enabled: false}\nphases:\n  - {name: a, duration_s: 1, dp_m: 0.2}\n",
     "wall.enabled is false"),
    ("name: x\nphases:\n  - {name: a, duration_s: 1}\n  - {name: a, duration_s: 1}\n",
     "repeated: a"),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_scenarios_give_one_line(tmp_path, capsys, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ComshiftInputError) as exc:
        load_scenario(str(f))
    assert needle in str(exc.value) and "\n" not in str(exc.value)
    assert main(["simulate", str(f), "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_unknown_scenario_and_bad_set(capsys, tmp_path):
    assert main(["simulate", "nosuch", "--quiet"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["simulate", "hover", "--set", "params.mass.nope=1", "--quiet"]) == 2
    assert "unknown key 'mass.nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse: invalid choice
        main(["simulate", "hover", "--engine", "warp", "--quiet"])
    assert exc.value.code == 2


def test_simulate_cli_writes_log_and_summary(tmp_path, capsys):
    import pandas as pd

    out = tmp_path / "run"
    rc = main(["simulate", "hover", "--engine", "reference", "--out", str(out),
               "--set", "phases.0.duration_s=1.0", "--set", "phases.1.duration_s=1.0"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "engine", "seed", "outcome", "sim_time_s", "wall_time_s", "phases"):
        assert key in summary
    for key in ("name", "t_start_s", "t_end_s", "mode", "dp_m", "plate_l_m", "f_contact_mean_N",
                "f_contact_std_N", "f_contact_max_N", "contact_fraction", "pos_rmse_m",
                "att_rmse_rad"):
        assert key in summary["phases"][0]
    log = pd.read_parquet(out / "log.parquet")
    assert len(log) == 500  # 2 s at 250 Hz
    assert "p_WB_W_x_m" in log.columns and "f_n_N" in log.columns
    assert summary["sim_time_s"] == pytest.approx(2.0)


@pytest.mark.parametrize("engine", ["reference", "mujoco"])
@pytest.mark.parametrize("name", library_names())
def test_every_library_scenario_runs_shortened_on_both_engines(name, engine):
    """Smoke test: each phase cut to 0.4 s; the run must not blow up on either plant."""
    from comshift.report.reproduce import smoke_sets
    from comshift.sim.run import run

    sets = smoke_sets(name, cap_s=0.4)
    res = run(resolve(load_scenario(name, sets), engine=engine))
    assert res.summary["outcome"] not in ("non_finite_state", "physics_warning", "diverged",
                                          "flipped"), res.summary["outcome_message"]
    assert len(res.log) == round(load_scenario(name, sets).duration_s * 250)


def test_saturated_fraction_follows_the_static_thrust_demand():
    """dp = 0.8 m at l = 0 needs 5.81 N per back rotor (statics): with 5.55 N rotors the push
    saturates for the whole phase, with the default 12 N never."""
    from comshift.sim.run import run

    sat = {}
    for omega_max in (680.0, 1000.0):
        scn = load_scenario("sensitivity-v1", {"phases.3.duration_s": 5.0})
        res = run(resolve(scn, engine="reference",
                          sets={"params.rotor.omega_max_rad_s": omega_max}))
        sat[omega_max] = res.summary["phases"][-1]["saturated_fraction"]
    assert sat[680.0] > 0.9
    assert sat[1000.0] == 0.0
