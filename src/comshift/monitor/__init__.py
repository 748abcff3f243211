"""Conditions that must persist: the outcome limits of ``simulate`` and the flight supervisor.

One set of limits (:data:`CONTACT_LOST_S`, :data:`SATURATED_S`, ...) read by the loop's outcome
monitor (:mod:`comshift.sim.loop`, compiled: it reads these floats) and by the supervisor's
defaults (:mod:`comshift.monitor.supervisor`), and one rule for a condition that must last: it
counts once it has held without a break for more than its time (:class:`Persisting`; the
kernel's ``_persisting`` is the same rule over a packed row).
"""

from __future__ import annotations

#: Distance from the set point beyond which a run has diverged [m].
DIVERGE_M = 3.0
#: Tilt of z_B from vertical beyond which the vehicle has flipped [deg].
FLIP_DEG = 60.0
#: Time out of contact while pushing before contact counts as lost [s].
CONTACT_LOST_S = 0.5
#: Contact (and the supervisor's tracking) counts from max(ramp, this) after a phase starts [s].
CONTACT_SETTLE_S = 1.0
#: Time of continuous rotor saturation before it is reported [s].
SATURATED_S = 1.0


class Persisting:
    """How long a condition has held without a break; a step where it does not resets it."""

    __slots__ = ("since",)

    def __init__(self) -> None:
        self.since: float | None = None

    def held(self, t: float, holds: bool) -> float | None:
        """The time the condition has held at ``t`` [s] (0 at its first step), or None."""
        if not holds:
            self.since = None
            return None
        if self.since is None:
            self.since = t
        return t - self.since
