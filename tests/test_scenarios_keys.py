"""One key language: the library, simulate --set and sweeps accept the same keys."""

from __future__ import annotations

import json
import math

import pytest

import comshift
from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.scenarios.keys import ALIASES, concrete_sets, target_key
from comshift.sweep.spec import make_sweep

K_T = comshift.load_params().rotor.k_t


def test_resolve_takes_scenario_keys_phase_names_aliases_and_parameter_keys():
    scn = comshift.load_scenario("push_map_fast")
    setup = comshift.resolve(scn, engine="reference", sets={
        "dp": 0.7,  # alias: the last pushing phase's dp_m
        "phases.approach.duration_s": 3.0,  # a phase by name
        "wall.stiffness_n_m": 4000.0,  # a scenario key
        "thrust_max": 9.0,  # alias with a unit conversion, in the plant's k_t
        "controller.mass.total_kg": 3.3,  # one copy only: model error
    })
    s = setup.scenario
    i_dp = int(target_key("dp", scn)[0].split(".")[1])
    assert s.phases[i_dp].dp_m == 0.7
    assert s.phases[[p.name for p in s.phases].index("approach")].duration_s == 3.0
    assert s.wall.stiffness_n_m == 4000.0
    assert setup.plant_params.rotor.omega_max_rad_s == pytest.approx(math.sqrt(9.0 / K_T))
    assert setup.controller_params.rotor.omega_max_rad_s == pytest.approx(math.sqrt(9.0 / K_T))
    assert setup.controller_params.mass.total_kg == 3.3
    assert setup.plant_params.mass.total_kg == comshift.load_params().mass.total_kg


def test_sweep_and_resolve_agree_on_every_alias():
    scn = comshift.load_scenario("push_map_fast")
    for name in ALIASES:
        key, _ = target_key(name, scn)
        sets = concrete_sets(scn, {name: 1.0})
        found = {**sets.scenario, **sets.params, **{k: v for k, _, v in sets.converted}}
        assert list(found) == [key], name
    defn = make_sweep("push_map_fast", ["dp=0.3,0.5"], sets=["friction=0.3"], engine="reference")
    assert defn.sets == {"wall.friction": 0.3}
    assert [r.spec.overrides[defn.axes[0].key] for r in defn.runs()] == [0.3, 0.5]


def test_unknown_keys_give_one_line():
    scn = comshift.load_scenario("hover")
    with pytest.raises(ComshiftInputError, match="unknown key 'frction'"):
        comshift.resolve(scn, sets={"frction": 0.3})
    with pytest.raises(ComshiftInputError, match="no phase 'nosuch'"):
        comshift.resolve(scn, sets={"phases.nosuch.duration_s": 1.0})
    with pytest.raises(ComshiftInputError, match="parameter keys start with"):
        comshift.resolve(scn, sets={"params": 1.0})


def test_simulate_set_takes_aliases_and_phase_names(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "hover", "--engine", "reference", "--quiet", "--out", str(out),
                 "--set", "phases.hover_nav.duration_s=0.5", "--set", "phases.1.duration_s=0.5",
                 "--set", "thrust_max=11", "--set", "latency=0.01"])
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["sim_time_s"] == pytest.approx(1.0)
    assert main(["simulate", "hover", "--set", "frction=1", "--quiet",
                 "--out", str(tmp_path / "x")]) == 2
    assert "unknown key 'frction'" in capsys.readouterr().err
