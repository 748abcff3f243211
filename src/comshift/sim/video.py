"""Offscreen rendering of MuJoCo runs to MP4, and the interactive viewer.

Rendering needs an OpenGL back end: ``MUJOCO_GL=egl`` (GPU or Mesa EGL) or ``MUJOCO_GL=osmesa``
(software; Debian package ``libosmesa6``). MP4 encoding uses ``imageio`` with its bundled ffmpeg
(``pip install 'comshift[video]'``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from comshift.errors import ComshiftInputError


def gl_unavailable_reason() -> str | None:
    """None if an offscreen MuJoCo renderer can be created here, else why not."""
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        r = mujoco.Renderer(m, 16, 16)
        r.close()
    except Exception as exc:  # every GL failure mode: missing library, no device, ...
        backend = os.environ.get("MUJOCO_GL", "default")
        return f"no OpenGL for offscreen rendering (MUJOCO_GL={backend}): {exc}"
    return None


class VideoRecorder:
    """Callback for :func:`comshift.sim.run.run` that renders frames of a MuJoCo plant.

    Args:
        path: output ``.mp4`` file.
        fps: frames per second of simulated time.
        width: frame width [px].
        height: frame height [px].
    """

    def __init__(self, path: str | Path, fps: float = 30.0, width: int = 960,
                 height: int = 540) -> None:
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ComshiftInputError(f"--video {path}: the file name must end in .mp4")
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise ComshiftInputError(
                "--video needs imageio with ffmpeg: pip install 'comshift[video]'"
            ) from None
        reason = gl_unavailable_reason()
        if reason is not None:
            raise ComshiftInputError(
                f"--video: {reason}; on a headless machine install libosmesa6 and set "
                "MUJOCO_GL=osmesa, or use MUJOCO_GL=egl with a GPU"
            )
        self._imageio = imageio
        self.period = 1.0 / fps
        self.fps = fps
        self.size = (width, height)
        self._writer: Any = None
        self._renderer: Any = None
        self._next = 0.0
        self.frames = 0

    def __call__(self, plant: Any, t: float) -> None:
        """Render a frame when one is due; plants without a MuJoCo model are refused."""
        if t + 1e-9 < self._next:
            return
        import mujoco

        if self._renderer is None:
            if not hasattr(plant, "model"):
                raise ComshiftInputError("--video needs the mujoco engine")
            w, h = self.size
            self._renderer = mujoco.Renderer(plant.model, h, w)
            self._writer = self._imageio.get_writer(self.path, fps=self.fps)
            self._cam = mujoco.MjvCamera()
            self._cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
            self._cam.trackbodyid = plant.model.body("airframe").id
            self._cam.distance, self._cam.azimuth, self._cam.elevation = 2.5, -120.0, -20.0
        self._renderer.update_scene(plant.data, self._cam)
        self._writer.append_data(self._renderer.render())
        self.frames += 1
        self._next += self.period

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.close()
        if self._renderer is not None:
            self._renderer.close()
