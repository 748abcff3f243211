"""Faults a scenario injects: what fails, when, for how long (``faults:`` in a scenario).

Each entry names a ``kind`` and when it starts: ``at_s`` seconds after the run's start, or
``after_s`` seconds into the phase named ``phase``; it lasts ``duration_s`` (default: to the end
of the run). The kinds and their own keys (units in the names):

=================  ==========================================================================
kind               effect (while active)
=================  ==========================================================================
``rotor``          rotor ``rotor`` (1..8) gives ``scale`` times its thrust and drag torque
                   (0: stopped or prop lost; the motor still reports its speed)
``mocap_dropout``  no motion-capture sample arrives (the estimate holds the last one)
``mocap_freeze``   motion capture keeps sending, but the pose is frozen at the last delivered
``mocap_latency``  motion capture delivers ``extra_s`` seconds later than its latency
``gyro_bias``      the gyro reads ``bias_rad_s`` (3, body frame B) on top of the rate
``wall``           ``action: remove`` (the wall is gone), ``move`` (``dx_m`` along the wall
                   normal away from the vehicle; negative: toward it) or ``slippery``
                   (tip-wall friction coefficient ``friction``)
``plate_stall``    the plate's lead screw holds its position, whatever it is commanded
``tilt_stall``     the back-rotor tilt servo holds its angle
``battery_sag``    the thrust ceiling falls by ``per_s`` (fraction of the fresh one per second)
                   from the start, down to ``floor``
``force``          an external force ``f_W_N`` (3, world frame W) at the body origin O_B
                   (``at: origin``, a gust) or at the alignment-frame tip (``at: tip``, a pull
                   on the frame)
=================  ==========================================================================

The run applies faults at control-period boundaries on both engines (:mod:`comshift.sim.faults`)
and reports each as an event in the summary.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt, model_validator

Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]

KINDS = ("rotor", "mocap_dropout", "mocap_freeze", "mocap_latency", "gyro_bias", "wall",
         "plate_stall", "tilt_stall", "battery_sag", "force")

#: The keys each kind requires, beyond the timing keys.
REQUIRED: dict[str, tuple[str, ...]] = {
    "rotor": ("rotor",),
    "mocap_latency": ("extra_s",),
    "gyro_bias": ("bias_rad_s",),
    "wall": ("action",),
    "battery_sag": ("per_s",),
    "force": ("f_W_N",),
}
#: The kind-specific keys each kind accepts.
ACCEPTED: dict[str, tuple[str, ...]] = {
    "rotor": ("rotor", "scale"),
    "mocap_latency": ("extra_s",),
    "gyro_bias": ("bias_rad_s",),
    "wall": ("action", "dx_m", "friction"),
    "battery_sag": ("per_s", "floor"),
    "force": ("f_W_N", "at"),
}
_SPECIFIC = ("rotor", "scale", "extra_s", "bias_rad_s", "action", "dx_m", "friction", "per_s",
             "floor", "f_W_N", "at")


class FaultSpec(BaseModel):
    """One fault of a scenario (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    kind: Literal[KINDS]  # type: ignore[valid-type]
    at_s: Annotated[StrictFloat | None, Field(ge=0, le=1e12)] = None
    phase: str | None = None
    after_s: Annotated[StrictFloat, Field(ge=0, le=1e12)] = 0.0
    duration_s: Annotated[StrictFloat | None, Field(gt=0, le=1e12)] = None
    rotor: Annotated[StrictInt | None, Field(ge=1, le=8)] = None
    scale: Annotated[StrictFloat, Field(ge=0, le=1)] = 0.0
    extra_s: Annotated[StrictFloat | None, Field(gt=0, le=10)] = None
    bias_rad_s: Vec3 | None = None
    action: Literal["remove", "move", "slippery"] | None = None
    dx_m: Annotated[StrictFloat, Field(ge=-1, le=10)] = 0.0
    friction: Annotated[StrictFloat, Field(ge=0, le=10)] = 0.0
    per_s: Annotated[StrictFloat | None, Field(gt=0, le=1)] = None
    floor: Annotated[StrictFloat, Field(ge=0, le=1)] = 0.0
    f_W_N: Vec3 | None = None
    at: Literal["origin", "tip"] = "origin"

    @model_validator(mode="after")
    def _keys_fit_the_kind(self) -> FaultSpec:
        if self.phase is not None:
            from comshift.params.schema import check_label

            check_label("faults: phase", self.phase)
        for name, v, top, why in (("bias_rad_s", self.bias_rad_s, 100.0, "a gyro's bias"),
                                  ("f_W_N", self.f_W_N, 1e4, "a force on a multirotor")):
            for i, x in enumerate(v or ()):
                if not -top <= x <= top:
                    raise ValueError(f"faults: {name}[{i}] = {x:g} must be in [{-top:g}, "
                                     f"{top:g}] ({why})")
        if (self.at_s is None) == (self.phase is None):
            raise ValueError(f"fault '{self.kind}': give exactly one of at_s (time from the "
                             "start) or phase (with after_s)")
        if self.at_s is not None and "after_s" in self.model_fields_set:
            raise ValueError(f"fault '{self.kind}': after_s goes with phase, not with at_s")
        for key in REQUIRED.get(self.kind, ()):
            if getattr(self, key) is None:
                raise ValueError(f"fault '{self.kind}' needs {key}")
        extra = [k for k in _SPECIFIC if k in self.model_fields_set
                 and k not in ACCEPTED.get(self.kind, ())]
        if extra:
            raise ValueError(f"fault '{self.kind}' takes no {', '.join(extra)}")
        if self.kind == "wall":
            if self.action == "move" and "dx_m" not in self.model_fields_set:
                raise ValueError("fault 'wall' with action move needs dx_m")
            if self.action == "slippery" and "friction" not in self.model_fields_set:
                raise ValueError("fault 'wall' with action slippery needs friction")
        if self.bias_rad_s is not None and any(abs(b) > 10 for b in self.bias_rad_s):
            raise ValueError("fault 'gyro_bias': bias_rad_s components must lie in [-10, 10]")
        if self.f_W_N is not None and any(abs(f) > 1000 for f in self.f_W_N):
            raise ValueError("fault 'force': f_W_N components must lie in [-1000, 1000] N")
        return self

    def start_s(self, phase_starts: dict[str, float]) -> float:
        """Start time from the run's start [s], given each phase's start time [s]."""
        if self.at_s is not None:
            return float(self.at_s)
        return phase_starts[str(self.phase)] + float(self.after_s)

    def end_s(self, phase_starts: dict[str, float]) -> float:
        """End time [s] (inf: to the end of the run)."""
        d = math.inf if self.duration_s is None else float(self.duration_s)
        return self.start_s(phase_starts) + d

    def label(self) -> str:
        """A short name for tables: the kind and its defining value."""
        k = self.kind
        if k == "rotor":
            return f"rotor {self.rotor} x{self.scale:g}"
        if k == "mocap_latency":
            return f"mocap latency +{self.extra_s:g} s"
        if k == "wall":
            return {"remove": "wall removed", "move": f"wall moved {self.dx_m:+g} m",
                    "slippery": f"wall mu={self.friction:g}"}[str(self.action)]
        if k == "battery_sag":
            return f"battery sag {self.per_s:g}/s"
        if k == "force":
            f = self.f_W_N or (0.0, 0.0, 0.0)
            return f"force {math.hypot(*f):g} N at {self.at}"
        return k.replace("_", " ")
