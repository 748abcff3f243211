"""Property-based hostile input (issue 13): any input loads or gives one line and exit 2.

Generated parameter files, scenarios, studies, ``--set`` overrides and command lines go through
the real parsers and the CLI entry point, in this process (``comshift.cli.main``) and a few
through a subprocess. A property fails on any other exception (a traceback), on a message of
more than one line, on an example slower than the deadline (a hang) and on any file written by
a command that refused its input (a partial write). Runs that would start are stopped at the
door (``sim.run.run`` and ``sweep.driver.run_sweep`` replaced by a stub), so the whole file
stays within about 30 s on 2 cores; raise ``FUZZ_EXAMPLES`` for a longer hunt.
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path
from unittest import mock

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from comshift.cli import main
from comshift.errors import ComshiftInputError

EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=5000, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


class StartedError(Exception):
    """Raised by the stubs: the input was accepted and the work would start here."""


def _stop(*_a, **_k):
    raise StartedError


@contextlib.contextmanager
def no_work():
    """Runs and sweeps stop where they would start (the input has loaded)."""
    with mock.patch("comshift.sim.run.run", _stop), \
            mock.patch("comshift.sweep.driver.run_sweep", _stop):
        yield


def one_line_or_loaded(argv: list[str], out: Path | None = None) -> int | None:
    """Run the CLI; assert it loaded (None) or exited 2 with one line and wrote nothing."""
    err = io.StringIO()
    try:
        with no_work(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
    except StartedError:
        return None
    except SystemExit as exc:  # argparse: a usage error is its own two lines, exit 2
        assert exc.code == 2, (argv, err.getvalue())
        return 2
    text = err.getvalue()
    assert "Traceback" not in text, (argv, text)
    if rc == 2:
        lines = text.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("comshift: error: "), (argv, lines)
        if out is not None:
            assert not out.exists() or not any(out.iterdir()), (argv, list(out.iterdir()))
    else:
        assert rc == 0, (argv, rc, text)
    return rc


# ---------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------
scalars = (st.none() | st.booleans() | st.integers(-10**12, 10**12)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12))
values = st.recursive(scalars, lambda c: st.lists(c, max_size=4)
                      | st.dictionaries(st.text(max_size=8), c, max_size=4), max_leaves=12)


def _leaves(d: dict, prefix: str = "") -> list[str]:
    out = []
    for k, v in d.items():
        if isinstance(v, dict):
            out += _leaves(v, f"{prefix}{k}.")
        else:
            out.append(f"{prefix}{k}")
    return out


def _default_params() -> dict:
    from comshift.params.load import default_params_dict

    return default_params_dict()


PARAM_KEYS = _leaves(_default_params())
SCENARIO_KEYS = ["name", "seed", "physics_rate_hz", "control_rate_hz", "wall.enabled", "wall.x_m",
                 "wall.friction", "initial.p_WB_m", "initial.plate_l_m", "initial.hover",
                 "phases", "phases.0.duration_s", "phases.1.mode", "phases.1.dp_m",
                 "phases.0.plate_target_m", "phases.1.plate_speed_m_s", "phases.0.ramp_s",
                 "phases.0.settle_s", "phases.nosuch.dp_m", "params", "plant", "controller",
                 "allocator", "sensors", "nosuch"]


def _set_dotted(data: dict, key: str, value) -> None:
    node = data
    parts = key.split(".")
    for p in parts[:-1]:
        if isinstance(node, list):
            if not p.isdigit() or int(p) >= len(node):
                return
            node = node[int(p)]
        elif isinstance(node, dict):
            node = node.setdefault(p, {})
        else:
            return
        if not isinstance(node, dict | list):
            return
    if isinstance(node, dict):
        node[parts[-1]] = value
    elif isinstance(node, list) and parts[-1].isdigit() and int(parts[-1]) < len(node):
        node[int(parts[-1])] = value


def _dump(data) -> str:
    return yaml.safe_dump(data, allow_unicode=True, sort_keys=False)


hostile_text = st.one_of(
    st.text(max_size=200),
    st.builds(lambda n: "a: " + "[" * n + "]" * n, st.integers(0, 5000)),
    st.builds(lambda n: "{a: " * n + "1" + "}" * n, st.integers(0, 3000)),
    st.builds(lambda k: "x: &a [1, 2, 3]\n" + "".join(
        f"y{i}: &a{i} [" + ", ".join(["*a" if i == 0 else f"*a{i - 1}"] * 6) + "]\n"
        for i in range(k)), st.integers(0, 12)),
    st.sampled_from(["mass: {total_kg: 1}\nmass: {total_kg: 2}\n", "!!python/object:os.system x",
                     "a: !!binary AAAA", "--- 1\n--- 2\n", "? [a, b]\n: 1\n", "\x00\x01", "{{{",
                     "a: *nosuch", "a: &x 1\nb: &x 2\n"]),
)


# ---------------------------------------------------------------------------------------------
# Parsers
# ---------------------------------------------------------------------------------------------
@FUZZ
@given(st.dictionaries(st.sampled_from([*PARAM_KEYS, "nosuch.key", "mass"]), values,
                       max_size=4))
def test_parameter_files_load_or_give_one_line(tmp_path_factory, changes):
    from comshift.params import load_params

    data = _default_params()
    for k, v in changes.items():
        _set_dotted(data, k, v)
    f = tmp_path_factory.mktemp("p") / "p.yaml"
    f.write_text(_dump(data))
    try:
        load_params(f)
    except ComshiftInputError as exc:
        assert "\n" not in str(exc) and str(f) in str(exc)


@FUZZ
@given(hostile_text)
def test_any_yaml_text_loads_or_gives_one_line(tmp_path_factory, text):
    from comshift.params.load import read_yaml

    f = tmp_path_factory.mktemp("y") / "in.yaml"
    f.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        read_yaml(f)
    except ComshiftInputError as exc:
        assert "\n" not in str(exc) and str(f) in str(exc)


@FUZZ
@given(st.text(max_size=60) | st.builds(lambda k, v: f"{k}={v}",
                                         st.sampled_from(PARAM_KEYS + SCENARIO_KEYS),
                                         hostile_text))
def test_overrides_parse_or_give_one_line(text):
    from comshift.params import load_params
    from comshift.params.load import parse_assignment

    try:
        key, value = parse_assignment(text)
        load_params(None, {key: value})
    except ComshiftInputError as exc:
        assert "\n" not in str(exc)


@FUZZ
@given(st.dictionaries(st.sampled_from([*SCENARIO_KEYS, *(f"params.{k}" for k in PARAM_KEYS[:20])]),
                       values, max_size=4))
def test_scenarios_load_or_give_one_line(tmp_path_factory, changes):
    from comshift.scenarios.load import load_scenario, scenario_dict
    from comshift.sim.setup import resolve

    data, _ = scenario_dict("hover")
    for k, v in changes.items():
        _set_dotted(data, k, v)
    f = tmp_path_factory.mktemp("s") / "s.yaml"
    f.write_text(_dump(data))
    try:
        resolve(load_scenario(str(f)), engine="reference")
    except ComshiftInputError as exc:
        assert "\n" not in str(exc)


STUDY_KEYS = ["title", "scenario", "engine", "params", "vary", "draw", "set", "seeds",
              "draw_seed", "phase", "plot", "nosuch"]
study_values = st.one_of(
    values, st.lists(st.sampled_from(["dp=0.3,0.4", "plate=0:0.18:3", "dp=", "=1", "x=1:2:3",
                                      "friction=uniform:0.2:0.8", "dp=0.3:0.4:99999999",
                                      "friction=normal:0:-1", "thrust_max=1"]), max_size=3),
    st.sampled_from(["push_map_fast", "nosuch", "reference", "bullet", "hold"]))


@FUZZ
@given(st.dictionaries(st.sampled_from(STUDY_KEYS), study_values, max_size=5))
def test_studies_load_or_give_one_line(tmp_path_factory, changes):
    base = {"scenario": "push_map_fast", "vary": ["dp=0.3,0.4"], "engine": "reference"}
    base.update(changes)
    d = tmp_path_factory.mktemp("st")
    f = d / "study.yaml"
    f.write_text(_dump(base))
    one_line_or_loaded(["sweep", "--study", str(f), "--quiet", "--out", str(d / "out")],
                       d / "out")


# ---------------------------------------------------------------------------------------------
# The command line, in this process
# ---------------------------------------------------------------------------------------------
set_texts = st.one_of(
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from([
        *SCENARIO_KEYS, "params.mass.total_kg", "plant.rotor.omega_max_rad_s",
        "controller.control.rate_hz", "thrust_max", "friction", "latency", "plate", "dp",
        "params.sensors.mocap.latency_s"]),
        st.one_of(st.text(max_size=10), st.floats().map(repr), st.integers().map(str),
                  st.sampled_from(["[1,2]", "{a: 1}", "-1", "1e12", "nan", "../../x", "/abs",
                                   "[[[[[[[[[[]]]]]]]]]]"]))),
    st.text(max_size=30))

command_lines = st.one_of(
    st.builds(lambda sets, seed: ["simulate", "hover", "--engine", "reference",
                                  *[a for s in sets for a in ("--set", s)],
                                  *(["--seed", seed] if seed is not None else [])],
              st.lists(set_texts, max_size=3), st.none() | st.integers(-5, 2**70).map(str)),
    st.builds(lambda vary, seeds: ["sweep", "push_map_fast", "--engine", "reference",
                                   *[a for v in vary for a in ("--vary", v)],
                                   "--seeds", seeds],
              st.lists(st.one_of(set_texts, st.sampled_from(["dp=0.3:0.5:3", "plate=0,0.1"])),
                       min_size=1, max_size=2),
              st.integers(-3, 10**9).map(str)),
    st.builds(lambda pts, g0: ["analyze", "wrench", "--points", pts, "--g0", g0],
              st.integers(-5, 10**10).map(str), st.floats().map(repr)),
    st.builds(lambda x: ["export-mjcf", "--wall-x", x], st.floats().map(repr)),
    st.builds(lambda k: ["params", "show", "--json", *k], st.just([])),
)


@FUZZ
@given(command_lines)
def test_command_lines_load_or_give_one_line(tmp_path_factory, argv):
    d = tmp_path_factory.mktemp("cli")
    out = d / "out"
    if argv[0] == "export-mjcf":
        argv = [*argv, "--out", str(d / "out" / "m.xml")]
        out.mkdir()
    elif argv[0] in ("simulate", "sweep"):
        argv = [*argv, "--quiet", "--out", str(out)]
    one_line_or_loaded(argv, out)


# ---------------------------------------------------------------------------------------------
# A few through a real process (the console entry, signals untouched)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ["params", "check", "{bomb}"],
    ["simulate", "{deep}", "--quiet"],
    ["analyze", "wrench", "--points", "1000000000"],
    ["sweep", "push_map_fast", "--vary", "dp=0.2:1:100000", "--vary", "plate=0:0.18:100000"],
    ["simulate", "hover", "--set", "phases.0.duration_s=1e12", "--quiet"],
])
def test_hostile_commands_in_a_subprocess(tmp_path, argv):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]\n" for i in range(1, 10))
        + "mass: *a9\n")
    deep = tmp_path / "deep.yaml"
    deep.write_text("name: " + "[" * 100_000 + "]" * 100_000 + "\n")
    argv = [a.format(bomb=bomb, deep=deep) for a in argv]
    if argv[0] in ("simulate", "sweep"):
        argv += ["--out", str(tmp_path / "o")]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.run([sys.executable, "-m", "comshift", *argv], capture_output=True,
                          text=True, timeout=60, env=env, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-500:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, lines[:3]
    assert not (tmp_path / "o").exists()
