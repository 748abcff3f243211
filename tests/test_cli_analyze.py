"""``comshift analyze wrench|hf|envelope`` through ``comshift.cli.main``."""

from __future__ import annotations

import json
import math

import pytest

from comshift.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_json(capsys, *argv):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def assert_one_line_error(capsys, argv, needle=""):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("comshift: error:") and "\n" not in err
    assert needle in err


def assert_png(path):
    data = path.read_bytes()
    assert len(data) > 1000 and data.startswith(PNG_MAGIC)


# ---------------------------------------------------------------- wrench


def test_wrench_json(capsys):
    out = run_json(capsys, "analyze", "wrench")
    rows = out["rows"]
    assert len(rows) == 102  # 101 points plus r_l = 2/3
    assert all(set(r) == {"r_l", "f_g_N", "T1_N", "f_c_N"} for r in rows)
    half = next(r for r in rows if r["r_l"] == 0.5)
    assert half["f_c_N"] == pytest.approx(math.sqrt(175.0))
    assert rows[0]["f_c_N"] == pytest.approx(20.0)
    assert all(r["f_c_N"] == 0.0 for r in rows if r["r_l"] >= 2 / 3)


def test_wrench_options_and_table(capsys):
    out = run_json(capsys, "analyze", "wrench", "--g0", "40", "--t2", "10", "--points", "5")
    assert [r["r_l"] for r in out["rows"]] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert out["rows"][1]["f_c_N"] == 0.0 and out["rows"][1]["f_g_N"] == pytest.approx(10.0)
    assert main(["analyze", "wrench", "--points", "3"]) == 0
    text = capsys.readouterr().out
    assert "f_c_N" in text and "13.23" in text and "0.6667" in text


def test_wrench_plot(capsys, tmp_path):
    png = tmp_path / "force_com.png"
    assert main(["analyze", "wrench", "--plot", str(png)]) == 0
    assert_png(png)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--g0", "0"], "G0"),
        (["--t2", "-3"], "T2"),
        (["--points", "1"], "points"),
        (["--spacing", "0"], "spacing"),
        (["--plot", "figure.pdf"], ".png"),
        (["--plot", "no/such/dir/f.png"], "does not exist"),
    ],
)
def test_wrench_bad_inputs(capsys, args, needle):
    assert_one_line_error(capsys, ["analyze", "wrench", *args], needle)


# ---------------------------------------------------------------- hf


def test_hf_json(capsys):
    rows = run_json(capsys, "analyze", "hf")["rows"]
    assert [r["system"] for r in rows][2:] == ["s2", "s3", "s4"]
    keys = {"system", "mass_kg", "dof", "n_tilt", "f_p_N", "h_f"}
    assert all(keys <= set(r) for r in rows)
    s3 = rows[3]
    assert s3["h_f"] == pytest.approx(30 / 39.2) and s3["h_f_paper"] == 0.76


def test_hf_table_flags_the_s3_discrepancy(capsys):
    assert main(["analyze", "hf"]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("s3"))
    assert "0.765" in line and "0.77" in line and "0.76" in line


def test_hf_user_rows_and_plot(capsys, tmp_path):
    f = tmp_path / "extra.yaml"
    f.write_text("- {system: mine, mass_kg: 2.0, dof: 5, n_tilt: 1, f_p_N: 19.6}\n")
    png = tmp_path / "hf.png"
    rows = run_json(capsys, "analyze", "hf", "--rows", str(f), "--plot", str(png))["rows"]
    assert len(rows) == 6 and rows[-1]["h_f"] == pytest.approx(1.0)
    assert rows[-1]["h_f_paper"] is None
    assert_png(png)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("system,mass_kg,dof,f_p_N\nx,1,5,10\n", "missing column 'n_tilt'"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,0,5,1,10\n", "mass_kg"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,1,5,1,-4\n", "f_p_N"),
        ("system,mass_kg,dof,n_tilt,f_p_N\nx,1,5,0,4\n", "n_tilt"),
    ],
)
def test_hf_bad_rows(capsys, tmp_path, text, needle):
    f = tmp_path / "rows.csv"
    f.write_text(text)
    assert_one_line_error(capsys, ["analyze", "hf", "--rows", str(f)], needle)


def test_hf_missing_file(capsys, tmp_path):
    assert_one_line_error(capsys, ["analyze", "hf", "--rows", str(tmp_path / "no.csv")],
                          "no such file")


# ---------------------------------------------------------------- envelope


def test_envelope_json(capsys):
    out = run_json(capsys, "analyze", "envelope", "--points", "2")
    rows = out["rows"]
    assert [r["plate_l_m"] for r in rows] == [0.0, 0.18]
    for r in rows:
        assert set(r) == {"plate_l_m", "f_max_N", "tilt_deg", "thrusts_N", "binding"}
        assert len(r["thrusts_N"]) == 8 and isinstance(r["binding"], list)
        assert -90.0 <= r["tilt_deg"] <= 90.0
    assert rows[1]["f_max_N"] > rows[0]["f_max_N"] > 0
    assert "back_thrust_max" in rows[0]["binding"]
    fric = run_json(capsys, "analyze", "envelope", "--points", "2", "--friction")["rows"]
    assert all(b["f_max_N"] >= a["f_max_N"] for a, b in zip(rows, fric, strict=True))


def test_envelope_table_and_plot(capsys, tmp_path):
    png = tmp_path / "envelope.png"
    assert main(["analyze", "envelope", "--points", "2", "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "f_max_N" in text and "back_thrust_max" in text
    assert_png(png)


def test_envelope_params_file_and_infeasible_rows(capsys, tmp_path):
    f = tmp_path / "heavy.yaml"
    f.write_text("mass:\n  total_kg: 12.0\n")
    rows = run_json(capsys, "analyze", "envelope", "--params", str(f), "--points", "2")["rows"]
    assert all(r["f_max_N"] is None and r["binding"] == ["infeasible"] for r in rows)
    assert main(["analyze", "envelope", "--params", str(f), "--points", "2"]) == 0
    assert "infeasible" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--points", "1"], "points"),
        (["--params", "/no/such/params.yaml"], "no such file"),
        (["--plot", "envelope.jpg"], ".png"),
    ],
)
def test_envelope_bad_inputs(capsys, args, needle):
    assert_one_line_error(capsys, ["analyze", "envelope", *args], needle)


def test_envelope_bad_params_value(capsys, tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("contact:\n  friction: -1.0\n")
    assert_one_line_error(capsys, ["analyze", "envelope", "--params", str(f)], "friction")


# --- --params (issue 14) ---------------------------------------------------------------------
def test_wrench_and_hf_follow_the_platform_with_params(capsys, tmp_path):
    f = tmp_path / "octo.yaml"
    f.write_text("name: octo\nmass: {total_kg: 4.2, plate_kg: 1.2}\nrotor: {thrust_max_n: 9}\n")
    out = run_json(capsys, "analyze", "wrench", "--params", str(f), "--points", "3")
    inp = out["inputs"]
    assert inp["g0_N"] == pytest.approx(4.2 * 9.81) and inp["t2_N"] == pytest.approx(36.0)
    assert inp["spacing_m"] == pytest.approx(0.27)
    # r_l reached with the plate at its limit: (L - (m_S/m) l_max) / 2L, where the derived
    # l_max = 0.375 (m / m_S) L keeps the paper's largest CoM shift d = 0.375 L (params/derive.py)
    l_max = 0.375 * 4.2 / 1.2 * 0.135
    assert inp["r_l_reach"][0] == pytest.approx((0.135 - 1.2 / 4.2 * l_max) / 0.27)
    # f_c at r_l = 0 is T2 (closed form), at r_l = 0.5 sqrt(T2^2 - (G0/2)^2)
    rows = {r["r_l"]: r["f_c_N"] for r in out["rows"]}
    assert rows[0.0] == pytest.approx(36.0)
    assert rows[0.5] == pytest.approx(math.sqrt(36.0**2 - (4.2 * 9.81 / 2) ** 2))
    # an explicit option still wins
    assert run_json(capsys, "analyze", "wrench", "--params", str(f), "--t2", "20")[
        "inputs"]["t2_N"] == 20.0
    hf = run_json(capsys, "analyze", "hf", "--params", str(f))["rows"]
    mine = [r for r in hf if r["system"].startswith("octo")]
    assert len(mine) == 1 and mine[0]["mass_kg"] == 4.2


def test_unknown_parameter_key_gets_a_hint_and_exit_2(capsys, tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("rotor: {thrust_max: 9}\n")
    assert_one_line_error(capsys, ["analyze", "envelope", "--params", str(f)],
                          "did you mean 'rotor.thrust_max_n'")
