"""How a run ends: the outcomes, their limits and the advice a person can act on.

A run stops on a terminal outcome (``non_finite_state``, ``flipped``, ``diverged``,
``physics_warning``, ``interrupted``, ``plugin_error``); it records, and continues after,
``contact_lost`` (out of contact for ``CONTACT_LOST_S`` while pushing, after the phase's ramp)
and ``saturated`` (the allocation left the rotor box for ``SATURATED_S``); the limits are
:mod:`comshift.monitor`'s. The kernels report an outcome by its index in :data:`OUTCOMES`.
"""

from __future__ import annotations

import enum

from comshift.monitor import CONTACT_LOST_S, DIVERGE_M, FLIP_DEG, SATURATED_S


class Outcome(enum.Enum):
    """How a run ended, with a message a person can act on (:func:`advice`)."""

    COMPLETE = "complete"
    DIVERGED = "diverged"
    NON_FINITE = "non_finite_state"
    CONTACT_LOST = "contact_lost"
    SATURATED = "saturated"
    FLIPPED = "flipped"
    PHYSICS_WARNING = "physics_warning"
    INTERRUPTED = "interrupted"
    #: A plug-in controller or allocator raised, called ``sys.exit`` or returned the wrong
    #: shape during the run (never reported by the kernels: not in :data:`OUTCOMES`).
    PLUGIN_ERROR = "plugin_error"

    @property
    def terminal(self) -> bool:
        """Whether the run stops at this event."""
        return self in (Outcome.DIVERGED, Outcome.NON_FINITE, Outcome.FLIPPED,
                        Outcome.PHYSICS_WARNING, Outcome.INTERRUPTED, Outcome.PLUGIN_ERROR)


#: Outcomes in the order of the kernels' outcome codes (``OUTCOMES[code]``).
OUTCOMES = (Outcome.COMPLETE, Outcome.DIVERGED, Outcome.NON_FINITE, Outcome.CONTACT_LOST,
            Outcome.SATURATED, Outcome.FLIPPED, Outcome.PHYSICS_WARNING, Outcome.INTERRUPTED)
#: The kernels' outcome codes.
OC_COMPLETE, OC_DIVERGED, OC_NON_FINITE, OC_CONTACT_LOST, OC_SATURATED, OC_FLIPPED, OC_WARNING, \
    OC_INTERRUPTED = range(8)

_ADVICE = {
    Outcome.COMPLETE: "run completed",
    Outcome.DIVERGED: (
        "position error exceeded {lim} m: the controller lost the vehicle; check gains, "
        "controller/plant parameter differences and set points"
    ),
    Outcome.NON_FINITE: (
        "the state became non-finite: the integration blew up; lower the physics step or soften "
        "the contact (wall.stiffness_n_m)"
    ),
    Outcome.CONTACT_LOST: (
        "the tip left the wall for more than {lim} s while pushing: push depth too small, "
        "friction too low or the push bounced"
    ),
    Outcome.SATURATED: (
        "rotors stayed saturated for more than {lim} s: the demand exceeds the thrust limits; "
        "lower dp or raise rotor.omega_max_rad_s"
    ),
    Outcome.FLIPPED: (
        "the vehicle tilted beyond {lim} deg: likely an over-displaced CoM or an unstable push"
    ),
    Outcome.PHYSICS_WARNING: (
        "the physics engine reported a warning ({lim}): the simulation became unreliable; lower "
        "the physics step or soften the contact"
    ),
    Outcome.INTERRUPTED: "interrupted by the user; the log up to this point was kept",
    Outcome.PLUGIN_ERROR: "the plug-in failed ({lim}); the log up to this point was kept",
}

_LIMITS = {Outcome.DIVERGED: DIVERGE_M, Outcome.CONTACT_LOST: CONTACT_LOST_S,
           Outcome.SATURATED: SATURATED_S, Outcome.FLIPPED: FLIP_DEG}


def advice(outcome: Outcome, detail: str | None = None) -> str:
    """The message of ``outcome``, with its limit, or ``detail`` (a MuJoCo warning) filled in."""
    lim = detail if detail is not None else _LIMITS.get(outcome, "")
    return _ADVICE[outcome].format(lim=lim)
