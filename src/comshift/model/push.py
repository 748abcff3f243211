"""The static push relation: the impedance law's spring and the foam in series.

At a steady push on a wall the impedance law (paper eq. ``close_loop``) holds the body at
f = K_x e, e the position error along the wall normal, and the foam at the tip is pressed by
f = k x_f. The set-point depth dp (measured at the tip, the scenarios' ``dp_m``: how far the set
point lies inside the wall) is the sum of the two, dp = e + x_f, so

    f = K_x dp / (1 + K_x / k)        and        dp = f (1 / K_x + 1 / k).

This module is the one place where that relation is written; the report, the stability
analysis, the sweep's figures and the ``target_force`` alias use it. It ignores friction, the
tilt of the contact normal and the vehicle's pitch (docs/conventions.md, "Static push").
"""

from __future__ import annotations

import math
from typing import Any


def _check(name: str, value: float) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name} = {value!r}: must be a positive finite stiffness [N/m]")
    return v


def series_stiffness_n_m(k_x_n_m: float, k_foam_n_m: float) -> float:
    """Stiffness of the impedance spring and the foam in series, 1 / (1 / K_x + 1 / k) [N/m].

    Args:
        k_x_n_m: the impedance law's stiffness along the wall normal, K_x [N/m].
        k_foam_n_m: the foam's normal stiffness k [N/m].

    Raises:
        ValueError: a stiffness that is not positive and finite.
    """
    k_x, k = _check("K_x", k_x_n_m), _check("k_foam", k_foam_n_m)
    return k_x / (1.0 + k_x / k)


def static_push_force_n(dp_m: Any, k_x_n_m: float, k_foam_n_m: float) -> Any:
    """Steady push force f = K_x dp / (1 + K_x / k) [N] of a set-point depth.

    Args:
        dp_m: set-point depth at the tip [m], a scalar or an array of any shape.
        k_x_n_m: impedance stiffness K_x [N/m].
        k_foam_n_m: foam normal stiffness k [N/m].

    Returns:
        The force, of the shape of ``dp_m`` [N].
    """
    k_x, k = _check("K_x", k_x_n_m), _check("k_foam", k_foam_n_m)
    return k_x * dp_m / (1.0 + k_x / k)


def set_point_depth_m(force_n: Any, k_x_n_m: float, k_foam_n_m: float) -> Any:
    """The set-point depth dp = f (1 / K_x + 1 / k) [m] that holds a steady force f.

    The inverse of :func:`static_push_force_n`.

    Args:
        force_n: the steady push force [N], a scalar or an array of any shape.
        k_x_n_m: impedance stiffness K_x [N/m].
        k_foam_n_m: foam normal stiffness k [N/m].

    Returns:
        The depth, of the shape of ``force_n`` [m].
    """
    k_x, k = _check("K_x", k_x_n_m), _check("k_foam", k_foam_n_m)
    return force_n * (1.0 / k_x + 1.0 / k)


def push_stiffnesses(controller_params: Any, plant_params: Any,
                     wall_stiffness_n_m: float | None = None) -> tuple[float, float]:
    """(K_x, k) of a run: the controller's impedance stiffness and the plant's foam.

    Args:
        controller_params: the controller's :class:`~comshift.params.PlatformParams`
            (K_x = ``control.K_p[0]``).
        plant_params: the plant's parameters (k = ``contact.stiffness_n_m``).
        wall_stiffness_n_m: a scenario's ``wall.stiffness_n_m`` (replaces the plant's k), or None.
    """
    k = plant_params.contact.stiffness_n_m if wall_stiffness_n_m is None else wall_stiffness_n_m
    return float(controller_params.control.K_p[0]), float(k)
