"""The video's side camera, checked geometrically (no OpenGL): rays through a pixel grid."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from comshift.params import load_params
from comshift.sim.contact import Wall
from comshift.sim.mujoco_model import build_mjcf
from comshift.sim.video import (
    CameraPose,
    camera_frame,
    first_hits,
    pixel_rays,
    plant_camera,
    project,
    wall_fraction,
    wall_surface,
)

W, H = 960, 540
#: The wall may cover at most this fraction of the frame.
WALL_MAX_FRACTION = 0.2


def scene(yaw_deg: float, gap_m: float):
    """Model and data: the vehicle at yaw ``yaw_deg`` facing a wall, its tip ``gap_m`` off it."""
    p = load_params()
    yaw = math.radians(yaw_deg)
    wall = Wall((1.0, 0.3, 0.0), yaw)
    b1 = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    p_WB = np.array(wall.p_W0) + gap_m * wall.n_W - p.tip_x_m * b1 + [0.0, 0.0, 1.0]
    m = mujoco.MjModel.from_xml_string(build_mjcf(p, wall=wall, p_WB0=tuple(p_WB)))
    d = mujoco.MjData(m)
    d.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    mujoco.mj_forward(m, d)
    return p, m, d, wall


def test_pinhole_puts_the_look_at_point_at_the_centre_and_is_right_handed():
    pose = CameraPose((1.0, 2.0, 1.0), 3.0, 90.0, -10.0)
    pos, fwd, right, up = camera_frame(pose)
    np.testing.assert_allclose(np.cross(right, up), -fwd, atol=1e-12)  # OpenGL: looks along -z
    np.testing.assert_allclose(pos + 3.0 * fwd, pose.lookat, atol=1e-12)
    uv = project(pose, 45.0, W, H, np.array([pose.lookat, np.add(pose.lookat, right),
                                             np.add(pose.lookat, up)]))
    np.testing.assert_allclose(uv[0], [W / 2, H / 2], atol=1e-9)
    assert uv[1, 0] > W / 2 and uv[2, 1] < H / 2  # right is right, up is up
    _, rays = pixel_rays(pose, 45.0, W, H, grid=(2, 2))
    # the four rays are symmetric about the view direction
    np.testing.assert_allclose(rays.sum(axis=0) / np.linalg.norm(rays.sum(axis=0)), fwd,
                               atol=1e-12)


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -90.0])
@pytest.mark.parametrize("gap_m", [0.0, 0.8])
def test_side_camera_frames_the_vehicle_and_the_contact_with_the_wall_aside(yaw_deg, gap_m):
    p, m, d, wall = scene(yaw_deg, gap_m)
    face, n = wall_surface(m, d)
    np.testing.assert_allclose(n, wall.n_W, atol=1e-9)
    assert float((face - np.array(wall.p_W0)) @ n) == pytest.approx(0.0, abs=1e-9)
    pose = plant_camera(m, d, p.tip_x_m)
    frac = wall_fraction(m, d, pose, W, H)
    assert 0.0 < frac < WALL_MAX_FRACTION  # the wall is in the picture, not filling it
    body = m.body("airframe").id
    R = d.xmat[body].reshape(3, 3)
    ends = np.array([d.xpos[body] + R @ [x, 0.0, 0.0] for x in (-p.geometry.arm_x_m, 0.0,
                                                                 p.tip_x_m)])
    uv = project(pose, float(m.vis.global_.fovy), W, H, ends)
    assert np.all((uv[:, 0] > 0.1 * W) & (uv[:, 0] < 0.9 * W)), uv
    assert np.all((uv[:, 1] > 0.1 * H) & (uv[:, 1] < 0.9 * H)), uv
    assert uv[2, 0] > uv[0, 0]  # seen from the side: the tip to the right of the back arm
    # nothing of the wall stands between the camera and the vehicle
    pos = camera_frame(pose)[0]
    rays = (ends - pos) / np.linalg.norm(ends - pos, axis=1, keepdims=True)
    dist = np.zeros(1)
    for r, e in zip(rays, ends, strict=True):
        gid = np.zeros(1, dtype=np.int32)
        dist = mujoco.mj_ray(m, d, pos, r, np.array([1, 1, 0, 0, 0, 0], np.uint8), 1, -1, gid)
        assert gid[0] != m.geom("wall").id or dist > np.linalg.norm(e - pos) - 0.02


def test_the_wall_fraction_sees_a_camera_behind_the_wall():
    """The old camera (tracking, azimuth -120 deg, 2.5 m) sat behind the wall: measured so."""
    _, m, d, _ = scene(0.0, 0.0)
    body = m.body("airframe").id
    old = CameraPose(tuple(d.xpos[body]), 2.5, -120.0, -20.0)
    assert wall_fraction(m, d, old, W, H) > 0.5
    pos, _, _, _ = camera_frame(old)
    ray = d.xpos[body] - pos
    hits = first_hits(m, d, pos, (ray / np.linalg.norm(ray))[None, :])
    assert hits[0] == m.geom("wall").id  # the vehicle is hidden
