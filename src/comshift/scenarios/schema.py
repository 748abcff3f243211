"""Scenario schema: a timed list of phases over a wall, stored as YAML.

A scenario names its rates, the wall, the initial state and the phases. Each phase holds a mode
(navigation or interaction), a position set point of O_B and attitude references, an optional push
depth ``dp_m`` measured at the alignment-frame tip (dp = 0: tip on the wall; dp > 0: inside), and a
plate target. Set points ramp linearly from the previous phase's over ``ramp_s``.
Parameter overrides can target both copies (``params``), the plant only (``plant``) or the
controller only (``controller``: model error).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    field_validator,
    model_validator,
)

from comshift.params.schema import (
    CONTROL_RATE_HZ,
    CONTROL_RATE_WHY,
    DAMPING_NS_M,
    DAMPING_WHY,
    FRICTION,
    FRICTION_WHY,
    LENGTH_M,
    PLATE_SPEED_M_S,
    STIFFNESS_N_M,
    STIFFNESS_WHY,
    check_label,
)
from comshift.scenarios.faults import FaultSpec

Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]
#: Most phases of one scenario (each phase's statistics pass over the whole log).
MAX_PHASES = 1000
#: Positions of the wall, the vehicle and its set points [m]: a 10 km flight area around W's
#: origin (the numbers stay far from where products of them overflow).
POSITION_M = 1e4
#: Initial speed [m/s]: a multirotor's, at most 100 m/s.
SPEED_M_S = 100.0
#: Longest phase [s]: the phases' sum stays finite; the log-row limit
#: (:data:`comshift.sim.setup.MAX_LOG_ROWS` control steps) is what bounds a run.
PHASE_S = 1e12
#: Push depths [m]: at most 10 m into or out of the wall.
DP_M = 10.0
#: Physics rate [Hz]: at least the slowest control rate; the limit of physics steps per
#: control step (:data:`comshift.sim.setup.MAX_SUBSTEPS`) bounds it from above.
PHYSICS_RATE_HZ = (CONTROL_RATE_HZ[0], 1e9)
#: Characters of a name or title.
MAX_NAME = 200


def _check_range(field: str, v: tuple[float, ...] | None, top: float, why: str) -> None:
    """Each component of ``v`` within [-top, top]."""
    for i, x in enumerate(v or ()):
        if not -top <= x <= top:
            raise ValueError(f"{field}[{i}] = {x:g} must be in [{-top:g}, {top:g}] ({why})")


_WHERE = "within a 10 km flight area"
_ANGLE = "an angle in degrees, one turn"
_SLIP = "a slip speed, at most 10 m/s"
_DP = "a push depth, at most 10 m into or out of the wall"
_PITCH = "a pitch a multirotor holds, at most 60 deg"
_SCREW = "a lead screw's speed, at most 10 m/s"
_PLATE = "a plate position on the airframe, at most 10 m"
_PHASE = "a phase's length, at most 1e12 s (the log-row limit bounds a run)"
_PHYSICS = ("a physics rate of at least the slowest control rate, 10 Hz (one physics step per "
            "control step or more)")


def B(why: str, **constraints: Any) -> Any:
    """A bounded field; ``why`` says why (a value outside is refused with it)."""
    return Field(json_schema_extra={"bounds": why}, **constraints)


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class WallSpec(_Frozen):
    """The wall: a vertical plane through (x_m, y_m, 0) facing the vehicle at yaw_deg = 0."""

    enabled: bool = True
    x_m: Annotated[StrictFloat, B(_WHERE, ge=-POSITION_M, le=POSITION_M)] = 1.0
    y_m: Annotated[StrictFloat, B(_WHERE, ge=-POSITION_M, le=POSITION_M)] = 0.0
    yaw_deg: Annotated[StrictFloat, B(_ANGLE, ge=-180, le=180)] = 0.0
    # None: params.contact; bounds of params.contact (comshift.params.schema)
    stiffness_n_m: Annotated[StrictFloat | None, B(STIFFNESS_WHY, gt=0, le=STIFFNESS_N_M)] = None
    damping_ns_m: Annotated[StrictFloat | None, B(DAMPING_WHY, ge=0, le=DAMPING_NS_M)] = None
    friction: Annotated[StrictFloat | None, B(FRICTION_WHY, ge=0, le=FRICTION)] = None
    friction_v_eps_m_s: Annotated[StrictFloat, B(_SLIP, gt=0, le=10)] = 0.05


class InitialSpec(_Frozen):
    """Initial state; ``hover: true`` starts the rotors at hover speed."""

    p_WB_m: Vec3 = (0.0, 0.0, 1.0)
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    v_WB_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    plate_l_m: Annotated[StrictFloat, B(_PLATE, ge=0, le=LENGTH_M[1])] = 0.0
    hover: bool = True

    @model_validator(mode="after")
    def _bounded(self) -> InitialSpec:
        _check_range("initial.p_WB_m", self.p_WB_m, POSITION_M, _WHERE)
        _check_range("initial.rpy_deg", self.rpy_deg, 180.0, "an angle in degrees")
        _check_range("initial.v_WB_W_m_s", self.v_WB_W_m_s, SPEED_M_S, "a multirotor's speed")
        return self


class PhaseSpec(_Frozen):
    """One timed phase. Unset set points carry over from the previous phase."""

    name: Annotated[str, Field(max_length=MAX_NAME)]
    duration_s: Annotated[StrictFloat, B(_PHASE, gt=0, le=PHASE_S)]
    mode: Literal["navigation", "interaction"] = "navigation"
    position_m: Vec3 | None = None
    dp_m: Annotated[StrictFloat | None, B(_DP, ge=-DP_M, le=DP_M)] = None
    pitch_deg: Annotated[StrictFloat | None, B(_PITCH, ge=-60, le=60)] = None
    yaw_deg: Annotated[StrictFloat | None, B(_ANGLE, ge=-180, le=180)] = None
    plate_target_m: Annotated[StrictFloat | None, B(_PLATE, ge=0, le=LENGTH_M[1])] = None
    plate_speed_m_s: Annotated[StrictFloat | None, B(_SCREW,
                                                      gt=0, le=PLATE_SPEED_M_S)] = None
    ramp_s: Annotated[StrictFloat, Field(ge=0)] = 0.0
    settle_s: Annotated[StrictFloat | None, Field(ge=0)] = None  # stats start; None: half

    @field_validator("name")
    @classmethod
    def _printable_name(cls, v: str) -> str:
        return check_label("phase name", v)

    @model_validator(mode="after")
    def _ramp_fits(self) -> PhaseSpec:
        _check_range(f"phase '{self.name}': position_m", self.position_m, POSITION_M, _WHERE)
        if self.ramp_s > self.duration_s:
            raise ValueError(
                f"phase '{self.name}': ramp_s = {self.ramp_s} exceeds duration_s = "
                f"{self.duration_s}"
            )
        if self.settle_s is not None and self.settle_s >= self.duration_s:
            raise ValueError(
                f"phase '{self.name}': settle_s = {self.settle_s} must be below duration_s = "
                f"{self.duration_s}"
            )
        return self

    @property
    def stats_start_s(self) -> float:
        """Offset into the phase where its steady-state statistics start [s]."""
        return 0.5 * self.duration_s if self.settle_s is None else self.settle_s


class Scenario(_Frozen):
    """A closed-loop experiment: rates, wall, initial state and phases."""

    name: Annotated[str, Field(max_length=MAX_NAME)]
    title: Annotated[str, Field(max_length=MAX_NAME)] = ""  # one line for `scenarios list`
    description: Annotated[str, Field(max_length=10_000)] = ""
    fast: bool = False  # a shortened form (for quick runs and tests), labelled wherever shown
    seed: Annotated[StrictInt, Field(ge=0, lt=2**63)] = 0
    physics_rate_hz: Annotated[StrictFloat, B(_PHYSICS, ge=PHYSICS_RATE_HZ[0],
                                                  le=PHYSICS_RATE_HZ[1])] = 1000.0
    # None: params (control.rate_hz); the bounds of control.rate_hz
    control_rate_hz: Annotated[StrictFloat | None, B(CONTROL_RATE_WHY, ge=CONTROL_RATE_HZ[0],
                                                         le=CONTROL_RATE_HZ[1])] = None
    wall: WallSpec = WallSpec()
    initial: InitialSpec = InitialSpec()
    phases: Annotated[list[PhaseSpec], Field(min_length=1, max_length=MAX_PHASES)]
    params: dict[str, Any] = {}
    plant: dict[str, Any] = {}
    controller: dict[str, Any] = {}
    plate_requires_contact: bool = True
    allocator: Literal["pinv", "bounded"] = "pinv"
    sensors: Literal["realistic", "ideal"] = "realistic"  # ideal: the controller sees the truth
    faults: Annotated[list[FaultSpec], Field(max_length=16)] = []  # comshift.scenarios.faults

    @field_validator("name", "title", "description")
    @classmethod
    def _printable(cls, v: str, info: Any) -> str:
        return check_label(info.field_name, v, lines=info.field_name == "description")

    @model_validator(mode="after")
    def _checks(self) -> Scenario:
        names = [p.name for p in self.phases]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"phase names must be unique; repeated: {', '.join(sorted(dup))}")
        for p in self.phases:
            if p.dp_m is not None and not self.wall.enabled:
                raise ValueError(f"phase '{p.name}' sets dp_m but wall.enabled is false")
        starts = self.phase_starts_s
        for i, fault in enumerate(self.faults):
            if fault.phase is not None and fault.phase not in starts:
                raise ValueError(f"faults.{i}: unknown phase '{fault.phase}' (phases: "
                                 f"{', '.join(names)})")
            if fault.start_s(starts) >= self.duration_s:
                raise ValueError(f"faults.{i}: starts at {fault.start_s(starts):g} s, after the "
                                 f"run's end ({self.duration_s:g} s)")
            if fault.kind in ("mocap_dropout", "mocap_freeze", "mocap_latency", "gyro_bias") \
                    and self.sensors == "ideal":
                raise ValueError(f"faults.{i}: a sensor fault needs sensors: realistic")
            if fault.kind == "wall" and not self.wall.enabled:
                raise ValueError(f"faults.{i}: a wall fault needs wall.enabled")
        return self

    @property
    def phase_starts_s(self) -> dict[str, float]:
        """Start time of each phase from the run's start [s], by name."""
        out, t = {}, 0.0
        for p in self.phases:
            out[p.name] = t
            t += p.duration_s
        return out

    @property
    def duration_s(self) -> float:
        """Total duration [s]: the sum of the phase durations."""
        return math.fsum(p.duration_s for p in self.phases)
