"""Compliant wall contact at the alignment-frame tip.

The wall is a vertical plane through ``p_W0`` with unit outward normal ``n_W`` (toward the
vehicle); the default faces -x_W. Penetration of the tip T is ``delta = n . (p_W0 - p_WT)``. The
foam gives a spring-damper normal force ``f_n = max(0, k delta + c delta')`` for ``delta > 0``,
and regularised Coulomb friction ``f_t = -mu f_n v_t / sqrt(|v_t|^2 + eps^2)`` opposes the
tangential tip velocity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
    """Spring-damper plus regularised-friction contact between the tip and a :class:`Wall`."""

    def __init__(
        self,
        wall: Wall,
        *,
        stiffness_n_m: float,
        damping_ns_m: float,
        friction: float,
        v_eps_m_s: float = 0.05,
    ) -> None:
        self.wall = wall
        self.n = wall.n_W
        self.p0 = np.array(wall.p_W0, dtype=float)
        self.k = stiffness_n_m
        self.c = damping_ns_m
        self.mu = friction
        self.eps2 = v_eps_m_s**2

    def penetration(self, p_WT: F64) -> float:
        """Delta [m] of the tip at ``p_WT`` (3,) in W; positive inside the wall."""
        n, p0 = self.n, self.p0
        return n[0] * (p0[0] - p_WT[0]) + n[1] * (p0[1] - p_WT[1]) + n[2] * (p0[2] - p_WT[2])

    def force_W(self, p_WT: F64, v_WT: F64) -> tuple[F64, float]:
        """Contact force on the vehicle at the tip.

        Args:
            p_WT: (3,) tip position in W [m].
            v_WT: (3,) tip velocity in W [m/s].

        Returns:
            f_C_W (3,) force on the vehicle in W [N], and the normal force f_n >= 0 [N].
        """
        delta = self.penetration(p_WT)
        if delta <= 0.0:
            return np.zeros(3), 0.0
        n = self.n
        vn = n[0] * v_WT[0] + n[1] * v_WT[1] + n[2] * v_WT[2]
        f_n = self.k * delta - self.c * vn  # delta' = -v_n
        if f_n <= 0.0:
            return np.zeros(3), 0.0
        vt = v_WT - vn * n
        scale = -self.mu * f_n / math.sqrt(vt[0] ** 2 + vt[1] ** 2 + vt[2] ** 2 + self.eps2)
        return f_n * n + scale * vt, f_n
