"""The node's odometry decoder against Cyclone's own serialiser, and the sample checks' figures.

The compiled decoder (:class:`comshift.flight.odometry.Decoder`) reads ``VehicleOdometry``
payloads that the ``cyclonedds`` binding serialised from random field values; every field must
come back as the binding holds it (float32 exactly), the pose in comshift's frames by the
closed form p_W = T p_NED, R_WB = T R(q) T with T = diag(1, -1, -1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("cyclonedds")

from comshift.flight import odometry as od
from comshift.flight import px4_msgs as msg
from comshift.flight.cdr import Codec
from comshift.model.rotations import quat_to_R

T = np.diag([1.0, -1.0, -1.0])
f32 = st.floats(-50.0, 50.0, width=32)
var = st.one_of(st.floats(0.0, 10.0, width=32), st.just(math.nan), st.just(math.inf),
                st.just(-1.0))
DECODER = od.Decoder(Codec(msg.VehicleOdometry))


@settings(max_examples=30, deadline=None)
@given(p=st.lists(f32, min_size=3, max_size=3), v=st.lists(f32, min_size=3, max_size=3),
       w=st.lists(f32, min_size=3, max_size=3),
       q=st.lists(st.floats(-1.0, 1.0, width=32), min_size=4, max_size=4).filter(
           lambda q: sum(x * x for x in q) > 0.01),
       pv=st.lists(var, min_size=3, max_size=3), ov=st.lists(var, min_size=3, max_size=3),
       vv=st.lists(var, min_size=3, max_size=3),
       stamp=st.integers(0, 2**53), sample=st.integers(0, 2**53),
       pose_frame=st.integers(0, 255), quality=st.integers(-128, 127),
       reset=st.integers(0, 255))
def test_decoder_reads_what_the_binding_wrote(p, v, w, q, pv, ov, vv, stamp, sample, pose_frame,
                                              quality, reset):
    m = msg.VehicleOdometry(
        timestamp=stamp, timestamp_sample=sample, pose_frame=pose_frame, position=p, q=q,
        velocity_frame=msg.VELOCITY_FRAME_NED, velocity=v, angular_velocity=w,
        position_variance=pv, orientation_variance=ov, velocity_variance=vv,
        reset_counter=reset, quality=quality)
    o = DECODER(m.serialize())
    assert (o.stamp_us, o.sample_us, o.pose_frame, o.quality, o.reset_counter) == (
        stamp, sample, pose_frame, quality, reset)
    for got, sent in ((o.position_variance, pv), (o.orientation_variance, ov),
                      (o.velocity_variance, vv)):
        np.testing.assert_array_equal(got, np.float32(sent).astype(float))
    np.testing.assert_allclose(o.p_WB, T @ np.float32(p), atol=1e-6)
    np.testing.assert_allclose(o.v_WB_W, T @ np.float32(v), atol=1e-6)
    np.testing.assert_allclose(o.w_WB_B, T @ np.float32(w), atol=1e-6)
    qq = np.float32(q).astype(float)
    assert o.q_norm == pytest.approx(np.linalg.norm(qq), rel=1e-6)
    np.testing.assert_allclose(o.R_WB, T @ quat_to_R(qq / np.linalg.norm(qq)) @ T, atol=1e-5)


def test_decoder_refuses_a_short_or_big_endian_payload():
    good = msg.VehicleOdometry(timestamp=1).serialize()
    for bad in (good[:20], b"\x00\x00" + good[2:]):
        with pytest.raises(ValueError, match="XCDR1"):
            DECODER(bad)


LIM = od.OdometryLimits(timeout_s=0.1, max_future_s=0.02, max_position_std_m=0.5,
                        max_velocity_std_m_s=1.0, max_attitude_std_rad=0.2, max_speed_m_s=10.0,
                        jump_m=0.2, max_accel_m_s2=50.0)


def _sample(**kw) -> od.Odometry:
    o = od.Odometry(0.0, np.array([1.0, 2.0, 3.0]), np.array([1.0, 0.0, 0.0]), np.eye(3),
                    np.zeros(3), sample_us=1_000_000)
    for k, x in kw.items():
        setattr(o, k, x)
    return o


@pytest.mark.parametrize(("kw", "line"), [
    ({"pose_frame": 2}, "pose_frame: 2 is not NED (1)"),
    ({"sample_us": 1_030_000}, "future: timestamp_sample 30.0 ms ahead of this clock"),
    ({"sample_us": 850_000}, "old: sample 0.150 s old > 0.1 s"),
    ({"position_variance": np.array([0.1, 0.3, math.nan])},
     "position_variance: 0.3 outside [0, 0.25]"),
    ({"orientation_variance": np.array([math.nan, math.inf, 0.0])},
     "orientation_variance: inf outside [0, 0.04]"),
    ({"p_WB": np.array([1.5, 2.0, 3.0]), "sample_us": 1_010_000},
     "jump: 0.500 m in 10.0 ms (more than 10 m/s plus 0.2 m)"),
    # on course at 1 m/s: 0.21 m in 0.1 s passes the jump, 0.11 m off its course does not
    ({"p_WB": np.array([1.21, 2.0, 3.0]), "sample_us": 1_100_000}, None),
    # 10 ms on: 0.25 m passes the jump (0.3 m) but is 0.25 m off its course (> 0.2025 m)
    ({"p_WB": np.array([1.01, 2.25, 3.0]), "sample_us": 1_010_000},
     "jump: 0.250 m off the previous sample's course in 10.0 ms (more than 0.2 m plus "
     "50 m/s^2)"),
])
def test_check_reasons_with_their_figures(kw, line):
    """Each rule at its threshold's side, the figures in the line worked out by hand."""
    prev = _sample(sample_us=1_000_000 - 1)
    o = _sample(**kw)
    now = o.sample_us if "p_WB" in kw else 1_000_000
    assert od.check(o, prev if "p_WB" in kw else None, now, LIM) == line
