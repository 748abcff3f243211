"""Checks before work: can the vehicle hover at every plate position, and what can it push?

:func:`vehicle_check` runs what ``comshift params check`` reports: the hover speeds of every
rotor (level hover, back rotors at a = 0, :func:`comshift.model.wrench.hover_speeds`) on a grid
of plate positions over [0, ``plate.operational_max_m``], against ``rotor.omega_max_rad_s``; and
the static push envelope (:func:`comshift.analysis.envelope.push_envelope`, frictionless, the
rotor and tilt limits) over the same grid, with the set-point depth that holds each largest
force (:func:`comshift.model.push.set_point_depth_m`, the controller's K_x and the foam).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from comshift.model.push import set_point_depth_m
from comshift.model.wrench import hover_speeds
from comshift.params import PlatformParams

#: Plate positions of the check (the ends included).
CHECK_POINTS = 19


@dataclass(frozen=True)
class VehicleCheck:
    """What a vehicle can do before any run.

    Attributes:
        plate_l_m: (n,) plate positions checked [m].
        hover_thrust_n: (n,) the largest rotor thrust level hover needs at each [N].
        hover_rotor: (n,) which rotor (1..8) needs it.
        thrust_max_n: one rotor's thrust limit k_t Omega_max^2 [N].
        f_max_n: (n,) largest steady frictionless push at each plate position [N] (NaN: none).
        dp_max_m: (n,) the set-point depth that holds it, f_max (1 / K_x + 1 / k) [m].
    """

    plate_l_m: np.ndarray
    hover_thrust_n: np.ndarray
    hover_rotor: np.ndarray
    thrust_max_n: float
    f_max_n: np.ndarray
    dp_max_m: np.ndarray

    @property
    def hovers(self) -> bool:
        """Whether level hover needs at most the thrust limit at every plate position."""
        return bool(np.all(self.hover_thrust_n <= self.thrust_max_n * (1.0 + 1e-9)))

    @property
    def worst(self) -> int:
        """Index of the plate position whose hover needs the most thrust."""
        return int(np.argmax(self.hover_thrust_n))


def vehicle_check(params: PlatformParams, points: int = CHECK_POINTS) -> VehicleCheck:
    """Hover need and push envelope of ``params`` on ``points`` plate positions."""
    from comshift.analysis.envelope import plate_grid, push_envelope

    ls = plate_grid(params, points)
    need, which = [], []
    for l_m in ls:
        om = np.asarray(hover_speeds(params, float(l_m)), dtype=float)
        t = params.rotor.k_t * np.where(np.isfinite(om), om, np.inf) ** 2
        need.append(float(t.max()))
        which.append(int(np.argmax(t)) + 1)
    env = push_envelope(params, plate_l_m=ls)
    f = np.array([p.f_max_n for p in env.points], dtype=float)
    dp = set_point_depth_m(f, params.control.K_p[0], params.contact.stiffness_n_m)
    return VehicleCheck(ls, np.array(need), np.array(which), params.thrust_max_n, f, dp)
