"""Hostile input that used to pass or crash (issue 13, first items): one line, exit status 2."""

from __future__ import annotations

from pathlib import Path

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


# --- C. output paths, --force, atomic writes ---------------------------------------------------
SHORT = ["--set", "phases.0.duration_s=0.2", "--set", "phases.1.duration_s=0.2", "--quiet",
         "--no-figures"]


def _no_run(monkeypatch):
    """Make a run an error: a bad path must be refused before anything runs."""
    import comshift.sim.run as run_mod

    def boom(*a, **k):
        raise AssertionError("the run started before the output path was checked")

    monkeypatch.setattr(run_mod, "run", boom)


@pytest.mark.parametrize("where", ["file", "under a file", "unwritable"])
def test_bad_out_is_refused_before_the_run(tmp_path, capsys, monkeypatch, where):
    _no_run(monkeypatch)
    f = tmp_path / "afile"
    f.write_text("x")
    out = {"file": f, "under a file": f / "sub" / "deeper", "unwritable": Path("/proc/x/y")}[where]
    assert main(["simulate", "hover", *SHORT, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"comshift: error: --out {out}"), err
    assert f.read_text() == "x"


def test_plot_and_video_targets_are_checked_first(tmp_path, capsys, monkeypatch):
    _no_run(monkeypatch)
    assert main(["analyze", "wrench", "--plot", str(tmp_path)]) == 2  # a folder
    assert "--plot" in capsys.readouterr().err
    assert main(["analyze", "wrench", "--plot", str(tmp_path / "no" / "f.png")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["simulate", "hover", *SHORT, "--out", str(tmp_path / "r"),
                 "--video", str(tmp_path / "nofolder" / "v.mp4")]) == 2
    assert "--video" in capsys.readouterr().err


def test_scenario_names_never_escape_runs(tmp_path, capsys, monkeypatch):
    from comshift.cli._common import safe_name

    for name in ["../../x", "/abs", "..", ".", "a/../../b", "", "ok-name_1.2"]:
        s = safe_name(name)
        assert "/" not in s and not s.startswith(".") and s, name
        assert (Path("runs") / s).resolve().parent == Path("runs").resolve()
    assert safe_name("ok-name_1.2") == "ok-name_1.2"  # harmless names are kept
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    scn = work / "s.yaml"
    scn.write_text("name: /abs/evil\nphases: [{name: a, duration_s: 0.2}]\n")
    assert main(["simulate", "hover", *SHORT, "--set", "name=../../x", "--engine",
                 "reference"]) == 0
    assert main(["simulate", str(scn), "--quiet", "--engine", "reference", "--no-figures"]) == 0
    capsys.readouterr()
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert written == ["a/b/runs/_.._x/log.parquet", "a/b/runs/_.._x/summary.json",
                       "a/b/runs/_abs_evil/log.parquet", "a/b/runs/_abs_evil/summary.json",
                       "a/b/s.yaml"]


def test_results_are_not_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["simulate", "hover", *SHORT, "--engine", "reference", "--out", str(out)]
    assert main(argv) == 0
    before = (out / "summary.json").read_bytes()
    assert main(argv) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_bytes() == before
    assert main([*argv, "--force"]) == 0
    xml = tmp_path / "m.xml"
    assert main(["export-mjcf", "--out", str(xml)]) == 0
    xml.write_text("mine")
    assert main(["export-mjcf", "--out", str(xml)]) == 2
    assert "--force" in capsys.readouterr().err and xml.read_text() == "mine"
    assert main(["export-mjcf", "--out", str(xml), "--force"]) == 0
    assert xml.read_text().startswith("<mujoco")
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "results.json").write_text("{}")
    assert main(["reproduce", "--out", str(rep), "--fast"]) == 2
    assert "--force" in capsys.readouterr().err and (rep / "results.json").read_text() == "{}"


def test_atomic_write_leaves_the_old_file_or_the_new_one(tmp_path):
    from comshift.sim.summary import atomic_write

    target = tmp_path / "log.parquet"
    target.write_text("old")

    def torn(p):
        Path(p).write_text("half")
        raise KeyboardInterrupt  # killed in the middle of the write

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, torn)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == [target.name]
    atomic_write(target, lambda p: Path(p).write_text("new"))
    assert target.read_text() == "new" and len(list(tmp_path.iterdir())) == 1
    assert target.stat().st_mode & 0o044  # the usual mode, not a private temporary file's


#: Writes that are not a finished output, by file and the call's text: the kernel cache's
#: stamp, a sweep's own temporary folder of scenario copies, the sweep's append-only row journal
#: (a torn last line is repaired on resume), and the atomic writer itself (None: the file).
_IN_PLACE_ALLOWED = {"jit.py": "stamp.write_text(", "sweep/backends.py": "target.write_text(",
                     "sweep/store.py": 'rows_path.open("a"', "sim/summary.py": None,
                     # writes into a temporary folder that is renamed into place whole
                     "flight/security.py": "(out / "}


def test_every_output_file_is_written_through_atomic_write():
    """No module writes an output in place: each file-writing call of src/ is the body of an
    ``atomic_write`` (on its line, or in a function defined for it just above)."""
    import ast
    import re

    root = Path(__file__).parents[1] / "src" / "comshift"
    writes = re.compile(r"\.(write_text|write_bytes|savefig|to_parquet|to_csv|tofile)\(|"
                        r"\bopen\([^)]*[\"'][wax]b?[\"']")
    bad = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        allowed = _IN_PLACE_ALLOWED.get(rel, "")
        if allowed is None:
            continue
        src = path.read_text()
        tree = ast.parse(src)
        lines = src.splitlines()
        # functions handed to atomic_write by name: their bodies are the temporary file's
        handed = {a.id for n in ast.walk(tree) if isinstance(n, ast.Call)
                  and getattr(n.func, "id", getattr(n.func, "attr", "")) == "atomic_write"
                  for a in n.args if isinstance(a, ast.Name)}
        spans = [(f.lineno, f.end_lineno) for f in ast.walk(tree)
                 if isinstance(f, ast.FunctionDef) and f.name in handed]
        # the writers given inline to a call of atomic_write_all (several files, all or none)
        spans += [(n.lineno, n.end_lineno) for n in ast.walk(tree) if isinstance(n, ast.Call)
                  and getattr(n.func, "id", getattr(n.func, "attr", "")) == "atomic_write_all"]
        for i, line in enumerate(lines, 1):
            code = line.split("#")[0]
            if not writes.search(code) or "atomic_write" in code or (allowed and allowed in code):
                continue
            if "atomic_write" in lines[i - 2] or any(a <= i <= b for a, b in spans):
                continue  # a call continued from the line above, or a handed function's body
            bad.append(f"{rel}:{i}: {line.strip()}")
    assert not bad, "written in place:\n" + "\n".join(bad)


def test_sweep_tables_and_definition_are_written_atomically(tmp_path, monkeypatch):
    """Every write of the sweep store goes through atomic_write (no file written in place)."""
    import pandas as pd

    from comshift.sweep import store as st
    from comshift.sweep.spec import make_sweep

    seen = []
    real = st.atomic_write

    def spy(path, write):
        seen.append(Path(path).name)
        return real(path, write)

    monkeypatch.setattr(st, "atomic_write", spy)
    monkeypatch.setattr(st, "atomic_write_text",
                        lambda p, t: spy(p, lambda q: Path(q).write_text(t)))
    d = st.SweepDir(tmp_path / "s")
    d.create(make_sweep("push_map_fast", ["dp=0.3,0.4"]))
    d.write_tables(pd.DataFrame({"run": [0]}), pd.DataFrame({"cell": [0]}))
    assert seen == ["sweep.json", "table.parquet", "table.csv", "cells.csv"]


# --- D. signals, workers, resume files ---------------------------------------------------------
@pytest.mark.parametrize("first", ["SIGINT", "SIGTERM"])
def test_a_stop_signal_then_more_keep_the_partial_run(tmp_path, capsys, monkeypatch, first):
    """First signal mid-run, a second and a third while the result is built: all is written."""
    import os
    import signal

    import comshift.sim.run as run_mod
    import comshift.sim.summary as summary_mod

    real_kernel, real_observer = run_mod._kernel, summary_mod.attach_observer
    calls = {"n": 0}

    def kernel(veh, noise, log):
        call = real_kernel(veh, noise, log)

        def counted(k_end):
            calls["n"] += 1
            if calls["n"] == 3:
                os.kill(os.getpid(), getattr(signal, first))
            return call(k_end)
        return counted

    def observer(result, gain=None):
        os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C while the summary is made
        os.kill(os.getpid(), signal.SIGTERM)
        return real_observer(result, gain)

    monkeypatch.setattr(run_mod, "_kernel", kernel)
    monkeypatch.setattr(summary_mod, "attach_observer", observer)
    out = tmp_path / "r"
    assert main(["simulate", "hover", "--engine", "reference", "--quiet", "--no-figures",
                 "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and "writing what was done" in err
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "interrupted" and 0 < s["sim_time_s"] < 10
    import pandas as pd

    log = pd.read_parquet(out / "log.parquet")
    assert len(log) > 0 and log.t_s.iloc[-1] < s["sim_time_s"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_pool_workers_die_with_their_parent(tmp_path):
    """SIGKILL of a sweep's parent: its workers end too (they used to be orphaned)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    code = ("import time\n"
            "from concurrent.futures import ProcessPoolExecutor\n"
            "from comshift.sim.pool import _init_worker\n"
            "import os\n"
            "pool = ProcessPoolExecutor(2, initializer=_init_worker,\n"
            "                           initargs=(False, os.getpid()))\n"
            "futs = [pool.submit(time.sleep, 300) for _ in range(2)]\n"
            "time.sleep(1.0)\n"
            "print(' '.join(str(p) for p in pool._processes), flush=True)\n"
            "time.sleep(300)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    pids = [int(p) for p in proc.stdout.readline().split()]
    assert len(pids) == 2
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    deadline = time.monotonic() + 10
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in pids if _alive(p)]
    assert not alive


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split()[2] != "Z"
    except OSError:
        return False


def test_ray_tasks_remove_their_temporary_folders(tmp_path, monkeypatch):
    import tempfile

    from comshift.sim import pool
    from comshift.sim.pool import RunSpec
    from comshift.sweep import backends

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    scn = tmp_path / "s.yaml"
    scn.write_text("name: s\nphases: [{name: a, duration_s: 0.1}]\n")
    seen = []
    monkeypatch.setattr(backends, "run_chunk",
                        lambda specs: seen.extend(Path(s.scenario).exists() for s in specs) or [])
    spec = RunSpec(str(scn), {}, 0, "reference")
    backends.ray_chunk([spec], backends.portable([spec]))
    assert seen == [True]  # the shipped file was there for the run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]  # and is gone after it
    assert pool.RunSpec is RunSpec


def _sweep_dir(tmp_path):
    from comshift.sweep import SweepDir, make_sweep

    d = SweepDir(tmp_path / "s")
    d.create(make_sweep("push_map_fast", ["dp=0.3,0.4"], engine="reference"))
    return d


def test_resume_cuts_a_torn_last_line_and_says_so(tmp_path, capsys):
    import json

    d = _sweep_dir(tmp_path)
    assert main(["sweep", "--resume", str(d.path), "--workers", "1", "--quiet",
                 "--no-plots"]) == 0
    lines = d.rows_path.read_text().splitlines()
    assert len(lines) == 2
    d.rows_path.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed mid-write
    assert main(["sweep", "--resume", str(d.path), "--workers", "1", "--quiet",
                 "--no-plots"]) == 0
    err = capsys.readouterr().err
    assert "torn last line" in err
    rows = [json.loads(x) for x in d.rows_path.read_text().splitlines()]
    assert sorted(r["run"] for r in rows) == [0, 1]  # the torn run was run again, nothing lost


@pytest.mark.parametrize(("what", "content", "needle"), [
    ("sweep.json", b"[1, 2]", "must be a JSON object"),
    ("sweep.json", bytes(range(256)), "not a UTF-8"),
    ("sweep.json", b"{" * 100_000, "not valid JSON"),
    ("rows.jsonl", b'{"run": 0, "key": "k"}\n\xff\xfe\n', "line 2: not UTF-8"),
    ("rows.jsonl", b'{"run": "abc", "key": "k"}\n', "run = 'abc'"),
    ("rows.jsonl", b'[1, 2]\n', "must be a JSON object"),
    ("rows.jsonl", b'{"run": 0, "key": "k"}\ngarbage\n{"run": 1, "key": "j"}\n', "line 2"),
])
def test_tampered_sweep_files_give_one_line(tmp_path, capsys, what, content, needle):
    d = _sweep_dir(tmp_path)
    (d.path / what).write_bytes(content)
    assert main(["sweep", "--resume", str(d.path), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and str(d.path) in err[0], err


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("engine", "bullet", "engine = 'bullet'"),
    ("seeds", -3, "seeds = -3"),
    ("seeds", "3", "seeds = '3'"),
    ("axes", [{"text": "x", "name": "x", "key": "x", "transform": "identity",
               "values": list(range(1000))}] * 3, "more than the limit"),
    ("sets", {"nosuch.key": 1}, "nosuch"),
    ("draws", [{"text": "d", "name": "wall.friction", "key": "wall.friction",
                "transform": "identity", "dist": "normal", "a": 0.5, "b": -1}], "draws.0"),
])
def test_ill_typed_sweep_definitions_stop_before_any_run(tmp_path, capsys, field, value, needle):
    import json

    d = _sweep_dir(tmp_path)
    data = json.loads((d.path / "sweep.json").read_text())
    data[field] = value
    (d.path / "sweep.json").write_text(json.dumps(data))
    assert main(["sweep", "--resume", str(d.path), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert d.rows_path.read_text() == ""  # nothing ran


# --- E. messages name the right thing ------------------------------------------------------------
def test_messages_name_the_option_the_phase_and_the_file(tmp_path, capsys):
    bad = tmp_path / "p.yaml"
    bad.write_text("mass:\n  total_kg: -1\n")
    assert main(["sweep", "push_map_fast", "--vary", "dp=0.3,0.4", "--params", str(bad),
                 "--quiet", "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert f"--params {bad}: mass.total_kg" in err and "--set" not in err
    from comshift.errors import ComshiftInputError
    from comshift.scenarios.load import load_scenario

    with pytest.raises(ComshiftInputError, match=r"unknown phase 'nosuch' \(phases: hover_nav"):
        load_scenario("hover", {"phases.nosuch.dp_m": 0.1})
    assert load_scenario("hover", {"phases.hover_int.duration_s": 2.0}).phases[1].duration_s == 2
    for section in ("params", "plant", "controller"):
        scn = tmp_path / f"{section}.yaml"
        scn.write_text(f"name: s\nphases: [{{name: a, duration_s: 1.0}}]\n"
                       f"{section}:\n  mass.total_kg: -3\n")
        assert main(["simulate", str(scn), "--quiet", "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert f"{scn}: {section}: mass.total_kg = -3" in err, err
        assert "default parameters" not in err


# --- B. sizes and feasibility checked before any work --------------------------------------------
@pytest.mark.parametrize(("argv", "needle"), [
    (["analyze", "wrench", "--points", "1000000000"], "--points 1000000000: must be in 2..100000"),
    (["analyze", "envelope", "--points", "5000"], "--points 5000: must be in 2..1000"),
    (["sweep", "push_map_fast", "--vary", "dp=0.2:1:100000000"], "more than the limit"),
    (["sweep", "push_map_fast", "--vary", "dp=0.2:1:10000", "--vary", "plate=0:0.18:10000"],
     "1e+08 runs"),
    (["sweep", "push_map_fast", "--vary", "dp=0.2,0.4", "--seeds", "100000000"], "--seeds"),
    (["simulate", "hover", "--set", "phases.0.duration_s=1e12"], "log rows, more than"),
    (["simulate", "hover", "--set", "physics_rate_hz=1e9"], "physics steps per control step"),
    (["simulate", "hover", "--set", "params.sensors.mocap.latency_s=1e6"],
     "sensors.mocap.latency_s = 1000000.0: must be <= 1 (a transport delay"),
    (["simulate", "hover", "--set", "params.sensors.gyro.rate_hz=1e9",
      "--set", "params.sensors.gyro.latency_s=5"], "sensors.gyro.rate_hz = 1000000000.0: must be"),
    (["simulate", "hover", "--set", "thrust_max=3"], "cannot hover"),
    (["simulate", "scenario1-fast-v1", "--set", "phases.3.plate_speed_m_s=5"],
     "above the platform's plate speed limit"),
])
def test_sizes_and_feasibility_are_checked_before_any_work(tmp_path, capsys, monkeypatch, argv,
                                                           needle):
    import comshift.sim.pool as pool_mod
    import comshift.sim.run as run_mod

    def boom(*a, **k):
        raise AssertionError("work started before the check")

    monkeypatch.setattr(run_mod, "run", boom)
    monkeypatch.setattr(pool_mod, "run_one", boom)
    extra = ["--quiet", "--out", str(tmp_path / "o")] if argv[0] in ("simulate", "sweep") else []
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "o").exists()


def test_hover_check_matches_the_closed_form():
    """The hover limit is where 8 rotors' thrust k_t Omega^2 equals the weight (plate at 0)."""
    from comshift.errors import ComshiftInputError
    from comshift.params import load_params
    from comshift.scenarios.load import load_scenario
    from comshift.sim.setup import resolve

    p = load_params()
    t_hover = p.mass.total_kg * p.gravity_m_s2 / 8  # equal rotors, coaxial efficiency 1
    resolve(load_scenario("hover"), sets={"thrust_max": 1.001 * t_hover})
    with pytest.raises(ComshiftInputError, match="cannot hover"):
        resolve(load_scenario("hover"), sets={"thrust_max": 0.999 * t_hover})


def test_every_bundled_scenario_and_study_passes_the_checks():
    from comshift.scenarios.load import library_names, load_scenario
    from comshift.sim.setup import resolve

    for name in library_names():
        resolve(load_scenario(name))
    from comshift.params.load import read_yaml
    from comshift.sweep.spec import make_sweep
    from comshift.sweep.study import load_study

    studies = [f for f in sorted((Path(__file__).parents[1] / "studies").glob("*.yaml"))
               if "vary" in read_yaml(f)]  # sweep studies (faults.yaml is a fault matrix)
    assert studies
    from comshift.sweep.faults import cells, load_fault_study

    for f in studies:
        if "moments" in f.read_text():  # a fault matrix (comshift faults), not a sweep
            fs = load_fault_study(f)
            assert cells(fs, load_scenario(fs.scenario))
            continue
        s = load_study(f)
        make_sweep(s.scenario, s.vary, draws=s.draw, sets=s.set, seeds=s.seeds,
                   draw_seed=s.draw_seed, engine=s.engine, params_file=s.params, phase=s.phase)


def test_drawn_values_a_run_rejects_stop_the_sweep_before_it_runs(tmp_path, capsys):
    """normal:0.1:5 draws negative friction for some replicate: refused up front (exit 2)."""
    from comshift.sweep.spec import Draw, drawn_values, make_sweep

    d = Draw("friction=normal:0.1:5", "friction", "wall.friction", "identity", "normal", 0.1, 5.0)
    vals = [v[0] for v in drawn_values([d], 3, 0)]
    assert min(vals) < 0  # the ends (the mean 0.1) alone pass; a real draw does not
    out = tmp_path / "sw"
    assert main(["sweep", "push_map_fast", "--vary", "dp=0.3,0.4", "--draw",
                 "friction=normal:0.1:5", "--seeds", "3", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"wall.friction = {min(vals)}" in err and "--draw" in err
    assert not out.exists()
    # the draws a definition lists are the ones checked (same generator, same order)
    ok = make_sweep("push_map_fast", ["dp=0.3"], draws=["friction=uniform:0.2:0.8",
                    "latency=uniform:0.005:0.02"], seeds=4)
    listed = [[r.spec.overrides["wall.friction"]] for r in ok.runs()]
    assert [v[:1] for v in drawn_values(ok.draws, 4, 0)] == listed


def test_forked_children_do_not_inherit_the_stop_handler():
    """A worker forked while the CLI's handler is installed ends on SIGTERM, as before."""
    import os
    import signal

    from comshift.sim import interrupts

    with interrupts.stop_signals():
        pid = os.fork()
        if pid == 0:  # the child: report its handlers through the exit status
            ok = (signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
                  and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
            os._exit(0 if ok else 3)
        _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0


def _sweep_until_first_row(out: Path, n_runs: int, gate: Path):
    """``comshift sweep push_map_fast`` of ``n_runs`` on 2 workers in a subprocess, returned once
    its first row is on disk and a later run waits at the closed gate (tests/data/gated.py):
    (process, rows.jsonl). The caller opens the gate."""
    import os
    import subprocess
    import sys
    import time

    import gated

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src"),
           **gated.closed_gate(gate, free=1)}
    proc = subprocess.Popen([sys.executable, "-m", "comshift", "sweep", "push_map_fast",
                             "--vary", f"dp=0.2:1.2:{n_runs}", "--workers", "2", "--out",
                             str(out), "--quiet", "--no-plots", "--controller", gated.SPEC],
                            stderr=subprocess.PIPE, text=True, env=env)
    rows = out / "rows.jsonl"
    deadline = time.monotonic() + 300
    while (proc.poll() is None and time.monotonic() < deadline
           and not (rows.exists() and rows.read_text().strip())):
        time.sleep(0.05)
    assert gated.blocked(gate, 1, proc=proc), proc.stderr.read() if proc.poll() else "timeout"
    return proc, rows


def test_a_killed_worker_keeps_the_rows_and_names_the_failure(tmp_path):
    """SIGKILL of one pool worker (the OOM killer): no traceback, the tables of what finished."""
    import json
    import os
    import signal

    import gated

    out = tmp_path / "s"
    proc, rows = _sweep_until_first_row(out, 12, tmp_path / "gate")
    kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text().split()
    assert kids, "the sweep has runs held at the gate but no worker process"
    os.kill(int(kids[0]), signal.SIGKILL)
    gated.release(tmp_path / "gate")
    _, err = proc.communicate(timeout=300)
    kept = [json.loads(x)["run"] for x in rows.read_text().splitlines()]
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "worker process died" in err and "--resume" in err
    import pandas as pd

    assert 1 <= len(pd.read_csv(out / "table.csv")) == len(kept) < 12


def test_special_files_are_never_replaced_and_odd_folders_refused(tmp_path, capsys):
    # root could rename a temporary file over /dev/null; --force must not make that possible
    assert main(["export-mjcf", "--out", "/dev/null", "--force"]) == 2
    assert "not a regular file" in capsys.readouterr().err
    assert Path("/dev/null").is_char_device()
    d = _sweep_dir(tmp_path)
    d.rows_path.unlink()
    d.rows_path.mkdir()
    assert main(["sweep", "--resume", str(d.path), "--quiet"]) == 2
    assert "rows.jsonl: not a regular file" in capsys.readouterr().err
    assert main(["sweep", "push_map_fast", "--vary", "dp=0.3", "--workers", "100000",
                 "--quiet", "--out", str(tmp_path / "w")]) == 2
    assert "--workers 100000: at most" in capsys.readouterr().err


def test_an_os_error_during_a_command_is_one_line(tmp_path, capsys, monkeypatch):
    import errno

    import comshift.sim.summary as summary_mod

    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "r" / "log.parquet"))

    monkeypatch.setattr(summary_mod, "write_outputs", full)
    assert main(["simulate", "hover", *SHORT, "--engine", "reference",
                 "--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"comshift: error: {tmp_path / 'r' / 'log.parquet'}: No space left on device"]


@pytest.mark.parametrize("signals", [("SIGTERM",), ("SIGINT", "SIGINT"), ("SIGTERM", "SIGINT")])
def test_stop_signals_on_a_sweep_keep_its_rows_and_tables(tmp_path, signals):
    import json
    import signal
    import time

    import gated

    out = tmp_path / "s"
    proc, rows = _sweep_until_first_row(out, 10, tmp_path / "gate")
    for name in signals:
        proc.send_signal(getattr(signal, name))
        time.sleep(0.2)
    gated.release(tmp_path / "gate")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    kept = [json.loads(x)["run"] for x in rows.read_text().splitlines()]
    import pandas as pd

    assert 1 <= len(pd.read_csv(out / "table.csv")) == len(kept) < 10
    assert len(set(kept)) == len(kept)


def test_a_stop_is_sticky_for_the_command(capsys):
    """After one Ctrl-C, a run that starts later in the same command stops at once (reproduce
    goes on to its next stage after an interrupted run; Ctrl-C must still stop it)."""
    import os
    import signal

    from comshift.scenarios.load import load_scenario
    from comshift.sim import interrupts
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    setup = resolve(load_scenario("hover"), engine="reference")
    with interrupts.stop_signals():
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(10**6):  # the handler runs between two bytecodes
                pass
        os.kill(os.getpid(), signal.SIGINT)  # a second one: noted, not raised
        res = run(setup)
        assert interrupts.stop_requested()
    assert res.summary["outcome"] == "interrupted" and res.summary["sim_time_s"] == 0.0
    assert "writing what was done" in capsys.readouterr().err
    assert not interrupts.stop_requested()  # the command is over
    assert run(setup).summary["outcome"] == "complete"  # outside the command: as before


def test_phase_count_is_bounded(tmp_path, capsys):
    from comshift.scenarios.schema import MAX_PHASES

    f = tmp_path / "s.yaml"
    f.write_text("name: s\nphases:\n" + "".join(
        f"  - {{name: p{i}, duration_s: 0.01}}\n" for i in range(MAX_PHASES + 1)))
    assert main(["simulate", str(f), "--quiet", "--out", str(tmp_path / "r")]) == 2
    assert "phases" in capsys.readouterr().err
