"""A scenario's phases resolved to absolute set points, and the set point at any time.

Each phase ramps its set point (position, pitch, yaw) from where the previous phase ended to its
own end values over ``ramp_s``. A push depth dp is measured at the alignment-frame tip (dp = 0
puts the tip on the wall, dp > 0 is inside): for the body origin that is
p*_x = x_wall - (L + L0) + dp along the wall normal (``docs/develop.md``, "Frames").

:data:`PLAN` is the packed form of one phase; :func:`reference_at` (hot code) writes the
controller's :data:`~comshift.control.types.REFERENCE` row for a time, and is the one
implementation of the set-point schedule, for the closed loop, the fleets and a flight node.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from comshift.control.types import REFERENCE, Mode
from comshift.jit import jit
from comshift.rows import Field, row
from comshift.scenarios.schema import PhaseSpec, Scenario
from comshift.sim.contact import Wall

F64 = NDArray[np.float64]

PLAN = row(
    "phase plan",
    Field("t_start", 1, "s", "", "start of the phase"),
    Field("t_end", 1, "s", "", "end of the phase"),
    Field("mode", 1, "0/1", "", "0 NAVIGATION, 1 INTERACTION"),
    Field("p_start", 3, "m", "W", "set point at the start of the ramp"),
    Field("p_end", 3, "m", "W", "set point at the end of the ramp"),
    Field("pitch_start", 1, "rad", "", "pitch at the start of the ramp"),
    Field("pitch_end", 1, "rad", "", "pitch at the end of the ramp"),
    Field("yaw_start", 1, "rad", "", "yaw at the start of the ramp"),
    Field("yaw_end", 1, "rad", "", "yaw at the end of the ramp"),
    Field("ramp", 1, "s", "", "ramp duration"),
    Field("plate_goal", 1, "m", "B", "plate position to move to"),
    Field("has_plate_speed", 1, "0/1", "", "the phase sets the plate speed"),
    Field("plate_speed", 1, "m/s", "", "that speed"),
    Field("has_dp", 1, "0/1", "", "the phase pushes at a depth"),
    Field("dp", 1, "m", "", "push depth at the tip"),
)
P, RF = PLAN.ix, REFERENCE.ix


@dataclass(frozen=True, slots=True)
class PhasePlan:
    """A phase resolved to absolute set points: start values ramp to end values over ramp_s.

    Attributes:
        spec: the scenario's phase.
        t_start, t_end: phase times [s].
        mode: the controller mode of the phase.
        p_start, p_end: (3,) set points of O_B in W [m].
        pitch_start, pitch_end, yaw_start, yaw_end: attitude references [rad].
        plate_goal: plate position to move to [m].
        plate_speed: plate rate limit of the phase [m/s], None for the platform's.
        dp: push depth at the tip [m] (carried over from an earlier phase), None when free.
    """

    spec: PhaseSpec
    t_start: float
    t_end: float
    mode: Mode
    p_start: F64
    p_end: F64
    pitch_start: float
    pitch_end: float
    yaw_start: float
    yaw_end: float
    plate_goal: float
    plate_speed: float | None
    dp: float | None

    def pushing(self) -> bool:
        """Whether the phase pushes on the wall (INTERACTION at dp > 0)."""
        return self.mode is Mode.INTERACTION and self.dp is not None and self.dp > 0


def wall_of(scn: Scenario) -> Wall:
    """The scenario's wall as a :class:`Wall`."""
    w = scn.wall
    return Wall(p_W0=(w.x_m, w.y_m, 0.0), yaw_rad=math.radians(w.yaw_deg))


def plan_phases(scn: Scenario, tip_x_m: float) -> list[PhasePlan]:
    """Resolve every phase of ``scn`` to absolute set points.

    Args:
        scn: the scenario.
        tip_x_m: x of the alignment-frame tip in B, L + L0 [m].
    """
    wall = wall_of(scn)
    n, p0 = wall.n_W, np.array(wall.p_W0)
    p = np.array(scn.initial.p_WB_m, dtype=float)
    pitch = math.radians(scn.initial.rpy_deg[1])
    yaw = math.radians(scn.initial.rpy_deg[2])
    plate = scn.initial.plate_l_m
    dp: float | None = None
    plans, t = [], 0.0
    for ph in scn.phases:
        p_end = np.array(ph.position_m, dtype=float) if ph.position_m is not None else p.copy()
        yaw_end = math.radians(ph.yaw_deg) if ph.yaw_deg is not None else yaw
        pitch_end = math.radians(ph.pitch_deg) if ph.pitch_deg is not None else pitch
        if ph.dp_m is not None or ph.position_m is not None:  # else the depth carries over
            dp = ph.dp_m
        if ph.dp_m is not None:
            b1 = np.array([math.cos(yaw_end), math.sin(yaw_end), 0.0])
            p_dp = p0 - ph.dp_m * n - tip_x_m * b1
            p_end = p_end + float(n @ (p_dp - p_end)) * n
        plate = ph.plate_target_m if ph.plate_target_m is not None else plate
        plans.append(
            PhasePlan(
                spec=ph, t_start=t, t_end=t + ph.duration_s, mode=Mode(ph.mode),
                p_start=p, p_end=p_end, pitch_start=pitch, pitch_end=pitch_end,
                yaw_start=yaw, yaw_end=yaw_end, plate_goal=plate,
                plate_speed=ph.plate_speed_m_s, dp=dp,
            )
        )
        p, pitch, yaw, t = p_end, pitch_end, yaw_end, t + ph.duration_s
    return plans


def pack_plans(plans: list[PhasePlan]) -> np.ndarray:
    """The phase table (n_phases, PLAN.size) of :func:`plan_phases`' output."""
    out = PLAN.zeros(len(plans))
    for r, p in zip(out, plans, strict=True):
        PLAN.pack(r, t_start=p.t_start, t_end=p.t_end, mode=p.mode is Mode.INTERACTION,
                  p_start=p.p_start, p_end=p.p_end, pitch_start=p.pitch_start,
                  pitch_end=p.pitch_end, yaw_start=p.yaw_start, yaw_end=p.yaw_end,
                  ramp=p.spec.ramp_s, plate_goal=p.plate_goal)
        if p.plate_speed is not None:
            PLAN.pack(r, has_plate_speed=1.0, plate_speed=p.plate_speed)
        if p.dp is not None:
            PLAN.pack(r, has_dp=1.0, dp=p.dp)
    return out


@jit
def phase_index(plans: np.ndarray, kp: int, t: float) -> int:
    """The phase active at ``t`` [s], searching forward from phase ``kp``."""
    while kp < plans.shape[0] - 1 and t >= plans[kp, P.t_end] - 1e-12:
        kp += 1
    return kp


@jit
def reference_at(pl: np.ndarray, t: float, ref: np.ndarray) -> None:
    """The controller's set point at ``t`` [s] within phase ``pl`` (PLAN.size,), into ``ref``.

    The set point moves linearly from the phase's start to its end values over ``ramp`` and
    holds them after; feed-forward velocity and acceleration are zero.
    """
    ramp = pl[P.ramp]
    if ramp <= 0.0:
        s = 1.0
    else:
        s = (t - pl[P.t_start]) / ramp
        s = 0.0 if 0.0 > s else s
        s = 1.0 if 1.0 < s else s
    ref[:] = 0.0
    ref[RF.mode] = pl[P.mode]
    for i in range(3):
        ref[RF.p_WD + i] = pl[P.p_start + i] + s * (pl[P.p_end + i] - pl[P.p_start + i])
    ref[RF.yaw] = pl[P.yaw_start] + s * (pl[P.yaw_end] - pl[P.yaw_start])
    ref[RF.pitch] = pl[P.pitch_start] + s * (pl[P.pitch_end] - pl[P.pitch_start])
    ref[RF.plate_goal] = pl[P.plate_goal]
    ref[RF.has_plate_speed] = pl[P.has_plate_speed]
    ref[RF.plate_speed] = pl[P.plate_speed]
