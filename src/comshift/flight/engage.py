"""Engaging PX4 in offboard the way PX4 documents it: set points first, then offboard, then arm.

:class:`Engagement` is stepped once per control period while the node is idle with ``--arm``.
The node streams its heartbeat and a position set point all along (PX4 accepts offboard only
while an offboard signal streams); after ``stream_s`` of that it requests offboard
(``VEHICLE_CMD_DO_SET_MODE``), and once PX4 reports offboard it arms
(``VEHICLE_CMD_COMPONENT_ARM_DISARM``), the order of PX4's offboard examples. Each command is
matched to its ``VehicleCommandAck``: accepted (then the state PX4 reports decides), in progress
(wait longer), temporarily rejected or unanswered (retried at most ``tries`` times, waiting
``backoff_s``, then twice as long), denied, unsupported, failed or cancelled (engagement fails,
named). Arming is spent once PX4 has reported armed or accepted an arm: it is never sent again
(nothing re-arms a vehicle). A vehicle already armed by another hand is not armed again.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from comshift.flight import px4_msgs as msg

#: The ``VEHICLE_CMD_RESULT_*`` names, by value.
RESULTS = {msg.VEHICLE_CMD_RESULT_ACCEPTED: "accepted",
           msg.VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED: "temporarily rejected",
           msg.VEHICLE_CMD_RESULT_DENIED: "denied",
           msg.VEHICLE_CMD_RESULT_UNSUPPORTED: "unsupported",
           msg.VEHICLE_CMD_RESULT_FAILED: "failed",
           msg.VEHICLE_CMD_RESULT_IN_PROGRESS: "in progress",
           msg.VEHICLE_CMD_RESULT_CANCELLED: "cancelled"}
#: The command id of each command name the node sends.
COMMAND_IDS = {"arm": msg.VEHICLE_CMD_COMPONENT_ARM_DISARM,
               "disarm": msg.VEHICLE_CMD_COMPONENT_ARM_DISARM,
               "kill": msg.VEHICLE_CMD_COMPONENT_ARM_DISARM,
               "offboard": msg.VEHICLE_CMD_DO_SET_MODE, "hold": msg.VEHICLE_CMD_DO_SET_MODE,
               "land": msg.VEHICLE_CMD_NAV_LAND}


class Phase(enum.Enum):
    """Where the engagement stands."""

    STREAM = "stream"
    OFFBOARD = "offboard"
    ARM = "arm"
    ENGAGED = "engaged"
    FAILED = "failed"


@dataclass(frozen=True)
class Ack:
    """One ``VehicleCommandAck``: the command id and PX4's result code."""

    command: int
    result: int


@dataclass
class Step:
    """What to do this period: a command to send (or None), and a line for the log/console."""

    send: str | None = None
    message: str | None = None


class Engagement:
    """Offboard, then arm, each command acknowledged (module docstring).

    Args:
        stream_s: how long set points stream before the offboard request [s].
        ack_timeout_s: how long to wait for an ack (or PX4's reported state) [s].
        tries: attempts per command (the first and the retries).
        backoff_s: wait before the first retry [s]; doubled for each further one.
        state_timeout_s: once PX4 accepted a command, how long to wait for its reported state
            to show it [s] (``vehicle_status`` comes at 5 Hz over the bridge, later on a busy
            machine: an accepted command is not taken as refused one status late).
    """

    def __init__(self, stream_s: float = 1.0, ack_timeout_s: float = 0.5, tries: int = 3,
                 backoff_s: float = 0.25, state_timeout_s: float = 2.0) -> None:
        self.stream_s, self.ack_timeout_s = stream_s, ack_timeout_s
        self.state_timeout_s = state_timeout_s
        self._accepted = False
        self.tries, self.backoff_s = tries, backoff_s
        self.phase = Phase.STREAM
        self.failure: str | None = None  # the outcome name when FAILED
        self.arm_spent = False
        self._t0: float | None = None
        self._sent_at = -math.inf
        self._retry_at: float | None = None
        self._n = 0
        self._last_result: int | None = None

    def step(self, t: float, armed: bool, offboard: bool, acks: list[Ack]) -> Step:
        """Advance one period at time ``t`` [s] with PX4's reported state and the new acks."""
        if armed:
            self.arm_spent = True
        if self._t0 is None:
            self._t0 = t
        if self.phase in (Phase.ENGAGED, Phase.FAILED):
            return Step()
        if armed and offboard:
            self.phase = Phase.ENGAGED
            return Step(message="PX4 armed and in offboard")
        if self.phase is Phase.STREAM:
            if t - self._t0 < self.stream_s:
                return Step()
            self.phase = Phase.ARM if offboard else Phase.OFFBOARD
            return self._send(t, "arm" if offboard else "offboard")
        if self.phase is Phase.ARM and not offboard:
            return self._fail("offboard_lost", "PX4 left offboard before it armed: not arming")
        name = "offboard" if self.phase is Phase.OFFBOARD else "arm"
        if self.phase is Phase.OFFBOARD and offboard:  # PX4 reports offboard: now arm
            if armed or self.arm_spent:
                return Step()
            self.phase = Phase.ARM
            return self._send(t, "arm")
        for a in acks:
            if a.command == COMMAND_IDS[name]:
                self._last_result = a.result
                if a.result in (msg.VEHICLE_CMD_RESULT_DENIED, msg.VEHICLE_CMD_RESULT_UNSUPPORTED,
                                msg.VEHICLE_CMD_RESULT_FAILED, msg.VEHICLE_CMD_RESULT_CANCELLED):
                    return self._fail(f"{name}_denied",
                                      f"PX4 answered {name}: {RESULTS[a.result]}")
                if a.result == msg.VEHICLE_CMD_RESULT_ACCEPTED:
                    self.arm_spent = self.arm_spent or name == "arm"
                    if not self._accepted:  # now wait for PX4's state to say so
                        self._accepted, self._sent_at = True, t
                if a.result == msg.VEHICLE_CMD_RESULT_IN_PROGRESS:
                    self._sent_at = t  # PX4 is working on it: wait afresh
                if a.result == msg.VEHICLE_CMD_RESULT_TEMPORARILY_REJECTED:
                    self._sent_at = -math.inf  # retry after the backoff
        wait = self.state_timeout_s if self._accepted else self.ack_timeout_s
        if self._retry_at is None and t - self._sent_at > wait:
            if self._n >= self.tries or (name == "arm" and self.arm_spent):
                what = RESULTS.get(self._last_result, "no answer") \
                    if self._last_result is not None else "no answer"
                return self._fail("no_ack" if self._last_result is None else f"{name}_rejected",
                                  f"PX4 did not take {name} after {self._n} tries "
                                  f"(last: {what})")
            self._retry_at = t + self.backoff_s * 2 ** (self._n - 1)
        if self._retry_at is not None and t >= self._retry_at:
            self._retry_at = None
            return self._send(t, name, retry=True)
        return Step()

    def _send(self, t: float, name: str, retry: bool = False) -> Step:
        if name == "arm" and self.arm_spent:
            return Step()
        if not retry:
            self._n = 0
            self._last_result = None
        self._n += 1
        self._sent_at = t
        self._accepted = False
        return Step(send=name, message=f"requesting {name} (try {self._n} of {self.tries})")

    def _fail(self, outcome: str, message: str) -> Step:
        self.phase = Phase.FAILED
        self.failure = outcome
        return Step(message=message)
