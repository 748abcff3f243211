"""Scenario files documented (issue 26): the key reference follows the schema, docs/scenarios.md
is its current output, and ``comshift scenarios new`` starts a file that loads."""

from pathlib import Path

import pytest
import yaml

from comshift.cli import main
from comshift.scenarios.load import load_scenario
from comshift.scenarios.reference import DOCS, markdown, rows, unit_of
from comshift.scenarios.schema import Scenario

ROOT = Path(__file__).resolve().parents[1]


def _schema_keys():
    """Every key of a scenario, walked from the models independently of the reference."""
    from comshift.scenarios.faults import FaultSpec
    from comshift.scenarios.schema import InitialSpec, PhaseSpec, WallSpec

    keys = list(Scenario.model_fields)
    keys += [f"wall.{k}" for k in WallSpec.model_fields]
    keys += [f"initial.{k}" for k in InitialSpec.model_fields]
    keys += [f"phases[].{k}" for k in PhaseSpec.model_fields]
    keys += [f"faults[].{k}" for k in FaultSpec.model_fields]
    return keys


def test_every_schema_key_is_documented_and_every_entry_is_a_key():
    keys = _schema_keys()
    assert sorted(r.key for r in rows()) == sorted(keys)
    assert sorted(DOCS) == sorted(keys)
    assert all(r.meaning for r in rows())


def test_units_come_from_the_name_endings():
    expect = {"wall.x_m": "m", "phases[].duration_s": "s", "physics_rate_hz": "Hz",
              "wall.yaw_deg": "deg", "wall.stiffness_n_m": "N/m", "wall.damping_ns_m": "N s/m",
              "initial.v_WB_W_m_s": "m/s", "faults[].bias_rad_s": "rad/s",
              "faults[].f_W_N": "N", "faults[].per_s": "1/s", "wall.friction_v_eps_m_s": "m/s",
              "seed": "-", "wall.friction": "-", "faults[].scale": "-"}
    for key, unit in expect.items():
        assert unit_of(key) == unit, key
    by_key = {r.key: r for r in rows()}
    assert all(by_key[k].unit == u for k, u in expect.items())


def test_defaults_and_bounds_are_the_schemas():
    by_key = {r.key: r for r in rows()}
    scn = Scenario.model_validate({"name": "x", "phases": [{"name": "a", "duration_s": 1.0}]})
    assert by_key["wall.x_m"].default == f"{scn.wall.x_m:g}" == "1"
    assert by_key["physics_rate_hz"].default == "1000"
    assert by_key["initial.p_WB_m"].default == "[0, 0, 1]"
    assert by_key["phases[].duration_s"].default == "required"
    assert by_key["allocator"].type == "pinv | bounded" and by_key["allocator"].default == "pinv"
    assert by_key["wall.yaw_deg"].bounds == ">= -180, <= 180"
    assert by_key["phases[].dp_m"].bounds == ">= -10, <= 10"
    assert by_key["wall.stiffness_n_m"].type == "number or null"


def test_docs_page_is_the_current_reference(capsys):
    assert (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8") == markdown(), \
        "regenerate: comshift scenarios keys --markdown > docs/scenarios.md"
    assert main(["scenarios", "keys"]) == 0
    out = capsys.readouterr().out
    assert "phases[].dp_m" in out and "N s/m" in out


def test_new_starts_a_file_from_a_bundled_scenario(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "new", "my push", "--from", "push_map"]) == 0
    assert "wrote my_push.yaml" in capsys.readouterr().out
    text = (tmp_path / "my_push.yaml").read_text(encoding="utf-8")
    assert "# " in text or "description" in text  # the bundled text, not a dump
    new, old = load_scenario(str(tmp_path / "my_push.yaml")), load_scenario("push_map")
    assert new.name == "my push"
    assert new.model_dump() == {**old.model_dump(), "name": "my push"}
    # from a file of one's own, to a chosen file; an existing file is kept without --force
    out = tmp_path / "b.yaml"
    assert main(["scenarios", "new", "b", "--from", "my_push.yaml", "--out", str(out)]) == 0
    assert load_scenario(str(out)).phases == new.phases
    assert main(["scenarios", "new", "b", "--out", str(out)]) == 2
    assert "exists already" in capsys.readouterr().err
    assert main(["scenarios", "new", "b", "--out", str(out), "--force"]) == 0
    assert yaml.safe_load(out.read_text())["name"] == "b"


@pytest.mark.parametrize(("args", "needle"), [
    (["bad\x1bname"], "must hold no control characters"),
    (["x", "--from", "nosuch"], "--from nosuch: not a bundled scenario"),
    (["x", "--out", "x.txt"], "must end in .yaml"),
    (["x", "--out", "no/such/x.yaml"], "does not exist"),
])
def test_new_refuses_bad_input_in_one_line(tmp_path, capsys, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "new", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert not list(tmp_path.iterdir())


def test_readme_library_call_with_a_parameter_file_and_a_target_force(tmp_path, monkeypatch):
    import comshift
    from comshift.errors import ComshiftWarning
    from comshift.model.push import push_stiffnesses, set_point_depth_m

    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "new", "my_push"]) == 0
    (tmp_path / "my_vehicle.yaml").write_text("mass: {total_kg: 3.5}\n")
    with pytest.warns(ComshiftWarning, match="paper's gains"):
        setup = comshift.resolve("my_push.yaml", params_file="my_vehicle.yaml",
                                 sets={"target_force": 30})
    assert setup.plant_params.mass.total_kg == 3.5
    assert any("paper's gains" in w for w in setup.warnings)
    k_x, k = push_stiffnesses(setup.controller_params, setup.plant_params,
                              setup.scenario.wall.stiffness_n_m)
    (dp,) = setup.derived.values()
    assert dp == pytest.approx(set_point_depth_m(30.0, k_x, k))
    assert dp == pytest.approx(30.0 * (1 / k_x + 1 / k))  # impedance spring and foam in series
