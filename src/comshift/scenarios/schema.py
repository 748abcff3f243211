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

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, model_validator

from comshift.scenarios.faults import FaultSpec

Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]
#: Most phases of one scenario (each phase's statistics pass over the whole log).
MAX_PHASES = 1000


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class WallSpec(_Frozen):
    """The wall: a vertical plane through (x_m, y_m, 0) facing the vehicle at yaw_deg = 0."""

    enabled: bool = True
    x_m: StrictFloat = 1.0
    y_m: StrictFloat = 0.0
    yaw_deg: Annotated[StrictFloat, Field(ge=-180, le=180)] = 0.0
    stiffness_n_m: Annotated[StrictFloat | None, Field(gt=0)] = None  # None: params.contact
    damping_ns_m: Annotated[StrictFloat | None, Field(ge=0)] = None
    friction: Annotated[StrictFloat | None, Field(ge=0)] = None
    friction_v_eps_m_s: Annotated[StrictFloat, Field(gt=0)] = 0.05


class InitialSpec(_Frozen):
    """Initial state; ``hover: true`` starts the rotors at hover speed."""

    p_WB_m: Vec3 = (0.0, 0.0, 1.0)
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    v_WB_W_m_s: Vec3 = (0.0, 0.0, 0.0)
    plate_l_m: Annotated[StrictFloat, Field(ge=0)] = 0.0
    hover: bool = True


class PhaseSpec(_Frozen):
    """One timed phase. Unset set points carry over from the previous phase."""

    name: str
    duration_s: Annotated[StrictFloat, Field(gt=0)]
    mode: Literal["navigation", "interaction"] = "navigation"
    position_m: Vec3 | None = None
    dp_m: StrictFloat | None = None
    pitch_deg: Annotated[StrictFloat | None, Field(ge=-60, le=60)] = None
    yaw_deg: Annotated[StrictFloat | None, Field(ge=-180, le=180)] = None
    plate_target_m: Annotated[StrictFloat | None, Field(ge=0)] = None
    plate_speed_m_s: Annotated[StrictFloat | None, Field(gt=0)] = None
    ramp_s: Annotated[StrictFloat, Field(ge=0)] = 0.0
    settle_s: Annotated[StrictFloat | None, Field(ge=0)] = None  # stats start; None: half

    @model_validator(mode="after")
    def _ramp_fits(self) -> PhaseSpec:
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

    name: str
    title: str = ""  # one line for `comshift scenarios list`
    description: str = ""
    fast: bool = False  # a shortened form (for quick runs and tests), labelled wherever shown
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    physics_rate_hz: Annotated[StrictFloat, Field(gt=0)] = 1000.0
    control_rate_hz: Annotated[StrictFloat | None, Field(gt=0)] = None  # None: params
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
