"""The flight supervisor: mode switching and every failsafe, as one deterministic state machine.

:class:`Supervisor` is stepped once per control period with what the vehicle knows
(:class:`SupervisorInput`) and returns what the node must do (:class:`Decision`): the supervisor's
state, the mode to command, whether the plate must stop and hold, whether the motors must be cut,
and the events of this step for the log. It is pure Python and NumPy: no transport, no plant, no
clock of its own (time is only the ``t`` it is given, so ``comshift fly`` and ``comshift simulate``
can both drive it).

States and what the node commands (:class:`SupervisorState`, :class:`Command`)::

    IDLE --armed+offboard--> NAVIGATION <--plan--> INTERACTION      (nominal: the plan's mode)
    INTERACTION --contact lost while pushing--> RETREAT
    any flying state --odometry stale/non-finite--> HOLD --hold_then_land_s--> LAND
    any flying state --tilt/rate beyond limits, intrusion--> HOLD
    NAVIGATION/INTERACTION --position/altitude error--> HOLD
    NAVIGATION/INTERACTION/RETREAT --PX4 left offboard or reports a failsafe--> PX4
    any engaged state --PX4 disarmed (not by comshift)--> DISARMED (absorbing but for a kill)
    any state --operator kill--> KILLED (absorbing)
    any flying state --operator hold/land--> HOLD/LAND; NOMINAL --operator retreat--> RETREAT
    RETREAT --operator clear (conditions gone)--> the plan's mode

Rules:

- **Latching.** RETREAT, HOLD, PX4, LAND, DISARMED, KILLED are failsafe states. Only RETREAT
  (comshift still flies the vehicle) can be cleared by the operator (:attr:`Operator.CLEAR`),
  which is refused while a failsafe condition is still present (odometry not fresh or not
  finite, tilt or rate beyond limits, a plate fault); in the others PX4 or nobody flies the
  vehicle and comshift never takes it back. A disarm comshift did not command (DISARMED) is
  never left, so nothing re-arms after an RC kill, the ground station or a PX4 failsafe.
- **Rules off.** A threshold is never disabled by a large number: each rule of :data:`RULES`
  is switched off only by naming it in ``disable``, and the first step logs one event per
  rule off.
- **Intrusion** (``intrusion``: another writer on the vehicle's topics, found by the link) holds
  a flying vehicle and keeps an idle one from engaging.
- **Following the plan**: from ``max(ramp_s, contact_settle_s)`` after a phase's start, the
  horizontal distance of O_B from the plan's set point ``p_WD`` (across the push direction
  while pushing) beyond ``max_position_error_m``, or the height error beyond
  ``max_altitude_error_m``, for ``tracking_error_s`` -> HOLD.
- **Severity.** A failsafe moves the state only toward a more severe one:
  NAVIGATION = INTERACTION < RETREAT < HOLD < PX4 < LAND < KILLED. The operator's hold, retreat
  and land are obeyed from any flying state (the operator is in charge); kill from any state.
- **Odometry** (stale: the newest sample is older than ``odometry_timeout_s``; or any of p_WB,
  R_WB, w_WB_B non-finite or of the wrong shape) hands back to PX4: HOLD, and LAND
  ``hold_then_land_s`` after the failsafe, whether or not the odometry comes back (the operator
  may hold or clear before). An operator hold cancels the timed landing.
- **Contact lost** counts only in INTERACTION while the plan pushes (dp > 0), from
  ``max(ramp_s, contact_settle_s)`` after the phase's start (as ``simulate``'s outcome monitor);
  out of contact for more than ``contact_lost_s`` -> RETREAT to the set point
  ``p_WB - standoff_m * push_dir_W`` (the plan's push direction, else the horizontal projection of
  x_B), latched at the moment of the failsafe.
- **Attitude and rate** (tilt of z_B from z_W beyond ``max_tilt_deg``, |w_WB_B| beyond
  ``max_rate_rad_s``) hand back to PX4: HOLD (no timed landing).
- **The plate** not following its command (``|cmd - measured| > plate_tolerance_m`` for more than
  ``plate_stall_s``), measured out of ``[plate_min_m, plate_max_m]`` by more than
  ``plate_tolerance_m`` or non-finite, or a fault code from the plate node
  (:class:`PlateFault`): the plate is stopped and held where it was last measured, and **the
  vehicle keeps flying its plan** (a held plate is a constant CoM offset, which the controller
  compensates from the measured l it keeps reading; a push may go on). The plate hold is latched
  until cleared. In every failsafe state the plate is held as well (PX4's controller does not
  know about a moving CoM).
- **PX4 leaving offboard** on its own (armed, offboard reported and then not, in a state that
  streams offboard commands) means PX4 or the pilot took over: state PX4, comshift commands
  nothing, so that it never fights PX4's own failsafe or the pilot.
- **Saturation** of the controller's allocation for more than ``saturated_s`` is a warning event
  only (as in ``simulate``); no state change.
- **Events** are logged exactly once when their condition triggers: a failsafe cause fires once
  until the operator clears (a plate fault once per fault code); the saturation warning once per
  saturated episode; mode switches, engagement and disarming on each change.
- **Time** ``t`` must not decrease; a smaller or non-finite ``t`` is replaced by the last one.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from comshift.errors import ComshiftInputError

F64 = NDArray[np.float64]


class SupervisorState(enum.Enum):
    """The supervisor's state (see the module docstring for the transitions)."""

    #: Not engaged: PX4 not armed or not in offboard yet; comshift commands nothing.
    IDLE = "idle"
    #: Following a navigation phase of the plan (PX4 flies the plan's set point).
    NAVIGATION = "navigation"
    #: Following an interaction phase of the plan (comshift's interaction controller).
    INTERACTION = "interaction"
    #: Failsafe: navigation (PX4 position control) to a standoff from the wall.
    RETREAT = "retreat"
    #: Failsafe: handed back to PX4's position hold; comshift's controller off.
    HOLD = "hold"
    #: Failsafe: PX4 left offboard on its own (its failsafe or the pilot); comshift sends nothing.
    PX4 = "px4"
    #: Failsafe: PX4 lands.
    LAND = "land"
    #: PX4 disarmed without comshift commanding it (an RC kill switch, the ground station, a
    #: PX4 failsafe): comshift commands nothing from then on and never re-arms.
    DISARMED = "disarmed"
    #: Operator kill: motors off, latched for good.
    KILLED = "killed"


class Command(enum.Enum):
    """What the node commands PX4 in a state (:data:`COMMAND_OF`)."""

    #: No actuator commands and no mode requests (the node may stream its heartbeat).
    NONE = "none"
    #: Offboard: the plan's navigation set point (``trajectory_setpoint``).
    NAVIGATION = "navigation"
    #: Offboard: comshift's interaction controller (``actuator_motors``, ``actuator_servos``).
    INTERACTION = "interaction"
    #: Offboard: ``trajectory_setpoint`` at :attr:`Decision.setpoint_W`.
    RETREAT = "retreat"
    #: PX4 position hold (request it once, on entering), comshift's controller off.
    HOLD = "hold"
    #: PX4 land (request it once, on entering).
    LAND = "land"
    #: Motors off (flight termination / forced disarm), repeated every step.
    KILL = "kill"


#: The command of each state.
COMMAND_OF = {
    SupervisorState.IDLE: Command.NONE, SupervisorState.NAVIGATION: Command.NAVIGATION,
    SupervisorState.INTERACTION: Command.INTERACTION, SupervisorState.RETREAT: Command.RETREAT,
    SupervisorState.HOLD: Command.HOLD, SupervisorState.PX4: Command.NONE,
    SupervisorState.LAND: Command.LAND, SupervisorState.DISARMED: Command.NONE,
    SupervisorState.KILLED: Command.KILL,
}

#: Severity of each state: a failsafe only moves toward a higher one.
SEVERITY = {
    SupervisorState.IDLE: 0, SupervisorState.NAVIGATION: 0, SupervisorState.INTERACTION: 0,
    SupervisorState.RETREAT: 1, SupervisorState.HOLD: 2, SupervisorState.PX4: 3,
    SupervisorState.LAND: 4, SupervisorState.DISARMED: 5, SupervisorState.KILLED: 6,
}

#: States that follow the plan.
NOMINAL = frozenset({SupervisorState.NAVIGATION, SupervisorState.INTERACTION})
#: Latched failsafe states.
FAILSAFE = frozenset({SupervisorState.RETREAT, SupervisorState.HOLD, SupervisorState.PX4,
                      SupervisorState.LAND, SupervisorState.DISARMED, SupervisorState.KILLED})
#: Failsafe states an operator clear may leave (comshift still flies the vehicle in them); in
#: every other failsafe state PX4 or nobody flies it, and comshift never takes it back.
CLEARABLE = frozenset({SupervisorState.RETREAT})
#: States after which the node has nothing left to command (it stops soon after).
FINAL = frozenset({SupervisorState.PX4, SupervisorState.DISARMED, SupervisorState.KILLED})
#: States in which the node streams offboard commands.
OFFBOARD = frozenset({SupervisorState.NAVIGATION, SupervisorState.INTERACTION,
                      SupervisorState.RETREAT})


class Cause(enum.Enum):
    """Why an event was logged."""

    ENGAGED = "engaged"
    MODE_SWITCH = "mode_switch"
    DISARMED = "disarmed"
    ODOMETRY_STALE = "odometry_stale"
    ODOMETRY_NON_FINITE = "odometry_non_finite"
    LAND_AFTER_HOLD = "land_after_hold"
    CONTACT_LOST = "contact_lost"
    ATTITUDE = "attitude"
    RATE = "rate"
    PLATE_NOT_FOLLOWING = "plate_not_following"
    PLATE_OUT_OF_RANGE = "plate_out_of_range"
    PLATE_FAULT = "plate_fault"
    PX4_OFFBOARD_LOST = "px4_offboard_lost"
    PX4_FAILSAFE = "px4_failsafe"
    INTRUSION = "intrusion"
    POSITION_ERROR = "position_error"
    ALTITUDE_ERROR = "altitude_error"
    RULE_DISABLED = "rule_disabled"
    SATURATED = "saturated"
    OPERATOR_HOLD = "operator_hold"
    OPERATOR_RETREAT = "operator_retreat"
    OPERATOR_LAND = "operator_land"
    OPERATOR_KILL = "operator_kill"
    OPERATOR_CLEAR = "operator_clear"
    OPERATOR_REFUSED = "operator_refused"


class Operator(enum.Enum):
    """An operator command from the console."""

    HOLD = "hold"
    RETREAT = "retreat"
    LAND = "land"
    KILL = "kill"
    #: Leave a latched failsafe state (and the plate hold) for the plan's mode.
    CLEAR = "clear"


class PlateFault(enum.Enum):
    """A fault reported by the plate node."""

    STALL = "stall"
    OUT_OF_RANGE = "out_of_range"
    HARDWARE_ERROR = "hardware_error"
    COMM_LOST = "comm_lost"


@dataclass(frozen=True, slots=True)
class Event:
    """One supervisor event, for the log.

    Attributes:
        t: time of the step that triggered it [s].
        cause: why.
        state: the supervisor's state right after the event.
        message: one line a person can read.
        values: the values that triggered it (SI units, named with their unit).
    """

    t: float
    cause: Cause
    state: SupervisorState
    message: str
    values: Mapping[str, float | str] = field(default_factory=dict)

    def record(self) -> dict[str, Any]:
        """The event as a flat JSON-ready mapping: t_s, cause, state, message, then the values."""
        return {"t_s": self.t, "cause": self.cause.value, "state": self.state.value,
                "message": self.message, **dict(self.values)}


def _real(v: Any) -> Any:
    """A threshold must be a real number: no bool, no string (YAML ``true`` is not 1)."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise PydanticCustomError("number", "must be a number, not {kind}",
                                  {"kind": type(v).__name__})
    return v


def _limit(default: float, lo: float, hi: float, why: str) -> Any:
    """A threshold field: ``default`` within the stated safe range [lo, hi], and why."""
    return Field(default, ge=lo, le=hi, allow_inf_nan=False, description=why)


Threshold = Annotated[float, BeforeValidator(_real)]

#: Rules a flight configuration may switch off by name (``supervisor.disable``); each one
#: disabled is logged as an event when the flight starts. Staleness, non-finite odometry,
#: intrusion by another writer, a disarm or kill comshift did not command, and PX4 taking over
#: cannot be disabled.
RULES = ("attitude", "rate", "position_error", "altitude_error", "contact_lost", "plate",
         "saturated")


class SupervisorConfig(BaseModel):
    """Failsafe thresholds, each within a stated safe range (``[lo, hi]`` below).

    A rule is switched off only by naming it in ``disable`` (one of :data:`RULES`), never by a
    large number. Attributes (default, safe range, unit):

    Attributes:
        odometry_timeout_s: newest valid odometry sample may be this old (0.1, [0.02, 0.5] s).
        hold_then_land_s: after an odometry failsafe PX4 holds this long, then lands
            (5, [0, 60] s).
        contact_lost_s: out of contact this long while pushing -> RETREAT (0.5, [0.05, 5] s).
        contact_settle_s: contact and tracking count from max(ramp_s, this) after a phase
            starts (1, [0, 10] s).
        standoff_m: RETREAT set point this far back along the push (0.3, [0.1, 2] m).
        max_tilt_deg: tilt of z_B from vertical beyond this -> HOLD (30, [5, 60] deg).
        max_rate_rad_s: |w_WB_B| beyond this -> HOLD (3, [0.5, 10] rad/s).
        max_position_error_m: horizontal distance of O_B from the plan's set point (across the
            push direction while pushing) beyond this -> HOLD (0.5, [0.05, 2] m).
        max_altitude_error_m: |z_WB - z_WD| beyond this -> HOLD (0.3, [0.05, 1] m).
        tracking_error_s: a position or altitude error must last this long (0.2, [0, 2] s).
        plate_tolerance_m: the plate may be this far from its command (0.005, [0.0005, 0.05] m).
        plate_stall_s: the plate may be off its command this long (0.5, [0.05, 5] s).
        plate_min_m: lower end of the plate's range along +x_B (0, [0, 1] m).
        plate_max_m: upper end of the plate's range along +x_B (0.18, (plate_min_m, 1] m).
        saturated_s: allocation saturated this long -> warning event (1, [0.05, 10] s).
        odometry_max_future_s: a sample stamped this far ahead of the node's clock is still
            accepted (clock-sync jitter) (0.005, [0, 0.05] s).
        odometry_max_position_std_m: largest position standard deviation accepted
            (0.1, [0.005, 1] m).
        odometry_max_velocity_std_m_s: largest velocity standard deviation accepted
            (0.3, [0.01, 3] m/s).
        odometry_max_attitude_std_rad: largest attitude standard deviation accepted
            (0.1, [0.005, 0.5] rad).
        odometry_max_speed_m_s: a sample may lie at most this speed times the time since the
            previous one, plus ``odometry_jump_m``, from it (5, [0.5, 20] m/s).
        odometry_jump_m: the position jump allowed on top of the speed bound (0.05, [0.005, 0.5] m).
        odometry_max_accel_m_s2: a sample may lie at most ``odometry_jump_m`` plus half this
            acceleration times the time squared from where the previous one's velocity carries
            it (30, [5, 100] m/s^2): a spoofed offset is refused until the stale rule holds.
        disable: rules switched off (:data:`RULES`), each logged when the flight starts.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    odometry_timeout_s: Threshold = _limit(0.1, 0.02, 0.5, "PX4 sends odometry at 100 Hz")
    hold_then_land_s: Threshold = _limit(5.0, 0.0, 60.0, "PX4 holds, then lands")
    contact_lost_s: Threshold = _limit(0.5, 0.05, 5.0, "a bounce lasts about 0.1 s")
    contact_settle_s: Threshold = _limit(1.0, 0.0, 10.0, "the impedance settles in ~1 s")
    standoff_m: Threshold = _limit(0.3, 0.1, 2.0, "clear of the wall, inside a room")
    max_tilt_deg: Threshold = _limit(30.0, 5.0, 60.0, "the push tilts the body a few deg")
    max_rate_rad_s: Threshold = _limit(3.0, 0.5, 10.0, "the attitude loop's rates")
    max_position_error_m: Threshold = _limit(0.5, 0.05, 2.0, "ramped set points track closely")
    max_altitude_error_m: Threshold = _limit(0.3, 0.05, 1.0, "K_z holds height to cm")
    tracking_error_s: Threshold = _limit(0.2, 0.0, 2.0, "a free fall drops 0.2 m in 0.2 s")
    plate_tolerance_m: Threshold = _limit(0.005, 0.0005, 0.05, "the screw's backlash")
    plate_stall_s: Threshold = _limit(0.5, 0.05, 5.0, "the servo's acceleration")
    plate_min_m: Threshold = _limit(0.0, 0.0, 1.0, "the plate's travel")
    plate_max_m: Threshold = _limit(0.18, 0.0, 1.0, "the paper's largest plate position")
    saturated_s: Threshold = _limit(1.0, 0.05, 10.0, "as simulate's outcome monitor")
    odometry_max_future_s: Threshold = _limit(0.005, 0.0, 0.05, "time-sync jitter")
    odometry_max_position_std_m: Threshold = _limit(0.1, 0.005, 1.0, "motion capture: mm")
    odometry_max_velocity_std_m_s: Threshold = _limit(0.3, 0.01, 3.0, "EKF velocity")
    odometry_max_attitude_std_rad: Threshold = _limit(0.1, 0.005, 0.5, "EKF attitude")
    odometry_max_speed_m_s: Threshold = _limit(5.0, 0.5, 20.0, "the vehicle's top speed")
    odometry_jump_m: Threshold = _limit(0.05, 0.005, 0.5, "motion-capture noise and lag")
    odometry_max_accel_m_s2: Threshold = _limit(30.0, 5.0, 100.0, "3 g: more than the rotors give")
    disable: tuple[Literal[RULES], ...] = ()  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _plate_range(self) -> SupervisorConfig:
        if not self.plate_max_m > self.plate_min_m:
            raise ValueError(f"plate_max_m = {self.plate_max_m} must be above plate_min_m = "
                             f"{self.plate_min_m}")
        return self

    def enabled(self, rule: str) -> bool:
        """Whether rule ``rule`` of :data:`RULES` is on."""
        return rule not in self.disable

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str = "supervisor") -> SupervisorConfig:
        """A config from a (partial) mapping, e.g. a flight YAML's ``supervisor`` section.

        Raises:
            ComshiftInputError: one line for an unknown key or a value that breaks its rule.
        """
        from comshift.params.load import validate

        if not isinstance(data, Mapping):
            raise ComshiftInputError(f"{where}: must be a mapping of thresholds")
        return validate(cls, dict(data), where)


@dataclass(frozen=True, slots=True)
class PlanState:
    """The plan's current phase, as the supervisor needs it.

    Attributes:
        interaction: the phase's mode is interaction (else navigation).
        pushing: the phase pushes on the wall (interaction at dp > 0).
        phase_start_s: start of the phase [s], on the supervisor's clock.
        ramp_s: the phase's set-point ramp [s]; contact counts from
            ``phase_start_s + max(ramp_s, contact_settle_s)``.
        push_dir_W: (3,) unit direction of the push, into the wall, in W (the wall's inward
            normal), or None: the horizontal projection of x_B is used.
    """

    interaction: bool = False
    pushing: bool = False
    phase_start_s: float = 0.0
    ramp_s: float = 0.0
    push_dir_W: F64 | None = None

    @classmethod
    def of_phase(cls, phase: Any, push_dir_W: Any = None, t0_s: float = 0.0) -> PlanState:
        """From a :class:`comshift.sim.phases.PhasePlan`.

        Anything with a PhasePlan's ``mode``, ``pushing()``, ``t_start`` and ``spec.ramp_s`` does.

        Args:
            phase: the phase.
            push_dir_W: (3,) push direction into the wall in W (minus the wall's outward normal
                ``Wall.n_W``), or None.
            t0_s: the supervisor's time of the plan's t = 0 [s].
        """
        mode = getattr(phase.mode, "value", phase.mode)
        return cls(interaction=mode == "interaction", pushing=bool(phase.pushing()),
                   phase_start_s=t0_s + float(phase.t_start), ramp_s=float(phase.spec.ramp_s),
                   push_dir_W=None if push_dir_W is None else np.asarray(push_dir_W, float))


def _identity() -> F64:
    return np.eye(3)


def _zeros() -> F64:
    return np.zeros(3)


@dataclass(frozen=True, slots=True)
class SupervisorInput:
    """What the vehicle knows at one control step.

    Attributes:
        t: time of the step [s], monotonic (not wall-clock).
        odom_stamp_s: sample time of the newest odometry sample, on the same clock as t [s].
        odom_new: a new odometry sample arrived since the last step (its stamp is odom_stamp_s).
        p_WB: (3,) estimated position of O_B in W [m].
        R_WB: (3, 3) estimated attitude, B to W.
        w_WB_B: (3,) estimated angular velocity of B relative to W, in B [rad/s].
        in_contact: the tip's contact switch.
        plan: the plan's current phase.
        plate_cmd_m: the plate command along +x_B [m].
        plate_meas_m: the measured plate position along +x_B [m].
        plate_fault: a fault code reported by the plate node this step, or None.
        saturated: the controller's allocation is saturated this step.
        operator: an operator command given this step, or None.
        armed: PX4 reports armed.
        offboard: PX4 reports offboard mode.
        p_WD: (3,) the plan's position set point of O_B in W [m], or None (no tracking check).
        px4_failsafe: PX4 reports one of its own failsafes active (``VehicleStatus.failsafe``).
        intrusion: a writer other than this node and the vehicle on the vehicle's topics (one
            line naming it), or None.
    """

    t: float
    odom_stamp_s: float = -math.inf
    odom_new: bool = False
    p_WB: F64 = field(default_factory=_zeros)
    R_WB: F64 = field(default_factory=_identity)
    w_WB_B: F64 = field(default_factory=_zeros)
    in_contact: bool = False
    plan: PlanState = field(default_factory=PlanState)
    plate_cmd_m: float = 0.0
    plate_meas_m: float = 0.0
    plate_fault: PlateFault | None = None
    saturated: bool = False
    operator: Operator | None = None
    armed: bool = False
    offboard: bool = False
    p_WD: F64 | None = None
    px4_failsafe: bool = False
    intrusion: str | None = None


@dataclass(frozen=True, slots=True)
class Decision:
    """What the node must do this step.

    Attributes:
        t: the step's time [s].
        state: the supervisor's state after the step.
        command: what to command PX4 (:data:`COMMAND_OF` of the state).
        entered: the state changed this step (send one-shot mode requests now).
        setpoint_W: (3,) position set point of O_B in W [m] in RETREAT, else None.
        plate_hold: stop the plate and hold it at plate_hold_m.
        plate_hold_m: where to hold the plate along +x_B [m] (None when not held, or never
            measured).
        motors_off: cut the motors (KILLED).
        ready: odometry fresh and finite, attitude and rate within limits, no plate fault: the
            node may arm and engage.
        odometry_age_s: age of the newest odometry sample [s] (inf before the first).
        events: the events of this step.
    """

    t: float
    state: SupervisorState
    command: Command
    entered: bool
    setpoint_W: F64 | None
    plate_hold: bool
    plate_hold_m: float | None
    motors_off: bool
    ready: bool
    odometry_age_s: float
    events: tuple[Event, ...]

    @property
    def offboard(self) -> bool:
        """Whether the node streams offboard commands (navigation, interaction, retreat)."""
        return self.command in (Command.NAVIGATION, Command.INTERACTION, Command.RETREAT)


def _vector(x: Any, shape: tuple[int, ...]) -> F64 | None:
    """``x`` as a finite float array of ``shape``, or None."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.shape != shape or not np.all(np.isfinite(a)):
        return None
    return a


def _number(x: Any) -> float:
    """``x`` as a float (NaN when it is not a real number)."""
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return math.nan


class Supervisor:
    """The flight supervisor (module docstring): step it once per control period.

    Args:
        config: thresholds; the defaults when None.

    Attributes:
        config: the thresholds.
        events: every event so far, in order.
    """

    def __init__(self, config: SupervisorConfig | None = None) -> None:
        self.config = config if config is not None else SupervisorConfig()
        self.events: list[Event] = []
        self._state = SupervisorState.IDLE
        self._t = -math.inf
        self._odom_stamp = -math.inf
        self._fired: set[Any] = set()  # failsafe keys fired since the last clear
        self._land_at: float | None = None  # odometry failsafe: LAND at this time
        self._setpoint: F64 | None = None
        self._plate_hold = False
        self._plate_hold_m: float | None = None
        self._plate_last: float | None = None  # last finite plate measurement (else command)
        self._plate_off_since: float | None = None
        self._out_since: float | None = None
        self._sat_since: float | None = None
        self._sat_fired = False
        self._armed = False
        self._offboard = False
        self._p_last: F64 | None = None  # last finite position [m]
        self._R_last: F64 | None = None
        self._started = False
        self._intruded = False
        self._pos_err_since: float | None = None
        self._alt_err_since: float | None = None

    @property
    def state(self) -> SupervisorState:
        """The current state."""
        return self._state

    # -- one step ---------------------------------------------------------------------------

    def step(self, inp: SupervisorInput) -> Decision:
        """Advance by one control period; never raises on values of the declared types.

        Args:
            inp: what the vehicle knows now.

        Returns:
            What the node must do this step, with the step's events.
        """
        c = self.config
        t = _number(inp.t)
        t = t if math.isfinite(t) and t >= self._t else self._t
        t = t if math.isfinite(t) else 0.0
        self._t = t
        before = self._state
        out: list[Event] = []

        # ---- what the inputs say
        if bool(inp.odom_new):
            stamp = _number(inp.odom_stamp_s)  # a stamp from the future counts as now
            self._odom_stamp = min(stamp, t) if math.isfinite(stamp) else -math.inf
        age = t - self._odom_stamp if self._odom_stamp > -math.inf else math.inf
        p = _vector(inp.p_WB, (3,))
        R = _vector(inp.R_WB, (3, 3))
        w = _vector(inp.w_WB_B, (3,))
        finite = p is not None and R is not None and w is not None
        if finite:
            self._p_last, self._R_last = p, R
        fresh = age <= c.odometry_timeout_s
        tilt_deg = math.degrees(math.acos(min(1.0, max(-1.0, float(R[2, 2]))))) if R is not None \
            else math.nan
        rate = math.hypot(*w) if w is not None else math.nan
        tilt_bad = R is not None and tilt_deg > c.max_tilt_deg and c.enabled("attitude")
        rate_bad = w is not None and rate > c.max_rate_rad_s and c.enabled("rate")
        meas = _number(inp.plate_meas_m)
        cmd = _number(inp.plate_cmd_m)
        if math.isfinite(meas):
            self._plate_last = meas
        elif self._plate_last is None and math.isfinite(cmd):
            self._plate_last = cmd
        fault = inp.plate_fault if isinstance(inp.plate_fault, PlateFault) else None
        lo, hi, tol = c.plate_min_m, c.plate_max_m, c.plate_tolerance_m
        plate_range_bad = not (lo - tol <= meas <= hi + tol) and c.enabled("plate")
        armed, offboard = bool(inp.armed), bool(inp.offboard)
        plan = inp.plan if isinstance(inp.plan, PlanState) else PlanState()
        plan_state = SupervisorState.INTERACTION if plan.interaction else \
            SupervisorState.NAVIGATION
        op = inp.operator if isinstance(inp.operator, Operator) else None

        def emit(cause: Cause, message: str, **values: float | str) -> None:
            out.append(Event(t, cause, self._state, message, values))

        def fire(key: Any, target: SupervisorState | None, cause: Cause, message: str,
                 **values: float | str) -> bool:
            """Log a failsafe once per latch and move toward ``target``; whether it fired."""
            if key in self._fired:
                return False
            self._fired.add(key)
            if target is not None and SEVERITY[target] > SEVERITY[self._state]:
                self._enter(target)
            emit(cause, message, **values)
            return True

        if not self._started:
            self._started = True
            for rule in c.disable:
                emit(Cause.RULE_DISABLED, f"failsafe rule '{rule}' disabled by the flight "
                     "configuration", rule=rule)
        if self._state is SupervisorState.KILLED:
            return self._decision(t, before, out, age, ready=False)

        # ---- operator kill: first, always
        if op is Operator.KILL:
            self._enter(SupervisorState.KILLED)
            emit(Cause.OPERATOR_KILL, "operator kill: motors off, latched")
            return self._decision(t, before, out, age, ready=False)
        if self._state is SupervisorState.DISARMED:
            self._armed, self._offboard = armed, offboard
            return self._decision(t, before, out, age, ready=False)

        # ---- engagement, disarming, PX4 taking over
        if self._state is SupervisorState.IDLE:
            if armed and offboard and not self._intruded:
                self._enter(plan_state)
                emit(Cause.ENGAGED, f"PX4 armed and in offboard: following the plan "
                     f"({plan_state.value})")
        elif self._armed and not armed:
            was = self._state
            self._enter(SupervisorState.DISARMED)
            why = "after landing" if was is SupervisorState.LAND else (
                f"in {was.value} (not commanded by comshift: a kill switch, the ground station "
                "or a PX4 failsafe)")
            emit(Cause.DISARMED, f"PX4 reports disarmed {why}: comshift stops commanding and "
                 "will not re-arm")
            self._armed, self._offboard = armed, offboard
            return self._decision(t, before, out, age, ready=False)
        elif self._state in OFFBOARD and bool(inp.px4_failsafe):  # (it leaves offboard too)
            fire(Cause.PX4_FAILSAFE, SupervisorState.PX4, Cause.PX4_FAILSAFE,
                 "PX4 reports a failsafe of its own: PX4 is in control, comshift sends nothing")
        elif self._state in OFFBOARD and self._offboard and not offboard and armed:
            fire(Cause.PX4_OFFBOARD_LOST, SupervisorState.PX4, Cause.PX4_OFFBOARD_LOST,
                 "PX4 left offboard on its own: PX4 or the pilot is in control, comshift "
                 "sends nothing")
        self._armed, self._offboard = armed, offboard
        flying = self._state is not SupervisorState.IDLE

        # ---- another writer on the vehicle's topics
        intrusion = inp.intrusion if isinstance(inp.intrusion, str) and inp.intrusion else None
        if intrusion is not None:
            self._intruded = True
            if fire(Cause.INTRUSION, SupervisorState.HOLD if flying else None, Cause.INTRUSION,
                    f"intrusion: {intrusion}: "
                    + ("handing back to PX4 (hold)" if flying else "comshift will not engage"),
                    writer=intrusion):
                pass

        # ---- the plan's mode
        if self._state in NOMINAL and plan_state is not self._state:
            old = self._state
            self._enter(plan_state)
            emit(Cause.MODE_SWITCH, f"plan: {old.value} -> {plan_state.value}")

        # ---- odometry
        if flying and not finite:
            if fire(Cause.ODOMETRY_NON_FINITE, SupervisorState.HOLD, Cause.ODOMETRY_NON_FINITE,
                    f"non-finite or malformed odometry: handing back to PX4 (hold, land after "
                    f"{c.hold_then_land_s:g} s)"):
                self._start_land_timer(t)
        if flying and not fresh:
            if fire(Cause.ODOMETRY_STALE, SupervisorState.HOLD, Cause.ODOMETRY_STALE,
                    f"odometry stale: age {age:.3f} s > {c.odometry_timeout_s:g} s: handing "
                    f"back to PX4 (hold, land after {c.hold_then_land_s:g} s)",
                    odometry_age_s=age, odometry_timeout_s=c.odometry_timeout_s):
                self._start_land_timer(t)

        # ---- following the plan: position and altitude error
        self._tracking(t, p, inp, plan, fire)

        # ---- attitude and rate
        if flying and tilt_bad:
            fire(Cause.ATTITUDE, SupervisorState.HOLD, Cause.ATTITUDE,
                 f"tilt {tilt_deg:.1f} deg > {c.max_tilt_deg:g} deg: handing back to PX4 (hold)",
                 tilt_deg=tilt_deg, max_tilt_deg=c.max_tilt_deg)
        if flying and rate_bad:
            fire(Cause.RATE, SupervisorState.HOLD, Cause.RATE,
                 f"body rate {rate:.2f} rad/s > {c.max_rate_rad_s:g} rad/s: handing back to PX4 "
                 "(hold)", rate_rad_s=rate, max_rate_rad_s=c.max_rate_rad_s)

        # ---- contact lost during a push
        counting = (self._state is SupervisorState.INTERACTION and bool(plan.pushing)
                    and t >= _number(plan.phase_start_s)
                    + max(_number(plan.ramp_s), c.contact_settle_s))
        if counting and not bool(inp.in_contact) and c.enabled("contact_lost"):
            if self._out_since is None:
                self._out_since = t
            out_s = t - self._out_since
            if out_s > c.contact_lost_s and finite:
                sp = self._retreat_point(plan, p, R)
                if Cause.CONTACT_LOST not in self._fired:
                    self._setpoint = sp
                fire(Cause.CONTACT_LOST, SupervisorState.RETREAT, Cause.CONTACT_LOST,
                     f"contact lost for {out_s:.2f} s > {c.contact_lost_s:g} s while pushing: "
                     f"retreat {c.standoff_m:g} m from the wall",
                     out_of_contact_s=out_s, contact_lost_s=c.contact_lost_s,
                     setpoint_x_m=float(sp[0]), setpoint_y_m=float(sp[1]),
                     setpoint_z_m=float(sp[2]))
        else:
            self._out_since = None

        # ---- the plate
        plate_rules = c.enabled("plate")
        off = not (abs(cmd - meas) <= tol) and plate_rules
        if off:
            if self._plate_off_since is None:
                self._plate_off_since = t
            off_s = t - self._plate_off_since
            if off_s > c.plate_stall_s and fire(
                    Cause.PLATE_NOT_FOLLOWING, None, Cause.PLATE_NOT_FOLLOWING,
                    f"plate not following: |cmd - measured| = {abs(cmd - meas):.4f} m > "
                    f"{tol:g} m for {off_s:.2f} s: plate stopped and held",
                    plate_cmd_m=cmd, plate_meas_m=meas, plate_tolerance_m=tol):
                self._hold_plate()
        else:
            self._plate_off_since = None
        if plate_range_bad and fire(
                Cause.PLATE_OUT_OF_RANGE, None, Cause.PLATE_OUT_OF_RANGE,
                f"plate at {meas:.4f} m, out of [{lo:g}, {hi:g}] m: plate stopped and held",
                plate_meas_m=meas, plate_min_m=lo, plate_max_m=hi):
            self._hold_plate()
        if fault is not None and fire(
                (Cause.PLATE_FAULT, fault), None, Cause.PLATE_FAULT,
                f"plate node reports {fault.value}: plate stopped and held",
                code=fault.value, plate_meas_m=meas):
            self._hold_plate()

        # ---- saturation (warning only)
        if self._state in NOMINAL and bool(inp.saturated) and c.enabled("saturated"):
            if self._sat_since is None:
                self._sat_since = t
            sat_s = t - self._sat_since
            if sat_s > c.saturated_s and not self._sat_fired:
                self._sat_fired = True
                emit(Cause.SATURATED, f"allocation saturated for {sat_s:.2f} s > "
                     f"{c.saturated_s:g} s (warning only)", saturated_s=sat_s)
        else:
            self._sat_since, self._sat_fired = None, False

        # ---- hold, then land (odometry)
        if self._land_at is not None and t >= self._land_at:
            self._land_at = None
            if self._state is SupervisorState.HOLD:
                self._enter(SupervisorState.LAND)
                emit(Cause.LAND_AFTER_HOLD, f"held {c.hold_then_land_s:g} s after the odometry "
                     "failsafe: PX4 lands", hold_then_land_s=c.hold_then_land_s)

        # ---- operator hold, retreat, land, clear
        ready = finite and fresh and not tilt_bad and not rate_bad and not self._intruded
        plate_ok = fault is None and not plate_range_bad
        if op is not None and not flying:
            if op is Operator.CLEAR and plate_ok:
                self._release_plate()
                emit(Cause.OPERATOR_CLEAR, "operator clear: plate hold released")
            else:
                emit(Cause.OPERATOR_REFUSED, f"operator {op.value} refused: not engaged")
        elif op is Operator.HOLD:
            self._enter(SupervisorState.HOLD)
            self._land_at = None
            emit(Cause.OPERATOR_HOLD, "operator hold: handing back to PX4 (hold)")
        elif op is Operator.LAND:
            self._enter(SupervisorState.LAND)
            emit(Cause.OPERATOR_LAND, "operator land: PX4 lands")
        elif op is Operator.RETREAT and self._state in FAILSAFE - CLEARABLE:
            emit(Cause.OPERATOR_REFUSED, f"operator retreat refused: in {self._state.value} "
                 "PX4 flies the vehicle and comshift does not take it back")
        elif op is Operator.RETREAT:
            if finite and fresh:
                self._setpoint = self._retreat_point(plan, p, R)
                self._enter(SupervisorState.RETREAT)
                sp = self._setpoint
                emit(Cause.OPERATOR_RETREAT, f"operator retreat: {c.standoff_m:g} m from the "
                     "wall", setpoint_x_m=float(sp[0]), setpoint_y_m=float(sp[1]),
                     setpoint_z_m=float(sp[2]))
            else:
                emit(Cause.OPERATOR_REFUSED, "operator retreat refused: no valid odometry to "
                     "retreat from")
        elif op is Operator.CLEAR and self._state in FAILSAFE - CLEARABLE:
            if plate_ok:
                self._release_plate()
            emit(Cause.OPERATOR_REFUSED, f"operator clear refused: in {self._state.value} PX4 "
                 "flies the vehicle and comshift does not take it back"
                 + (" (plate hold released)" if plate_ok else ""))
        elif op is Operator.CLEAR:
            why = [w_ for w_, bad in (("odometry not fresh", not fresh),
                                      ("odometry not finite", not finite),
                                      ("tilt beyond limit", tilt_bad),
                                      ("rate beyond limit", rate_bad),
                                      ("plate fault", not plate_ok)) if bad]
            if why:
                emit(Cause.OPERATOR_REFUSED, f"operator clear refused: {', '.join(why)}")
            else:
                self._reset_latches()
                self._release_plate()
                self._enter(plan_state if armed else SupervisorState.IDLE)
                emit(Cause.OPERATOR_CLEAR, f"operator clear: following the plan "
                     f"({self._state.value})")

        return self._decision(t, before, out, age, ready=ready and plate_ok)

    # -- helpers ----------------------------------------------------------------------------

    def _tracking(self, t: float, p: F64 | None, inp: SupervisorInput, plan: PlanState,
                  fire: Any) -> None:
        """Position and altitude error against the plan's set point, in the nominal states.

        Counted from ``max(ramp_s, contact_settle_s)`` after the phase's start; while pushing,
        the error along the push is the set point's depth in the wall and is not counted.
        """
        c = self.config
        p_D = _vector(inp.p_WD, (3,)) if inp.p_WD is not None else None
        settled = t >= _number(plan.phase_start_s) + max(_number(plan.ramp_s),
                                                          c.contact_settle_s)
        if self._state not in NOMINAL or p is None or p_D is None or not settled:
            self._pos_err_since = self._alt_err_since = None
            return
        e = p - p_D
        e_h = np.array([e[0], e[1], 0.0])
        if plan.pushing:
            d_h = self._push_dir(plan, _vector(inp.R_WB, (3, 3)))
            e_h = e_h - float(e_h @ d_h) * d_h
        e_pos, e_alt = math.hypot(e_h[0], e_h[1]), abs(float(e[2]))
        for rule, err, limit, since, cause in (
                ("position_error", e_pos, c.max_position_error_m, "_pos_err_since",
                 Cause.POSITION_ERROR),
                ("altitude_error", e_alt, c.max_altitude_error_m, "_alt_err_since",
                 Cause.ALTITUDE_ERROR)):
            if not (err > limit and c.enabled(rule)):
                setattr(self, since, None)
                continue
            if getattr(self, since) is None:
                setattr(self, since, t)
            lasted = t - getattr(self, since)
            if lasted >= c.tracking_error_s:
                what = "horizontal position" if rule == "position_error" else "altitude"
                fire(cause, SupervisorState.HOLD, cause,
                     f"not following the plan: {what} error {err:.3f} m > {limit:g} m for "
                     f"{lasted:.2f} s: handing back to PX4 (hold)",
                     error_m=err, limit_m=limit)

    def _enter(self, state: SupervisorState) -> None:
        self._state = state
        if state in FAILSAFE:
            self._hold_plate()
        if state is not SupervisorState.RETREAT:
            self._setpoint = None

    def _start_land_timer(self, t: float) -> None:
        if self._land_at is None and self._state is SupervisorState.HOLD:
            self._land_at = t + self.config.hold_then_land_s

    def _hold_plate(self) -> None:
        if not self._plate_hold:
            self._plate_hold, self._plate_hold_m = True, self._plate_last

    def _release_plate(self) -> None:
        self._plate_hold, self._plate_hold_m = False, None
        self._plate_off_since = None
        self._fired = {k for k in self._fired if not (
            k in (Cause.PLATE_NOT_FOLLOWING, Cause.PLATE_OUT_OF_RANGE)
            or (isinstance(k, tuple) and k[0] is Cause.PLATE_FAULT))}

    def _reset_latches(self) -> None:
        self._fired = {k for k in self._fired if k is Cause.INTRUSION}
        self._pos_err_since = self._alt_err_since = None
        self._land_at = None
        self._out_since = None
        self._sat_since, self._sat_fired = None, False

    def _retreat_point(self, plan: PlanState, p: F64 | None, R: F64 | None) -> F64:
        """``p_WB - standoff_m * d`` [m], d the push direction (the plan's, else x_B level)."""
        p = p if p is not None else self._p_last
        R = R if R is not None else self._R_last
        base = p.copy() if p is not None else np.zeros(3)
        return base - self.config.standoff_m * self._push_dir(plan, R)

    @staticmethod
    def _push_dir(plan: PlanState, R: F64 | None) -> F64:
        """(3,) level unit push direction in W: the plan's, else x_B levelled, else x_W."""
        d = _vector(plan.push_dir_W, (3,)) if plan.push_dir_W is not None else None
        if d is None or not math.hypot(d[0], d[1]) > 1e-9:
            d = np.array([R[0, 0], R[1, 0], 0.0]) if R is not None else np.zeros(3)
        n = math.hypot(d[0], d[1])
        return np.array([d[0] / n, d[1] / n, 0.0]) if n > 1e-9 else np.array([1.0, 0.0, 0.0])

    def _decision(self, t: float, before: SupervisorState, out: list[Event], age: float,
                  ready: bool) -> Decision:
        self.events.extend(out)
        s = self._state
        return Decision(
            t=t, state=s, command=COMMAND_OF[s], entered=s is not before,
            setpoint_W=None if s is not SupervisorState.RETREAT or self._setpoint is None
            else self._setpoint.copy(),
            plate_hold=self._plate_hold, plate_hold_m=self._plate_hold_m,
            motors_off=s is SupervisorState.KILLED, ready=ready, odometry_age_s=age,
            events=tuple(out))
