"""Planar wrench analysis of the paper's design motivation (eqs. `force_com`..`force_com3`).

A planar H-frame with a fixed front rotor (thrust T1) and a tilting back rotor (thrust T2) pushes a
vertical wall through a rigid link. With the CoM at distance l1 behind the front rotor and l2 in
front of the back rotor, r_l = l1 / (l1 + l2) in [0, 1], and in equilibrium

    f_g = G0 r_l              (vertical part of T2),
    T1  = G0 (1 - r_l),
    f_c = sqrt(T2^2 - f_g^2)  (horizontal part of T2 = contact force),

with f_c = 0 once f_g would exceed T2, i.e. for r_l >= T2 / G0 (the back rotor can no longer carry
its share of the weight, let alone push). Torque balance about the CoM is T1 l1 = f_g l2.

For the octocopter, r_l = (L - d) / (2 L) with the CoM offset d along +x_B
(docs/conventions.md, erratum 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.errors import ComshiftInputError

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class WrenchAnalysis:
    """Forces of the planar model on a grid of r_l.

    Attributes:
        r_l: (n,) CoM ratio l1 / (l1 + l2), increasing, in [0, 1] [-].
        f_g_n: (n,) vertical component of the back thrust, G0 r_l [N].
        t1_n: (n,) front thrust, G0 (1 - r_l) [N].
        f_c_n: (n,) contact (push) force, sqrt(T2^2 - f_g^2), 0 for r_l >= T2/G0 [N].
        l1_m: (n,) CoM to front rotor, r_l (l1 + l2) [m].
        l2_m: (n,) CoM to back rotor, (1 - r_l) (l1 + l2) [m].
        g0_n: weight G0 [N].
        t2_n: back-rotor thrust T2 [N].
        spacing_m: rotor spacing l1 + l2 [m].
        r_l_critical: T2 / G0 where f_c reaches 0, or None when T2 >= G0 (never in [0, 1)).
    """

    r_l: F64
    f_g_n: F64
    t1_n: F64
    f_c_n: F64
    l1_m: F64
    l2_m: F64
    g0_n: float
    t2_n: float
    spacing_m: float
    r_l_critical: float | None

    def rows(self) -> list[dict[str, float]]:
        """One JSON-ready dict per grid point: keys r_l, f_g_N, T1_N, f_c_N."""
        return [
            {"r_l": float(r), "f_g_N": float(g), "T1_N": float(t), "f_c_N": float(c)}
            for r, g, t, c in zip(self.r_l, self.f_g_n, self.t1_n, self.f_c_n, strict=True)
        ]

    def inputs(self) -> dict[str, Any]:
        """The analysis inputs and the critical ratio, JSON-ready."""
        return {
            "g0_N": self.g0_n,
            "t2_N": self.t2_n,
            "spacing_m": self.spacing_m,
            "r_l_critical": self.r_l_critical,
        }


def critical_ratio(g0_n: float, t2_n: float) -> float | None:
    """r_l = T2 / G0 at which f_c reaches zero; None if T2 >= G0 (f_c > 0 on [0, 1)).

    Args:
        g0_n: weight G0 [N], > 0.
        t2_n: back-rotor thrust T2 [N], > 0.
    """
    r = t2_n / g0_n
    return r if r < 1.0 else None


def ratio_grid(points: int, r_critical: float | None) -> F64:
    """(n,) evenly spaced r_l on [0, 1] with ``r_critical`` included exactly.

    Args:
        points: number of evenly spaced points, >= 2.
        r_critical: ratio to insert (replaces a grid point within 1e-12), or None.

    Returns:
        Sorted grid of ``points`` or ``points + 1`` values [-].
    """
    grid = np.linspace(0.0, 1.0, points)
    if r_critical is None:
        return grid
    near = np.abs(grid - r_critical) < 1e-12
    if near.any():
        grid[np.argmax(near)] = r_critical
        return grid
    return np.sort(np.append(grid, r_critical))


def planar_push_force(t2_n: float, f_g_n: ArrayLike) -> F64:
    """f_c = sqrt(T2^2 - f_g^2), 0 where f_g >= T2 (eq. `force_com3`).

    Args:
        t2_n: back-rotor thrust T2 [N].
        f_g_n: (...) vertical share of T2 that balances weight [N].

    Returns:
        (...) push force [N].
    """
    f_g = np.asarray(f_g_n, dtype=float)
    return np.where(f_g < t2_n, np.sqrt(np.maximum(t2_n**2 - f_g**2, 0.0)), 0.0)


def ratio_from_offset(d_m: ArrayLike, L: float) -> F64:
    """r_l = (L - d) / (2 L) for CoM offset d along +x_B [m] and half-spacing L [m]."""
    return (L - np.asarray(d_m, dtype=float)) / (2.0 * L)


def _check_inputs(g0_n: float, t2_n: float, spacing_m: float, points: int) -> None:
    """Raise a one-line :class:`ComshiftInputError` for a non-physical input."""
    for name, v in (("G0", g0_n), ("T2", t2_n), ("spacing l1 + l2", spacing_m)):
        if not np.isfinite(v) or v <= 0.0:
            raise ComshiftInputError(f"{name} = {v}: must be a positive, finite number")
    if points < 2:
        raise ComshiftInputError(f"points = {points}: need at least 2 grid points")


def wrench_analysis(
    g0_n: float = 30.0, t2_n: float = 20.0, spacing_m: float = 0.27, points: int = 101
) -> WrenchAnalysis:
    """Evaluate eqs. `force_com`..`force_com3` on r_l in [0, 1].

    Args:
        g0_n: weight of the whole system G0 [N] (paper: 30 N).
        t2_n: back-rotor thrust T2 [N] (paper: 20 N).
        spacing_m: front-back rotor spacing l1 + l2 [m] (paper: 0.27 m).
        points: evenly spaced grid points; r_l = T2/G0 is added if it is not one of them.

    Returns:
        The forces on the grid.

    Raises:
        ComshiftInputError: G0, T2 or the spacing not positive, or fewer than 2 points.
    """
    _check_inputs(g0_n, t2_n, spacing_m, points)
    r_crit = critical_ratio(g0_n, t2_n)
    r = ratio_grid(points, r_crit)
    f_g = g0_n * r
    f_c = planar_push_force(t2_n, f_g)
    if r_crit is not None:
        f_c = np.where(r >= r_crit, 0.0, f_c)
    return WrenchAnalysis(
        r_l=r,
        f_g_n=f_g,
        t1_n=g0_n * (1.0 - r),
        f_c_n=f_c,
        l1_m=r * spacing_m,
        l2_m=(1.0 - r) * spacing_m,
        g0_n=float(g0_n),
        t2_n=float(t2_n),
        spacing_m=float(spacing_m),
        r_l_critical=r_crit,
    )
