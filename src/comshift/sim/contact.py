"""The wall and the foam's contact values at the alignment-frame tip.

The wall is a vertical plane through ``p_W0`` with unit outward normal ``n_W`` (toward the
vehicle); the default faces -x_W. The force law (spring-damper foam at one or four contact
points, stick-slip or regularised Coulomb friction) is the reference plant's kernel
:func:`comshift.sim.reference.contact_wrench`; MuJoCo models the same foam with slide joints
(:mod:`comshift.sim.mujoco_model`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Wall:
    """A vertical wall: the point ``p_W0`` (3,) [m] on it and its yaw [rad].

    Yaw 0 means the wall faces -x_W (the vehicle at yaw 0 pushes along +x_W).
    """

    p_W0: tuple[float, float, float]
    yaw_rad: float = 0.0

    @property
    def n_W(self) -> F64:
        """(3,) unit outward normal (toward the vehicle)."""
        return np.array([-math.cos(self.yaw_rad), -math.sin(self.yaw_rad), 0.0])


class WallContact:
    """The wall and the foam's values for the reference plant (no force law of its own).

    Args:
        wall: the wall.
        stiffness_n_m: foam stiffness k [N/m].
        damping_ns_m: foam damping c [N s/m].
        friction: Coulomb friction coefficient mu [-].
        v_eps_m_s: friction regularisation speed v_eps [m/s] (``foam.friction_model:
            regularised`` only).
    """

    __slots__ = ("c", "k", "mu", "v_eps", "wall")

    def __init__(self, wall: Wall, *, stiffness_n_m: float, damping_ns_m: float,
                 friction: float, v_eps_m_s: float = 0.05) -> None:
        self.wall = wall
        self.k = float(stiffness_n_m)
        self.c = float(damping_ns_m)
        self.mu = float(friction)
        self.v_eps = float(v_eps_m_s)

    def __repr__(self) -> str:
        return (f"WallContact({self.wall}, stiffness_n_m={self.k}, damping_ns_m={self.c}, "
                f"friction={self.mu}, v_eps_m_s={self.v_eps})")


def contact_points(params: PlatformParams) -> F64:
    """p_BC: (n, 3) the foam's contact points in B [m] (1 point at the tip or 4 of a patch).

    The tip is p_BT = (L + L0, 0, z_T) (z_T = ``vertical.tip_z_m``, 0 in the paper); a patch of
    side s = ``foam.patch_span_m`` > 0 puts four points at p_BT + (0, +-h, +-h): h = s/2 (its
    corners, ``foam.patch_model: corners``) or h = s / (2 sqrt 3) (``uniform``: the 2-point
    Gauss rule in y and z, exact for the second moments of a uniform pad, so its tilt stiffness
    is k s^2 / 12 and its twist stiffness k_s s^2 / 6; the corners give k s^2 / 4, k_s s^2 / 2).
    """
    p_BT = np.array([params.tip_x_m, 0.0, params.vertical.tip_z_m])
    s = params.foam.patch_span_m
    if s == 0.0:
        return p_BT[None, :]
    h = 0.5 * s if params.foam.patch_model == "corners" else s / (2.0 * math.sqrt(3.0))
    return p_BT + np.array([[0.0, y, z] for y in (h, -h) for z in (h, -h)])
