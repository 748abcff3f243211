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


def test_key_parser_matches_the_longest_known_phase_name():
    from comshift.scenarios.load import match_name, name_or_index, set_path

    names = ["plate", "plate.fast", "dp_0.6", "0.5", "3"]
    assert match_name("plate.fast.dp_m".split("."), names) == 2  # not 'plate' (1 part)
    assert match_name("plate.dp_m".split("."), names) == 1
    assert match_name("dp_0.6".split("."), names) == 2  # the whole key is the name
    assert match_name("dp_0.dp_m".split("."), names) == 0
    assert name_or_index("plate.fast.dp_m".split("."), names) == (1, 2)
    assert name_or_index("dp_0.6.ramp_s".split("."), names) == (2, 2)
    assert name_or_index("0.5.dp_m".split("."), names) == (3, 2)  # a dotted name beats index 0
    assert name_or_index("3.dp_m".split("."), names) == (3, 1)  # one number: still an index
    assert name_or_index("4.dp_m".split("."), names) == (4, 1)
    assert name_or_index("nosuch.dp_m".split("."), names) == (None, 0)
    data = {"phases": [{"name": n} for n in names]}
    set_path(data, "phases.plate.fast.dp_m", 0.1)
    set_path(data, "phases.dp_0.6", {"name": "dp_0.6", "dp_m": 0.6})
    set_path(data, "phases.0.5.dp_m", 0.2)
    assert [p.get("dp_m") for p in data["phases"]] == [None, 0.1, 0.6, 0.2, None]
    with pytest.raises(ComshiftInputError, match=r"unknown phase 'dp_0' \(phases: plate"):
        set_path(data, "phases.dp_0.dp_m", 0.3)


def test_dotted_phase_names_work_in_resolve_sweeps_and_load_scenario():
    scn = comshift.load_scenario("scenario1-fast-v1")
    names = [p.name for p in scn.phases]
    i_plate, i_dp = names.index("plate_to_0.18"), names.index("dp_0.8")
    sets = {"phases.plate_to_0.18.duration_s": 25.0, "phases.dp_0.8.dp_m": 0.75}
    setup = comshift.resolve("scenario1-fast-v1", engine="reference", sets=sets)
    assert setup.scenario.phases[i_plate].duration_s == 25.0
    assert setup.scenario.phases[i_dp].dp_m == 0.75
    changed = [i for i, (a, b) in enumerate(zip(scn.phases, setup.scenario.phases, strict=True))
               if a != b]
    assert changed == sorted([i_plate, i_dp])
    # scenario keys applied while loading (a sweep's --resume) take the same names
    loaded = comshift.load_scenario("scenario1-fast-v1", sets)
    assert loaded.phases == setup.scenario.phases
    defn = make_sweep("scenario1-fast-v1", ["phases.plate_to_0.18.duration_s=24,26"],
                      sets=["phases.dp_0.8.dp_m=0.75"], engine="reference")
    assert defn.axes[0].key == f"phases.{i_plate}.duration_s"
    assert defn.sets == {f"phases.{i_dp}.dp_m": 0.75}
    with pytest.raises(ComshiftInputError, match="no phase 'plate_to_0'"):
        comshift.resolve(scn, sets={"phases.plate_to_0.17.duration_s": 25.0})


def test_simulate_set_takes_a_dotted_phase_name(tmp_path):
    text = (comshift.scenarios.load.library_text("hover")
            .replace("hover_nav", "nav_1.0").replace("hover_int", "int_1.0"))
    f = tmp_path / "dotted.yaml"
    f.write_text(text)
    out = tmp_path / "run"
    code = main(["simulate", str(f), "--engine", "reference", "--quiet", "--out", str(out),
                 "--set", "phases.nav_1.0.duration_s=0.5",
                 "--set", "phases.int_1.0.duration_s=0.3"])
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert [(p["name"], p["t_start_s"], p["t_end_s"]) for p in s["phases"]] == [
        ("nav_1.0", 0.0, pytest.approx(0.5)), ("int_1.0", pytest.approx(0.5), pytest.approx(0.8))]
