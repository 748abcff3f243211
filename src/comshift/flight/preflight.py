"""What is checked before a flight: the plan's plate motion against its servo, and ``--check``.

:func:`plate_plan_problems` compares every plate goal of a plan with the plate servo that will
drive it (``plate:`` of the flight configuration) and with the supervisor's plate rules: a plan
the servo cannot follow is refused before anything arms (``comshift fly`` exits 2, one line).
For each phase that sets a plate goal (``plate_target_m``), with v the phase's plate speed
(``plate_speed_m_s``, else the controller's ``plate.speed_m_s``):

- **speed**: v <= the servo's ``speed_m_s`` (a faster plan leaves the plate behind: the
  supervisor's ``plate not following``);
- **lag**: the plate thread reads and commands the servo every :data:`PLATE_PERIOD_S`, so a plate
  moving at v is measured up to v * :data:`PLATE_LAG_PERIODS` * :data:`PLATE_PERIOD_S` behind
  its command: that must stay below the supervisor's ``plate_tolerance_m``;
- **range**: the goal inside the servo's [0, ``l_max_m``] and the supervisor's
  [``plate_min_m``, ``plate_max_m``];
- **steps**: the move from the previous goal, |delta l| / v, fits in the phase's duration (else
  the phase ends before the plate arrives), and the goal is a whole number of servo ticks within
  the tolerance (always, for any lead screw the servo configuration accepts).

:func:`run_check` is ``comshift fly PLAN --check``: one line per item, pass or fail.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from comshift.errors import ComshiftInputError

#: The plate thread's bus period [s] (:data:`comshift.flight.plate_thread.RATE_HZ`).
PLATE_PERIOD_S = 0.05
#: Periods a measured plate may lag its command: the command waits up to one period for the
#: thread, the reading is taken one transaction after the write.
PLATE_LAG_PERIODS = 2.0


def plate_goals(plans: Sequence[Any], default_speed_m_s: float, start_m: float
                ) -> list[tuple[str, float, float, float, float]]:
    """The plan's plate goals: (phase name, previous goal [m], goal [m], speed [m/s], duration [s]).

    Only phases that set ``plate_target_m``; the speed is the phase's, else the default.
    """
    out = []
    prev = start_m
    for p in plans:
        if p.spec.plate_target_m is None:
            continue
        v = p.plate_speed if p.plate_speed is not None else default_speed_m_s
        out.append((p.spec.name, prev, float(p.plate_goal), float(v), float(p.t_end - p.t_start)))
        prev = float(p.plate_goal)
    return out


def plate_plan_problems(plans: Sequence[Any], params: Any, servo: Any, supervisor: Any,
                        start_m: float) -> list[str]:
    """Every reason the servo cannot fly the plan's plate motion (module docstring); [] if none.

    Args:
        plans: the plan's phases (:func:`comshift.sim.phases.plan_phases`).
        params: the controller's parameters (its default plate speed ``plate.speed_m_s``).
        servo: the plate servo (:class:`~comshift.flight.plate.PlateServoConfig`).
        supervisor: the supervisor's thresholds
            (:class:`~comshift.flight.supervisor.SupervisorConfig`).
        start_m: the plate position the plan starts from [m].
    """
    tol = float(supervisor.plate_tolerance_m)
    lag_s = PLATE_LAG_PERIODS * PLATE_PERIOD_S
    out = []
    for name, prev, goal, v, duration in plate_goals(plans, float(params.plate.speed_m_s),
                                                     start_m):
        where = f"phase '{name}' (plate to {goal:.3f} m at {v:g} m/s)"
        if v > servo.speed_m_s * (1.0 + 1e-9):
            out.append(f"{where}: the plate servo moves at most plate.speed_m_s = "
                       f"{servo.speed_m_s:g} m/s; slow the phase (plate_speed_m_s) or use a "
                       "faster servo")
        elif v * lag_s > tol:
            out.append(f"{where}: at this speed the measured plate lags its command by up to "
                       f"{v * lag_s * 1e3:.1f} mm ({lag_s:g} s of bus cycles), above the "
                       f"supervisor's plate_tolerance_m = {tol * 1e3:g} mm")
        if not 0.0 <= goal <= servo.l_max_m:
            out.append(f"{where}: outside the servo's range [0, {servo.l_max_m:g}] m "
                       "(plate.l_max_m)")
        if not supervisor.plate_min_m <= goal <= supervisor.plate_max_m:
            out.append(f"{where}: outside the supervisor's plate range "
                       f"[{supervisor.plate_min_m:g}, {supervisor.plate_max_m:g}] m")
        need = abs(goal - prev) / v if v > 0 else math.inf
        if need > duration + 1e-9:
            out.append(f"{where}: moving {abs(goal - prev):.3f} m takes {need:.1f} s, the "
                       f"phase lasts {duration:g} s")
        if servo.m_per_tick / 2.0 > tol:
            out.append(f"{where}: one servo tick is {servo.m_per_tick * 1e3:.3f} mm, coarser "
                       f"than the tolerance {tol * 1e3:g} mm")
    return out


def check_plate_plan(plans: Sequence[Any], params: Any, servo: Any, supervisor: Any,
                     start_m: float) -> None:
    """Refuse a plan whose plate motion the servo cannot follow (one line: the first reason).

    Raises:
        ComshiftInputError: :func:`plate_plan_problems` found a reason.
    """
    problems = plate_plan_problems(plans, params, servo, supervisor, start_m)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise ComshiftInputError(f"the plan's plate motion cannot be flown with this servo: "
                                 f"{problems[0]}{more}")


@dataclass(frozen=True)
class Item:
    """One line of the pre-flight check."""

    name: str
    ok: bool
    detail: str

    def line(self) -> str:
        """``PASS name: detail`` or ``FAIL name: detail``."""
        return f"{'PASS' if self.ok else 'FAIL'}  {self.name}: {self.detail}"


def run_items(items: Sequence[tuple[str, Callable[[], tuple[bool, str]]]]) -> list[Item]:
    """Run each check; a check that raises fails with its one-line reason."""
    out = []
    for name, fn in items:
        try:
            ok, detail = fn()
        except Exception as exc:  # a check must never end the list: it fails, named
            ok, detail = False, f"{type(exc).__name__}: {exc}".splitlines()[0]
        out.append(Item(name, bool(ok), detail))
    return out
