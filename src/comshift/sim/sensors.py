"""Sensor models: what the controller sees instead of the true state.

Each channel samples the true state (:data:`comshift.sim.state.TRUTH`) at its own rate, adds white
Gaussian noise and delivers the sample ``latency_s`` later. Motion capture gives the pose of O_B
(position, and the roll-pitch-yaw of R_WB times a small random rotation); its velocity is
estimated by differencing consecutive delivered mocap samples through a first-order low-pass
filter, ``v <- v + (1 - e^{-2 pi f_c dt}) ((p - p_prev) / dt - v)``. The gyro gives w_WB_B;
encoders give the tilt and the plate position; rotor-speed feedback gives Omega (8,), clipped at
0. Contact is a binary switch at the tip (the foam's contact sensor), without delay. An ideal suite
passes the true state through unchanged.

Written once over packed rows (:mod:`comshift.rows`) and run compiled or interpreted
(:mod:`comshift.jit`):

* :data:`SENSOR_CONFIG` from :func:`sensor_config`: rates, latencies, noise, and the layout of
  the state row, whose delay lines are sized from the latencies when the configuration is built
  (``ceil(latency x rate) + 2`` samples per channel, so any latency fits);
* the state row from :func:`sensor_state`: the fixed part :data:`SENSOR_STATE`, then one block
  per channel: :data:`CHANNEL` (schedule and ring indices), the delivered value (dim slots) and a
  ring of ``capacity`` entries (sample time, value);
* the noise: standard normals in a pre-drawn buffer, consumed from the state's ``cursor`` in a
  fixed order (per physics step: mocap attitude 3, mocap position 3, gyro 3, rotor speeds 8, tilt
  1, plate 1, each channel only when due; at most :data:`NOISE_PER_STEP`). Drawing a block from a
  NumPy ``Generator`` gives the same numbers as drawing them one at a time, so a seed gives the
  same run however the buffer is refilled.

:func:`sensors_sample` runs after every physics step, :func:`sensors_estimate` writes the
controller's :data:`~comshift.control.types.ESTIMATE` row, :func:`readings` the raw rotor-speed,
tilt and plate readings. :class:`SensorSuite` is a thin stateful wrapper over them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from comshift.control.types import ESTIMATE, Estimate
from comshift.jit import ijit, jit
from comshift.model.rotations import R_to_rpy_into, rpy_to_R_into
from comshift.params.schema import PlatformParams
from comshift.rows import Field, row
from comshift.sim.state import TRUTH, TrueState

F64 = NDArray[np.float64]

#: Standard normals one physics step may consume at most.
NOISE_PER_STEP = 19
#: Channel indices, in sampling order, and the number of values each carries.
MOCAP, GYRO, ROTOR, TILT, PLATE = range(5)
CH_DIMS = (6, 3, 8, 1, 1)
_NAMES = ("mocap", "gyro", "rotor_speed", "tilt_encoder", "plate_encoder")

#: Configuration of a sensor suite, built from parameters by :func:`sensor_config`.
SENSOR_CONFIG = row(
    "sensor configuration",
    Field("ideal", 1, "0/1", "", "pass the true state through"),
    Field("period", 5, "s", "", "sample period of mocap, gyro, rotor, tilt, plate"),
    Field("latency", 5, "s", "", "transport delay of each channel"),
    Field("sig_pos", 1, "m", "W", "mocap position noise (1 sigma)"),
    Field("sig_att", 1, "rad", "B", "mocap attitude noise (1 sigma, per rpy angle)"),
    Field("sig_gyro", 1, "rad/s", "B", "gyro noise (1 sigma)"),
    Field("sig_rotor", 1, "rad/s", "", "rotor-speed noise (1 sigma)"),
    Field("sig_tilt", 1, "rad", "B", "tilt encoder noise (1 sigma)"),
    Field("sig_plate", 1, "m", "B", "plate encoder noise (1 sigma)"),
    Field("f_c", 1, "Hz", "", "cut-off of the mocap velocity low-pass"),
    Field("capacity", 5, "-", "", "samples each delay line holds, ceil(latency x rate) + 2"),
    Field("base", 5, "-", "", "offset of each channel's block in the state row"),
    Field("state_size", 1, "-", "", "length of the state row"),
    Field("fault_mocap", 1, "-", "", "injected mocap fault: 0 none, 1 dropout, 2 freeze "
          "(written by comshift.sim.faults)"),
    Field("fault_latency", 1, "s", "", "injected extra mocap latency (comshift.sim.faults)"),
    Field("fault_gyro_bias", 3, "rad/s", "B", "injected gyro bias (comshift.sim.faults)"),
)
#: Values of ``fault_mocap``.
MOCAP_OK, MOCAP_DROPOUT, MOCAP_FREEZE = 0, 1, 2

#: Fixed part of a sensor state row; the channel blocks follow it.
SENSOR_STATE = row(
    "sensor state",
    Field("v_WB_W", 3, "m/s", "W", "velocity estimate (low-passed mocap differences)"),
    Field("has_prev", 1, "0/1", "", "a previous mocap position is held"),
    Field("prev_t", 1, "s", "", "sample time of the previous mocap position"),
    Field("prev_p", 3, "m", "W", "previous mocap position"),
    Field("contact", 1, "0/1", "", "tip contact switch"),
    Field("primed", 1, "0/1", "", "the delivered values were started from the true state"),
    Field("cursor", 1, "-", "", "index of the next standard normal in the noise buffer"),
    Field("wk", 32, "", "", "scratch, not state: values 8, dR 9, pose 6, R dR 9"),
)

#: Head of one channel block; then the delivered value (dim), then the ring of
#: capacity x (1 + dim) entries (sample time, value).
CHANNEL = row(
    "sensor channel",
    Field("next_t", 1, "s", "", "time the next sample is due"),
    Field("value_t", 1, "s", "", "sample time of the delivered value"),
    Field("head", 1, "-", "", "ring index of the oldest sample in flight"),
    Field("count", 1, "-", "", "samples in flight"),
)

_C, _S, _H = SENSOR_CONFIG.ix, SENSOR_STATE.ix, CHANNEL.ix
_T, _E = TRUTH.ix, ESTIMATE.ix
_V = _H.SIZE  # offset of the delivered value in a channel block
_WK = _S.wk


def channel_capacity(rate_hz: float, latency_s: float) -> int:
    """Samples a delay line must hold: ``ceil(latency x rate) + 2``.

    At most ``floor(latency x rate) + 1`` samples wait for delivery after a physics step, and
    one more is pushed before the next delivery.
    """
    return math.ceil(latency_s * rate_hz) + 2


def sensor_config(params: PlatformParams, ideal: bool = False,
                  extra_mocap_latency_s: float = 0.0) -> F64:
    """The configuration row (:data:`SENSOR_CONFIG`) of the sensors of ``params``.

    The delay lines are sized here (any latency fits); :func:`sensor_state` allocates them.

    Args:
        params: the plant's parameters (sensor rates, noise, latency).
        ideal: pass the true state through.
        extra_mocap_latency_s: the largest extra mocap latency a fault may inject [s] (the mocap
            delay line is sized for the sum).

    Returns:
        ``(SENSOR_CONFIG.size,)`` float64 row.
    """
    s = params.sensors
    chans = [getattr(s, name) for name in _NAMES]
    sc = SENSOR_CONFIG.zeros()
    caps = [channel_capacity(ch.rate_hz, ch.latency_s + (extra_mocap_latency_s if i == MOCAP
                                                          else 0.0))
            for i, ch in enumerate(chans)]
    base, k = [], SENSOR_STATE.size
    for n, cap in zip(CH_DIMS, caps, strict=True):
        base.append(k)
        k += CHANNEL.size + n + cap * (1 + n)
    SENSOR_CONFIG.pack(
        sc, ideal=float(ideal), period=[1.0 / ch.rate_hz for ch in chans],
        latency=[ch.latency_s for ch in chans], sig_pos=s.mocap.pos_noise_m,
        sig_att=math.radians(s.mocap.att_noise_deg), sig_gyro=s.gyro.noise,
        sig_rotor=s.rotor_speed.noise, sig_tilt=math.radians(s.tilt_encoder.noise),
        sig_plate=s.plate_encoder.noise, f_c=s.mocap.velocity_cutoff_hz, capacity=caps,
        base=base, state_size=k,
    )
    return sc


@jit
def noise_per_step(sc: np.ndarray) -> int:
    """Standard normals one physics step may consume: 0 for an ideal suite."""
    return 0 if sc[_C.ideal] != 0.0 else NOISE_PER_STEP


@jit
def noise_cursor(ss: np.ndarray) -> int:
    """Index of the next standard normal the suite reads in its noise buffer."""
    return int(ss[_S.cursor])


def reset_noise_cursor(ss: np.ndarray) -> None:
    """Point the suite at the start of a new noise buffer (after a refill)."""
    ss[_S.cursor] = 0.0


def sensor_state(config: F64) -> F64:
    """A new (unprimed) state row of the size ``config`` asks for."""
    return np.zeros(int(config[_C.state_size]))


# -------------------------------------------------------------------------------------------
# Kernels
# -------------------------------------------------------------------------------------------
@ijit
def _push(ss: np.ndarray, b: int, n: int, cap: int, period: float, t: float,
          vals: np.ndarray) -> None:
    """Append the sample (t, vals[:n]) to the ring of the channel at ``b``; schedule the next."""
    head, count = int(ss[b + _H.head]), int(ss[b + _H.count])
    e = b + _V + n + ((head + count) % cap) * (1 + n)
    ss[e] = t
    for i in range(n):
        ss[e + 1 + i] = vals[i]
    ss[b + _H.count] = count + 1
    nxt = ss[b + _H.next_t] + period
    if nxt <= t:  # fell behind (coarse stepping): resynchronise
        nxt = t + period
    ss[b + _H.next_t] = nxt


@ijit
def _deliver(ss: np.ndarray, b: int, n: int, cap: int, latency: float, t: float) -> bool:
    """Move every sample whose latency has passed at ``t`` to the value; True if one arrived."""
    arrived = False
    while ss[b + _H.count] > 0:
        head = int(ss[b + _H.head])
        e = b + _V + n + head * (1 + n)
        if not ss[e] + latency <= t + 1e-12:
            break
        ss[b + _H.value_t] = ss[e]
        for i in range(n):
            ss[b + _V + i] = ss[e + 1 + i]
        ss[b + _H.head] = (head + 1) % cap
        ss[b + _H.count] -= 1
        arrived = True
    return arrived


@ijit
def _base(sc: np.ndarray, ch: int) -> int:
    return int(sc[_C.base + ch])


@ijit
def _cap(sc: np.ndarray, ch: int) -> int:
    return int(sc[_C.capacity + ch])


@jit
def sensors_prime(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray) -> None:
    """Start every delivered value from the true state ``tr`` (the first estimate's source).

    Args:
        sc: :data:`SENSOR_CONFIG` row.
        ss: state row (:func:`sensor_state`), written.
        tr: ``TRUTH`` row.
    """
    b = _base(sc, MOCAP)
    for i in range(3):
        ss[b + _V + i] = tr[_T.p_WB + i]
    R_to_rpy_into(tr[_T.R_WB:_T.R_WB + 9], ss, b + _V + 3)
    ss[b + _H.value_t] = tr[_T.t] - sc[_C.latency + MOCAP]
    ss[_S.has_prev] = 1.0
    ss[_S.prev_t] = ss[b + _H.value_t]
    g = _base(sc, GYRO)
    for i in range(3):
        ss[_S.prev_p + i] = tr[_T.p_WB + i]
        ss[_S.v_WB_W + i] = tr[_T.v_WB_W + i]
        ss[g + _V + i] = tr[_T.w_WB_B + i]
    r = _base(sc, ROTOR)
    for i in range(8):
        ss[r + _V + i] = tr[_T.omega + i]
    ss[_base(sc, TILT) + _V] = tr[_T.tilt]
    ss[_base(sc, PLATE) + _V] = tr[_T.plate_l]
    ss[_S.primed] = 1.0


@jit
def sensors_sample(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, noise: np.ndarray) -> None:
    """Sample every channel due at tr's time and deliver what arrived; after every physics step.

    Args:
        sc: :data:`SENSOR_CONFIG` row.
        ss: state row (:func:`sensor_state`), updated.
        tr: ``TRUTH`` row after the step.
        noise: standard normals, consumed from ``ss[cursor]`` on (at most
            :data:`NOISE_PER_STEP`; the caller keeps enough behind the cursor).
    """
    if sc[_C.ideal] != 0.0:
        return
    t = tr[_T.t]
    if ss[_S.primed] == 0.0:
        sensors_prime(sc, ss, tr)
    k = int(ss[_S.cursor])
    vals = ss[_WK:_WK + 8]
    b = _base(sc, MOCAP)
    if t + 1e-12 >= ss[b + _H.next_t]:
        # pose: p + noise; rpy of R_WB dR with dR = R(noise roll, pitch, yaw)
        sa = sc[_C.sig_att]
        dR = ss[_WK + 8:_WK + 17]
        rpy_to_R_into(sa * noise[k], sa * noise[k + 1], sa * noise[k + 2], dR)
        sp = sc[_C.sig_pos]
        pose = ss[_WK + 17:_WK + 23]
        for i in range(3):
            pose[i] = tr[_T.p_WB + i] + sp * noise[k + 3 + i]
        k += 6
        mode = sc[_C.fault_mocap]
        if mode == MOCAP_DROPOUT:  # nothing sent: only the schedule moves on
            nxt = ss[b + _H.next_t] + sc[_C.period + MOCAP]
            ss[b + _H.next_t] = t + sc[_C.period + MOCAP] if nxt <= t else nxt
        else:
            if mode == MOCAP_FREEZE:  # fresh stamps, the last delivered pose
                for i in range(6):
                    pose[i] = ss[b + _V + i]
            else:
                RdR = ss[_WK + 23:_WK + 32]
                R = _T.R_WB
                for i in range(3):
                    for j in range(3):
                        RdR[3 * i + j] = (tr[R + 3 * i] * dR[0 + j] + tr[R + 3 * i + 1] * dR[3 + j]
                                          + tr[R + 3 * i + 2] * dR[6 + j])
                R_to_rpy_into(RdR, pose, 3)
            _push(ss, b, 6, _cap(sc, MOCAP), sc[_C.period + MOCAP], t, pose)
    b = _base(sc, GYRO)
    if t + 1e-12 >= ss[b + _H.next_t]:
        sg = sc[_C.sig_gyro]
        for i in range(3):
            vals[i] = tr[_T.w_WB_B + i] + sg * noise[k + i] + sc[_C.fault_gyro_bias + i]
        k += 3
        _push(ss, b, 3, _cap(sc, GYRO), sc[_C.period + GYRO], t, vals)
    b = _base(sc, ROTOR)
    if t + 1e-12 >= ss[b + _H.next_t]:
        sr = sc[_C.sig_rotor]
        for i in range(8):
            x = tr[_T.omega + i] + sr * noise[k + i]
            vals[i] = 0.0 if x < 0.0 else x  # np.maximum(x, 0), NaN propagating
        k += 8
        _push(ss, b, 8, _cap(sc, ROTOR), sc[_C.period + ROTOR], t, vals)
    b = _base(sc, TILT)
    if t + 1e-12 >= ss[b + _H.next_t]:
        vals[0] = tr[_T.tilt] + sc[_C.sig_tilt] * noise[k]
        k += 1
        _push(ss, b, 1, _cap(sc, TILT), sc[_C.period + TILT], t, vals)
    b = _base(sc, PLATE)
    if t + 1e-12 >= ss[b + _H.next_t]:
        vals[0] = tr[_T.plate_l] + sc[_C.sig_plate] * noise[k]
        k += 1
        _push(ss, b, 1, _cap(sc, PLATE), sc[_C.period + PLATE], t, vals)
    ss[_S.cursor] = k
    ss[_S.contact] = tr[_T.in_contact]
    _deliver(ss, _base(sc, GYRO), 3, _cap(sc, GYRO), sc[_C.latency + GYRO], t)
    _deliver(ss, _base(sc, ROTOR), 8, _cap(sc, ROTOR), sc[_C.latency + ROTOR], t)
    _deliver(ss, _base(sc, TILT), 1, _cap(sc, TILT), sc[_C.latency + TILT], t)
    _deliver(ss, _base(sc, PLATE), 1, _cap(sc, PLATE), sc[_C.latency + PLATE], t)
    b = _base(sc, MOCAP)
    if _deliver(ss, b, 6, _cap(sc, MOCAP), sc[_C.latency + MOCAP] + sc[_C.fault_latency], t):
        # velocity: first-order low-pass of the differenced delivered positions
        tv = ss[b + _H.value_t]
        if ss[_S.has_prev] != 0.0 and tv > ss[_S.prev_t]:
            dt = tv - ss[_S.prev_t]
            a = 1.0 - math.exp(-2.0 * math.pi * sc[_C.f_c] * dt)
            for i in range(3):
                v_raw = (ss[b + _V + i] - ss[_S.prev_p + i]) / dt
                ss[_S.v_WB_W + i] += a * (v_raw - ss[_S.v_WB_W + i])
        ss[_S.has_prev] = 1.0
        ss[_S.prev_t] = tv
        for i in range(3):
            ss[_S.prev_p + i] = ss[b + _V + i]


@ijit
def estimate_into(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, est: np.ndarray,
                  with_tilt: bool) -> None:
    """:func:`sensors_estimate`; ``with_tilt`` False leaves the ``tilt`` slot untouched."""
    if sc[_C.ideal] != 0.0:
        for i in range(3):
            est[_E.p_WB + i] = tr[_T.p_WB + i]
            est[_E.v_WB_W + i] = tr[_T.v_WB_W + i]
            est[_E.w_WB_B + i] = tr[_T.w_WB_B + i]
        for i in range(9):
            est[_E.R_WB + i] = tr[_T.R_WB + i]
        est[_E.plate_l] = tr[_T.plate_l]
        est[_E.in_contact] = tr[_T.in_contact]
        if with_tilt:
            est[_E.tilt] = tr[_T.tilt]
        return
    if ss[_S.primed] == 0.0:
        sensors_prime(sc, ss, tr)
    b = _base(sc, MOCAP) + _V
    g = _base(sc, GYRO) + _V
    for i in range(3):
        est[_E.p_WB + i] = ss[b + i]
        est[_E.v_WB_W + i] = ss[_S.v_WB_W + i]
        est[_E.w_WB_B + i] = ss[g + i]
    R = ss[_WK + 8:_WK + 17]
    rpy_to_R_into(ss[b + 3], ss[b + 4], ss[b + 5], R)
    for i in range(9):
        est[_E.R_WB + i] = R[i]
    est[_E.plate_l] = ss[_base(sc, PLATE) + _V]
    est[_E.in_contact] = ss[_S.contact]
    if with_tilt:
        est[_E.tilt] = ss[_base(sc, TILT) + _V]


@jit
def sensors_estimate(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, est: np.ndarray) -> None:
    """The controller's estimate at tr's time into ``est`` (the true state when ideal).

    Args:
        sc: :data:`SENSOR_CONFIG` row.
        ss: state row (primed from ``tr`` on the first call).
        tr: ``TRUTH`` row.
        est: :data:`~comshift.control.types.ESTIMATE` row, written: the delivered mocap pose
            (R_WB rebuilt from its rpy), the filtered velocity, the gyro, the plate and tilt
            encoders and the contact switch.
    """
    estimate_into(sc, ss, tr, est, True)


@jit
def readings(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, out: np.ndarray, k: int) -> None:
    """Raw readings into ``out[k:k + 10]``: rotor speeds (8) [rad/s], tilt [rad], plate [m].

    The true values when the suite is ideal.
    """
    if sc[_C.ideal] != 0.0:
        for i in range(8):
            out[k + i] = tr[_T.omega + i]
        out[k + 8] = tr[_T.tilt]
        out[k + 9] = tr[_T.plate_l]
        return
    r = _base(sc, ROTOR) + _V
    for i in range(8):
        out[k + i] = ss[r + i]
    out[k + 8] = ss[_base(sc, TILT) + _V]
    out[k + 9] = ss[_base(sc, PLATE) + _V]


# -------------------------------------------------------------------------------------------
# Stateful wrapper
# -------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Readings:
    """Raw measurements beside the estimate (for observers and logs).

    Attributes:
        omega_rad_s: (8,) rotor-speed feedback [rad/s].
        tilt_rad: tilt encoder [rad].
        plate_l_m: plate encoder [m].
    """

    omega_rad_s: F64
    tilt_rad: float
    plate_l_m: float


class SensorSuite:
    """Mocap, gyro, rotor speed, tilt and plate encoders, and the tip contact switch.

    Owns the configuration and state rows and the noise buffer, drawn in blocks from its own
    generator when :meth:`sample` first needs noise (the generator is untouched before: a
    compiled loop may draw from it instead).

    Args:
        params: the plant's parameters (sensor rates, noise, latency).
        seed: seed of the noise generator.
        ideal: pass the true state through (no noise, no delay, no sampling).

    Attributes:
        ideal: the suite passes the true state through.
        rng: the noise generator.
        config: :data:`SENSOR_CONFIG` row.
        ss: state row (:func:`sensor_state`).
    """

    #: Standard normals drawn per refill of the noise buffer.
    BLOCK = 1000 * NOISE_PER_STEP

    def __init__(self, params: PlatformParams, seed: int = 0, *, ideal: bool = False) -> None:
        self.ideal = ideal
        self.rng = np.random.default_rng(seed)
        self.config = sensor_config(params, ideal)
        self.ss = sensor_state(self.config)
        self._noise = np.zeros(0)
        self._est = ESTIMATE.zeros()
        self._read = np.zeros(10)

    def sample(self, s: TrueState) -> None:
        """Sample every channel that is due at ``s.t``; call after every physics step."""
        if self.ideal:
            return
        ss = self.ss
        cur = int(ss[_S.cursor])
        if cur + NOISE_PER_STEP > self._noise.size:
            self._noise = np.concatenate([self._noise[cur:], self.rng.standard_normal(self.BLOCK)])
            ss[_S.cursor] = 0.0
        sensors_sample(self.config, ss, s.row, self._noise)

    def estimate(self, s: TrueState) -> Estimate:
        """The controller's estimate at ``s.t`` (the true state when ideal)."""
        e = self._est
        sensors_estimate(self.config, self.ss, s.row, e)
        return Estimate(
            p_WB=e[_E.p_WB:_E.p_WB + 3].copy(), v_WB_W=e[_E.v_WB_W:_E.v_WB_W + 3].copy(),
            R_WB=e[_E.R_WB:_E.R_WB + 9].reshape(3, 3).copy(),
            w_WB_B=e[_E.w_WB_B:_E.w_WB_B + 3].copy(), tilt_rad=float(e[_E.tilt]),
            plate_l_m=float(e[_E.plate_l]), in_contact=bool(e[_E.in_contact]))

    def readings(self, s: TrueState) -> Readings:
        """Raw rotor-speed, tilt and plate readings (true values when ideal)."""
        r = self._read
        readings(self.config, self.ss, s.row, r, 0)
        return Readings(r[:8].copy(), float(r[8]), float(r[9]))
