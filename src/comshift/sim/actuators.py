"""Actuator models of the plant: motors, tilt servo, lead-screw plate.

Each is discretised exactly (zero-order-hold command) at the physics step ``dt`` and holds its
own state. Commands are saturated here, as the hardware would.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]


class MotorBank:
    """Eight first-order motors: Omega' = (sat(Omega_cmd) - Omega) / tau_m.

    The command is saturated to [0, Omega_max] first.
    """

    def __init__(self, params: PlatformParams, dt: float, omega0: F64) -> None:
        self.omega_max = params.rotor.omega_max_rad_s
        self._decay = math.exp(-dt / params.rotor.time_constant_s)
        self.omega = np.array(omega0, dtype=float)  # (8,) [rad/s]
        self._cmd = np.empty(8)

    def step(self, omega_cmd: F64) -> F64:
        """Advance one step toward ``omega_cmd`` (8,) [rad/s]; returns the speeds (8,) [rad/s]."""
        np.clip(omega_cmd, 0.0, self.omega_max, out=self._cmd)
        # Omega <- cmd + (Omega - cmd) e^{-dt/tau}
        self.omega -= self._cmd
        self.omega *= self._decay
        self.omega += self._cmd
        return self.omega


class TiltServo:
    """Back-rotor tilt: first-order lag with a rate limit and the mechanical range."""

    def __init__(self, params: PlatformParams, dt: float, tilt0: float) -> None:
        self.lo, self.hi = params.tilt_range_rad
        self._gain = 1.0 - math.exp(-dt / params.tilt.time_constant_s)
        self._max_step = params.tilt.rate_limit_rad_s * dt
        self.angle = min(max(float(tilt0), self.lo), self.hi)  # [rad]

    def step(self, tilt_cmd: float) -> float:
        """Advance one step toward ``tilt_cmd`` [rad]; returns the tilt [rad]."""
        target = min(max(tilt_cmd, self.lo), self.hi)
        delta = (target - self.angle) * self._gain
        delta = min(max(delta, -self._max_step), self._max_step)
        self.angle += delta
        return self.angle


class PlateDrive:
    """Lead-screw plate: moves toward its target at most at ``plate.speed_m_s`` (rate limit).

    The mechanical travel is [0, L + L0 - l_S / 2]; the lead screw is self-locking, so the plate's
    own dynamics are neglected (as in the paper).
    """

    def __init__(self, params: PlatformParams, dt: float, l0: float) -> None:
        g = params.geometry
        self.hi = g.arm_x_m + g.frame_length_m - 0.5 * g.plate_length_m
        self._max_step = params.plate.speed_m_s * dt
        self.position = min(max(float(l0), 0.0), self.hi)  # [m]

    def step(self, l_cmd: float, speed_m_s: float | None = None, dt: float = 0.0) -> float:
        """Advance one step toward ``l_cmd`` [m]; ``speed_m_s`` with ``dt`` overrides the rate."""
        max_step = self._max_step if speed_m_s is None else speed_m_s * dt
        target = min(max(l_cmd, 0.0), self.hi)
        delta = min(max(target - self.position, -max_step), max_step)
        self.position += delta
        return self.position
