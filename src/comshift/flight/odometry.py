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

    @classmethod
    def of(cls, cfg: object) -> OdometryLimits:
        """From a :class:`comshift.flight.supervisor.SupervisorConfig`."""
        g = cfg.__getattribute__
        return cls(g("odometry_timeout_s"), g("odometry_max_future_s"),
                   g("odometry_max_position_std_m"), g("odometry_max_velocity_std_m_s"),
                   g("odometry_max_attitude_std_rad"), g("odometry_max_speed_m_s"),
                   g("odometry_jump_m"), g("odometry_max_accel_m_s2"))


def _variance_bad(var: np.ndarray, std_max: float) -> float | None:
    """The offending variance, or None (NaN means unknown and passes)."""
    v = np.asarray(var, dtype=float)
    bad = v[np.isfinite(v) & ((v < 0.0) | (v > std_max * std_max))]
    if bad.size:
        return float(bad[0])
    if np.isinf(v).any():
        return math.inf
    return None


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
    if o.pose_frame != msg.POSE_FRAME_NED:
        return f"pose_frame: {o.pose_frame} is not NED ({msg.POSE_FRAME_NED})"
    if o.velocity_frame not in (msg.VELOCITY_FRAME_NED, msg.VELOCITY_FRAME_BODY_FRD):
        return f"velocity_frame: {o.velocity_frame} is neither NED nor body FRD"
    if o.sample_us <= 0:
        return "timestamp_sample: not set"
    age_s = (now_us - o.sample_us) * 1e-6
    if age_s < -lim.max_future_s:
        return f"future: timestamp_sample {-age_s * 1e3:.1f} ms ahead of this clock"
    if prev is not None and o.sample_us <= prev.sample_us:
        return (f"not_monotonic: timestamp_sample {o.sample_us} us not after the previous "
                f"{prev.sample_us} us")
    if age_s > lim.timeout_s:
        return f"old: sample {age_s:.3f} s old > {lim.timeout_s:g} s"
    if not abs(o.q_norm - 1.0) <= QUAT_NORM_TOL:
        return f"quaternion: norm {o.q_norm:.4g} is not 1"
    if o.quality < 0:
        return f"quality: {o.quality} < 0 (failure)"
    for name, var, std in (("position_variance", o.position_variance, lim.max_position_std_m),
                           ("velocity_variance", o.velocity_variance, lim.max_velocity_std_m_s),
                           ("orientation_variance", o.orientation_variance,
                            lim.max_attitude_std_rad)):
        bad = _variance_bad(var, std)
        if bad is not None:
            return f"{name}: {bad:.3g} outside [0, {std * std:.3g}]"
    if prev is not None and o.reset_counter == prev.reset_counter \
            and np.isfinite(o.p_WB).all() and np.isfinite(prev.p_WB).all():
        dt = (o.sample_us - prev.sample_us) * 1e-6
        jump = float(np.linalg.norm(o.p_WB - prev.p_WB))
        if jump > lim.max_speed_m_s * dt + lim.jump_m:
            return (f"jump: {jump:.3f} m in {dt * 1e3:.1f} ms (more than "
                    f"{lim.max_speed_m_s:g} m/s plus {lim.jump_m:g} m)")
        v = prev.v_WB_W if np.isfinite(prev.v_WB_W).all() else np.zeros(3)
        off = float(np.linalg.norm(o.p_WB - prev.p_WB - v * dt))
        if off > lim.jump_m + 0.5 * lim.max_accel_m_s2 * dt * dt:
            return (f"jump: {off:.3f} m off the previous sample's course in {dt * 1e3:.1f} ms "
                    f"(more than {lim.jump_m:g} m plus {lim.max_accel_m_s2:g} m/s^2)")
    return None
