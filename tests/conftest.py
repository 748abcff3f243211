"""Helpers shared by the tests: small scenarios built in code."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

import pytest

from comshift.scenarios import Scenario

#: Where the tests keep their data (golden logs and the script that makes them).
DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))


def pytest_addoption(parser):
    """``--cpu-load N``: N busy processes beside the whole session (tests/cpu_load.py)."""
    parser.addoption("--cpu-load", dest="cpu_load", type=int, default=0, metavar="N",
                     help="keep N busy processes running during the tests (a loaded machine)")


@pytest.fixture(scope="session", autouse=True)
def _cpu_load(request):
    from cpu_load import cpu_load

    with cpu_load(request.config.getoption("cpu_load")) as procs:
        yield procs


def push_scenario(*, plate=None, dp=0.6, hold=6.0, friction=None, sensors="realistic", seed=0,
                  plate_speed=0.02) -> Scenario:
    """Approach (4 s), hand-over (1 s), a push at ``dp`` held ``hold`` s, then the plate to
    ``plate`` at ``plate_speed`` while pushing (when given); the wall at x = 1 m."""
    phases = [
        {"name": "approach", "duration_s": 4.0, "mode": "navigation", "dp_m": -0.1,
         "position_m": [0.3, 0.0, 1.0], "ramp_s": 2.0},
        {"name": "handover", "duration_s": 1.0, "mode": "interaction"},
        {"name": "push", "duration_s": hold, "mode": "interaction", "dp_m": dp, "ramp_s": 1.5},
    ]
    if plate is not None:
        phases.append({"name": "plate", "duration_s": plate / plate_speed + 5.0,
                       "mode": "interaction", "plate_target_m": plate,
                       "plate_speed_m_s": plate_speed, "settle_s": plate / plate_speed + 2.0})
    wall = {"enabled": True, "x_m": 1.0}
    if friction is not None:
        wall["friction"] = friction
    return Scenario.model_validate({"name": "test_push", "seed": seed, "wall": wall,
                                    "initial": {"p_WB_m": [0.3, 0.0, 1.0]}, "phases": phases,
                                    "sensors": sensors})


def start_sitl(tmp_path: Path, scn: Scenario, env: dict, config: str = "wait_for_vehicle_s: 30.0\n"
               ) -> tuple[subprocess.Popen, Path, Path]:
    """``comshift sitl`` of ``scn`` in the background; returns (process, plan file, config file).

    The plan and a flight configuration (``config``) are written to ``tmp_path`` for the
    ``comshift fly`` the test starts beside it; the caller terminates the process.
    """
    import yaml

    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(scn.model_dump(mode="json")))
    cfg = tmp_path / "flight.yaml"
    cfg.write_text(config)
    sitl = subprocess.Popen([sys.executable, "-m", "comshift", "sitl", str(plan), "--config",
                             str(cfg), "--duration", "60", "--out", str(tmp_path / "sitl")],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return sitl, plan, cfg


def phase(summary: dict, name: str) -> dict:
    """The summary of the phase called ``name``."""
    return next(p for p in summary["phases"] if p["name"] == name)


def unit_in_brackets(label: str) -> bool:
    """Whether an axis label names its unit in brackets, e.g. ``push force [N]``."""
    import re

    return re.search(r"\[[^\]]+\]", label) is not None


def axis_label_problems(fig) -> list[str]:
    """Labels missing a [unit] on the figure's numeric axes (categorical ones need a label only).

    An axis counts when its tick labels are drawn (the bottom row when x is shared); its label
    must name a unit in brackets where the tick labels are numbers, and must not be empty.
    """
    import re

    number = re.compile(r"^[\u2212\-+]?[\d.]+(e[\u2212\-+]?\d+)?%?$")
    fig.canvas.draw()  # tick labels get their text when drawn
    out = []
    for k, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        name = ax.get_title() or f"axes {k}"
        for which, ticks, label in (("x", ax.get_xticklabels(), ax.get_xlabel()),
                                    ("y", ax.get_yticklabels(), ax.get_ylabel())):
            texts = [t.get_text() for t in ticks if t.get_visible() and t.get_text()]
            if not texts:
                continue
            numeric = all(number.match(t.replace(",", "")) for t in texts)
            if not label or (numeric and not unit_in_brackets(label)):
                out.append(f"{name}: {which} label {label!r}")
    return out


def synthetic_log(n: int = 4000, dt: float = 0.008):
    """A run log with every column: a hover, then a push with one bounce at t = 10 s."""
    import numpy as np
    import pandas as pd

    from comshift.model.wrench import hover_speeds
    from comshift.params import load_params
    from comshift.sim.log import COLUMNS

    p = load_params()
    t = np.arange(n) * dt
    df = pd.DataFrame(0.0, index=np.arange(n), columns=COLUMNS)
    df["t_s"] = t
    df["p_WB_W_z_m"] = df["p_WD_W_z_m"] = 1.0
    df["rpy_WD_roll_rad"] = 0.01 * np.random.default_rng(0).standard_normal(n)
    om = hover_speeds(p)
    for i in range(8):
        df[f"omega_{i + 1}_rad_s"] = om[i]
    push = t >= 10.0
    contact = push & ~((t > 10.2) & (t < 10.3))
    df["in_contact"] = contact
    df["mode_interaction"] = push
    df["dp_m"] = np.where(push, 0.6, np.nan)
    df["f_n_N"] = np.where(contact, 13.0 + 20.0 * np.exp(-(t - 10.0) / 0.05), 0.0)
    df["f_n_est_N"] = df["f_n_N"] + 0.5
    df["plate_l_m"] = df["plate_cmd_m"] = np.clip((t - 15.0) * 0.01, 0.0, 0.18)
    df["rotor_saturated"] = (t > 20) & (t < 21)
    for c in ("in_contact", "mode_interaction", "rotor_saturated"):
        df[c] = df[c].astype(bool)
    return df


#: A summary for :func:`synthetic_log`.
SUMMARY = {"scenario": "synthetic", "engine": "reference", "outcome": "complete",
           "phases": [{"name": "hover", "t_start_s": 0.0, "t_end_s": 10.0},
                      {"name": "push", "t_start_s": 10.0, "t_end_s": 32.0}]}


def capture_figures(monkeypatch, module) -> list:
    """Keep every Figure that ``module`` makes (it must build them as ``Figure(...)``)."""
    from matplotlib.figure import Figure

    figs: list = []

    class Keep(Figure):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            figs.append(self)

    monkeypatch.setattr(module, "Figure", Keep)
    return figs


def texts_outside(fig) -> list[str]:
    """What ``fig`` draws past its edges (labels, annotations, legends): [] when nothing.

    Uses the tight bounding box of everything drawn (ticks out of view are not drawn).
    """
    fig.canvas.draw()
    tb = fig.get_tightbbox(fig.canvas.get_renderer())  # inches
    w, h = fig.get_size_inches()
    tol = 0.01
    if tb.x0 < -tol or tb.y0 < -tol or tb.x1 > w + tol or tb.y1 > h + tol:
        return [f"drawn extent {tb.bounds} beyond the {w} x {h} in figure"]
    return []


def break_savefig(monkeypatch) -> list:
    """Make every ``Figure.savefig`` write a few bytes to its target, then fail (a full disk).

    Returns the list of paths it was asked to write to.
    """
    from matplotlib.figure import Figure

    asked: list = []

    def broken(self, fname, *a, **k):
        asked.append(str(fname))
        with open(fname, "wb") as f:
            f.write(b"\x89PNG partial")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", broken)
    return asked


def assert_kept_whole(path, old: bytes, asked: list) -> None:
    """``path`` still holds ``old``, savefig wrote elsewhere, and no temporary file is left."""
    from pathlib import Path

    path = Path(path)
    assert asked and all(Path(a) != path for a in asked)  # never written in place
    assert path.read_bytes() == old
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]


@functools.cache
def gl_backend() -> str | None:
    """A ``MUJOCO_GL`` value that renders offscreen here (egl, then osmesa), or None.

    Probed in subprocesses: MuJoCo picks its GL backend once per process, and a failed GLFW
    start can abort the process that tried it.
    """
    code = ("from comshift.sim.video import gl_unavailable_reason as r; "
            "import sys; sys.exit(0 if r() is None else 1)")
    for backend in ("egl", "osmesa"):
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        if subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          timeout=60).returncode == 0:
            return backend
    return None


# ---- tiers -------------------------------------------------------------------------------------
# The fast tier (``python -m pytest -m "not full"``): unit and closed-form tests, no process
# started, no DDS, each well under a second. The full tier (``-m full``) is the rest: command
# lines in subprocesses, DDS between processes, sweeps, the stability analysis, rendering, long
# simulations. A new test that starts a process or takes over a second on a quiet machine goes
# here: its module in FULL_MODULES, or the test's name in FULL_TESTS.

#: Modules whose every test is in the full tier.
FULL_MODULES = frozenset({
    "test_analysis_plots", "test_analysis_stability", "test_bench", "test_cli_analyze",
    "test_analysis_identify", "test_analysis_lateral", "test_analysis_robustness",
    "test_flight_cycle", "test_flight_realtime",
    "test_envs_learn",
    "test_cli_files", "test_cli_plot", "test_cli_simulate", "test_examples", "test_flight_config",
    "test_flight_intrusion", "test_flight_node", "test_flight_ops", "test_flight_safety",
    "test_flight_security", "test_hardening", "test_hardening_fuzz", "test_layout", "test_report",
    "test_report_figures", "test_report_run_figures", "test_sim_video", "test_sweep",
    "test_sweep_faults", "test_sweep_plots",
})

#: Tests (function names, any parameters) of other modules that are in the full tier.
FULL_TESTS = frozenset({
    "test_link_and_bus_in_one_process_through_the_codec",
    "test_controller_plugin_failures_in_the_loop_end_the_run_named",
    "test_reference_plant_saturates_at_the_sagging_ceiling",
    "test_converges_to_a_constant_force_within_its_time_constant",
    "test_recovers_a_constant_wrench_in_closed_form_while_manoeuvring",
    "test_observer_map_with_per_rotor_thrust_coefficients",
    "test_interpreted_equals_compiled_on_both_engines", "test_fleet_vehicles_equal_single_runs",
    "test_closed_loop_integrals_remove_model_error", "test_control_imports_without_mujoco",
    "test_allocator_wrench_map_and_pinv_match_numpy", "test_closed_loop_with_model_converges",
    "test_pinv_reproduces_wrench_consistent_with_the_tilt",
    "test_render_gives_an_rgb_frame_of_the_video_camera",
    "test_high_interface_with_the_schedule_reproduces_simulate",
    "test_example_largest_push_follows_the_static_envelope",
    "test_vector_env_equals_single_envs_step_for_step",
    "test_arbitrary_sequences_never_raise_and_killed_absorbs",
    "test_altitude_and_position_error_hold_after_they_last",
    "test_cli_errors_in_a_subprocess_are_one_line_without_traceback",
    "test_controller_plugin_failure_on_the_command_line",
    "test_push_above_the_contact_gives_the_static_torque_f_dz",
    "test_simulate_set_takes_a_dotted_phase_name",
    "test_simulate_set_takes_aliases_and_phase_names",
    "test_anchor_set_on_touch_dragged_at_slip_and_dropped_off_the_wall",
    "test_rotating_one_body_vector_at_many_attitudes_matches_scipy",
    "test_faults_by_set_on_the_command_line", "test_both_plants_hold_the_tip_over_a_long_push",
    "test_the_loop_modules_start_without_pandas", "test_simulate_cli_writes_log_and_summary",
    "test_dds_round_trip_between_processes_on_loopback",
    "test_fleet_and_single_runs_agree_through_a_mujoco_warning",
    "test_mujoco_vector_env_equals_single_envs_through_physics_warnings",
    "test_envelope_grows_with_plate_position", "test_envelope_reduces_to_planar_analysis",
    "test_a_run_reports_margin_and_impact_deceleration_that_its_log_gives",
    "test_the_issue_vehicle_with_scaled_gains_holds_the_series_force_and_hits_hard",
    "test_compare_simulates_the_recorded_plan_and_writes_table_and_figure",
    "test_online_observer_steps_as_the_batch_recursion",
    "test_connect_waits_for_a_late_emulator_and_names_a_dead_bus",
    "test_both_plants_hold_the_closed_form_static_push",
    "test_the_loophole_push_leans_on_friction_on_the_reference_plant",
    "test_mujoco_with_a_stiff_friction_holds_the_lean_as_the_reference_plant",
})

#: A fast-tier test slower than this [s] is named at the end of the run (move it to the full tier).
FAST_TIER_LIMIT_S = 2.0


def pytest_configure(config) -> None:
    """Declare the tier marker."""
    config.addinivalue_line("markers", "full: the full tier (processes, DDS, long runs); the "
                            "fast tier is -m 'not full'")


def pytest_collection_modifyitems(config, items) -> None:
    """Mark the full tier's tests (FULL_MODULES, FULL_TESTS)."""
    import pytest

    for item in items:
        name = getattr(item, "originalname", item.name)
        if item.module.__name__.rpartition(".")[2] in FULL_MODULES or name in FULL_TESTS:
            item.add_marker(pytest.mark.full)


_SLOW_FAST: list[tuple[float, str]] = []


def pytest_runtest_logreport(report) -> None:
    """Collect fast-tier tests whose call took longer than FAST_TIER_LIMIT_S."""
    if (report.when == "call" and "full" not in report.keywords
            and report.duration > FAST_TIER_LIMIT_S):
        _SLOW_FAST.append((report.duration, report.nodeid))


def pytest_terminal_summary(terminalreporter) -> None:
    """Name the fast-tier tests that were slow (a hint, not a failure: the machine may be busy)."""
    if _SLOW_FAST:
        terminalreporter.write_line(f"fast-tier tests over {FAST_TIER_LIMIT_S:g} s (a busy "
                                    "machine, or a test for the full tier):")
        for d, nodeid in sorted(_SLOW_FAST, reverse=True)[:10]:
            terminalreporter.write_line(f"  {d:6.1f} s  {nodeid}")
