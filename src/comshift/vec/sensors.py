"""The sensor suite (:class:`comshift.sim.sensors.SensorSuite`) as compiled kernels.

Same channels, rates, latencies, noise and velocity filter as the plain suite, with each
channel's delay line a fixed ring of :data:`CAP` samples inside the state row. The noise comes
from a pre-drawn buffer of standard normals consumed in the plain suite's order (per physics
step: mocap attitude 3, mocap position 3, gyro 3, rotor speeds 8, tilt 1, plate 1, each channel
only when due). Drawing a block from a NumPy ``Generator`` gives the same numbers as drawing them
one call at a time, so a buffer filled from ``default_rng(seed)`` reproduces the plain suite
exactly.

Packed rows (float64): ``sc`` (:data:`SC_SIZE`,) configuration from :func:`pack_config`;
``ss`` (:data:`SS_SIZE`,) state (channels, velocity filter, contact switch, noise cursor).
"""

from __future__ import annotations

import math

import numpy as np

from comshift.params.schema import PlatformParams
from comshift.vec._jit import ijit, jit, layout
from comshift.vec.control import CI_CONTACT, CI_L, CI_P, CI_R, CI_V, CI_W, r_zyx
from comshift.vec.plant import TS_CONTACT, TS_OMEGA, TS_P, TS_PLATE, TS_R, TS_T, TS_TILT, TS_V, TS_W

#: Samples a channel's delay line holds (latency x rate + 2 must fit).
CAP = 16
#: Standard normals one physics step may consume at most.
NOISE_PER_STEP = 19
#: Channels: mocap pose (6), gyro (3), rotor speeds (8), tilt (1), plate (1).
CH_DIMS = (6, 3, 8, 1, 1)

(SC_IDEAL, SC_PERIOD, SC_LATENCY, SC_SIG_POS, SC_SIG_ATT, SC_SIG_GYRO, SC_SIG_ROTOR,
 SC_SIG_TILT, SC_SIG_PLATE, SC_FC, SC_SIZE) = layout(
    ("ideal (0/1)", 1), ("period (5,) [s]", 5), ("latency (5,) [s]", 5), ("pos noise [m]", 1),
    ("att noise [rad]", 1), ("gyro noise [rad/s]", 1), ("rotor noise [rad/s]", 1),
    ("tilt noise [rad]", 1), ("plate noise [m]", 1), ("velocity cut-off [Hz]", 1),
)

#: Within a channel block: next sample time, time of the delivered value, ring head, count,
#: delivered value (dim), ring of (t, value) entries.
CH_NEXT, CH_VT, CH_HEAD, CH_COUNT, CH_VAL = 0, 1, 2, 3, 4


def _channel_offsets() -> tuple[tuple[int, ...], int]:
    offs, k = [], 0
    for n in CH_DIMS:
        offs.append(k)
        k += 4 + n + CAP * (1 + n)
    return tuple(offs), k


(MOCAP, GYRO, ROTOR, TILT, PLATE), _CH_TOTAL = _channel_offsets()

(SS_CH, SS_V, SS_HAS_PREV, SS_PREV_T, SS_PREV_P, SS_CONTACT, SS_PRIMED, SS_CURSOR, SS_WK,
 SS_SIZE) = layout(
    ("channels", _CH_TOTAL), ("velocity estimate (3,) [m/s]", 3),
    ("has previous pose (0/1)", 1), ("previous pose time [s]", 1),
    ("previous position (3,) [m]", 3), ("contact switch (0/1)", 1), ("primed (0/1)", 1),
    ("noise cursor", 1), ("scratch, not state: values 8, dR 9, pose 6, R dR 9", 32),
)


def pack_config(params: PlatformParams, ideal: bool) -> np.ndarray:
    """The configuration row ``sc`` (:data:`SC_SIZE`,) of the sensors of ``params``.

    Args:
        params: the plant's parameters (sensor rates, noise, latency).
        ideal: pass the true state through.

    Returns:
        (SC_SIZE,) float64 row.

    Raises:
        ValueError: a channel's latency holds more than :data:`CAP` - 2 samples.
    """
    s = params.sensors
    chans = (s.mocap, s.gyro, s.rotor_speed, s.tilt_encoder, s.plate_encoder)
    sc = np.zeros(SC_SIZE)
    sc[SC_IDEAL] = float(ideal)
    for i, ch in enumerate(chans):
        if math.ceil(ch.latency_s * ch.rate_hz) + 2 > CAP:
            raise ValueError(f"sensor latency {ch.latency_s} s at {ch.rate_hz} Hz: more than "
                             f"{CAP - 2} samples in flight")
        sc[SC_PERIOD + i] = 1.0 / ch.rate_hz
        sc[SC_LATENCY + i] = ch.latency_s
    sc[SC_SIG_POS] = s.mocap.pos_noise_m
    sc[SC_SIG_ATT] = math.radians(s.mocap.att_noise_deg)
    sc[SC_SIG_GYRO] = s.gyro.noise
    sc[SC_SIG_ROTOR] = s.rotor_speed.noise
    sc[SC_SIG_TILT] = math.radians(s.tilt_encoder.noise)
    sc[SC_SIG_PLATE] = s.plate_encoder.noise
    sc[SC_FC] = s.mocap.velocity_cutoff_hz
    return sc


@ijit
def r_to_rpy(R: np.ndarray, out: np.ndarray, k: int) -> None:
    """(roll, pitch, yaw) of R (9,), row-major, into out[k:k + 3] (rotations.R_to_rpy)."""
    m20 = R[6]
    if m20 < -1.0:
        m20 = -1.0
    if m20 > 1.0:
        m20 = 1.0
    out[k + 1] = -math.asin(m20)
    out[k] = math.atan2(R[7], R[8])
    out[k + 2] = math.atan2(R[3], R[0])


@ijit
def _push(ss: np.ndarray, b: int, n: int, period: float, t: float, vals: np.ndarray) -> None:
    """_Channel.push: append (t, vals) to the ring and schedule the next sample."""
    head, count = int(ss[b + CH_HEAD]), int(ss[b + CH_COUNT])
    e = b + CH_VAL + n + ((head + count) % CAP) * (1 + n)
    ss[e] = t
    for i in range(n):
        ss[e + 1 + i] = vals[i]
    ss[b + CH_COUNT] = count + 1
    nxt = ss[b + CH_NEXT] + period
    if nxt <= t:
        nxt = t + period
    ss[b + CH_NEXT] = nxt


@ijit
def _deliver(ss: np.ndarray, b: int, n: int, latency: float, t: float) -> bool:
    """_Channel.deliver: move every sample whose latency has passed to the value."""
    arrived = False
    while ss[b + CH_COUNT] > 0:
        head = int(ss[b + CH_HEAD])
        e = b + CH_VAL + n + head * (1 + n)
        if not ss[e] + latency <= t + 1e-12:
            break
        ss[b + CH_VT] = ss[e]
        for i in range(n):
            ss[b + CH_VAL + i] = ss[e + 1 + i]
        ss[b + CH_HEAD] = (head + 1) % CAP
        ss[b + CH_COUNT] -= 1
        arrived = True
    return arrived


@jit
def sensors_prime(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray) -> None:
    """SensorSuite._prime: start every delivered value from the true state ``tr``."""
    R = tr[TS_R:TS_R + 9]
    b = MOCAP
    for i in range(3):
        ss[b + CH_VAL + i] = tr[TS_P + i]
    r_to_rpy(R, ss, b + CH_VAL + 3)
    ss[b + CH_VT] = tr[TS_T] - sc[SC_LATENCY]
    ss[SS_HAS_PREV] = 1.0
    ss[SS_PREV_T] = ss[b + CH_VT]
    for i in range(3):
        ss[SS_PREV_P + i] = tr[TS_P + i]
        ss[SS_V + i] = tr[TS_V + i]
        ss[GYRO + CH_VAL + i] = tr[TS_W + i]
    for i in range(8):
        ss[ROTOR + CH_VAL + i] = tr[TS_OMEGA + i]
    ss[TILT + CH_VAL] = tr[TS_TILT]
    ss[PLATE + CH_VAL] = tr[TS_PLATE]
    ss[SS_PRIMED] = 1.0


@jit
def sensors_sample(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, noise: np.ndarray) -> None:
    """SensorSuite.sample: sample every channel due at tr's time; after every physics step.

    Args:
        sc: (SC_SIZE,) configuration.
        ss: (SS_SIZE,) state, updated.
        tr: (TS_SIZE,) true state after the step.
        noise: standard normals, consumed from ``ss[SS_CURSOR]`` on.
    """
    if sc[SC_IDEAL] != 0.0:
        return
    t = tr[TS_T]
    if ss[SS_PRIMED] == 0.0:
        sensors_prime(sc, ss, tr)
    k = int(ss[SS_CURSOR])
    vals = ss[SS_WK:SS_WK + 8]
    if t + 1e-12 >= ss[MOCAP + CH_NEXT]:
        sa = sc[SC_SIG_ATT]
        dR = ss[SS_WK + 8:SS_WK + 17]
        r_zyx(sa * noise[k], sa * noise[k + 1], sa * noise[k + 2], dR)
        sp = sc[SC_SIG_POS]
        pose = ss[SS_WK + 17:SS_WK + 23]
        for i in range(3):
            pose[i] = tr[TS_P + i] + sp * noise[k + 3 + i]
        k += 6
        RdR = ss[SS_WK + 23:SS_WK + 32]
        for i in range(3):
            for j in range(3):
                RdR[3 * i + j] = (tr[TS_R + 3 * i] * dR[0 + j] + tr[TS_R + 3 * i + 1] * dR[3 + j]
                             + tr[TS_R + 3 * i + 2] * dR[6 + j])
        r_to_rpy(RdR, pose, 3)
        _push(ss, MOCAP, 6, sc[SC_PERIOD], t, pose)
    if t + 1e-12 >= ss[GYRO + CH_NEXT]:
        sg = sc[SC_SIG_GYRO]
        for i in range(3):
            vals[i] = tr[TS_W + i] + sg * noise[k + i]
        k += 3
        _push(ss, GYRO, 3, sc[SC_PERIOD + 1], t, vals)
    if t + 1e-12 >= ss[ROTOR + CH_NEXT]:
        sr = sc[SC_SIG_ROTOR]
        for i in range(8):
            x = tr[TS_OMEGA + i] + sr * noise[k + i]
            vals[i] = 0.0 if x < 0.0 else x  # np.maximum(x, 0), NaN propagating
        k += 8
        _push(ss, ROTOR, 8, sc[SC_PERIOD + 2], t, vals)
    if t + 1e-12 >= ss[TILT + CH_NEXT]:
        vals[0] = tr[TS_TILT] + sc[SC_SIG_TILT] * noise[k]
        k += 1
        _push(ss, TILT, 1, sc[SC_PERIOD + 3], t, vals)
    if t + 1e-12 >= ss[PLATE + CH_NEXT]:
        vals[0] = tr[TS_PLATE] + sc[SC_SIG_PLATE] * noise[k]
        k += 1
        _push(ss, PLATE, 1, sc[SC_PERIOD + 4], t, vals)
    ss[SS_CURSOR] = k
    ss[SS_CONTACT] = tr[TS_CONTACT]
    _deliver(ss, GYRO, 3, sc[SC_LATENCY + 1], t)
    _deliver(ss, ROTOR, 8, sc[SC_LATENCY + 2], t)
    _deliver(ss, TILT, 1, sc[SC_LATENCY + 3], t)
    _deliver(ss, PLATE, 1, sc[SC_LATENCY + 4], t)
    if _deliver(ss, MOCAP, 6, sc[SC_LATENCY], t):  # SensorSuite._update_velocity
        tv = ss[MOCAP + CH_VT]
        if ss[SS_HAS_PREV] != 0.0 and tv > ss[SS_PREV_T]:
            dt = tv - ss[SS_PREV_T]
            a = 1.0 - math.exp(-2.0 * math.pi * sc[SC_FC] * dt)
            for i in range(3):
                v_raw = (ss[MOCAP + CH_VAL + i] - ss[SS_PREV_P + i]) / dt
                ss[SS_V + i] += a * (v_raw - ss[SS_V + i])
        ss[SS_HAS_PREV] = 1.0
        ss[SS_PREV_T] = tv
        for i in range(3):
            ss[SS_PREV_P + i] = ss[MOCAP + CH_VAL + i]


@jit
def sensors_estimate(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, ci: np.ndarray) -> None:
    """SensorSuite.estimate into the controller input row ``ci`` (p, v, R, w, l, contact)."""
    if sc[SC_IDEAL] != 0.0:
        for i in range(3):
            ci[CI_P + i] = tr[TS_P + i]
            ci[CI_V + i] = tr[TS_V + i]
            ci[CI_W + i] = tr[TS_W + i]
        for i in range(9):
            ci[CI_R + i] = tr[TS_R + i]
        ci[CI_L] = tr[TS_PLATE]
        ci[CI_CONTACT] = tr[TS_CONTACT]
        return
    if ss[SS_PRIMED] == 0.0:
        sensors_prime(sc, ss, tr)
    b = MOCAP + CH_VAL
    for i in range(3):
        ci[CI_P + i] = ss[b + i]
        ci[CI_V + i] = ss[SS_V + i]
        ci[CI_W + i] = ss[GYRO + CH_VAL + i]
    R = ss[SS_WK + 8:SS_WK + 17]
    r_zyx(ss[b + 3], ss[b + 4], ss[b + 5], R)
    for i in range(3):
        for j in range(3):
            ci[CI_R + 3 * i + j] = R[3 * i + j]
    ci[CI_L] = ss[PLATE + CH_VAL]
    ci[CI_CONTACT] = ss[SS_CONTACT]


@jit
def readings(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, out: np.ndarray, k: int) -> None:
    """SensorSuite.readings into out[k:k + 10]: rotor speeds (8), tilt, plate."""
    if sc[SC_IDEAL] != 0.0:
        for i in range(8):
            out[k + i] = tr[TS_OMEGA + i]
        out[k + 8] = tr[TS_TILT]
        out[k + 9] = tr[TS_PLATE]
        return
    for i in range(8):
        out[k + i] = ss[ROTOR + CH_VAL + i]
    out[k + 8] = ss[TILT + CH_VAL]
    out[k + 9] = ss[PLATE + CH_VAL]
