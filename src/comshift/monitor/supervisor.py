"""The flight supervisor: mode switching and every failsafe, as one deterministic state machine.

:class:`Supervisor` is stepped once per control period with what the vehicle knows
(:class:`SupervisorInput`) and returns what the node must do (:class:`Decision`): the supervisor's
state, the mode to command, whether the plate must stop and hold, whether the motors must be cut,
and the events of this step for the log. It is pure Python and NumPy: no transport, no plant, no
clock of its own (time is only the ``t`` it is given, so ``comshift fly`` and ``comshift simulate``
can both drive it). The failsafes that are conditions of the inputs are one table,
:data:`CHECKS` (a :class:`Rule` each: condition, how long it must persist, target state, message),
checked in order after the state machine's own transitions.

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
- **Severity.** A failsafe moves the state only toward a more severe one:
  NAVIGATION = INTERACTION < RETREAT < HOLD < PX4 < LAND < KILLED. The operator's hold, retreat
  and land are obeyed from any flying state (the operator is in charge); kill from any state.
- **Odometry** stale (older than ``odometry_timeout_s``) or non-finite (or of the wrong shape):
  HOLD, then LAND ``hold_then_land_s`` later, whether or not the odometry comes back (an operator
  hold cancels the landing).
- **Following the plan** and **contact lost** count from ``max(ramp_s, contact_settle_s)`` after
  a phase's start (as ``simulate``'s outcome monitor); the position error is horizontal and,
  while pushing, across the push direction; contact counts in INTERACTION while the plan pushes.
  RETREAT flies to ``p_WB - standoff_m * push_dir_W`` (the plan's push direction, else x_B
  levelled), latched when the failsafe fires.
- **The plate** not following, out of range or non-finite, or a fault of the plate node
  (:class:`PlateFault`): the plate is stopped and held where it was last measured, and **the
  vehicle keeps flying its plan** (a held plate is a constant CoM offset, which the controller
  compensates from the measured l it keeps reading; a push may go on). The plate hold is latched
  until cleared. In every failsafe state the plate is held as well (PX4's controller does not
  know about a moving CoM).
- **Intrusion** (``intrusion``: another writer on the vehicle's topics, found by the link) holds
  a flying vehicle and keeps an idle one from engaging.
- **PX4 leaving offboard** on its own (armed, offboard reported and then not, in a state that
  streams offboard commands) means PX4 or the pilot took over: state PX4, comshift commands
  nothing, so that it never fights PX4's own failsafe or the pilot.
- **Events**: a failsafe cause is logged once until the operator clears (a plate fault once per
  code); saturation is a warning only, once per saturated episode; mode switches, engagement and
  disarming on each change.
- **Time** ``t`` must not decrease; a smaller or non-finite ``t`` is replaced by the last one.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

from comshift.errors import ComshiftInputError
from comshift.monitor import CONTACT_LOST_S, CONTACT_SETTLE_S, SATURATED_S, Persisting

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
#: States after engagement (the vehicle may be flying).
FLYING = frozenset(SupervisorState) - {SupervisorState.IDLE}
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
    ROTOR_LOST = "rotor_lost"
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
    """A fault of the plate servo (``comshift.flight.plate``): "stop the plate and hold"."""

    #: The plate has not followed its command within its tolerance for its stall time.
    STALL = "stall"
    #: The measured position is outside the plate's range by more than the tolerance.
    OUT_OF_RANGE = "out_of_range"
    #: The servo reports a hardware error (Alert bit; Hardware Error Status (70) non-zero).
    HARDWARE_ERROR = "hardware_error"
    #: No valid status packet for the servo's timeout (timeouts or corrupt packets).
    COMM_LOSS = "comm_loss"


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
         "saturated", "rotor")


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
        rotor_lost_fraction: in INTERACTION (comshift commands the rotors), a rotor whose
            reported speed stays below this fraction of its command -> HOLD: PX4 flies on
            (0.5, [0.1, 0.9]).
        rotor_lost_min_rad_s: the rotor rule judges only rotors commanded at least this fast
            (150, [10, 2000] rad/s).
        rotor_lost_s: a rotor must stay below its fraction this long to be called lost
            (0.2, [0.02, 2] s).
        disable: rules switched off (:data:`RULES`), each logged when the flight starts.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    odometry_timeout_s: Threshold = _limit(0.1, 0.02, 0.5, "PX4 sends odometry at 100 Hz")
    hold_then_land_s: Threshold = _limit(5.0, 0.0, 60.0, "PX4 holds, then lands")
    contact_lost_s: Threshold = _limit(CONTACT_LOST_S, 0.05, 5.0, "a bounce lasts about 0.1 s")
    contact_settle_s: Threshold = _limit(CONTACT_SETTLE_S, 0.0, 10.0,
                                         "the impedance settles in ~1 s")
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
    saturated_s: Threshold = _limit(SATURATED_S, 0.05, 10.0, "as simulate's outcome monitor")
    odometry_max_future_s: Threshold = _limit(0.005, 0.0, 0.05, "time-sync jitter")
    odometry_max_position_std_m: Threshold = _limit(0.1, 0.005, 1.0, "motion capture: mm")
    odometry_max_velocity_std_m_s: Threshold = _limit(0.3, 0.01, 3.0, "EKF velocity")
    odometry_max_attitude_std_rad: Threshold = _limit(0.1, 0.005, 0.5, "EKF attitude")
    odometry_max_speed_m_s: Threshold = _limit(5.0, 0.5, 20.0, "the vehicle's top speed")
    odometry_jump_m: Threshold = _limit(0.05, 0.005, 0.5, "motion-capture noise and lag")
    odometry_max_accel_m_s2: Threshold = _limit(30.0, 5.0, 100.0, "3 g: more than the rotors give")
    rotor_lost_fraction: Threshold = _limit(0.5, 0.1, 0.9, "a rotor at half its command")
    rotor_lost_min_rad_s: Threshold = _limit(150.0, 10.0, 2000.0,
                                             "idle speed: a stopped rotor reads 0")
    rotor_lost_s: Threshold = _limit(0.2, 0.02, 2.0, "a motor's lag is 20-50 ms")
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
        rotor_cmd_rad_s: (8,) the rotor speeds commanded this step [rad/s], or None.
        rotor_meas_rad_s: (8,) the rotor speeds the vehicle reports (its ESC report, fresh), or
            None: no report (the rotor rule then does not judge).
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
    rotor_cmd_rad_s: F64 | None = None
    rotor_meas_rad_s: F64 | None = None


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
    if type(x) is np.ndarray and x.dtype == np.float64:  # the node's own rows: no copy
        a = x
    else:
        try:
            a = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            return None
    if a.shape != shape or not all(map(math.isfinite, a.flat)):
        return None
    return a


def _number(x: Any) -> float:
    """``x`` as a float (NaN when it is not a real number)."""
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return math.nan


@dataclass
class _Seen:
    """One step's inputs, checked: what the rules' conditions and messages read."""

    t: float
    age: float  # of the newest odometry sample [s]
    p: F64 | None  # position, attitude (None: non-finite or malformed)
    R: F64 | None
    finite: bool  # p, R and w all valid
    fresh: bool
    tilt_deg: float
    rate: float
    tilt_bad: bool  # beyond the limit, with the rule on
    rate_bad: bool
    cmd: float  # plate command and measurement [m]
    meas: float
    plate_error_m: float
    plate_off: bool  # |cmd - meas| beyond the tolerance (or either non-finite)
    plate_range_bad: bool  # out of range, with the rule on
    fault: PlateFault | None
    fault_code: str | None
    in_contact: bool
    saturated: bool
    plan: PlanState
    settled: bool  # max(ramp_s, contact_settle_s) after the phase's start
    e_pos: float  # tracking errors [m] (NaN when not counted)
    e_alt: float
    pos_bad: bool
    alt_bad: bool
    rotor: int  # the first rotor below its command (1..8; 0: none), its speeds [rad/s]
    rotor_cmd: float
    rotor_meas: float


def _rotor_lost(cmd: Any, meas: Any, fraction: float, min_rad_s: float
                ) -> tuple[int, float, float]:
    """The first rotor (1..8) reported below ``fraction`` of a command >= ``min_rad_s``.

    Returns ``(rotor, command, reported)``, ``(0, nan, nan)`` when none is (or either vector is
    missing or malformed).
    """
    c, m = _vector(cmd, (8,)), _vector(meas, (8,))
    if c is None or m is None:
        return 0, math.nan, math.nan
    for i in range(8):
        if c[i] >= min_rad_s and m[i] < fraction * c[i]:
            return i + 1, float(c[i]), float(m[i])
    return 0, math.nan, math.nan


@dataclass(frozen=True, slots=True)
class Rule:
    """One condition of :data:`CHECKS`, with how long it must hold and what firing does.

    It fires once (until the operator clears) when ``when`` has held, at once or for
    ``persist``; it moves toward ``target`` (only to a more severe state) and logs ``message``:
    ``message`` is ``str.format`` over the config's fields, the checked inputs (``_Seen``),
    ``held`` [s] and what ``then`` returns; ``values`` are the event's values, ``name`` or
    ``name=key`` of those. ``switch``: the entry of :data:`RULES` that turns it off. ``persist``:
    the config field of the time it must hold, more than it (at least it with ``at_least``: the
    tracking times may be 0). ``then``: what else firing does. ``key``: it fires once per distinct
    key (the plate's fault codes). ``rearm``: it fires again once the condition has stopped (a
    warning per episode). ``with_previous``: ``when`` reads the state the previous rule read (a
    position and an altitude error of one step both fire).
    """

    cause: Cause
    when: Callable[[_Seen, SupervisorState], bool]
    target: SupervisorState | None
    message: str
    values: tuple[str, ...] = ()
    switch: str | None = None
    persist: str | None = None
    at_least: bool = False
    then: Callable[[Supervisor, _Seen], dict[str, float] | None] | None = None
    key: Callable[[_Seen], Any] | None = None
    rearm: bool = False
    with_previous: bool = False


def _land_later(sup: Supervisor, s: _Seen) -> None:
    sup._start_land_timer(s.t)


def _hold_plate(sup: Supervisor, s: _Seen) -> None:
    sup._hold_plate()


def _retreat(sup: Supervisor, s: _Seen) -> dict[str, float]:
    sp = sup._setpoint = sup._retreat_point(s.plan, s.p, s.R)
    return {"setpoint_x_m": float(sp[0]), "setpoint_y_m": float(sp[1]),
            "setpoint_z_m": float(sp[2])}


_HOLD, _LAND_AFTER = SupervisorState.HOLD, "handing back to PX4 (hold, land after "
_FOR_HOLD = " m for {held:.2f} s: handing back to PX4 (hold)"

#: The supervisor's conditions, checked in this order each step once the state machine's own
#: transitions (engagement, disarm, PX4 taking over, intrusion, the plan's mode) are done.
CHECKS = (
    Rule(Cause.ODOMETRY_NON_FINITE, lambda s, st: st in FLYING and not s.finite, _HOLD,
         "non-finite or malformed odometry: " + _LAND_AFTER + "{hold_then_land_s:g} s)",
         then=_land_later),
    Rule(Cause.ODOMETRY_STALE, lambda s, st: st in FLYING and not s.fresh, _HOLD,
         "odometry stale: age {age:.3f} s > {odometry_timeout_s:g} s: " + _LAND_AFTER
         + "{hold_then_land_s:g} s)", ("odometry_age_s=age", "odometry_timeout_s"),
         then=_land_later),
    Rule(Cause.POSITION_ERROR, lambda s, st: st in NOMINAL and s.pos_bad, _HOLD,
         "not following the plan: horizontal position error {e_pos:.3f} m > "
         "{max_position_error_m:g}" + _FOR_HOLD, ("error_m=e_pos", "limit_m=max_position_error_m"),
         switch="position_error", persist="tracking_error_s", at_least=True),
    Rule(Cause.ALTITUDE_ERROR, lambda s, st: st in NOMINAL and s.alt_bad, _HOLD,
         "not following the plan: altitude error {e_alt:.3f} m > {max_altitude_error_m:g}"
         + _FOR_HOLD, ("error_m=e_alt", "limit_m=max_altitude_error_m"),
         switch="altitude_error", persist="tracking_error_s", at_least=True, with_previous=True),
    Rule(Cause.ATTITUDE, lambda s, st: st in FLYING and s.tilt_bad, _HOLD,
         "tilt {tilt_deg:.1f} deg > {max_tilt_deg:g} deg: handing back to PX4 (hold)",
         ("tilt_deg", "max_tilt_deg"), switch="attitude"),
    Rule(Cause.RATE, lambda s, st: st in FLYING and s.rate_bad, _HOLD,
         "body rate {rate:.2f} rad/s > {max_rate_rad_s:g} rad/s: handing back to PX4 (hold)",
         ("rate_rad_s=rate", "max_rate_rad_s"), switch="rate"),
    Rule(Cause.ROTOR_LOST, lambda s, st: st is SupervisorState.INTERACTION and s.rotor > 0,
         _HOLD, "rotor {rotor} at {rotor_meas:.0f} rad/s for a {rotor_cmd:.0f} rad/s command "
         "(< {rotor_lost_fraction:g} of it) for {held:.2f} s: handing back to PX4 (hold)",
         ("rotor", "rotor_cmd_rad_s=rotor_cmd", "rotor_meas_rad_s=rotor_meas"),
         switch="rotor", persist="rotor_lost_s"),
    Rule(Cause.CONTACT_LOST, lambda s, st: st is SupervisorState.INTERACTION
         and bool(s.plan.pushing) and s.settled and not s.in_contact, SupervisorState.RETREAT,
         "contact lost for {held:.2f} s > {contact_lost_s:g} s while pushing: retreat "
         "{standoff_m:g} m from the wall",
         ("out_of_contact_s=held", "contact_lost_s", "setpoint_x_m", "setpoint_y_m",
          "setpoint_z_m"),
         switch="contact_lost", persist="contact_lost_s", then=_retreat),
    Rule(Cause.PLATE_NOT_FOLLOWING, lambda s, st: s.plate_off, None,
         "plate not following: |cmd - measured| = {plate_error_m:.4f} m > {plate_tolerance_m:g} "
         "m for {held:.2f} s: plate stopped and held",
         ("plate_cmd_m=cmd", "plate_meas_m=meas", "plate_tolerance_m"), switch="plate",
         persist="plate_stall_s", then=_hold_plate),
    Rule(Cause.PLATE_OUT_OF_RANGE, lambda s, st: s.plate_range_bad, None,
         "plate at {meas:.4f} m, out of [{plate_min_m:g}, {plate_max_m:g}] m: plate stopped and "
         "held", ("plate_meas_m=meas", "plate_min_m", "plate_max_m"), switch="plate",
         then=_hold_plate),
    Rule(Cause.PLATE_FAULT, lambda s, st: s.fault is not None, None,
         "plate node reports {fault_code}: plate stopped and held",
         ("code=fault_code", "plate_meas_m=meas"), then=_hold_plate, key=lambda s: s.fault),
    Rule(Cause.SATURATED, lambda s, st: st in NOMINAL and s.saturated, None,
         "allocation saturated for {held:.2f} s > {saturated_s:g} s (warning only)",
         ("saturated_s=held",), switch="saturated", persist="saturated_s", rearm=True),
)
_PLATE_CAUSES = frozenset({Cause.PLATE_NOT_FOLLOWING, Cause.PLATE_OUT_OF_RANGE,
                           Cause.PLATE_FAULT})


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
        self._out: list[Event] = []  # this step's events
        self._odom_stamp = -math.inf
        self._fired: set[tuple[Cause, Any]] = set()  # (cause, detail) fired since the last clear
        self._timers = {r.cause: Persisting() for r in CHECKS if r.persist is not None}
        self._land_at: float | None = None  # odometry failsafe: LAND at this time
        self._setpoint: F64 | None = None
        self._plate_hold = False
        self._plate_hold_m: float | None = None
        self._plate_last: float | None = None  # last finite plate measurement (else command)
        self._armed = False
        self._offboard = False
        self._p_last: F64 | None = None  # last finite position [m]
        self._R_last: F64 | None = None
        self._started = False
        self._intruded = False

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
        self._t, self._out = t, []
        before = self._state
        s = self._see(inp, t)
        armed, offboard = bool(inp.armed), bool(inp.offboard)
        plan_state = SupervisorState.INTERACTION if s.plan.interaction else \
            SupervisorState.NAVIGATION
        op = inp.operator if isinstance(inp.operator, Operator) else None

        if not self._started:
            self._started = True
            for rule in c.disable:
                self._emit(Cause.RULE_DISABLED, f"failsafe rule '{rule}' disabled by the flight "
                           "configuration", rule=rule)
        if self._state is SupervisorState.KILLED:
            return self._decision(before, s, ready=False)
        if op is Operator.KILL:  # first, always
            self._enter(SupervisorState.KILLED)
            self._emit(Cause.OPERATOR_KILL, "operator kill: motors off, latched")
            return self._decision(before, s, ready=False)
        if self._state is SupervisorState.DISARMED:
            self._armed, self._offboard = armed, offboard
            return self._decision(before, s, ready=False)

        # ---- engagement, disarming, PX4 taking over
        if self._state is SupervisorState.IDLE:
            if armed and offboard and not self._intruded:
                self._enter(plan_state)
                self._emit(Cause.ENGAGED, f"PX4 armed and in offboard: following the plan "
                           f"({plan_state.value})")
        elif self._armed and not armed:
            was = self._state
            self._enter(SupervisorState.DISARMED)
            why = "after landing" if was is SupervisorState.LAND else (
                f"in {was.value} (not commanded by comshift: a kill switch, the ground station "
                "or a PX4 failsafe)")
            self._emit(Cause.DISARMED, f"PX4 reports disarmed {why}: comshift stops commanding "
                       "and will not re-arm")
            self._armed, self._offboard = armed, offboard
            return self._decision(before, s, ready=False)
        elif self._state in OFFBOARD and bool(inp.px4_failsafe):  # (it leaves offboard too)
            self._fire(Cause.PX4_FAILSAFE, SupervisorState.PX4, "PX4 reports a failsafe of its "
                       "own: PX4 is in control, comshift sends nothing")
        elif self._state in OFFBOARD and self._offboard and not offboard and armed:
            self._fire(Cause.PX4_OFFBOARD_LOST, SupervisorState.PX4, "PX4 left offboard on its "
                       "own: PX4 or the pilot is in control, comshift sends nothing")
        self._armed, self._offboard = armed, offboard

        # ---- another writer on the vehicle's topics
        intrusion = inp.intrusion if isinstance(inp.intrusion, str) and inp.intrusion else None
        if intrusion is not None:
            self._intruded = True
            flying = self._state in FLYING
            self._fire(Cause.INTRUSION, _HOLD if flying else None, f"intrusion: {intrusion}: "
                       + ("handing back to PX4 (hold)" if flying else "comshift will not engage"),
                       writer=intrusion)

        # ---- the plan's mode
        if self._state in NOMINAL and plan_state is not self._state:
            old = self._state
            self._enter(plan_state)
            self._emit(Cause.MODE_SWITCH, f"plan: {old.value} -> {plan_state.value}")

        # ---- the conditions of the inputs, in the table's order
        st = self._state
        for rule in CHECKS:
            st = st if rule.with_previous else self._state
            self._check(rule, s, st)

        # ---- hold, then land (odometry)
        if self._land_at is not None and t >= self._land_at:
            self._land_at = None
            if self._state is SupervisorState.HOLD:
                self._enter(SupervisorState.LAND)
                self._emit(Cause.LAND_AFTER_HOLD, f"held {c.hold_then_land_s:g} s after the "
                           "odometry failsafe: PX4 lands", hold_then_land_s=c.hold_then_land_s)

        if op is not None:
            self._operator(op, s, plan_state, armed)
        ready = s.finite and s.fresh and not s.tilt_bad and not s.rate_bad and not self._intruded
        return self._decision(before, s, ready=ready and self._plate_ok(s))

    # -- helpers ----------------------------------------------------------------------------

    def _see(self, inp: SupervisorInput, t: float) -> _Seen:
        """The step's inputs, checked; keeps the newest odometry stamp and the last valid values."""
        c = self.config
        if bool(inp.odom_new):
            stamp = _number(inp.odom_stamp_s)  # a stamp from the future counts as now
            self._odom_stamp = min(stamp, t) if math.isfinite(stamp) else -math.inf
        age = t - self._odom_stamp if self._odom_stamp > -math.inf else math.inf
        p = _vector(inp.p_WB, (3,))
        R = _vector(inp.R_WB, (3, 3))
        w = _vector(inp.w_WB_B, (3,))
        finite = p is not None and R is not None and w is not None
        if finite:
            self._p_last, self._R_last = p.copy(), R.copy()  # (p, R may be the caller's rows)
        tilt_deg = math.degrees(math.acos(min(1.0, max(-1.0, float(R[2, 2]))))) if R is not None \
            else math.nan
        rate = math.hypot(*w) if w is not None else math.nan
        meas, cmd = _number(inp.plate_meas_m), _number(inp.plate_cmd_m)
        if math.isfinite(meas):
            self._plate_last = meas
        elif self._plate_last is None and math.isfinite(cmd):
            self._plate_last = cmd
        fault = inp.plate_fault if isinstance(inp.plate_fault, PlateFault) else None
        lo, hi, tol = c.plate_min_m, c.plate_max_m, c.plate_tolerance_m
        plan = inp.plan if isinstance(inp.plan, PlanState) else PlanState()
        settled = t >= _number(plan.phase_start_s) + max(_number(plan.ramp_s),
                                                          c.contact_settle_s)
        # following the plan: while pushing, the error along the push is the set point's depth
        # in the wall and is not counted
        p_D = _vector(inp.p_WD, (3,)) if inp.p_WD is not None else None
        rotor = _rotor_lost(inp.rotor_cmd_rad_s, inp.rotor_meas_rad_s, c.rotor_lost_fraction,
                            c.rotor_lost_min_rad_s)
        e_pos = e_alt = math.nan
        if p is not None and p_D is not None and settled:
            e = p - p_D
            e_h = np.array([e[0], e[1], 0.0])
            if plan.pushing:
                d_h = self._push_dir(plan, R)
                e_h = e_h - float(e_h @ d_h) * d_h
            e_pos, e_alt = math.hypot(e_h[0], e_h[1]), abs(float(e[2]))
        return _Seen(
            t=t, age=age, p=p, R=R, finite=finite, fresh=age <= c.odometry_timeout_s,
            tilt_deg=tilt_deg, rate=rate,
            tilt_bad=R is not None and tilt_deg > c.max_tilt_deg and c.enabled("attitude"),
            rate_bad=w is not None and rate > c.max_rate_rad_s and c.enabled("rate"),
            cmd=cmd, meas=meas, plate_error_m=abs(cmd - meas), plate_off=not abs(cmd - meas) <= tol,
            plate_range_bad=not (lo - tol <= meas <= hi + tol) and c.enabled("plate"),
            fault=fault, fault_code=None if fault is None else fault.value,
            in_contact=bool(inp.in_contact), saturated=bool(inp.saturated), plan=plan,
            settled=settled, e_pos=e_pos, e_alt=e_alt, pos_bad=e_pos > c.max_position_error_m,
            alt_bad=e_alt > c.max_altitude_error_m, rotor=rotor[0], rotor_cmd=rotor[1],
            rotor_meas=rotor[2])

    def _check(self, rule: Rule, s: _Seen, st: SupervisorState) -> None:
        """One rule of :data:`CHECKS`: its timer, then whether it fires (once per latch)."""
        c = self.config
        holds = (rule.switch is None or c.enabled(rule.switch)) and rule.when(s, st)
        held = self._timers[rule.cause].held(s.t, holds) if rule.persist is not None else 0.0
        if not holds:
            if rule.rearm:
                self._fired.discard((rule.cause, None))
            return
        if rule.persist is not None:
            limit = getattr(c, rule.persist)
            if not (held >= limit if rule.at_least else held > limit):
                return
        key = (rule.cause, None if rule.key is None else rule.key(s))
        if key in self._fired:
            return
        self._latch(key, rule.target)
        extra = rule.then(self, s) if rule.then is not None else None
        names = {**c.model_dump(), **vars(s), "held": held, **(extra or {})}
        values = {}
        for v in rule.values:
            name, _, src = v.partition("=")
            values[name] = names[src or name]
        self._emit(rule.cause, rule.message.format(**names), **values)

    def _latch(self, key: tuple[Cause, Any], target: SupervisorState | None) -> None:
        self._fired.add(key)
        if target is not None and SEVERITY[target] > SEVERITY[self._state]:
            self._enter(target)

    def _fire(self, cause: Cause, target: SupervisorState | None, message: str,
              **values: float | str) -> None:
        """Log a failsafe once per latch and move toward ``target``."""
        if (cause, None) not in self._fired:
            self._latch((cause, None), target)
            self._emit(cause, message, **values)

    def _emit(self, cause: Cause, message: str, **values: float | str) -> None:
        self._out.append(Event(self._t, cause, self._state, message, values))

    def _plate_ok(self, s: _Seen) -> bool:
        return s.fault is None and not s.plate_range_bad

    def _operator(self, op: Operator, s: _Seen, plan_state: SupervisorState,
                  armed: bool) -> None:
        """The operator's hold, retreat, land or clear (kill is handled first)."""
        plate_ok = self._plate_ok(s)
        if self._state not in FLYING:
            if op is Operator.CLEAR and plate_ok:
                self._release_plate()
                self._emit(Cause.OPERATOR_CLEAR, "operator clear: plate hold released")
            else:
                self._emit(Cause.OPERATOR_REFUSED, f"operator {op.value} refused: not engaged")
        elif op is Operator.HOLD:
            self._enter(SupervisorState.HOLD)
            self._land_at = None
            self._emit(Cause.OPERATOR_HOLD, "operator hold: handing back to PX4 (hold)")
        elif op is Operator.LAND:
            self._enter(SupervisorState.LAND)
            self._emit(Cause.OPERATOR_LAND, "operator land: PX4 lands")
        elif op is Operator.RETREAT and self._state in FAILSAFE - CLEARABLE:
            self._emit(Cause.OPERATOR_REFUSED, f"operator retreat refused: in "
                       f"{self._state.value} PX4 flies the vehicle and comshift does not take "
                       "it back")
        elif op is Operator.RETREAT:
            if s.finite and s.fresh:
                self._setpoint = self._retreat_point(s.plan, s.p, s.R)
                self._enter(SupervisorState.RETREAT)
                sp = self._setpoint
                self._emit(Cause.OPERATOR_RETREAT, f"operator retreat: {self.config.standoff_m:g}"
                           " m from the wall", setpoint_x_m=float(sp[0]),
                           setpoint_y_m=float(sp[1]), setpoint_z_m=float(sp[2]))
            else:
                self._emit(Cause.OPERATOR_REFUSED, "operator retreat refused: no valid odometry "
                           "to retreat from")
        elif op is Operator.CLEAR and self._state in FAILSAFE - CLEARABLE:
            if plate_ok:
                self._release_plate()
            self._emit(Cause.OPERATOR_REFUSED, f"operator clear refused: in {self._state.value} "
                       "PX4 flies the vehicle and comshift does not take it back"
                       + (" (plate hold released)" if plate_ok else ""))
        elif op is Operator.CLEAR:
            why = [w for w, bad in (("odometry not fresh", not s.fresh),
                                    ("odometry not finite", not s.finite),
                                    ("tilt beyond limit", s.tilt_bad),
                                    ("rate beyond limit", s.rate_bad),
                                    ("plate fault", not plate_ok)) if bad]
            if why:
                self._emit(Cause.OPERATOR_REFUSED, f"operator clear refused: {', '.join(why)}")
            else:
                self._fired = {k for k in self._fired if k[0] is Cause.INTRUSION}
                for timer in self._timers.values():
                    timer.since = None
                self._land_at = None
                self._release_plate()
                self._enter(plan_state if armed else SupervisorState.IDLE)
                self._emit(Cause.OPERATOR_CLEAR, f"operator clear: following the plan "
                           f"({self._state.value})")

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
        self._timers[Cause.PLATE_NOT_FOLLOWING].since = None
        self._fired = {k for k in self._fired if k[0] not in _PLATE_CAUSES}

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

    def _decision(self, before: SupervisorState, s: _Seen, ready: bool) -> Decision:
        self.events.extend(self._out)
        st = self._state
        return Decision(
            t=s.t, state=st, command=COMMAND_OF[st], entered=st is not before,
            setpoint_W=None if st is not SupervisorState.RETREAT or self._setpoint is None
            else self._setpoint.copy(),
            plate_hold=self._plate_hold, plate_hold_m=self._plate_hold_m,
            motors_off=st is SupervisorState.KILLED, ready=ready, odometry_age_s=s.age,
            events=tuple(self._out))
