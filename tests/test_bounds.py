"""Every number finite and physical before work; names escaped; files that are not YAML named
without their contents; ComshiftInputError from every public entry point (issue 20, item 8).

Each hostile case is checked where a user meets it: the command line (exit status 2, one line
naming the field, the bound and why, never a traceback nor a raw control character) and the
Python API (a :class:`ComshiftInputError`, never another exception).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import comshift
from comshift.cli import main
from comshift.errors import ComshiftInputError, PluginError
from comshift.params import load_params
from comshift.params.load import with_overrides
from comshift.scenarios.load import load_scenario
from comshift.sim.setup import check_feasible, resolve, setup_from_provenance
from comshift.text import needs_escape, printable

SRC = str(Path(comshift.__file__).resolve().parents[1])


def _cli(capsys, *argv: str) -> str:
    """Run the CLI in-process; assert exit 2 and one clean line; return that line."""
    rc = main(list(argv))
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert rc == 2, (rc, out.err)
    assert len(lines) == 1, lines
    assert "Traceback" not in out.err
    assert not any(needs_escape(c) for c in lines[0]), repr(lines[0])
    assert lines[0].startswith("comshift: error: ")
    return lines[0]


def _yaml(tmp_path: Path, name: str, data: object) -> str:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return str(path)


# --- A. parameter files: every number finite and within bounds that say why -------------------
PARAM_CASES = [
    ({"rotor": {"k_t": 1e-308}}, ["rotor.k_t = 1e-308", ">= 1e-12", "propeller"]),
    ({"rotor": {"k_b": 1e300}}, ["rotor.k_b = 1e+300", "<= 1", "propeller"]),
    ({"rotor": {"omega_max_rad_s": 1e200}}, ["rotor.omega_max_rad_s", "<= 20000", "rpm"]),
    ({"rotor": {"k_t": 1e-5, "omega_max_rad_s": 19999.0}}, ["k_t Omega_max^2", "1000] N"]),
    ({"rotor": {"k_b": 1e-4}}, ["k_b / k_t", "m"]),
    ({"mass": {"total_kg": 1e308}}, ["mass.total_kg = 1e+308", "<= 1000", "multirotor"]),
    ({"mass": {"total_kg": float("inf")}}, ["mass.total_kg = inf", "finite", "multirotor"]),
    ({"mass": {"total_kg": float("nan")}}, ["mass.total_kg = nan", "finite"]),
    ({"mass": {"total_kg": -3.0}}, ["mass.total_kg = -3.0", ">= 0.01"]),
    ({"gravity_m_s2": 1e308}, ["gravity_m_s2 = 1e+308", "<= 100", "Jupiter"]),
    ({"gravity_m_s2": 0.0}, ["gravity_m_s2 = 0.0", ">= 0.1"]),
    ({"inertia": {"ixx_kgm2": 1e308}}, ["inertia.ixx_kgm2", "<= 100000", "m r^2"]),
    ({"inertia": {"iyy_slope_kg": 1e300}}, ["inertia.iyy_slope_kg", "<= 1000"]),
    ({"geometry": {"arm_x_m": 1e200}}, ["geometry.arm_x_m", "<= 10", "airframe"]),
    ({"control": {"rate_hz": 1e-3}}, ["control.rate_hz = 0.001", ">= 10", "loop rate"]),
    ({"control": {"rate_hz": 1e9}}, ["control.rate_hz", "<= 10000"]),
    ({"control": {"K_p": [22.0, 1e300, 80.0]}}, ["control.K_p[1]", "at most 1e+06", "gain"]),
    ({"sensors": {"gyro": {"rate_hz": 1e-3}}}, ["sensors.gyro.rate_hz", ">= 1", "sample rate"]),
    ({"sensors": {"gyro": {"latency_s": 1e9}}}, ["sensors.gyro.latency_s", "<= 1", "delay"]),
    ({"sensors": {"mocap": {"latency_s": -1.0}}}, ["sensors.mocap.latency_s", ">= 0"]),
    ({"tilt": {"min_deg": -1e308}}, ["tilt.min_deg", ">= -90", "tilt of the back rotors"]),
    ({"tilt": {"time_constant_s": 1e-9}}, ["tilt.time_constant_s", ">= 0.001", "lag"]),
    ({"vertical": {"com_z_m": 1e308}}, ["vertical.com_z_m", "<= 0.5", "height"]),
    ({"contact": {"stiffness_n_m": 1e300}}, ["contact.stiffness_n_m", "<= 1e+12", "steel"]),
    ({"plate": {"speed_m_s": 1e300}}, ["plate.speed_m_s", "<= 10", "lead screw"]),
]


@pytest.mark.parametrize(("data", "needles"), PARAM_CASES,
                         ids=[repr(d)[:50] for d, _ in PARAM_CASES])
def test_params_check_refuses_numbers_out_of_bounds(tmp_path, capsys, data, needles):
    path = _yaml(tmp_path, "p.yaml", data)
    line = _cli(capsys, "params", "check", path)
    assert path in line
    for needle in needles:
        assert needle in line, (needle, line)
    with pytest.raises(ComshiftInputError) as exc:
        load_params(path)
    assert needles[0] in str(exc.value)


def test_the_bundled_parameters_are_within_the_bounds(capsys):
    assert main(["params", "check", str(Path(comshift.__file__).parent / "params"
                                            / "default.yaml")]) == 0
    assert "ok" in capsys.readouterr().out


NUMERIC_KEYS = ["mass.total_kg", "mass.plate_kg", "gravity_m_s2", "rotor.k_t", "rotor.k_b",
                "rotor.omega_max_rad_s", "rotor.time_constant_s", "inertia.ixx_kgm2",
                "inertia.iyy0_kgm2", "inertia.iyy_slope_kg", "geometry.arm_x_m",
                "geometry.frame_length_m", "control.rate_hz", "control.c2",
                "sensors.gyro.rate_hz", "sensors.gyro.latency_s", "sensors.mocap.latency_s",
                "contact.stiffness_n_m", "tilt.rate_limit_rad_s", "plate.speed_m_s"]
HOSTILE = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([1e308, -1e308, 1e-308, 5e-324, 1e200, 1e-200, 0.0, -0.0]))


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(NUMERIC_KEYS), value=HOSTILE)
def test_any_number_is_refused_or_gives_finite_derived_quantities(key, value):
    """No value passes the schema to overflow later: thrust, hover speeds, ratios stay finite."""
    from comshift.model.wrench import hover_speeds

    try:
        p = load_params(None, {key: value})
    except ComshiftInputError as exc:
        assert key in str(exc) or "rotor." in str(exc) or "plate" in str(exc), str(exc)
        return
    assert math.isfinite(value)
    derived = [p.thrust_max_n, p.com_ratio, p.mass.total_kg * p.gravity_m_s2,
               p.rotor.k_b / p.rotor.k_t, *np.asarray(hover_speeds(p, 0.0), dtype=float)]
    assert all(math.isfinite(x) for x in derived), (key, value, derived)


def test_hover_check_is_not_bypassed_by_inf_or_nan():
    """``check_feasible`` compares with ``not need <= limit``: inf and NaN fail it."""
    scn = load_scenario("hover")
    p = load_params()
    check_feasible(scn, p)  # the bundled platform hovers
    for field, section, value in (("gravity_m_s2", None, math.inf),
                                  ("gravity_m_s2", None, math.nan),
                                  ("total_kg", "mass", math.inf),
                                  ("total_kg", "mass", math.nan)):
        if section is None:
            bad = p.model_copy(update={field: value})  # model_copy does not validate
        else:
            part = getattr(p, section).model_copy(update={field: value})
            bad = p.model_copy(update={section: part})
        with pytest.raises(ComshiftInputError, match="cannot hover"):
            check_feasible(scn, bad)


# --- B. scenarios: rates, positions, phases ---------------------------------------------------
SCN = {"name": "probe", "phases": [{"name": "hold", "duration_s": 1.0}]}
SCENARIO_CASES = [
    ({"control_rate_hz": 1e-3}, ["control_rate_hz = 0.001", ">= 10", "loop rate"]),
    ({"physics_rate_hz": 1e-3}, ["physics_rate_hz = 0.001", ">= 10", "physics rate"]),
    ({"physics_rate_hz": 1e300}, ["physics_rate_hz", "<= 1e+09"]),
    ({"initial": {"p_WB_m": [0.0, 0.0, 1e308]}}, ["initial.p_WB_m[2]", "10 km"]),
    ({"initial": {"v_WB_W_m_s": [1e300, 0.0, 0.0]}}, ["initial.v_WB_W_m_s[0]", "speed"]),
    ({"wall": {"x_m": 1e308}}, ["wall.x_m", "<= 10000", "10 km"]),
    ({"phases": [{"name": "hold", "duration_s": 1e300}]}, ["duration_s", "<= 1e+12"]),
    ({"phases": [{"name": "hold", "duration_s": 1.0, "position_m": [1e308, 0, 1]}]},
     ["position_m[0]", "10 km"]),
    ({"phases": [{"name": "hold", "duration_s": 1.0, "dp_m": 1e308}]}, ["dp_m", "push depth"]),
    ({"phases": [{"name": "hold", "duration_s": 1e-5}]}, ["shorter than one control period"]),
    ({"seed": 2**70}, ["seed"]),
]


@pytest.mark.parametrize(("data", "needles"), SCENARIO_CASES,
                         ids=[repr(d)[:50] for d, _ in SCENARIO_CASES])
def test_scenario_numbers_out_of_bounds_are_refused(tmp_path, capsys, monkeypatch, data,
                                                    needles):
    import comshift.sim.run as run_mod

    def boom(*a, **k):
        raise AssertionError("work started before the check")

    monkeypatch.setattr(run_mod, "run", boom)
    path = _yaml(tmp_path, "s.yaml", {**SCN, **data})
    line = _cli(capsys, "simulate", path, "--quiet", "--out", str(tmp_path / "o"))
    for needle in needles:
        assert needle in line, (needle, line)
    assert not (tmp_path / "o").exists()
    with pytest.raises(ComshiftInputError):
        resolve(path)


@pytest.mark.parametrize("assignment", ["control_rate_hz=1e-3", "physics_rate_hz=1e-3",
                                        "params.control.rate_hz=1e-3",
                                        "params.mass.total_kg=1e308",
                                        "params.gravity_m_s2=1e308", "params.rotor.k_t=1e-308"])
def test_set_out_of_bounds_is_refused(tmp_path, capsys, assignment):
    key = assignment.split("=")[0].removeprefix("params.")
    line = _cli(capsys, "simulate", "hover", "--set", assignment, "--quiet", "--out",
                str(tmp_path / "o"))
    assert key in line, line
    assert not (tmp_path / "o").exists()


def test_stability_latency_is_bounded_before_any_allocation(capsys, monkeypatch):
    import comshift.analysis.stability as stab

    def boom(*a, **k):
        raise AssertionError("work started before the check")

    monkeypatch.setattr(stab, "pack_push", boom)
    for value in ("1e9", "nan", "inf", "-1"):
        line = _cli(capsys, "analyze", "stability", "--latency", value)
        assert "latency" in line and "[0, 0.1] s" in line and "sensor sample" in line, line
    p = load_params()
    with pytest.raises(ComshiftInputError, match="latency"):
        stab.check_case(p, stab.StabilityCase(push_N=5.0, latency_s=1e9))
    with pytest.raises(ComshiftInputError, match="StabilityCase"):
        stab.check_case(p, None)  # type: ignore[arg-type]


# --- C. names and keys printed escaped --------------------------------------------------------
ESC = "\x1b[31m"


@pytest.mark.parametrize(("data", "shown"), [
    ({"name": f"a{ESC}red"}, "a\\x1b[31mred"),
    ({"name": "two\nlines"}, "two\\nlines"),
    ({"name": "bidi\u202eevil"}, "bidi\\u202eevil"),
    ({"mass": {"total_kg": 3.0}, f"{ESC}key\nx": 1}, "\\x1b[31mkey\\nx"),
    ({"mass": {f"{ESC}total": 1.0}}, "mass.\\x1b[31mtotal"),
])
def test_params_names_and_keys_are_printed_escaped(tmp_path, capsys, data, shown):
    line = _cli(capsys, "params", "check", _yaml(tmp_path, "p.yaml", data))
    assert shown in line, line
    assert "\x1b" not in line and "\u202e" not in line


@pytest.mark.parametrize("data", [
    {**SCN, "name": f"x{ESC}"},
    {**SCN, "title": "t\nu"},
    {**SCN, "phases": [{"name": f"p{ESC}", "duration_s": 1.0}]},
    {**SCN, f"{ESC}": 1},
])
def test_scenario_names_and_keys_are_printed_escaped(tmp_path, capsys, data):
    path = _yaml(tmp_path, "s.yaml", data)
    for argv in (["scenarios", "show", path],
                 ["simulate", path, "--quiet", "--out", str(tmp_path / "o")]):
        line = _cli(capsys, *argv)
        assert "\\x1b" in line or "\\n" in line, line


def test_set_key_with_an_escape_is_printed_escaped(tmp_path, capsys):
    line = _cli(capsys, "simulate", "hover", "--set", f"phases.{ESC}.dp_m=1", "--quiet",
                "--out", str(tmp_path / "o"))
    assert "\\x1b[31m" in line


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=300))
def test_printable_and_error_messages_hold_no_control_characters(text):
    shown = printable(text)
    assert not any(needs_escape(c) for c in shown)
    msg = str(ComshiftInputError(f"key '{text}'"))
    assert not any(needs_escape(c) for c in msg)
    if len(text) <= 100 and not any(needs_escape(c) for c in text):
        assert shown == text  # an ordinary name reads unchanged


# --- D. files that are not YAML are named, never echoed ---------------------------------------
SECRET = "s3cr3t-HASH"


def _not_yaml_files(tmp_path: Path) -> dict[str, Path]:
    shadow = tmp_path / "shadow"
    shadow.write_text("".join(f"user{i}:$6${SECRET}{i}:19000:0:99999:7:::\n" for i in range(5)))
    lines = tmp_path / "lines.txt"
    lines.write_text(f"first line {SECRET}\nsecond line\nthird: {SECRET}: x\n")
    prose = tmp_path / "prose.txt"
    prose.write_text(f"just one line of {SECRET}\n")
    binary = tmp_path / "blob.bin"
    binary.write_bytes(bytes(range(256)) * 8 + SECRET.encode())
    keyed = tmp_path / "keyed.yaml"
    keyed.write_text("".join(f"{SECRET}{i}: value\n" for i in range(3)))
    return {"shadow": shadow, "lines": lines, "prose": prose, "binary": binary, "keyed": keyed}


@pytest.mark.parametrize("kind", ["shadow", "lines", "prose", "binary", "keyed"])
@pytest.mark.parametrize("argv", [["params", "check", "{}"], ["params", "show", "--params", "{}"],
                                  ["scenarios", "show", "{}"],
                                  ["analyze", "wrench", "--params", "{}"]])
def test_a_file_that_is_not_yaml_is_named_without_its_contents(tmp_path, capsys, kind, argv):
    path = _not_yaml_files(tmp_path)[kind]
    line = _cli(capsys, *[a.format(path) for a in argv])
    assert str(path) in line
    assert SECRET not in line and "user0" not in line, line


def test_not_a_parameter_file_api(tmp_path):
    path = _not_yaml_files(tmp_path)["shadow"]
    with pytest.raises(ComshiftInputError, match="not a parameter file") as exc:
        load_params(path)
    assert SECRET not in str(exc.value)
    with pytest.raises(ComshiftInputError, match="not a scenario file"):
        load_scenario(str(path))


def test_cli_errors_in_a_subprocess_are_one_line_without_traceback(tmp_path):
    path = _not_yaml_files(tmp_path)["shadow"]
    bad = _yaml(tmp_path, "k.yaml", {"rotor": {"k_t": 1e-308}, "name": f"n{ESC}"})
    for argv in (["params", "check", str(path)], ["params", "check", bad],
                 ["analyze", "stability", "--latency", "1e9"]):
        r = subprocess.run([sys.executable, "-m", "comshift", *argv], capture_output=True,
                           text=True, env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"},
                           timeout=300, check=False)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert "\x1b" not in r.stderr and SECRET not in r.stderr


# --- E. ComshiftInputError from every public entry point --------------------------------------
@pytest.fixture(scope="module")
def hover_setup():
    return resolve("hover")


def _api_cases(setup):
    from comshift.control.controller import Controller

    p = setup.plant_params
    return [
        ("resolve sets str", lambda: resolve("hover", sets="abc")),
        ("resolve sets list", lambda: resolve("hover", sets=[("a", 1)])),
        ("resolve sets int key", lambda: resolve("hover", sets={1: 2})),
        ("resolve scenario None", lambda: resolve(None)),
        ("resolve params_file int", lambda: resolve("hover", params_file=5)),
        ("resolve engine int", lambda: resolve("hover", engine=1)),
        ("resolve seed negative", lambda: resolve("hover", seed=-1)),
        ("resolve seed bool", lambda: resolve("hover", seed=True)),
        ("resolve seed huge", lambda: resolve("hover", seed=2**70)),
        ("load_params int path", lambda: load_params(5)),
        ("load_params overrides str", lambda: load_params(None, "abc")),
        ("load_params overrides int key", lambda: load_params(None, {3: 1})),
        ("load_scenario None", lambda: load_scenario(None)),
        ("load_scenario int", lambda: load_scenario(5)),
        ("load_scenario sets str", lambda: load_scenario("hover", "abc")),
        ("with_overrides None", lambda: with_overrides(None, {})),
        ("with_overrides str", lambda: with_overrides(p, "abc")),
        ("with_overrides 1e308", lambda: with_overrides(p, {"mass.total_kg": 1e308})),
        ("Fleet.perturbed 0", lambda: comshift.Fleet.perturbed(setup, 0)),
        ("Fleet.perturbed -1", lambda: comshift.Fleet.perturbed(setup, -1)),
        ("Fleet.perturbed 1.5", lambda: comshift.Fleet.perturbed(setup, 1.5)),
        ("Fleet.perturbed True", lambda: comshift.Fleet.perturbed(setup, True)),
        ("Fleet.perturbed 10**9", lambda: comshift.Fleet.perturbed(setup, 10**9)),
        ("Fleet.perturbed spread nan", lambda: comshift.Fleet.perturbed(setup, 2,
                                                                        spread=math.nan)),
        ("Fleet.perturbed spread 1", lambda: comshift.Fleet.perturbed(setup, 2, spread=1.0)),
        ("Fleet.perturbed seed -1", lambda: comshift.Fleet.perturbed(setup, 2, seed=-1)),
        ("Fleet.perturbed None", lambda: comshift.Fleet.perturbed(None, 2)),
        ("Fleet.perturbed record huge", lambda: comshift.Fleet.perturbed(setup, 100_000,
                                                                         record=True)),
        ("Fleet.from_setups []", lambda: comshift.Fleet.from_setups([])),
        ("Fleet.from_setups str", lambda: comshift.Fleet.from_setups("abc")),
        ("Fleet.from_setups [None]", lambda: comshift.Fleet.from_setups([None])),
        ("Controller None", lambda: Controller(None)),
        ("Controller allocator", lambda: Controller(p, allocator=5)),
        ("Controller blend nan", lambda: Controller(p, blend_time_s=math.nan)),
        ("provenance None", lambda: setup_from_provenance(None)),
        ("provenance empty", lambda: setup_from_provenance({})),
    ]


def test_api_entry_points_raise_comshift_input_error(hover_setup):
    for label, call in _api_cases(hover_setup):
        try:
            call()
        except ComshiftInputError as exc:
            assert "\n" not in str(exc), label
            continue
        except Exception as exc:
            pytest.fail(f"{label}: {type(exc).__name__}: {exc}")
        pytest.fail(f"{label}: accepted")


def test_tampered_provenance_is_refused(hover_setup):
    from comshift.sim.summary import provenance

    prov = provenance(hover_setup)
    setup_from_provenance(prov)  # the record as written is accepted
    tampered = [
        ("engine", "bogus"), ("engine", 3), ("seed", -5), ("seed", "x"), ("seed", 2**80),
        ("controller", 5), ("overrides", "abc"),
    ]
    for key, value in tampered:
        with pytest.raises(ComshiftInputError, match=key):
            setup_from_provenance({**prov, key: value})
    for key, path, value in (("plant_params", ("mass", "total_kg"), 1e308),
                             ("controller_params", ("rotor", "k_t"), 1e-308)):
        rec = {**prov, key: {**prov[key], path[0]: {**prov[key][path[0]], path[1]: value}}}
        with pytest.raises(ComshiftInputError, match=path[1]):
            setup_from_provenance(rec)
    long = {**prov["scenario"], "phases": [{**prov["scenario"]["phases"][0],
                                            "duration_s": 1e11}]}
    with pytest.raises(ComshiftInputError, match="log rows"):
        setup_from_provenance({**prov, "scenario": long})


@pytest.mark.parametrize("bad", [None, "scenario1-v1", 3, {}])
def test_run_refuses_what_is_not_a_setup(bad):
    """``comshift.run(None)`` and friends: one line naming the entry point, no AttributeError."""
    import comshift
    from comshift.sim.run import pack_vehicle

    with pytest.raises(ComshiftInputError, match=r"^run: setup must be a RunSetup"):
        comshift.run(bad)
    with pytest.raises(ComshiftInputError, match=r"^pack_vehicle: setup must be a RunSetup"):
        pack_vehicle(bad)


# --- F. plug-ins that raise or return the wrong shape -----------------------------------------
class _Base:
    def __init__(self, params, **kw):
        pass

    def reset(self, est=None, mode=None):
        pass


class _Raises(_Base):
    def step_rows(self, est, ref, out):
        raise RuntimeError("boom")


class _NaN(_Base):
    def step_rows(self, est, ref, out):
        out[:] = np.nan


class _ResetRaises(_Raises):
    def reset(self, est=None, mode=None):
        raise ZeroDivisionError("in reset")


class _NoMethods:
    def __init__(self, params, **kw):
        pass


class _CtorRaises:
    def __init__(self, params, **kw):
        raise KeyError("ctor")


@pytest.mark.parametrize(("plugin", "needle"), [
    (_Raises, "step_rows raised RuntimeError: boom"),
    (_NaN, "step_rows wrote omega"),
])
def test_controller_plugin_failures_in_the_loop_end_the_run_named(plugin, needle):
    """A plug-in failing in the loop ends the run ``plugin_error``: the log so far is kept."""
    setup = resolve("hover", controller=plugin)
    result = comshift.run(setup, observer=False)
    s = result.summary
    assert s["outcome"] == "plugin_error"
    assert needle in s["outcome_message"] and plugin.__qualname__ in s["outcome_message"]
    assert len(result.log) < round(setup.scenario.duration_s * 250)


@pytest.mark.parametrize(("plugin", "needle"), [
    (_ResetRaises, "reset raised ZeroDivisionError"),
    (_NoMethods, "has no method reset, step_rows"),
    (_CtorRaises, "construction raised KeyError"),
])
def test_controller_plugins_that_cannot_be_built_are_named_errors(plugin, needle):
    setup = resolve("hover", controller=plugin)
    with pytest.raises(PluginError, match=needle) as exc:
        comshift.run(setup, observer=False)
    assert plugin.__qualname__ in str(exc.value)
    assert isinstance(exc.value, ComshiftInputError)


def test_allocator_plugin_failures_are_named_errors():
    from comshift.control.allocation import plugin_lambda
    from comshift.control.controller import load_plugin

    class Raises:
        def __init__(self, params):
            pass

        def allocate(self, a, wrench):
            raise RuntimeError("alloc boom")

    class Short(Raises):
        def allocate(self, a, wrench):
            return [1.0, 2.0]

    class Text(Raises):
        def allocate(self, a, wrench):
            return "eight"

    p = load_params()
    for cls, needle in ((Raises, "allocate raised RuntimeError"),
                        (Short, "expected 8 finite numbers"), (Text, "expected 8 finite")):
        factory, name = load_plugin(cls, "--allocator")
        alloc = factory(p)
        with pytest.raises(PluginError, match=needle) as exc:
            plugin_lambda(alloc, 1e6, 0.0, np.zeros(6))
        assert "Raises" in name or cls.__qualname__ in str(exc.value)


def test_controller_plugin_failure_on_the_command_line(tmp_path, capsys):
    plug = tmp_path / "plug.py"
    plug.write_text("class Bad:\n    def __init__(self, params, **kw): pass\n"
                    "    def reset(self, est=None, mode=None): pass\n"
                    "    def step_rows(self, est, ref, out): raise RuntimeError('boom')\n")
    rc = main(["simulate", "hover", "--controller", f"{plug}:Bad", "--quiet", "--out",
               str(tmp_path / "o")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0 and len(err) == 1, err
    assert "plug-in" in err[0] and "boom" in err[0] and "Traceback" not in err[0]


# --- G. Gymnasium entry points ---------------------------------------------------------------
gym = pytest.importorskip("gymnasium")


def test_env_keywords_and_reset_options_are_checked():
    import comshift.envs  # noqa: F401 - registers the environments
    from comshift.envs.vector import ComshiftVectorEnv

    bad_make = [dict(num_envs=10**6), dict(num_envs=0), dict(num_envs=2.5)]
    for kw in bad_make:
        with pytest.raises(ComshiftInputError, match="num_envs"):
            gym.make_vec("comshift/Hover-v1", vectorization_mode="vector_entry_point", **kw)
    for kw in (dict(periods=10**9), dict(sets="abc"), dict(draws="abc"), dict(draws=[1]),
               dict(action="residual", residual_m=math.nan),
               dict(action="residual", residual_m=1e308), dict(residual_force_n=math.inf)):
        with pytest.raises(ComshiftInputError):
            gym.make("comshift/Hover-v1", **kw)
    env = gym.make("comshift/Hover-v1").unwrapped
    with pytest.raises(ComshiftInputError, match="reset"):
        env.step(np.zeros(env.action_space.shape))
    for kwargs in (dict(options="abc"), dict(options=[1]), dict(options={"bogus": 1}),
                   dict(options={"sets": "abc"}), dict(options={"noise_seed": -1}),
                   dict(options={"noise_seed": "x"}), dict(options={"noise_seed": 1.5}),
                   dict(options={"sets": {"params.mass.total_kg": 1e308}}),
                   dict(seed="x"), dict(seed=-1), dict(seed=1.5)):
        with pytest.raises(ComshiftInputError):
            env.reset(**kwargs)
    obs, _ = env.reset(seed=0, options={"noise_seed": 3})
    assert np.isfinite(obs).all()
    venv = ComshiftVectorEnv(2, "hover")
    for kwargs in (dict(seed="ab"), dict(seed=1.5), dict(seed=["a", "b"]), dict(seed=[1]),
                   dict(options="abc"), dict(options={"mask": "xx"})):
        with pytest.raises(ComshiftInputError):
            venv.reset(**kwargs)
    venv.reset(seed=0)
    for mask in ([True] * 5, [7, 9], np.array([1, 0])):
        with pytest.raises(ComshiftInputError, match="mask"):
            venv.reset(options={"mask": mask})
    venv.reset(options={"mask": np.array([True, False])})
