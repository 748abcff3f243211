"""Sensor models: what the controller sees instead of the true state.

Each channel samples the true state at its own rate, adds white Gaussian noise and delivers the
sample ``latency_s`` later. Motion capture gives the pose of O_B; its velocity is estimated by
differencing consecutive mocap samples through a first-order low-pass filter. The gyro gives
w_WB_B; encoders give the tilt and the plate position; rotor-speed feedback gives Omega (8,).
Contact is a binary switch at the tip (the foam's contact sensor). ``ideal=True`` passes the true
state through unchanged. One seeded generator per suite makes runs reproducible.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from comshift.control.types import Estimate
from comshift.model.rotations import R_to_rpy, rpy_to_R
from comshift.params.schema import PlatformParams
from comshift.sim.reference import TrueState

F64 = NDArray[np.float64]


class _Channel:
    """Sample-and-delay line: samples at ``rate``, readable after ``latency``."""

    def __init__(self, rate_hz: float, latency_s: float, first: F64) -> None:
        self.period = 1.0 / rate_hz
        self.latency = latency_s
        self.next_t = 0.0
        self.queue: deque[tuple[float, F64]] = deque()
        self.value = np.array(first, dtype=float)  # last delivered value
        self.value_t = -math.inf  # sample time of the delivered value

    def due(self, t: float) -> bool:
        return t + 1e-12 >= self.next_t

    def push(self, t: float, value: F64) -> None:
        self.queue.append((t, value))
        self.next_t += self.period
        if self.next_t <= t:  # fell behind (coarse stepping): resynchronise
            self.next_t = t + self.period

    def deliver(self, t: float) -> bool:
        """Move every sample whose latency has passed to ``value``; True if one arrived."""
        arrived = False
        while self.queue and self.queue[0][0] + self.latency <= t + 1e-12:
            self.value_t, self.value = self.queue.popleft()
            arrived = True
        return arrived


@dataclass(frozen=True, slots=True)
class Readings:
    """Raw measurements beside the estimate (for observers and logs)."""

    omega_rad_s: F64  # (8,) rotor-speed feedback
    tilt_rad: float
    plate_l_m: float


class SensorSuite:
    """Mocap, gyro, rotor speed, tilt and plate encoders, and the tip contact switch.

    Args:
        params: the plant's parameters (sensor rates, noise, latency).
        seed: seed of the noise generator.
        ideal: pass the true state through (no noise, no delay, no sampling).
    """

    def __init__(self, params: PlatformParams, seed: int = 0, *, ideal: bool = False) -> None:
        self.ideal = ideal
        self.rng = np.random.default_rng(seed)
        s = params.sensors
        self.mocap = _Channel(s.mocap.rate_hz, s.mocap.latency_s, np.zeros(6))
        self.gyro = _Channel(s.gyro.rate_hz, s.gyro.latency_s, np.zeros(3))
        self.rotor = _Channel(s.rotor_speed.rate_hz, s.rotor_speed.latency_s, np.zeros(8))
        self.tilt = _Channel(s.tilt_encoder.rate_hz, s.tilt_encoder.latency_s, np.zeros(1))
        self.plate = _Channel(s.plate_encoder.rate_hz, s.plate_encoder.latency_s, np.zeros(1))
        self.sig_pos = s.mocap.pos_noise_m
        self.sig_att = math.radians(s.mocap.att_noise_deg)
        self.sig_gyro = s.gyro.noise
        self.sig_rotor = s.rotor_speed.noise
        self.sig_tilt = math.radians(s.tilt_encoder.noise)
        self.sig_plate = s.plate_encoder.noise
        self.fc = s.mocap.velocity_cutoff_hz
        self._v = np.zeros(3)
        self._prev_pose: tuple[float, F64] | None = None
        self._in_contact = False
        self._primed = False

    def _pose_sample(self, s: TrueState) -> F64:
        """(6,) noisy pose: p_WB plus noise, and the rpy of R_WB times a small random rotation."""
        dR = rpy_to_R(*(self.sig_att * self.rng.standard_normal(3)))
        return np.concatenate([s.p_WB + self.sig_pos * self.rng.standard_normal(3),
                               R_to_rpy(s.R_WB @ dR)])

    def sample(self, s: TrueState) -> None:
        """Sample every channel that is due at ``s.t``; call after every physics step."""
        if self.ideal:
            return
        t, rng = s.t, self.rng
        if not self._primed:  # the first estimate must not start from zeros
            self._prime(s)
        if self.mocap.due(t):
            self.mocap.push(t, self._pose_sample(s))
        if self.gyro.due(t):
            self.gyro.push(t, s.w_WB_B + self.sig_gyro * rng.standard_normal(3))
        if self.rotor.due(t):
            self.rotor.push(t, np.maximum(s.omega + self.sig_rotor * rng.standard_normal(8), 0))
        if self.tilt.due(t):
            self.tilt.push(t, np.array([s.tilt_rad + self.sig_tilt * rng.standard_normal()]))
        if self.plate.due(t):
            self.plate.push(t, np.array([s.plate_l_m + self.sig_plate * rng.standard_normal()]))
        self._in_contact = s.in_contact
        for ch in (self.gyro, self.rotor, self.tilt, self.plate):
            ch.deliver(t)
        if self.mocap.deliver(t):
            self._update_velocity()

    def _prime(self, s: TrueState) -> None:
        pose = np.concatenate([s.p_WB, R_to_rpy(s.R_WB)])
        self.mocap.value, self.mocap.value_t = pose, s.t - self.mocap.latency
        self._prev_pose = (self.mocap.value_t, pose[:3].copy())
        self._v = s.v_WB_W.copy()
        self.gyro.value = s.w_WB_B.copy()
        self.rotor.value = s.omega.copy()
        self.tilt.value = np.array([s.tilt_rad])
        self.plate.value = np.array([s.plate_l_m])
        self._primed = True

    def _update_velocity(self) -> None:
        t, pose = self.mocap.value_t, self.mocap.value
        if self._prev_pose is not None and t > self._prev_pose[0]:
            dt = t - self._prev_pose[0]
            v_raw = (pose[:3] - self._prev_pose[1]) / dt
            a = 1.0 - math.exp(-2.0 * math.pi * self.fc * dt)
            self._v += a * (v_raw - self._v)
        self._prev_pose = (t, pose[:3].copy())

    def estimate(self, s: TrueState) -> Estimate:
        """The controller's estimate at ``s.t`` (true state when ideal)."""
        if self.ideal:
            return Estimate(p_WB=s.p_WB.copy(), v_WB_W=s.v_WB_W.copy(), R_WB=s.R_WB.copy(),
                            w_WB_B=s.w_WB_B.copy(), tilt_rad=s.tilt_rad, plate_l_m=s.plate_l_m,
                            in_contact=s.in_contact)
        if not self._primed:
            self._prime(s)
        pose = self.mocap.value
        return Estimate(p_WB=pose[:3].copy(), v_WB_W=self._v.copy(), R_WB=rpy_to_R(*pose[3:]),
                        w_WB_B=self.gyro.value.copy(), tilt_rad=float(self.tilt.value[0]),
                        plate_l_m=float(self.plate.value[0]), in_contact=self._in_contact)

    def readings(self, s: TrueState) -> Readings:
        """Raw rotor-speed, tilt and plate readings (true values when ideal)."""
        if self.ideal:
            return Readings(s.omega.copy(), s.tilt_rad, s.plate_l_m)
        return Readings(self.rotor.value.copy(), float(self.tilt.value[0]),
                        float(self.plate.value[0]))
