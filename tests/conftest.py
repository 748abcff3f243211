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
