import json

import numpy as np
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
        if key == "rotor.thrust_max_n":  # an input key: derived from k_t and Omega_max
            assert source.startswith("derived"), key
            continue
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


# --- issue 14: platform-first keys -------------------------------------------------------
def test_thrust_limit_in_newton_gives_speed_sqrt_T_over_kt(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("rotor:\n  thrust_max_n: 9\n  k_t: 1.5e-5\n")
    p = load_params(f)
    assert p.rotor.omega_max_rad_s == pytest.approx((9 / 1.5e-5) ** 0.5, rel=1e-14)
    assert p.thrust_max_n == pytest.approx(9.0, rel=1e-12)
    # the same as an override, with k_t from the file below it
    q = load_params(f, {"rotor.thrust_max_n": 4.0})
    assert q.rotor.omega_max_rad_s == pytest.approx((4 / 1.5e-5) ** 0.5, rel=1e-14)
    # a later layer naming the speed wins over the file's thrust
    assert load_params(f, {"rotor.omega_max_rad_s": 700.0}).rotor.omega_max_rad_s == 700.0
    assert with_overrides(p, {"rotor.thrust_max_n": 12.0}).thrust_max_n == pytest.approx(12.0)


def test_thrust_and_speed_limit_together_is_an_error(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("rotor: {thrust_max_n: 9, omega_max_rad_s: 900.0}\n")
    with pytest.raises(ComshiftInputError, match="give exactly one"):
        load_params(f)
    with pytest.raises(ComshiftInputError, match="give exactly one"):
        load_params(None, {"rotor.thrust_max_n": 9, "rotor.omega_max_rad_s": 900.0})
    with pytest.raises(ComshiftInputError, match="thrust_max_n = -1"):
        load_params(None, {"rotor.thrust_max_n": -1})


def test_unknown_keys_get_a_did_you_mean_hint(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("rotor: {thrust_max: 9}\n")
    with pytest.raises(ComshiftInputError, match=r"did you mean 'rotor\.thrust_max_n'"):
        load_params(f)
    with pytest.raises(ComshiftInputError, match=r"did you mean 'mass\.plate_kg'"):
        load_params(None, {"mass.plate_mass": 1.0})
    with pytest.raises(ComshiftInputError) as exc:
        load_params(None, {"zzz.qqq": 1.0})
    assert "did you mean" not in str(exc.value)


def _parallel_axis_inertia(p, l):
    """Independent: every body of the layout as a tensor, shifted to the system CoM at l."""
    m, ms = p.mass.total_kg, p.mass.plate_kg
    L, W, lS = p.geometry.arm_x_m, p.geometry.arm_y_m, p.geometry.plate_length_m
    fr, c = p.inertia.rotor_mass_fraction, p.inertia.core_box_per_frame
    rest = m - ms
    bodies = []  # (mass, position (3,), central inertia (3, 3))
    for sx in (1, -1):
        for sy in (1, -1):
            bodies.append((fr * rest / 4, np.array([sx * L, sy * W, 0.0]), np.zeros((3, 3))))
    a, b, h = c[0] * 2 * L, c[1] * 2 * W, c[2] * 2 * W
    mc = (1 - fr) * rest
    bodies.append((mc, np.zeros(3), np.diag([mc * (b * b + h * h), mc * (a * a + h * h),
                                             mc * (a * a + b * b)]) / 12))
    bodies.append((ms, np.array([l, 0.0, 0.0]), np.diag([0.0, ms * lS**2 / 12, ms * lS**2 / 12])))
    com = sum(mi * r for mi, r, _ in bodies) / m
    J = np.zeros((3, 3))
    for mi, r, Jc in bodies:
        d = r - com
        J += Jc + mi * (d @ d * np.eye(3) - np.outer(d, d))
    return J


def test_layout_inertia_is_the_parallel_axis_sum_of_its_bodies(tmp_path):
    from comshift.model.inertia import inertia_diag

    f = tmp_path / "p.yaml"
    f.write_text("mass: {total_kg: 4.2, plate_kg: 1.2}\ngeometry: {arm_x_m: 0.15, arm_y_m: 0.2}\n")
    p = load_params(f)
    assert p.inertia.model == "auto"  # another vehicle: the layout's values
    assert p.inertia.iyy_slope_kg == pytest.approx(1.2 * (1 - 1.2 / 4.2))
    for l in (0.0, 0.07, 0.18):
        J = _parallel_axis_inertia(p, l)
        assert np.abs(J - np.diag(np.diag(J))).max() < 1e-15  # principal axes along B
        np.testing.assert_allclose(inertia_diag(l, p), np.diag(J), rtol=1e-12)


def test_layout_reproduces_the_paper_inertia_on_the_paper_vehicle():
    p = load_params(None, {"inertia.model": "layout"})
    np.testing.assert_allclose([p.inertia.ixx_kgm2, p.inertia.iyy0_kgm2, p.inertia.izz0_kgm2],
                               [0.0444, 0.0538, 0.0795], rtol=2e-5)
    assert p.inertia.iyy_slope_kg == pytest.approx(0.8775 * (1 - 0.8775 / 3.12))
    d = load_params()  # auto on the paper's vehicle: the paper's fits, unchanged
    assert (d.inertia.model, d.inertia.iyy_slope_kg, d.inertia.izz_slope_kg) == ("auto", 0.49, 0.52)


def test_auto_inertia_follows_later_changes_of_mass_and_back():
    import warnings

    from comshift.errors import ComshiftWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", ComshiftWarning)  # auto never warns
        heavy = with_overrides(load_params(), {"mass.total_kg": 4.2})
        back = with_overrides(heavy, {"mass.total_kg": 3.12})
    assert heavy.inertia == load_params(None, {"mass.total_kg": 4.2}).inertia
    assert heavy.inertia.ixx_kgm2 != 0.0444
    assert back.inertia == load_params().inertia  # the paper's fits again


def test_paper_inertia_kept_for_another_vehicle_warns(tmp_path):
    from comshift.errors import ComshiftWarning

    with pytest.warns(ComshiftWarning, match="keep the paper's values"):
        p = load_params(None, {"mass.total_kg": 4.2, "inertia.model": "fit"})
    assert p.inertia.ixx_kgm2 == 0.0444
    own = tmp_path / "own.yaml"
    own.write_text("mass: {total_kg: 4.2}\ninertia: {ixx_kgm2: 0.06, iyy0_kgm2: 0.07, "
                   "izz0_kgm2: 0.1, iyy_slope_kg: 0.8, izz_slope_kg: 0.8}\n")
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ComshiftWarning)
        q = load_params(own)  # own values: auto keeps them, no inertia warning
    # (the paper's gains on a 4.2 kg vehicle are warned about: control.gains)
    assert [str(w.message) for w in caught if "inertia." in str(w.message)] == []
    assert (q.inertia.model, q.inertia.ixx_kgm2) == ("fit", 0.06)
