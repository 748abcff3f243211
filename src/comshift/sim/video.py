"""Offscreen rendering of MuJoCo runs to MP4, and the interactive viewer.

The video's camera looks at the vehicle from the side, along the wall's surface (its view
direction is the wall's tangent, so the wall is seen edge-on at the right of the frame, the
vehicle's contact tip touching it) and follows the vehicle, centred between O_B and the tip.
Without a wall it looks along the initial heading's left (+y_B at yaw 0). The camera's geometry
is plain functions (:func:`side_camera`, :func:`camera_frame`, :func:`project`), so it is checked
without OpenGL: :func:`wall_fraction` casts a ray per pixel of a coarse grid with ``mj_ray``.

Rendering needs an OpenGL back end: ``MUJOCO_GL=egl`` (GPU or Mesa EGL) or ``MUJOCO_GL=osmesa``
(software; Debian package ``libosmesa6``). MP4 encoding uses ``imageio`` with its bundled ffmpeg
(``pip install 'comshift[video]'``).
"""

from __future__ import annotations

import functools
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from comshift.errors import ComshiftInputError

F64 = NDArray[np.float64]

#: Distance of the side camera from the point it looks at [m] (beyond the wall's 2 m half-width).
SIDE_DISTANCE_M = 3.2
#: Its elevation (negative: looking down) [deg].
SIDE_ELEVATION_DEG = -10.0
#: The camera looks at O_B + this fraction of the tip offset (L + L0) along x_B.
LOOKAT_TIP_FRACTION = 0.5
#: The camera sits this far in front of the wall's surface [m]: the wall is seen at a grazing
#: angle, a thin band right of the contact, instead of filling the frame.
WALL_MARGIN_M = 0.05
#: Visual geom groups the camera draws and the rays see (0: scene, 1: vehicle visuals).
VISUAL_GROUPS = (0, 1)


@dataclass(frozen=True)
class CameraPose:
    """A free MuJoCo camera (``mjCAMERA_FREE``).

    Attributes:
        lookat: (3,) the point looked at, in W [m].
        distance_m: distance from the camera to ``lookat`` [m].
        azimuth_deg: heading of the view direction about z_W [deg] (MuJoCo's convention).
        elevation_deg: elevation of the view direction [deg] (negative: down).
    """

    lookat: tuple[float, float, float]
    distance_m: float
    azimuth_deg: float
    elevation_deg: float


def side_camera(p_WB: F64, yaw_rad: float, tip_x_m: float,
                wall: tuple[F64, F64] | None = None) -> CameraPose:
    """The side camera for a vehicle at ``p_WB`` with heading ``yaw_rad``.

    It looks at c = O_B + f (L + L0) b1(yaw) (f = :data:`LOOKAT_TIP_FRACTION`) from
    :data:`SIDE_DISTANCE_M`. Without a wall the view is horizontal-left of the heading
    (b2 = (-sin yaw, cos yaw, 0)), the nose to the right. With a wall it looks along the wall's
    tangent t = n x e3 (the wall to the right of the frame), turned away from the wall by the
    angle b with sin b = (s_c - m) / (D cos el) that puts the camera :data:`WALL_MARGIN_M` (m) in
    front of the surface (s_c: c's distance in front of it).

    Args:
        p_WB: (3,) O_B in W [m].
        yaw_rad: the vehicle's yaw [rad].
        tip_x_m: L + L0 [m].
        wall: (a point of the wall's surface (3,), its outward unit normal n_W (3,)) in W, or None.
    """
    b1 = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    c = np.asarray(p_WB, dtype=float) + LOOKAT_TIP_FRACTION * tip_x_m * b1
    el = math.radians(SIDE_ELEVATION_DEG)
    if wall is None:
        h = np.array([-b1[1], b1[0], 0.0])
    else:
        p_face, n = np.asarray(wall[0], dtype=float), np.asarray(wall[1], dtype=float)
        t = np.cross(n, [0.0, 0.0, 1.0])
        t /= np.linalg.norm(t)
        s_c = float((c - p_face) @ n)
        sin_b = float(np.clip((s_c - WALL_MARGIN_M) / (SIDE_DISTANCE_M * math.cos(el)), -0.9,
                              0.9))
        h = math.sqrt(1.0 - sin_b**2) * t + sin_b * n
    return CameraPose((float(c[0]), float(c[1]), float(c[2])), SIDE_DISTANCE_M,
                      math.degrees(math.atan2(h[1], h[0])), SIDE_ELEVATION_DEG)


def camera_frame(pose: CameraPose) -> tuple[F64, F64, F64, F64]:
    """(position, forward, right, up) of a free camera, each (3,) in W (MuJoCo's mjv_camera)."""
    az, el = math.radians(pose.azimuth_deg), math.radians(pose.elevation_deg)
    fwd = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    up = np.array([-math.sin(el) * math.cos(az), -math.sin(el) * math.sin(az), math.cos(el)])
    right = np.cross(fwd, up)
    return np.asarray(pose.lookat) - pose.distance_m * fwd, fwd, right, up


def project(pose: CameraPose, fovy_deg: float, width: int, height: int, p_W: F64) -> F64:
    """(n, 2) pixel coordinates (column from the left, row from the top) of points (n, 3) in W.

    A pinhole with MuJoCo's vertical field of view ``fovy_deg``; points behind the camera get NaN.
    """
    pos, fwd, right, up = camera_frame(pose)
    d = np.atleast_2d(np.asarray(p_W, dtype=float)) - pos
    z = d @ fwd
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(z > 0, 0.5 * width + f * (d @ right) / z, np.nan)
        v = np.where(z > 0, 0.5 * height - f * (d @ up) / z, np.nan)
    return np.stack([u, v], axis=1)


def pixel_rays(pose: CameraPose, fovy_deg: float, width: int, height: int,
               grid: tuple[int, int] = (64, 36)) -> tuple[F64, F64]:
    """The camera's position (3,) and unit rays (grid_w * grid_h, 3) through a grid of pixels."""
    pos, fwd, right, up = camera_frame(pose)
    f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2)
    u = (np.arange(grid[0]) + 0.5) / grid[0] * width - 0.5 * width
    v = (np.arange(grid[1]) + 0.5) / grid[1] * height - 0.5 * height
    uu, vv = np.meshgrid(u, v)
    rays = f * fwd + uu.reshape(-1, 1) * right - vv.reshape(-1, 1) * up
    return pos, rays / np.linalg.norm(rays, axis=1, keepdims=True)


def first_hits(model: Any, data: Any, pos: F64, rays: F64) -> NDArray[np.int64]:
    """Geom id first hit by each ray (-1: none), seeing only :data:`VISUAL_GROUPS`."""
    import mujoco

    group = np.zeros(6, dtype=np.uint8)
    group[list(VISUAL_GROUPS)] = 1
    out = np.full(len(rays), -1, dtype=np.int64)
    gid = np.zeros(1, dtype=np.int32)
    for k, r in enumerate(rays):
        if mujoco.mj_ray(model, data, pos, r, group, 1, -1, gid) >= 0:
            out[k] = int(gid[0])
    return out


def wall_fraction(model: Any, data: Any, pose: CameraPose, width: int, height: int) -> float:
    """Fraction of the image the wall covers (rays through a 64 x 36 pixel grid)."""
    pos, rays = pixel_rays(pose, float(model.vis.global_.fovy), width, height)
    return float(np.mean(first_hits(model, data, pos, rays) == model.geom("wall").id))


def wall_surface(model: Any, data: Any) -> tuple[F64, F64] | None:
    """(a point of the surface (3,), outward normal n_W (3,)) of the model's wall box, or None.

    The generated box (:mod:`comshift.sim.mujoco_model`) has its x axis along -n_W and its face
    half a thickness from its centre.
    """
    try:
        g = model.geom("wall").id
    except KeyError:
        return None
    R = data.geom_xmat[g].reshape(3, 3)
    n = -R[:, 0]
    return data.geom_xpos[g] + model.geom_size[g][0] * n, n


def plant_camera(model: Any, data: Any, tip_x_m: float) -> CameraPose:
    """The side camera (:func:`side_camera`) for the MuJoCo plant's current state."""
    body = model.body("airframe").id
    R = data.xmat[body].reshape(3, 3)
    return side_camera(data.xpos[body], math.atan2(R[1, 0], R[0, 0]), tip_x_m,
                       wall_surface(model, data))


@functools.cache
def gl_unavailable_reason() -> str | None:
    """None if an offscreen MuJoCo renderer can be created here, else why not.

    Probed once per process (MuJoCo picks its GL backend once, from ``MUJOCO_GL``, and GLFW
    aborts the process when it is initialised a second time after a failure). With the default
    backend (GLFW) and no display, it answers without trying.
    """
    backend = os.environ.get("MUJOCO_GL", "")
    if backend in ("", "glfw") and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("no OpenGL for offscreen rendering: no display and MUJOCO_GL is not set "
                "(set MUJOCO_GL=egl, or MUJOCO_GL=osmesa with libosmesa6)")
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
            self._cam.type = mujoco.mjtCamera.mjCAMERA_FREE
            self._opt = mujoco.MjvOption()
            self._opt.geomgroup[:] = 0
            self._opt.geomgroup[list(VISUAL_GROUPS)] = 1
        pose = plant_camera(plant.model, plant.data, plant.params.tip_x_m)
        self._cam.lookat[:] = pose.lookat
        self._cam.distance, self._cam.azimuth = pose.distance_m, pose.azimuth_deg
        self._cam.elevation = pose.elevation_deg
        self._renderer.update_scene(plant.data, self._cam, self._opt)
        self._writer.append_data(self._renderer.render())
        self.frames += 1
        self._next += self.period

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.close()
        if self._renderer is not None:
            self._renderer.close()
