import json

import pytest
from pydantic import ValidationError

from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.params import PlatformParams, field_table, load_params, with_overrides


def test_default_matches_paper_and_conventions():
    p = load_params()
    assert p.mass.total_kg == 3.12
    assert p.geometry.arm_x_m == 0.135
    # (m/m_S) L = 0.48 m is how the assumed plate mass was derived
    assert p.mass.total_kg / p.mass.plate_kg * p.geometry.arm_x_m == pytest.approx(0.48)
    assert p.thrust_max_n == pytest.approx(12.0)
    assert p.control.K_p == (22.0, 22.0, 80.0)
    assert p.tip_x_m == pytest.approx(0.535)


def test_every_field_has_unit_and_source():
    rows = field_table(load_params())
    assert len(rows) > 50
    for key, _value, unit, source in rows:
        assert unit, key
        assert source in {"paper", "assumed"}, key


def test_partial_override_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("mass:\n  plate_kg: 0.5\ncontact:\n  friction: 0.1\n")
    p = load_params(f)
    assert p.mass.plate_kg == 0.5
    assert p.mass.total_kg == 3.12  # untouched keys keep the default
    assert p.contact.friction == 0.1
    src = {k: s for k, _, _, s in field_table(p)}
    assert src["mass.plate_kg"] == "override"
    assert src["mass.total_kg"] == "paper"


def test_frozen():
    p = load_params()
    with pytest.raises(ValidationError):
        p.mass.total_kg = 1.0  # type: ignore[misc]


def test_with_overrides_validates():
    p = with_overrides(load_params(), {"rotor.omega_max_rad_s": 900.0})
    assert p.thrust_max_n == pytest.approx(1.2e-5 * 900.0**2)
    with pytest.raises(ComshiftInputError, match="plate_kg"):
        with_overrides(p, {"mass.plate_kg": 4.0})


BAD = [
    ("mass:\n  plate_kg: 5.0\n", "mass.plate_kg = 5.0 must be below mass.total_kg = 3.12"),
    ("mass:\n  total_kg: -1.0\n", "mass.total_kg = -1.0"),
    ("geometry:\n  arm_y_m: 0\n", "geometry.arm_y_m = 0"),
    ("plate:\n  operational_max_m: 0.6\n", "(m_S/m) l <= L"),
    ("tilt:\n  max_deg: 120\n", "tilt.max_deg = 120"),
    ("tilt:\n  min_deg: 10\n  max_deg: 5\n", "tilt.min_deg = 10.0 must be below"),
    ("mass:\n  total_kgg: 3.0\n", "unknown key 'mass.total_kgg'"),
    ("rotor:\n  k_t: fast\n", "rotor.k_t = 'fast'"),
    ("control:\n  K_p: [1, 2]\n", "control.K_p"),
    ("control:\n  K_R: [1, -2, 3]\n", "control.K_R[1] = -2.0"),
    ("mass: 3\n", "must be a mapping"),
    ("mass: [1, 2\n", "YAML error"),
    ("- 1\n- 2\n", "top level must be a mapping"),
    ("rotor:\n  coaxial_efficiency: 1.5\n", "rotor.coaxial_efficiency = 1.5"),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_files_give_one_line(tmp_path, capsys, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ComshiftInputError) as exc:
        load_params(f)
    assert needle in str(exc.value)
    assert "\n" not in str(exc.value)
    assert main(["params", "check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("comshift: error:") and "\n" not in err and "Traceback" not in err


def test_missing_file(capsys):
    assert main(["params", "check", "/nonexistent/p.yaml"]) == 2
    assert "no such file" in capsys.readouterr().err


def test_show_json_round_trips(tmp_path, capsys):
    assert main(["params", "show", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    f = tmp_path / "full.yaml"
    f.write_text(json.dumps(data))  # JSON is YAML
    assert main(["params", "check", str(f)]) == 0
    assert PlatformParams.model_validate(data) == load_params()


def test_show_table(capsys):
    assert main(["params", "show"]) == 0
    out = capsys.readouterr().out
    assert "mass.plate_kg" in out and "assumed" in out and "kg m^2" in out


MORE_BAD = [
    ("geometry:\n  arm_x_m: .inf\n", "geometry.arm_x_m"),
    ("mass:\n  total_kg: .nan\n", "mass.total_kg"),
    ("control:\n  K_p: [1.0, 2.0]\n", "control.K_p: needs 3 values"),
]


@pytest.mark.parametrize(("text", "needle"), MORE_BAD)
def test_non_finite_and_short_vectors_rejected(tmp_path, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ComshiftInputError, match=needle.replace("[", r"\[")):
        load_params(f)


def test_non_utf8_file_gives_one_line(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_bytes(b"mass:\n  total_kg: \xff\xfe3\n")
    assert main(["params", "check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "UTF-8" in err and "Traceback" not in err


def test_yaml_12_floats_are_numbers(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("rotor:\n  k_t: 1e-5\n  k_b: 2E-7\n")
    p = load_params(f)
    assert p.rotor.k_t == 1e-5 and p.rotor.k_b == 2e-7
    assert load_params(overrides={"rotor.k_t": 1.5e-5}).rotor.k_t == 1.5e-5


def test_partial_section_in_dotted_override():
    p = load_params(overrides={"mass": {"total_kg": 3.0}})
    assert p.mass.total_kg == 3.0 and p.mass.plate_kg == 0.8775


def test_section_given_a_scalar_names_the_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("mass: 3\n")
    with pytest.raises(ComshiftInputError, match=str(f)):
        load_params(f)
