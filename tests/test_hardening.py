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


# --- A. one safe YAML loader for every input -----------------------------------------------------
def _deep_list(n: int) -> str:
    return "mass: " + "[" * n + "]" * n + "\n"


def _alias_bomb(levels: int = 10, fan: int = 9) -> str:
    """Anchors a0..a{levels-1}, each a list of ``fan`` references to the previous one."""
    lines = ["x:", "  a0: &a0 [" + ", ".join(["1"] * fan) + "]"]
    lines += [f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * fan) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\nmass: *a{levels - 1}\n"


HOSTILE_YAML = {
    "deep list": _deep_list(100_000),
    "deep mapping": "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "deep block mapping": "".join(f"{'  ' * i}k{i}:\n" for i in range(300)) + "  " * 300 + "x: 1\n",
    "alias bomb": _alias_bomb(),
    "many aliases": "a: &a 1\nb: [" + ", ".join(["*a"] * 1500) + "]\n",
    "duplicate key": "mass:\n  total_kg: 3.0\n  total_kg: 4.0\n",
    "binary": "\udcff",
}


def _write(path, text: str) -> None:
    if text == "\udcff":
        path.write_bytes(bytes(range(256)) * 4)
    else:
        path.write_text(text)


def _commands(f, tmp_path) -> dict[str, list[str]]:
    """Every command that reads a YAML file, pointed at ``f``."""
    return {
        "params check": ["params", "check", str(f)],
        "params show --params": ["params", "show", "--params", str(f)],
        "simulate FILE": ["simulate", str(f), "--quiet", "--out", str(tmp_path / "o1")],
        "simulate --params": ["simulate", "hover", "--params", str(f), "--quiet",
                              "--out", str(tmp_path / "o2")],
        "sweep --study": ["sweep", "--study", str(f), "--quiet", "--out", str(tmp_path / "o3")],
        "analyze hf --rows": ["analyze", "hf", "--rows", str(f)],
        "fly --config": ["fly", "hover", "--config", str(f), "--dry-run", "--quiet",
                         "--out", str(tmp_path / "o4")],
    }


@pytest.mark.parametrize("kind", list(HOSTILE_YAML))
def test_hostile_yaml_gives_one_line_in_every_reader(tmp_path, capsys, kind):
    f = tmp_path / "in.yaml"
    _write(f, HOSTILE_YAML[kind])
    for name, argv in _commands(f, tmp_path).items():
        assert main(argv) == 2, name
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and str(f) in err[0], (name, err[:3])
        assert len(err[0]) < 400, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.yaml"]  # nothing written


def test_yaml_limits_name_the_rule():
    import yaml

    from comshift.params.load import (
        MAX_YAML_ALIASES,
        MAX_YAML_DEPTH,
        MAX_YAML_NODES,
        load_yaml_text,
    )

    ok = "[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH  # the limit itself loads
    assert load_yaml_text(ok) is not None
    for text, rule in [("[" * (MAX_YAML_DEPTH + 1) + "]" * (MAX_YAML_DEPTH + 1), "deeper"),
                       (_alias_bomb(), f"more than {MAX_YAML_NODES} values"),
                       ("a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_YAML_ALIASES + 1)) + "]",
                        f"more than {MAX_YAML_ALIASES} alias")]:
        with pytest.raises(yaml.YAMLError, match=rule):
            load_yaml_text(text)
    # aliases that stay small are fine: the expansion counts, not the syntax
    assert load_yaml_text("a: &a [1, 2]\nb: [*a, *a]")["b"] == [[1, 2], [1, 2]]


def test_oversized_and_special_files_are_refused(tmp_path, capsys):
    from comshift.params.load import MAX_YAML_BYTES

    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * MAX_YAML_BYTES + "\n")
    assert main(["params", "check", str(big)]) == 2
    assert "larger than the limit" in capsys.readouterr().err
    assert main(["params", "check", str(tmp_path)]) == 2  # a folder
    assert "not a regular file" in capsys.readouterr().err


def test_override_values_use_the_same_loader(tmp_path, capsys):
    assert main(["simulate", "hover", "--set", "params.mass.total_kg=" + "[" * 200 + "]" * 200,
                 "--quiet", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "deeper than" in err[0]


def test_error_messages_quote_values_briefly():
    from comshift.errors import MAX_MESSAGE, ComshiftInputError
    from comshift.params.load import deep_merge, short_repr

    huge = [list(range(1000))] * 1000
    assert len(short_repr(huge)) <= 120
    with pytest.raises(ComshiftInputError) as exc:
        deep_merge({"mass": {"total_kg": 1.0}}, {"mass": huge})
    assert len(str(exc.value)) < 300 and "mass = [[0, 1, 2" in str(exc.value)
    e = ComshiftInputError("a\nb" + "x" * 10 * MAX_MESSAGE)
    assert "\n" not in str(e) and len(str(e)) == MAX_MESSAGE
