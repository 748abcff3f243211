"""Hostile input that used to pass or crash (issue 13, first items): one line, exit status 2."""

from __future__ import annotations

import pytest

from comshift.cli import main


@pytest.mark.parametrize(("text", "needle"), [
    ("mass:\n  total_kg: 3.0\n  total_kg: 4.0\n", "duplicate key 'total_kg'"),
    ("a: 1\na: 2\n", "duplicate key 'a'"),
])
def test_duplicate_yaml_keys_are_refused(tmp_path, capsys, text, needle):
    f = tmp_path / "p.yaml"
    f.write_text(text)
    assert main(["params", "check", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "line" in err[0]


def test_negative_seeds_are_refused(tmp_path, capsys):
    assert main(["simulate", "hover", "--seed", "-1", "--quiet",
                 "--out", str(tmp_path / "r")]) == 2
    assert "--seed -1" in capsys.readouterr().err
    scn = tmp_path / "s.yaml"
    scn.write_text("name: s\nseed: -5\nphases: [{name: a, duration_s: 1.0}]\n")
    assert main(["simulate", str(scn), "--quiet", "--out", str(tmp_path / "r2")]) == 2
    assert "seed" in capsys.readouterr().err
    assert main(["sweep", "push_map_fast", "--vary", "dp=0.3,0.4", "--draw-seed", "-1",
                 "--quiet", "--out", str(tmp_path / "sw")]) == 2
    assert "--draw-seed -1" in capsys.readouterr().err


@pytest.mark.parametrize("x", ["nan", "inf", "1e9"])
def test_export_mjcf_refuses_a_wall_nowhere(tmp_path, capsys, x):
    assert main(["export-mjcf", "--wall-x", x, "--out", str(tmp_path / "m.xml")]) == 2
    assert "--wall-x" in capsys.readouterr().err
    assert not (tmp_path / "m.xml").exists()


def test_plate_targets_beyond_the_limit_are_errors_not_clamps(tmp_path, capsys):
    assert main(["simulate", "scenario1-fast-v1", "--set", "phases.3.plate_target_m=5",
                 "--quiet", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "plate_target_m = 5" in err and "plate limit 0.18" in err
    assert main(["simulate", "hover", "--set", "initial.plate_l_m=3.0", "--quiet",
                 "--out", str(tmp_path / "r2")]) == 2
    assert "initial.plate_l_m = 3.0" in capsys.readouterr().err
    # a sweep stops before it runs (it used to label the cell 5.0 and "stable")
    assert main(["sweep", "push_map_fast", "--vary", "plate=0,5", "--quiet",
                 "--out", str(tmp_path / "sw")]) == 2
    assert "plate limit" in capsys.readouterr().err
    assert not (tmp_path / "sw" / "rows.jsonl").exists()
