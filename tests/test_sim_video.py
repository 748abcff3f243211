"""Looking at runs: the viewer refuses cleanly without a display; video where GL exists."""

import os
import subprocess
import sys

import pytest

from comshift.cli import main
from conftest import gl_backend


def test_view_without_display_gives_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "hover"]) == 2
    err = capsys.readouterr().err
    assert "needs a display" in err and err.count("\n") == 1


def test_video_needs_the_mujoco_engine(tmp_path, capsys):
    rc = main(["simulate", "hover", "--engine", "reference", "--video", str(tmp_path / "a.mp4"),
               "--quiet", "--out", str(tmp_path)])
    assert rc == 2 and "--video needs --engine mujoco" in capsys.readouterr().err


def test_offscreen_video(tmp_path):
    pytest.importorskip("imageio")
    backend = gl_backend()
    if backend is None:
        pytest.skip("no OpenGL for offscreen rendering: install libosmesa6 (MUJOCO_GL=osmesa) "
                    "or use a GPU with EGL")
    out = tmp_path / "hover.mp4"
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    r = subprocess.run([sys.executable, "-m", "comshift", "simulate", "hover", "--quiet",
                        "--set", "phases.0.duration_s=0.5", "--set", "phases.1.duration_s=0.5",
                        "--video", str(out), "--out", str(tmp_path / "run")],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 1000
    import imageio.v2 as imageio

    frames = imageio.get_reader(out).count_frames()
    assert frames == 30  # 1 s at 30 frames per second


def test_no_display_gives_a_reason_not_an_abort():
    """Without a display and MUJOCO_GL, asking twice (GLFW aborts on a second start) and
    rendering an environment give one-line reasons, not a dead process."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")}
    code = (
        "from comshift.sim.video import gl_unavailable_reason as r\n"
        "a, b = r(), r()\n"
        "assert a is not None and a == b and 'MUJOCO_GL' in a, a\n"
        "from comshift.envs.single import ComshiftEnv\n"
        "from comshift.errors import ComshiftInputError\n"
        "e = ComshiftEnv('hover', 'residual', render_mode='rgb_array', periods=5)\n"
        "e.reset(seed=0)\n"
        "try:\n"
        "    e.render()\n"
        "except ComshiftInputError as exc:\n"
        "    print('refused:', exc)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("refused: render_mode='rgb_array': no OpenGL")
    assert r.stdout.count("\n") == 1
