"""The flight node (``comshift fly``): the paper's controller at 250 Hz against PX4 over DDS.

One cycle per control period: on each odometry sample's arrival when the vehicle sends
odometry at the control rate (``cycle: auto``, the default, measures it; the command then follows
the sample by the compute time alone), else on a monotonic deadline clock (PX4's stock 100 Hz
odometry against the law's 250 Hz):

1. take the newest odometry (NED/FRD, checked on arrival) through a :class:`Link` and convert it
   to comshift's frames (:mod:`comshift.flight.frames`): the controller's
   :data:`~comshift.control.types.ESTIMATE` row; the plate position from the plate servo when
   there is one;
2. the plan's set point (:func:`comshift.sim.phases.reference_at`: the plan is a scenario file,
   what was simulated is what is flown), the controller step
   (:meth:`comshift.control.Controller.step_rows`, the same law ``simulate`` runs) and, while
   the supervisor's last verdict is INTERACTION, ``ActuatorMotors`` and ``ActuatorServos`` at
   once: the log's ``compute_us`` is this part, the command's delay after the sample's arrival;
3. the vehicle's other topics (status, rotor speeds, acknowledgements, foreign writers), then the
   supervisor (:mod:`comshift.flight.supervisor`) on this cycle's sample: it decides the mode and
   the failsafes; a hold, land or kill goes out at once, and its verdict governs the next cycle's
   actuator commands (at most one period later, far inside every rule's persistence time);
4. the other commands: the offboard heartbeat (direct actuator control in INTERACTION), in
   NAVIGATION a ``TrajectorySetpoint`` (PX4 flies), on a failsafe PX4's hold or land, on kill
   the motors off; in a dry run nothing but the heartbeat-free monitoring; the plate's target;
5. the log row (the columns of ``simulate``, the truth columns holding what the vehicle measured,
   plus the timing of the cycle: compute time, the whole cycle's work ``cycle_us``, period,
   odometry age, deadline misses).

Tilt: PX4 reports no servo position, so the measured tilt is the last tilt command (the servo is
taken to follow it; the wrench observer reads it as the paper's pipeline would).

Contact: PX4 reports none, so the tip counts as touching the wall while the odometry puts it
between ``contact_margin_m`` before the plan's wall plane and ``contact_max_compression_m`` past
it (the foam compresses about 10 mm at 28 N; a tip much deeper means there is no wall). The plate
moves only in contact, and the supervisor's contact-lost failsafe reads the same switch.

Nothing arms and nothing is sent unless ``arm=True`` (but an operator's kill); ``dry_run=True``
runs everything, following the plan from the start, and sends nothing. With ``arm`` and the
operator's go, :class:`~comshift.flight.engage.Engagement` takes PX4's order: set points stream,
offboard is requested, then arming, each command matched to PX4's acknowledgement and tried a
bounded number of times; "arm" is never sent again once accepted. A disarm, kill or failsafe the
node did not command latches (the supervisor's DISARMED or PX4 states): it never re-arms.

Odometry is checked on arrival (:func:`comshift.flight.odometry.check`) and dated by its own
``timestamp_sample`` (docs/conventions.md, "Flight clock"); a rejected sample counts as missing.
The link reports writers other than the vehicle's and this node's (an intrusion: hold, and no
engagement). The outcome (:data:`OUTCOMES`) is ``complete`` only for a plan followed to its end
within every failsafe threshold.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd

from comshift.control import Controller
from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE
from comshift.estimation.observer import DEFAULT_GAIN as DEFAULT_OBSERVER_GAIN
from comshift.estimation.observer import OnlineObserver
from comshift.flight import realtime
from comshift.flight.config import FlightConfig, motor_controls, servo_controls
from comshift.flight.engage import Ack, Engagement, Phase
from comshift.flight.odometry import Odometry, OdometryLimits, check, pack
from comshift.flight.supervisor import (
    FINAL,
    Command,
    Operator,
    PlanState,
    PlateFault,
    SupervisorConfig,
    SupervisorInput,
)
from comshift.jit import jit
from comshift.model.wrench import thrust_coefficients
from comshift.params import PlatformParams
from comshift.scenarios.schema import Scenario
from comshift.sim.log import LOG, frame, new_log, write_log_row
from comshift.sim.phases import (
    PLAN,
    pack_plans,
    phase_index,
    plan_phases,
    reference_at,
    wall_of,
)
from comshift.sim.state import TRUTH

E, RF, O, T, L, P = ESTIMATE.ix, REFERENCE.ix, OUTPUT.ix, TRUTH.ix, LOG.ix, PLAN.ix

#: Longest the node waits for PX4 to arm and take offboard before giving up [s].
ENGAGE_MAX_S = 30.0
#: Timing columns a flight log has beyond a simulated one. ``time_us``: the cycle's start on
#: the epoch clock PX4's messages are stamped with (``timestamp``, as the SITL truth's
#: ``timestamp_us``): the time base common to the node's log, PX4's (or the SITL's) records;
#: ``odometry_sample_us``: the ``timestamp_sample`` of the odometry the cycle used.
TIMING_COLUMNS = ("compute_us", "period_us", "odometry_age_ms", "deadline_missed",
                  "supervisor_state", "time_us", "odometry_sample_us", "cycle_us")


_EP, _EV, _ER, _EW, _EC = E.p_WB, E.v_WB_W, E.R_WB, E.w_WB_B, E.in_contact


@jit
def estimate_into(rec: np.ndarray, contact: np.ndarray, est: np.ndarray) -> None:
    """The ESTIMATE row's pose, velocity, attitude, rate and contact from odometry, compiled.

    Args:
        rec: (REC,) the packed odometry record (:mod:`comshift.flight.odometry`), W and B.
        contact: (10,) 1 if the plan has a wall (else 0), its point p_W0 (3,) [m] and normal
            n_W (3,) in W, the tip's x_B [m], ``contact_margin_m``,
            ``contact_max_compression_m``: the tip touches while its depth past the wall plane,
            n_W . (p_W0 - p_WT), lies between -margin and the compression.
        est: the ESTIMATE row, written (the contact switch only with a wall and a finite pose).
    """
    for i in range(3):
        est[_EP + i], est[_EV + i], est[_EW + i] = rec[i], rec[3 + i], rec[19 + i]
    for i in range(9):
        est[_ER + i] = rec[6 + i]
    if contact[0] != 0.0 and math.isfinite(rec[0] + rec[1] + rec[2]):
        depth = 0.0
        for i in range(3):  # p_WT = p_WB + x_T R_WB e_x
            depth += contact[4 + i] * (contact[1 + i] - rec[i] - contact[7] * rec[6 + 3 * i])
        est[_EC] = 1.0 if -contact[8] < depth < contact[9] else 0.0


class FlightError(RuntimeError):
    """The flight cannot start or go on (no vehicle on the domain, a lost link)."""


@dataclass
class Inputs:
    """What arrived from the vehicle since the last cycle (None where nothing came)."""

    odometry: Odometry | None = None
    armed: bool | None = None
    offboard: bool | None = None
    px4_failsafe: bool | None = None
    rotor_speeds_rad_s: np.ndarray | None = None
    plate_l_m: float | None = None
    in_contact: bool | None = None
    acks: list[Ack] = field(default_factory=list)
    #: A writer other than this node and the vehicle on the vehicle's topics (one line).
    intrusion: str | None = None
    #: Samples the link dropped (from an untrusted writer), one reason each.
    rejected: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)


class Link(Protocol):
    """The node's connection to the vehicle (PX4 over DDS, or a test double)."""

    def poll(self) -> Inputs:
        """Everything new since the last call (non-blocking)."""

    def heartbeat(self, *, direct_actuator: bool, position: bool) -> None:
        """PX4's ``OffboardControlMode``: which offboard set point this node streams."""

    def actuators(self, motors: np.ndarray, servos: np.ndarray, sample_us: int = 0) -> None:
        """``ActuatorMotors`` (12,) and ``ActuatorServos`` (8,) in PX4's normalised units.

        ``sample_us`` is the time stamp of the odometry they were computed from.
        """

    def setpoint(self, p_WD: np.ndarray, yaw_rad: float) -> None:
        """``TrajectorySetpoint``: position of O_B in W [m] and yaw [rad] (PX4 flies)."""

    def command(self, name: str) -> None:
        """``VehicleCommand``: ``arm``, ``disarm``, ``offboard``, ``hold``, ``land``, ``kill``."""

    # optional: wait_odometry(timeout_s: float) -> bool, block until an odometry sample waits
    # (at most timeout_s); a link without it has the node cycle on its clock.
    # optional: poll_odometry() -> Inputs and poll_rest() -> Inputs, ``poll`` in two halves
    # (the odometry; the rest): the node sends its command between them.


@dataclass
class FlightResult:
    """A finished (or stopped) flight: its log (the columns of simulate plus timing), summary."""

    log: pd.DataFrame
    summary: dict[str, Any]


class Node:
    """The control node for one plan (see the module docstring).

    Args:
        plan: the scenario to fly.
        params: the controller's parameter copy (the vehicle's own model).
        cfg: the flight configuration.
        link: the connection to PX4.
        arm: engage the vehicle: request offboard and arm (never without it).
        dry_run: send no actuator command and no set point.
        supervisor: the failsafe supervisor, or None for none (tests of the loop only).
        clock: monotonic clock [ns] (deadlines, the node's time).
        sleep: sleeps for a time [s] (a test runs the vehicle in lock step through it).
        plate: the plate servo (a :class:`~comshift.flight.plate_thread.PlateThread`), or None:
            then the plate is taken to follow its command (a separate plate node moves it).
        wall_us: the clock PX4's time stamps are in [us] (the Unix epoch, which PX4's
            time-synced stamps use); None: ``time.time_ns() // 1000`` with the default
            ``clock``, else ``clock() // 1000`` (a test's simulated time).
    """

    def __init__(self, plan: Scenario, params: PlatformParams, cfg: FlightConfig, link: Link,
                 *, arm: bool = False, dry_run: bool = False, supervisor: Any = None,
                 clock: Callable[[], int] = time.monotonic_ns,
                 sleep: Callable[[float], None] = time.sleep, plate: Any = None,
                 wall_us: Callable[[], int] | None = None) -> None:
        if arm and dry_run:
            raise ValueError("--arm and --dry-run exclude each other")
        self.plan, self.params, self.cfg, self.link = plan, params, cfg, link
        self.arm, self.dry_run, self.clock, self.sleep = arm, dry_run, clock, sleep
        if wall_us is None:
            wall_us = _epoch_us if clock is time.monotonic_ns else (lambda: clock() // 1000)
        self.wall_us = wall_us
        self.supervisor = supervisor
        self.limits = OdometryLimits.of(supervisor.config if supervisor is not None
                                        else SupervisorConfig())
        self.plate = plate
        rate = plan.control_rate_hz or cfg.rate_hz
        self.dt = 1.0 / rate
        self.controller = Controller(params, allocator=plan.allocator,
                                     plate_requires_contact=plan.plate_requires_contact)
        self.plans = plan_phases(plan, params.tip_x_m)
        self.table = pack_plans(self.plans)
        self.n_ctrl = round(plan.duration_s * rate)
        self.est, self.ref, self.out = ESTIMATE.zeros(), REFERENCE.zeros(), OUTPUT.zeros()
        self.truth = TRUTH.zeros()
        self.wk = np.zeros(9)
        n_rows = self.n_ctrl + round(ENGAGE_MAX_S * rate)  # engaging (arm, offboard) takes time
        self.log = new_log(n_rows)
        self.timing = np.full((n_rows, len(TIMING_COLUMNS)), np.nan)
        self.k_t = thrust_coefficients(params)
        self.thrust_max = self.k_t * params.rotor.omega_max_rad_s**2
        self.motors = np.full(12, math.nan, dtype=np.float32)
        self.servos = np.full(8, math.nan, dtype=np.float32)
        self.rows = 0
        self.events: list[dict[str, Any]] = []
        self.rejected: dict[str, int] = {}
        self.engagement = Engagement()
        self._acks: list[Ack] = []
        self._go = False  # the operator's go (run: ``go`` or the console's ``a``)
        self._odom: Odometry | None = None
        self._fresh = False
        self._armed = self._offboard = False
        self._px4_failsafe = False
        self._intrusion: str | None = None
        self._plan_t = 0.0
        self._kp = 0
        self._retreat: np.ndarray | None = None
        w = wall_of(plan)
        self._wall = (np.array(w.p_W0), w.n_W) if plan.wall.enabled else None
        #: :func:`estimate_into`'s contact switch: wall or not, p_W0, n_W, tip, margins.
        self._contact = np.array([float(plan.wall.enabled), *w.p_W0, *w.n_W, params.tip_x_m,
                                  cfg.contact_margin_m, cfg.contact_max_compression_m])
        self._t0 = clock()
        self._rotor = np.zeros(8)
        self._rotor_at = -(1 << 62)  # when the vehicle last reported its rotor speeds [ns]
        #: The wrench observer, online: stepped on each new odometry sample (its PX4 sample
        #: time), with the measured rotor speeds, the commanded tilt and the plate.
        self.observer = OnlineObserver(params, self._wall[1] if self._wall is not None else None)
        #: Its push force along the plan's wall normal [N] (NaN without a wall).
        self.f_n_est_N = self.observer.f_n
        self._obs_us = -1
        #: Called with each event's record the moment it fires (the console prints it).
        self.on_event: Callable[[dict[str, Any]], None] | None = None
        #: Each plate goal the plan set: where the plate was measured at its phase's end.
        self.plate_goals: list[dict[str, Any]] = []
        self.plate_tolerance_m = (supervisor.config.plate_tolerance_m if supervisor is not None
                                  else SupervisorConfig().plate_tolerance_m)
        #: The node's time when the plan ended [s] (None: it did not).
        self.plan_end_s: float | None = None
        self._ending: tuple[float, np.ndarray, np.ndarray] | None = None
        self.on_odometry = False  # cycles on each odometry sample (run: cfg.cycle)
        self.cycle = "clock"
        self._hb_direct: bool | None = None
        self._hb_t = -math.inf
        #: The supervisor's last verdict streams actuator commands (INTERACTION, armed).
        self._stream = False
        #: The link takes the odometry apart from the rest (``poll_odometry``).
        self._split = callable(getattr(link, "poll_odometry", None)) \
            and callable(getattr(link, "poll_rest", None))

    # ---------------------------------------------------------------- inputs
    def wait_for_vehicle(self, timeout_s: float) -> None:
        """Wait until a valid odometry sample arrives.

        Raises:
            FlightError: nothing valid within ``timeout_s`` (one line: no vehicle on the domain,
                or why every sample was rejected), or another writer on the domain's topics.
        """
        t_end = self.clock() + int(timeout_s * 1e9)
        while self.clock() < t_end:
            self._take(self.link.poll())
            if self._intrusion is not None:
                raise FlightError(f"intrusion: {self._intrusion}: comshift will not engage")
            if self._odom is not None:
                return
            self.sleep(0.01)
        if self.rejected:
            reason, n = max(self.rejected.items(), key=lambda kv: kv[1])
            raise FlightError(f"no usable odometry within {timeout_s:g} s: {n} samples rejected "
                              f"({reason})")
        raise FlightError(f"no vehicle: no odometry on DDS domain {self.cfg.resolved_domain_id()}"
                          f" (namespace '{self.cfg.namespace}') within {timeout_s:g} s")

    def _reject(self, reason: str) -> None:
        """Count a rejected sample; the first of each kind is an event."""
        key = reason.split(":", 1)[0]
        n = self.rejected.get(key, 0)
        self.rejected[key] = n + 1
        if n == 0:
            self._event({"t_s": (self.clock() - self._t0) * 1e-9,
                                "cause": "odometry_rejected", "state": "-",
                                "message": f"odometry sample rejected: {reason} (counted as "
                                "missing; later ones of this kind are counted in the summary)",
                                "reason": key})

    def _take(self, inp: Inputs) -> None:
        for reason in inp.rejected:
            self._reject(reason)
        o = inp.odometry
        if o is not None:
            now_us = self.wall_us()
            reason = check(o, self._odom, now_us, self.limits)
            if reason is not None:
                self._reject(reason)
            else:  # its sample time on this node's clock, from its own stamp
                age_s = max(0, now_us - o.sample_us) * 1e-6
                o.t_s = (self.clock() - self._t0) * 1e-9 - age_s
                self._odom = o
                self._fresh = True
        if inp.rotor_speeds_rad_s is not None:
            self._rotor[:] = inp.rotor_speeds_rad_s
            self._rotor_at = self.clock()
        if inp.plate_l_m is not None:
            self.est[E.plate_l] = inp.plate_l_m
        if inp.in_contact is not None:
            self.est[E.in_contact] = float(inp.in_contact)
        if inp.armed is not None:
            self._armed = inp.armed
        if inp.offboard is not None:
            self._offboard = inp.offboard
        if inp.px4_failsafe is not None:
            self._px4_failsafe = inp.px4_failsafe
        if inp.intrusion and self._intrusion is None:
            self._intrusion = inp.intrusion
        self._acks = inp.acks  # the engagement reads this cycle's acks

    def _estimate(self) -> None:
        """The ESTIMATE row from the latest odometry (the law's input; the contact switch)."""
        o = self._odom
        assert o is not None
        estimate_into(pack(o), self._contact, self.est)

    def _observe(self, tilt: float, plate_l: float) -> None:
        """The log's truth row (what the vehicle measured) and the wrench observer's step.

        After the command is sent: the law does not read them. ``tilt`` [rad] and ``plate_l``
        [m] are the estimate's as the sample came (before this cycle's law).
        """
        o, est, tr = self._odom, self.est, self.truth
        tr[T.p_WB:T.p_WB + 3] = o.p_WB
        tr[T.v_WB_W:T.v_WB_W + 3] = o.v_WB_W
        tr[T.R_WB:T.R_WB + 9] = o.R_WB.reshape(9)
        tr[T.w_WB_B:T.w_WB_B + 3] = o.w_WB_B
        tr[T.omega:T.omega + 8] = self._rotor
        tr[T.tilt], tr[T.plate_l] = tilt, plate_l
        if o.sample_us != self._obs_us and math.isfinite(o.v_WB_W[0] + o.w_WB_B[0]
                                                         + o.R_WB[0, 0]):
            self._obs_us = o.sample_us  # a new sample: one observer step (PX4's sample time)
            self.observer.update(o.sample_us * 1e-6, o.R_WB, o.v_WB_W, o.w_WB_B, self._rotor,
                                 tilt, plate_l)
            self.f_n_est_N = self.observer.f_n
        # not measured in flight: the wrench observer's estimate (the external force on B)
        tr[T.f_C_W:T.f_C_W + 3] = self.observer.w_hat[:3]
        tr[T.f_n] = self.f_n_est_N
        tr[T.in_contact] = est[E.in_contact]

    @property
    def go_given(self) -> bool:
        """Whether the operator has given the go to arm (``a``, or ``--arm`` without a console)."""
        return self._go

    # ---------------------------------------------------------------- loop
    def run(self, *, operator: Callable[[], Any] | None = None,
            on_cycle: Callable[[Node, int], None] | None = None,
            go: Callable[[], bool] | None = None) -> FlightResult:
        """Fly the plan to its end, a final failsafe or Ctrl-C; returns the log and summary.

        Args:
            operator: called every cycle; returns an operator command of the supervisor
                (``Operator``) or None (the console's keys).
            on_cycle: called after every cycle with the node and the cycle's index (console).
            go: with ``arm``, called every cycle before engaging: the operator's go (the
                console's ``a``); None: ``arm`` itself is the go.
        """
        self._t0 = self.clock()
        self.wait_for_vehicle(self.cfg.wait_for_vehicle_s)
        self._choose_cycle()
        self.controller.reset(None, self.plans[0].mode)
        self._estimate()
        self._observe(float(self.est[E.tilt]), float(self.est[E.plate_l]))
        reference_at(self.table[0], 0.0, self.ref)
        self.controller.step_rows(self.est, self.ref, self.out)  # load the kernels now
        phase_index(self.table, 0, 0.0)
        write_log_row(self.log[0], 0.0, 0, self.table[0], self.est, self.ref, self.out,
                      self.truth, self.wk)  # (row 0 is written again by the first cycle)
        self.controller.reset(None, self.plans[0].mode)
        t0 = self.clock()  # the plan's t = 0
        period_ns = round(self.dt * 1e9)
        state = "idle"
        interrupted = False
        final_at: float | None = None
        self._go = go is None
        last = t0
        gc_was = gc.isenabled()
        gc.disable()  # no collector pauses inside the real-time loop (nothing cyclic is made)
        k = 0
        rt = realtime.hold(self.cfg.realtime_priority)
        try:
            try:
                rt.__enter__()
            except realtime.RealtimeError as exc:
                raise FlightError(str(exc)) from None
            for k in range(len(self.log)):
                if self._plan_t >= self.plan.duration_s - 1e-9 and self._ending is None:
                    self._plate_goal_check(self._kp)
                    self.plan_end_s = (self.clock() - self._t0) * 1e-9
                    if not self._begin_end(state, self.plan_end_s):
                        break
                if self._ending is not None and self._end_done(state):
                    break
                if self.on_odometry:  # on the sample's arrival, half to 1.5 periods apart
                    if k > 0:
                        now = self.clock()
                        if now < last + period_ns // 2:
                            self.sleep((last + period_ns // 2 - now) * 1e-9)
                        self.link.wait_odometry((last + 3 * period_ns // 2 - self.clock())
                                                * 1e-9)
                    deadline = self.clock()
                else:
                    deadline = t0 + k * period_ns
                    now = self.clock()
                    if deadline > now:
                        self.sleep((deadline - now) * 1e-9)
                    elif now - deadline > period_ns:  # a whole period late: resynchronise
                        t0 += now - deadline
                        deadline = now
                start = self.clock()
                start_us = self.wall_us()
                # 1. the odometry (only it, when the link can split), checked and estimated
                inp = self._poll_hot()
                if self.plate is not None:
                    inp.plate_l_m = self.plate.l_m
                    if self.plate.fault is not None:
                        inp.extra["plate_fault"] = PlateFault(self.plate.fault)
                self._take(inp)
                # the cycle's time: after the inputs are taken (no sample is younger than it)
                t = (self.clock() - self._t0) * 1e-9
                new_odom, self._fresh = self._fresh, False
                self._estimate()
                tilt_in, plate_in = float(self.est[E.tilt]), float(self.est[E.plate_l])
                tau = self._plan_t  # the plan's clock: it starts when the vehicle engages
                kp = phase_index(self.table, self._kp, tau)
                if kp != self._kp:
                    self._plate_goal_check(self._kp)
                self._kp = kp
                pl, plan = self.table[kp], self.plans[kp]
                reference_at(pl, tau, self.ref)
                if self._ending is not None:  # the plan is over: off the wall, then PX4 holds
                    self._end_reference(t)
                # 2. the law and, while the supervisor's last verdict streams them, the
                # actuator commands: first, so that they follow the sample by this much only
                if state not in FROZEN_STATES:  # in a failsafe the last command stands
                    self.controller.step_rows(self.est, self.ref, self.out)
                self.est[E.tilt] = self.out[O.tilt_cmd]  # no servo feedback: it follows
                if self.plate is None:  # no servo here: a plate node follows the command
                    self.est[E.plate_l] = self.out[O.plate_cmd]
                if self._stream:
                    self._actuate()
                sent = self.clock()
                # 3. the vehicle's other topics, the operator, the supervisor on this cycle's
                # sample (its verdict governs the next command; a mode change, hold, land or
                # kill goes out at once), the set points and heartbeat, the plate
                if self._split:
                    self._take(self.link.poll_rest())
                self._observe(tilt_in, plate_in)
                op = operator() if operator is not None else None
                if op == "arm":
                    self._go, op = True, None
                elif go is not None and not self._go:
                    self._go = bool(go())
                decision = None
                if self.supervisor is not None:
                    o = self._odom
                    plan_state = PlanState.of_phase(plan, t0_s=t - tau) if self._ending is None \
                        else PlanState(phase_start_s=self._ending[0], ramp_s=END_RAMP_S)
                    decision = self.supervisor.step(SupervisorInput(
                        t=t, odom_stamp_s=o.t_s, odom_new=new_odom, p_WB=o.p_WB, R_WB=o.R_WB,
                        w_WB_B=o.w_WB_B, in_contact=bool(self.est[E.in_contact]),
                        plan=plan_state,
                        plate_cmd_m=float(self.out[O.plate_cmd]),
                        plate_meas_m=float(self.est[E.plate_l]),
                        plate_fault=inp.extra.get("plate_fault"),
                        saturated=bool(self.out[O.rotor_saturated]),
                        operator=Operator(op) if op is not None else None,
                        armed=self._armed, offboard=self._offboard,
                        p_WD=self.ref[RF.p_WD:RF.p_WD + 3], px4_failsafe=self._px4_failsafe,
                        intrusion=self._intrusion, rotor_cmd_rad_s=self.out[O.omega:O.omega + 8],
                        rotor_meas_rad_s=self._rotor if self.clock() - self._rotor_at
                        <= ESC_FRESH_NS else None))
                    state = decision.state.value
                    for ev in decision.events:
                        self._event(ev.record())
                self._send(decision, pl, t)
                if self.plate is not None:  # without --arm (or dry) the plate stays put too
                    self.plate.command(float(self.out[O.plate_cmd]),
                                       (decision is not None and decision.plate_hold)
                                       or not self.arm or self.dry_run)
                if self._ending is None and (decision is None or not self.arm or self.dry_run
                                             or decision.state.value != "idle"):
                    self._plan_t += self.dt  # (a dry run follows the plan from the start)
                end = self.clock()
                write_log_row(self.log[k], tau, kp, pl, self.est, self.ref, self.out,
                              self.truth, self.wk)
                self.log[k, L.meas_omega:L.meas_omega + 8] = self._rotor
                self.log[k, L.meas_tilt] = self.est[E.tilt]
                self.log[k, L.meas_plate_l] = self.est[E.plate_l]
                odom_age = (t - self._odom.t_s) * 1e3
                self.timing[k] = ((sent - start) * 1e-3, (start - last) * 1e-3, odom_age,
                                  float(end - deadline > period_ns),
                                  STATE_CODES.get(state, -1), start_us, self._odom.sample_us,
                                  (end - start) * 1e-3)
                last = start
                self.rows = k + 1
                if on_cycle is not None:
                    on_cycle(self, k)
                if self.engagement.phase is Phase.FAILED:
                    break
                if state == "idle" and self._intrusion is not None:
                    final_at = t if final_at is None else final_at
                    if t - final_at >= FINAL_LINGER_S:
                        break  # it will not engage: nothing left to do
                if decision is not None and decision.state in FINAL:
                    final_at = t if final_at is None else final_at
                    if t - final_at >= FINAL_LINGER_S:
                        break  # nothing left to command: PX4 flies, or nobody
        except KeyboardInterrupt:
            interrupted = True
        finally:
            rt.__exit__(None, None, None)
            if gc_was:
                gc.enable()
            if self.arm and not self.dry_run and state in ("navigation", "interaction",
                                                           "retreat"):
                self.link.command("hold")  # the plan is over: PX4 holds the vehicle
        return self._result(interrupted, state)

    # ---------------------------------------------------------------- events, goals, the end
    def _event(self, record: dict[str, Any]) -> None:
        """Keep an event for the summary and tell the operator at once (``on_event``)."""
        self.events.append(record)
        if self.on_event is not None:
            self.on_event(record)

    def _plate_goal_check(self, kp: int) -> None:
        """At the end of phase ``kp``: if it set a plate goal, where the plate was measured."""
        p = self.plans[kp]
        if p.spec.plate_target_m is None or any(g["index"] == kp for g in self.plate_goals):
            return
        meas = float(self.est[E.plate_l])
        tol = self.plate_tolerance_m
        err = meas - float(p.plate_goal)
        self.plate_goals.append({
            "index": kp, "phase": p.spec.name, "goal_m": float(p.plate_goal),
            "measured_m": meas, "error_m": err, "tolerance_m": tol,
            "feedback": self.plate is not None,
            "reached": bool(abs(err) <= tol) if self.plate is not None else None})

    def _begin_end(self, state: str, t: float) -> bool:
        """The plan is over: whether the node flies an end retreat before PX4 holds.

        With ``--arm``, in the plan's modes, with the tip within the supervisor's ``standoff_m``
        of the plan's wall: the set point ramps over :data:`END_RAMP_S` to the tip ``standoff_m``
        before the wall (PX4's position control flies it), held :data:`END_SETTLE_S`; then PX4
        holds there. Anywhere else PX4 holds where the vehicle is (a named event either way).
        """
        if not self.arm or self.dry_run or state not in ("navigation", "interaction") \
                or self._odom is None:
            return False
        o = self._odom
        depth = None
        if self._wall is not None:
            p0, n_W = self._wall
            depth = float(n_W @ (p0 - (o.p_WB + self.params.tip_x_m * o.R_WB[:, 0])))
        standoff = self.supervisor.config.standoff_m if self.supervisor is not None else 0.3
        if depth is None or depth < -standoff:
            gap = "" if depth is None else f" (the tip {-depth:.3f} m before the wall)"
            self._event({"t_s": t, "cause": "plan_end_hold", "state": state,
                         "message": f"plan over: PX4 holds where the vehicle is{gap}"})
            return False
        p_end = self._retreat_to(standoff)
        self._ending = (t, o.p_WB.copy(), p_end)
        self._event({"t_s": t, "cause": "plan_end_retreat", "state": state,
                     "message": f"plan over with the tip {depth * 1e3:+.0f} mm into the wall: "
                     f"retreat to {standoff:g} m before it, then PX4 holds",
                     "setpoint_x_m": float(p_end[0]), "setpoint_y_m": float(p_end[1]),
                     "setpoint_z_m": float(p_end[2])})
        return True

    def _retreat_to(self, standoff: float) -> np.ndarray:
        """(3,) O_B in W [m] that puts the tip ``standoff`` before the plan's wall."""
        p0, n_W = self._wall
        o = self._odom
        depth = float(n_W @ (p0 - (o.p_WB + self.params.tip_x_m * o.R_WB[:, 0])))
        return o.p_WB + (depth + standoff) * n_W

    def _end_reference(self, t: float) -> None:
        """The end retreat's set point at time ``t``: a navigation reference ramped to it."""
        t0, p_a, p_b = self._ending
        s = min(max((t - t0) / END_RAMP_S, 0.0), 1.0)
        self.ref[RF.mode] = 0.0
        self.ref[RF.p_WD:RF.p_WD + 3] = p_a + s * (p_b - p_a)

    def _end_done(self, state: str) -> bool:
        """Whether the end retreat is over: ramped and settled, or PX4 or nobody flies."""
        t = (self.clock() - self._t0) * 1e-9
        return (t - self._ending[0] >= END_RAMP_S + END_SETTLE_S
                or state in ("px4", "disarmed", "killed"))

    def _engage(self, t: float) -> None:
        """With ``arm``, while idle: PX4's order (set points streaming, offboard, arm)."""
        if not self._go or self._intrusion is not None:
            return
        step = self.engagement.step(t, self._armed, self._offboard, self._acks)
        self._acks.clear()
        if step.message is not None:
            self._event({"t_s": t, "cause": f"engage_{self.engagement.phase.value}",
                                "state": "idle", "message": step.message})
        if step.send is not None:
            self.link.command(step.send)

    def _send(self, decision: Any, pl: np.ndarray, t: float) -> None:
        """The commands of this cycle.

        Without ``arm`` (and in a dry run) nothing is sent but the operator's kill: the node
        monitors only, even if PX4 is armed and in offboard by another hand.
        """
        cmd = (Command.INTERACTION if self.ref[RF.mode] else Command.NAVIGATION) \
            if decision is None else decision.command
        self._stream = cmd is Command.INTERACTION and self.arm and not self.dry_run
        if not self.arm or self.dry_run:
            if cmd is Command.KILL:
                self.link.command("kill")
            return
        if decision is not None and decision.entered:
            if cmd is Command.HOLD:
                self.link.command("hold")
            elif cmd is Command.LAND:
                self.link.command("land")
        if cmd is Command.KILL:
            self.link.command("kill")
            return
        if cmd is Command.NONE and decision is not None and decision.state.value == "idle":
            # before offboard: PX4 takes offboard only while set points already stream
            self._heartbeat(False, t)
            self.link.setpoint(self.ref[RF.p_WD:RF.p_WD + 3].copy(), float(self.ref[RF.yaw]))
            self._engage(t)
            return
        if cmd not in (Command.NAVIGATION, Command.INTERACTION, Command.RETREAT):
            return
        if cmd is Command.INTERACTION:
            self._heartbeat(True, t)  # (the actuators follow each sample: _actuate)
        else:
            self._heartbeat(False, t)
            if cmd is Command.RETREAT:
                p = self._retreat_point(decision)
            else:
                p = self.ref[RF.p_WD:RF.p_WD + 3]
            self.link.setpoint(np.asarray(p, dtype=float), float(self.ref[RF.yaw]))

    def _actuate(self) -> None:
        """``ActuatorMotors`` and ``ActuatorServos`` from this cycle's law output."""
        motor_controls(self.out[O.omega:O.omega + 8], self.k_t, self.thrust_max,
                       self.cfg.motors, self.motors)
        servo_controls(float(self.out[O.tilt_cmd]), self.cfg.servo, self.servos)
        self.link.actuators(self.motors, self.servos, self._odom.sample_us)

    def _poll_hot(self) -> Inputs:
        """This cycle's odometry (``poll_odometry``), else everything the link has (``poll``)."""
        return self.link.poll_odometry() if self._split else self.link.poll()

    def _heartbeat(self, direct: bool, t: float) -> None:
        """The offboard heartbeat at ``cfg.heartbeat_hz``, and at once when its mode changes."""
        if direct != self._hb_direct or t - self._hb_t >= 0.9 / self.cfg.heartbeat_hz:
            self.link.heartbeat(direct_actuator=direct, position=not direct)
            self._hb_direct, self._hb_t = direct, t

    def _choose_cycle(self) -> None:
        """Cycle on each odometry sample or on the clock (``cfg.cycle``; the module docstring).

        ``auto`` measures the vehicle's odometry rate over at most 0.5 s (12 samples) and cycles
        on odometry when it is the control rate within 10 %; a link that cannot wait for a
        sample (a lock-step test's) cycles on the clock. Said in an event (``cycle``).
        """
        mode = self.cfg.cycle
        can_wait = hasattr(self.link, "wait_odometry")
        rate = None
        if mode == "auto" and can_wait:
            stamps = [self._odom.sample_us]
            t_end = self.clock() + 500_000_000
            while len(stamps) < 12 and self.clock() < t_end:
                self.link.wait_odometry(0.05)
                self._take(self.link.poll())
                if self._odom.sample_us != stamps[-1]:
                    stamps.append(self._odom.sample_us)
            if len(stamps) >= 3:
                rate = 1e6 / float(np.median(np.diff(stamps)))
            mode = "odometry" if rate is not None and abs(rate * self.dt - 1.0) <= 0.1 \
                else "clock"
        elif mode == "auto" or not can_wait:
            mode = "clock"
        self.on_odometry = mode == "odometry"
        why = (f"on each odometry sample (odometry at {rate:.0f} Hz)" if self.on_odometry and rate
               else "on each odometry sample" if self.on_odometry
               else f"on the clock at {1 / self.dt:.0f} Hz" + (
                   f" (odometry at {rate:.0f} Hz: set vehicle_odometry's rate_limit in PX4's "
                   "dds_topics.yaml to the control rate to cycle on each sample)"
                   if rate is not None else ""))
        self.cycle = mode
        if can_wait or self.cfg.cycle == "odometry":  # (a lock-step test's link: nothing to say)
            self._event({"t_s": (self.clock() - self._t0) * 1e-9, "cause": "cycle",
                         "state": "-", "message": f"control cycles {why}", "reason": mode})

    def _retreat_point(self, decision: Any) -> np.ndarray:
        """Where to retreat: the tip ``standoff_m`` before the plan's wall.

        Taken once, from the position when the retreat began; the supervisor's own point where
        the plan has no wall.
        """
        if self._retreat is None:
            p = np.asarray(decision.setpoint_W, dtype=float)
            if self._wall is not None and self._odom is not None:
                p0, n_W = self._wall
                o = self._odom
                p_WT = o.p_WB + self.params.tip_x_m * o.R_WB[:, 0]
                depth = float(n_W @ (p0 - p_WT))
                p = o.p_WB + (depth + self.supervisor.config.standoff_m) * n_W
            self._retreat = p
        return self._retreat

    def _outcome(self, interrupted: bool, state: str) -> tuple[str, str]:
        """The flight's outcome and one line saying why (see :data:`OUTCOMES`)."""
        failsafe = next((e for e in self.events if e["cause"] in FAILSAFE_CAUSES), None)
        if interrupted:
            return "interrupted", "stopped by the operator (Ctrl-C or q)"
        if self.engagement.phase is Phase.FAILED:
            msg = next((e["message"] for e in reversed(self.events)
                        if e["cause"].startswith("engage_")), "")
            return self.engagement.failure or "not_engaged", msg
        if not self.arm or self.dry_run:
            return "monitored", ("dry run: the plan followed, nothing sent" if self.dry_run
                                 else "monitored only (no --arm): nothing sent")
        if failsafe is not None:
            return failsafe["cause"], failsafe["message"]
        if state == "idle":
            why = "an intrusion" if self._intrusion else "no go from the operator" \
                if not self._go else "PX4 never armed and took offboard"
            return "not_engaged", f"not engaged: {why}"
        if self._plan_t < self.plan.duration_s - 0.5 * self.dt:
            return "plan_unfinished", (f"the plan stopped at {self._plan_t:.2f} s of "
                                       f"{self.plan.duration_s:.2f} s")
        short = next((g for g in self.plate_goals if g["reached"] is False), None)
        if short is not None:
            return "plate_short", (
                f"phase '{short['phase']}' ended with the plate at {short['measured_m']:.4f} m, "
                f"{abs(short['error_m']) * 1e3:.1f} mm from its goal {short['goal_m']:.4f} m "
                f"(tolerance {short['tolerance_m'] * 1e3:g} mm)")
        return "complete", "the plan followed to its end within every failsafe threshold" + (
            "" if not self.plate_goals or self.plate is None
            else f", the plate within {self.plate_tolerance_m * 1e3:g} mm of each goal")

    def _result(self, interrupted: bool, state: str) -> FlightResult:
        rows = self.rows
        df = frame(self.log[:rows])
        for i, name in enumerate(TIMING_COLUMNS):
            df[name] = self.timing[:rows, i]
        df["deadline_missed"] = df["deadline_missed"].astype(bool)
        for name in ("time_us", "odometry_sample_us"):
            df[name] = df[name].astype(np.int64)
        period = df["period_us"].to_numpy()[1:]
        compute = df["compute_us"].to_numpy()
        outcome, reason = self._outcome(interrupted, state)
        summary = {
            "plan": self.plan.name,
            "outcome": outcome,
            "reason": reason,
            "supervisor_state": state,
            "armed_by_comshift": self.arm,
            "dry_run": self.dry_run,
            "rate_hz": 1.0 / self.dt,
            "cycle": self.cycle,
            "cycles": rows,
            "flight_time_s": rows * self.dt,
            "plan_time_s": self._plan_t,
            "deadline_misses": int(df["deadline_missed"].sum()),
            "period_us": _stats(period),
            "period_jitter_p99_us": float(np.percentile(np.abs(period - self.dt * 1e6), 99))
            if len(period) else None,
            "compute_us": _stats(compute),
            "cycle_us": _stats(df["cycle_us"].to_numpy()),
            "odometry_age_ms": _stats(df["odometry_age_ms"].to_numpy()),
            "odometry_rejected": dict(self.rejected),
            "intrusion": self._intrusion,
            "plate_feedback": self.plate is not None,
            "realtime_priority": self.cfg.realtime_priority,
            "warnings": ([NO_PLATE_WARNING] if self.plate is None else []) + realtime.demoted,
            "plate_goals": self.plate_goals,
            "plan_end_s": self.plan_end_s,
            "end": next((e["cause"] for e in self.events
                         if e["cause"] in ("plan_end_retreat", "plan_end_hold")), None),
            "events": self.events,
        }
        return FlightResult(df, summary)


#: Said when the flight configuration has no ``plate:`` section (console and summary).
NO_PLATE_WARNING = ("no plate: section in the flight configuration: the plate has no feedback; "
                    "the node takes it to follow its command (the log's plate_l_m is the "
                    "command, not a measurement)")
#: A rotor-speed report (``EscStatus``) this recent is judged by the rotor rule [ns] (PX4 sends
#: it at 10-100 Hz).
ESC_FRESH_NS = 200_000_000
#: How long the node goes on logging after a state with nothing left to command [s].
FINAL_LINGER_S = 1.0
#: The end retreat (a plan that ends at the wall): set-point ramp to the standoff, then a settle
#: before PX4 is told to hold [s].
END_RAMP_S, END_SETTLE_S = 2.0, 1.0
#: Supervisor states in which the controller is not stepped: PX4 (or nobody) flies the vehicle,
#: or comshift flies a set point; the last command (and its force) stands in the log and console.
FROZEN_STATES = frozenset({"retreat", "hold", "px4", "land", "disarmed", "killed"})

#: Events that end a flight's claim to ``complete``: the outcome is the first one's cause.
FAILSAFE_CAUSES = frozenset({
    "odometry_stale", "odometry_non_finite", "contact_lost", "attitude", "rate",
    "plate_not_following", "plate_out_of_range", "plate_fault", "px4_offboard_lost",
    "px4_failsafe", "intrusion", "position_error", "altitude_error", "disarmed",
    "operator_hold", "operator_retreat", "operator_land", "operator_kill", "rotor_lost"})

#: Every outcome of ``fly`` (exit status 0 only for ``complete`` and ``monitored``).
OUTCOMES = ("complete", "monitored", "interrupted", "not_engaged", "plan_unfinished",
            "plate_short", "no_ack",
            "offboard_denied", "arm_denied", "offboard_rejected", "arm_rejected", "offboard_lost",
            *sorted(FAILSAFE_CAUSES))


def _epoch_us() -> int:
    return time.time_ns() // 1000


#: The supervisor's states as the log's ``supervisor_state`` codes (the console reads them).
STATE_CODES = {"idle": 0, "navigation": 1, "interaction": 2, "retreat": 3, "hold": 4, "px4": 5,
                "land": 6, "killed": 7, "disarmed": 8}


def _stats(x: np.ndarray) -> dict[str, float] | None:
    x = x[np.isfinite(x)]
    if not len(x):
        return None
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)),
            "max": float(x.max())}


def add_run_record(result: FlightResult, setup: Any, cfg: Any) -> None:
    """Give ``fly``'s summary what ``simulate``'s has: per-phase figures and provenance.

    Adds ``scenario``, ``fast``, ``stats_window``, ``phases`` (:func:`comshift.sim.summary.
    phase_stats` over the log's plan time: the flown force is the wrench observer's, run
    online), ``contacts``, ``force_source``, ``provenance`` (as ``simulate``'s, plus
    ``flight_config``: every key of the flight configuration).
    """
    from comshift.sim.phases import plan_phases
    from comshift.sim.summary import contact_events, jsonable, phase_stats, provenance

    scn, params = setup.scenario, setup.controller_params
    plans = plan_phases(scn, params.tip_x_m)
    n_W = wall_of(scn).n_W if scn.wall.enabled else None
    tip = np.array([params.tip_x_m, 0.0, params.vertical.tip_z_m])
    log = result.log
    in_plan = log[log.t_s < scn.duration_s - 1e-9]  # not the end retreat (at the plan's end)
    s = result.summary
    s["scenario"] = scn.name
    s["fast"] = scn.fast
    s["engine"] = "fly"  # (provenance.engine: the model the plan was resolved with)
    s["stats_window"] = ("each phase from t_start_s + settle_s (default: half its duration) to "
                         "t_end_s in the plan's time (t_s); the forces are the wrench "
                         "observer's estimate (force_source)")
    s["force_source"] = ("wrench observer, online in fly (comshift.estimation.observer, K_o "
                         f"{DEFAULT_OBSERVER_GAIN:g} 1/s): measured rotor speeds, commanded "
                         "tilt, odometry")
    s["phases"] = [phase_stats(in_plan, p, n_W, tip) for p in plans]
    s["contacts"] = contact_events(in_plan, plans) if scn.wall.enabled else []
    prov = provenance(setup)
    prov["flight_config"] = jsonable(cfg.model_dump(mode="json"), nonfinite_as_text=True)
    s["provenance"] = prov
