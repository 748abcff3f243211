"""Odometry as the flight node receives it, and the checks a sample must pass before it is used.

PX4's ``VehicleOdometry`` arrives with its own time stamps and frames; a sample is used only if
its frames are the ones comshift converts (pose NED; velocity NED or body FRD), its sample time
is after the previous sample's, not in the future and not older than the odometry timeout (one
time base: the companion's Unix-epoch clock, which PX4's time-synced stamps are in, see
docs/conventions.md "Flight clock"), its quaternion has unit norm, its quality is not negative,
its variances are within the supervisor's limits and it does not jump farther than the vehicle
can move. A rejected sample counts as missing: the supervisor's stale-odometry rule applies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from comshift.flight import px4_msgs as msg
from comshift.flight.cdr import HEADER, Codec
from comshift.flight.frames import ODOMETRY_ROW, odometry_row_into
from comshift.jit import jit

#: Largest |1 - |q|| accepted (PX4 sends float32 unit quaternions: ~1e-7).
QUAT_NORM_TOL = 1e-3


def _nan3() -> np.ndarray:
    return np.full(3, math.nan)


@dataclass
class Odometry:
    """One odometry sample in comshift's frames (converted from PX4's NED/FRD).

    Attributes:
        t_s: sample time on the node's clock [s] (set by the node when it takes the sample).
        p_WB: (3,) position of O_B in W [m].
        v_WB_W: (3,) velocity in W [m/s].
        R_WB: (3, 3) attitude.
        w_WB_B: (3,) body rate in B [rad/s].
        stamp_us: PX4's ``timestamp`` (publication) [us, epoch with time sync].
        sample_us: PX4's ``timestamp_sample`` (measurement) [us, same base]; 0: not given.
        pose_frame: PX4's ``pose_frame`` (``POSE_FRAME_*``).
        velocity_frame: PX4's ``velocity_frame`` (``VELOCITY_FRAME_*``).
        q_norm: norm of the quaternion as received.
        quality: PX4's ``quality`` (0 unknown; negative: failure).
        position_variance: (3,) [m^2]; orientation_variance (3,) [rad^2];
            velocity_variance (3,) [m^2/s^2]; NaN: unknown.
        reset_counter: PX4's estimator reset counter (a jump is allowed when it changes).
    """

    t_s: float
    p_WB: np.ndarray
    v_WB_W: np.ndarray
    R_WB: np.ndarray
    w_WB_B: np.ndarray
    stamp_us: int = 0
    sample_us: int = 0
    pose_frame: int = msg.POSE_FRAME_NED
    velocity_frame: int = msg.VELOCITY_FRAME_NED
    q_norm: float = 1.0
    quality: int = 0
    position_variance: np.ndarray = field(default_factory=_nan3)
    orientation_variance: np.ndarray = field(default_factory=_nan3)
    velocity_variance: np.ndarray = field(default_factory=_nan3)
    reset_counter: int = 0
    #: (REC,) the packed record the attributes are views of (:func:`decode_into`), or None.
    rec: np.ndarray | None = None


#: The packed odometry record (float64): ``frames.odometry_row_into``'s 22 values (p_W, v_W,
#: R_WB row-major, q_WB, w_B), then PX4's ``timestamp`` and ``timestamp_sample`` [us], pose and
#: velocity frames, |q| as received, quality, the position, orientation and velocity variances
#: (3 each) and the reset counter.
STAMP, SAMPLE, POSE_FRAME, VEL_FRAME, Q_NORM, QUALITY = range(ODOMETRY_ROW, ODOMETRY_ROW + 6)
POS_VAR, ORI_VAR, VEL_VAR, RESET = (ODOMETRY_ROW + 6, ODOMETRY_ROW + 9, ODOMETRY_ROW + 12,
                                    ODOMETRY_ROW + 15)
REC = ODOMETRY_ROW + 16
#: ``VehicleOdometry``'s fields :func:`decode_into` reads, in its order (offsets from a Codec).
DECODED_FIELDS = ("timestamp", "timestamp_sample", "pose_frame", "position", "q",
                  "velocity_frame", "velocity", "angular_velocity", "position_variance",
                  "orientation_variance", "velocity_variance", "reset_counter", "quality")


@jit
def decode_into(buf: np.ndarray, off: np.ndarray, rec: np.ndarray) -> None:
    """One serialised ``VehicleOdometry`` (uint8, little endian) into ``rec`` (REC,), compiled.

    ``off``: (13,) byte offsets of :data:`DECODED_FIELDS` in ``buf`` (header included).
    """
    rec[STAMP] = buf[off[0]:off[0] + 8].view(np.uint64)[0]
    rec[SAMPLE] = buf[off[1]:off[1] + 8].view(np.uint64)[0]
    rec[POSE_FRAME] = buf[off[2]]
    q = buf[off[4]:off[4] + 16].view(np.float32)
    vf = int(buf[off[5]])
    rec[VEL_FRAME] = vf
    odometry_row_into(buf[off[3]:off[3] + 12].view(np.float32), q,
                      buf[off[6]:off[6] + 12].view(np.float32),
                      buf[off[7]:off[7] + 12].view(np.float32), vf, rec)
    rec[Q_NORM] = math.sqrt(float(q[0]) ** 2 + float(q[1]) ** 2 + float(q[2]) ** 2
                            + float(q[3]) ** 2)
    for j, at in ((8, POS_VAR), (9, ORI_VAR), (10, VEL_VAR)):
        v = buf[off[j]:off[j] + 12].view(np.float32)
        rec[at], rec[at + 1], rec[at + 2] = v[0], v[1], v[2]
    rec[RESET] = buf[off[11]]
    rec[QUALITY] = buf[off[12]:off[12] + 1].view(np.int8)[0]


class Decoder:
    """Serialised ``VehicleOdometry`` payloads -> :class:`Odometry` (compiled, no lookups).

    Args:
        codec: the ``VehicleOdometry`` :class:`~comshift.flight.cdr.Codec` (its layout).
    """

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        fields = codec.dtype.fields
        self.off = np.array([len(HEADER) + fields[name][1] for name in DECODED_FIELDS],
                            dtype=np.int64)
        self.room = len(HEADER) + codec.dtype.itemsize

    def __call__(self, data: bytes) -> Odometry:
        """One payload (header included) in comshift's frames.

        Raises:
            ValueError: not a little-endian XCDR1 ``VehicleOdometry`` (its length, header).
        """
        if len(data) < self.codec.size - 3 or data[:2] != HEADER[:2]:
            self.codec.decode(data)  # (raises the one-line error)
        if len(data) < self.room:
            data = bytes(data) + bytes(self.room - len(data))
        rec = np.empty(REC)
        decode_into(np.frombuffer(data, np.uint8), self.off, rec)
        return of_record(rec)


def pack(o: Odometry) -> np.ndarray:
    """``o`` as a packed record (REC,) (its own if it has one)."""
    if o.rec is not None:
        return o.rec
    rec = np.full(REC, math.nan)
    rec[0:3], rec[3:6], rec[6:15], rec[19:22] = o.p_WB, o.v_WB_W, np.ravel(o.R_WB), o.w_WB_B
    rec[STAMP], rec[SAMPLE], rec[POSE_FRAME], rec[VEL_FRAME] = (o.stamp_us, o.sample_us,
                                                               o.pose_frame, o.velocity_frame)
    rec[Q_NORM], rec[QUALITY], rec[RESET] = o.q_norm, o.quality, o.reset_counter
    rec[POS_VAR:POS_VAR + 3] = o.position_variance
    rec[ORI_VAR:ORI_VAR + 3] = o.orientation_variance
    rec[VEL_VAR:VEL_VAR + 3] = o.velocity_variance
    return rec


def of_record(rec: np.ndarray) -> Odometry:
    """An :class:`Odometry` whose arrays are views of ``rec`` (REC,)."""
    return Odometry(0.0, rec[0:3], rec[3:6], rec[6:15].reshape(3, 3), rec[19:22],
                    stamp_us=int(rec[STAMP]), sample_us=int(rec[SAMPLE]),
                    pose_frame=int(rec[POSE_FRAME]), velocity_frame=int(rec[VEL_FRAME]),
                    q_norm=float(rec[Q_NORM]), quality=int(rec[QUALITY]),
                    position_variance=rec[POS_VAR:POS_VAR + 3],
                    orientation_variance=rec[ORI_VAR:ORI_VAR + 3],
                    velocity_variance=rec[VEL_VAR:VEL_VAR + 3], reset_counter=int(rec[RESET]),
                    rec=rec)


@dataclass(frozen=True)
class OdometryLimits:
    """What a sample may be (the supervisor's ``odometry_*`` thresholds, SI units)."""

    timeout_s: float
    max_future_s: float
    max_position_std_m: float
    max_velocity_std_m_s: float
    max_attitude_std_rad: float
    max_speed_m_s: float
    jump_m: float
    max_accel_m_s2: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "array", np.array([
            self.timeout_s, self.max_future_s, self.max_position_std_m,
            self.max_velocity_std_m_s, self.max_attitude_std_rad, self.max_speed_m_s,
            self.jump_m, self.max_accel_m_s2], dtype=float))

    @classmethod
    def of(cls, cfg: object) -> OdometryLimits:
        """From a :class:`comshift.flight.supervisor.SupervisorConfig`."""
        g = cfg.__getattribute__
        return cls(g("odometry_timeout_s"), g("odometry_max_future_s"),
                   g("odometry_max_position_std_m"), g("odometry_max_velocity_std_m_s"),
                   g("odometry_max_attitude_std_rad"), g("odometry_max_speed_m_s"),
                   g("odometry_jump_m"), g("odometry_max_accel_m_s2"))


# the reasons of :func:`_check_code` (0: the sample passes)
(_OK, _POSE, _VEL_FRAME, _NO_SAMPLE, _FUTURE, _NOT_MONOTONIC, _OLD, _QUAT, _QUALITY, _POS_VAR,
 _VEL_VAR, _ORI_VAR, _JUMP, _OFF_COURSE) = range(14)


@jit
def _variance_bad(rec: np.ndarray, at: int, std_max: float) -> float:
    """The offending variance of rec[at:at + 3], else NaN (NaN means unknown and passes)."""
    lim = std_max * std_max
    inf = False
    for i in range(3):
        v = rec[at + i]
        if math.isfinite(v):
            if v < 0.0 or v > lim:
                return v
        elif math.isinf(v):
            inf = True
    return math.inf if inf else math.nan


@jit
def _finite3(rec: np.ndarray, at: int) -> bool:
    return math.isfinite(rec[at] + rec[at + 1] + rec[at + 2])


@jit
def _check_code(rec: np.ndarray, prev: np.ndarray, has_prev: bool, now_us: float,
                lim: np.ndarray, detail: np.ndarray) -> int:
    """Why record ``rec`` must not be used (a reason code, 0: it passes), compiled.

    ``prev``: the last record accepted (read only with ``has_prev``); ``lim``: (8,)
    :attr:`OdometryLimits.array`; ``detail`` (2,) gets the reason's figures.
    """
    if rec[POSE_FRAME] != _POSE_FRAME_NED:
        detail[0] = rec[POSE_FRAME]
        return _POSE
    vf = rec[VEL_FRAME]
    if vf != _VELOCITY_FRAME_NED and vf != _VELOCITY_FRAME_BODY_FRD:
        detail[0] = vf
        return _VEL_FRAME
    if rec[SAMPLE] <= 0.0:
        return _NO_SAMPLE
    age_s = (now_us - rec[SAMPLE]) * 1e-6
    if age_s < -lim[1]:
        detail[0] = -age_s
        return _FUTURE
    if has_prev and rec[SAMPLE] <= prev[SAMPLE]:
        detail[0], detail[1] = rec[SAMPLE], prev[SAMPLE]
        return _NOT_MONOTONIC
    if age_s > lim[0]:
        detail[0] = age_s
        return _OLD
    if not abs(rec[Q_NORM] - 1.0) <= QUAT_NORM_TOL:
        detail[0] = rec[Q_NORM]
        return _QUAT
    if rec[QUALITY] < 0:
        detail[0] = rec[QUALITY]
        return _QUALITY
    for code, at, std in ((_POS_VAR, POS_VAR, lim[2]), (_VEL_VAR, VEL_VAR, lim[3]),
                          (_ORI_VAR, ORI_VAR, lim[4])):
        bad = _variance_bad(rec, at, std)
        if not math.isnan(bad):
            detail[0], detail[1] = bad, std * std
            return code
    if has_prev and rec[RESET] == prev[RESET] and _finite3(rec, 0) and _finite3(prev, 0):
        dt = (rec[SAMPLE] - prev[SAMPLE]) * 1e-6
        d0, d1, d2 = rec[0] - prev[0], rec[1] - prev[1], rec[2] - prev[2]
        jump = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        detail[1] = dt
        if jump > lim[5] * dt + lim[6]:
            detail[0] = jump
            return _JUMP
        if _finite3(prev, 3):
            d0, d1, d2 = d0 - prev[3] * dt, d1 - prev[4] * dt, d2 - prev[5] * dt
        off = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if off > lim[6] + 0.5 * lim[7] * dt * dt:
            detail[0] = off
            return _OFF_COURSE
    return _OK


_POSE_FRAME_NED = msg.POSE_FRAME_NED
_VELOCITY_FRAME_NED = msg.VELOCITY_FRAME_NED
_VELOCITY_FRAME_BODY_FRD = msg.VELOCITY_FRAME_BODY_FRD
_DETAIL = np.zeros(2)


def check(o: Odometry, prev: Odometry | None, now_us: int, lim: OdometryLimits) -> str | None:
    """Why sample ``o`` must not be used, or None.

    Args:
        o: the sample.
        prev: the last sample accepted, or None.
        now_us: the node's clock in the samples' base [us].
        lim: the limits.

    Returns:
        One short reason (the key of the summary's rejection counts comes first, before ':').
    """
    rec = pack(o)
    d = _DETAIL
    code = _check_code(rec, pack(prev) if prev is not None else rec, prev is not None,
                       float(now_us), lim.array, d)
    if code == _OK:
        return None
    return _reason(code, d, lim)


def _reason(code: int, d: np.ndarray, lim: OdometryLimits) -> str:
    """The one line of reason ``code`` of :func:`_check_code` with its figures ``d``."""
    dt_ms = d[1] * 1e3
    return {
        _POSE: lambda: f"pose_frame: {d[0]:.0f} is not NED ({msg.POSE_FRAME_NED})",
        _VEL_FRAME: lambda: f"velocity_frame: {d[0]:.0f} is neither NED nor body FRD",
        _NO_SAMPLE: lambda: "timestamp_sample: not set",
        _FUTURE: lambda: f"future: timestamp_sample {d[0] * 1e3:.1f} ms ahead of this clock",
        _NOT_MONOTONIC: lambda: (f"not_monotonic: timestamp_sample {d[0]:.0f} us not after "
                                 f"the previous {d[1]:.0f} us"),
        _OLD: lambda: f"old: sample {d[0]:.3f} s old > {lim.timeout_s:g} s",
        _QUAT: lambda: f"quaternion: norm {d[0]:.4g} is not 1",
        _QUALITY: lambda: f"quality: {d[0]:.0f} < 0 (failure)",
        _POS_VAR: lambda: f"position_variance: {d[0]:.3g} outside [0, {d[1]:.3g}]",
        _VEL_VAR: lambda: f"velocity_variance: {d[0]:.3g} outside [0, {d[1]:.3g}]",
        _ORI_VAR: lambda: f"orientation_variance: {d[0]:.3g} outside [0, {d[1]:.3g}]",
        _JUMP: lambda: (f"jump: {d[0]:.3f} m in {dt_ms:.1f} ms (more than "
                        f"{lim.max_speed_m_s:g} m/s plus {lim.jump_m:g} m)"),
        _OFF_COURSE: lambda: (f"jump: {d[0]:.3f} m off the previous sample's course in "
                              f"{dt_ms:.1f} ms (more than {lim.jump_m:g} m plus "
                              f"{lim.max_accel_m_s2:g} m/s^2)"),
    }[code]()

