"""Shifting-mass plate command: clamped target, rate limit, mode and contact gating.

The plate moves the CoM by d = (m_S/m) l along +x_B. Its command is

* clamped to [0, l_max] with l_max = min(plate.operational_max_m, L m / m_S), the second bound
  keeping the CoM between the rotor rows (d <= L, CONVENTIONS "Plate");
* rate-limited to the plate speed (the reference's, else ``plate.speed_m_s``);
* allowed to move only in INTERACTION mode and, when contact is required, only while the tip is
  in contact; otherwise it is held where it is (the last command), and the step reports
  ``blocked`` if the target differs from it.
"""

from __future__ import annotations

from comshift.params import PlatformParams

#: Target and command closer than this count as equal [m].
PLATE_TOL_M = 1e-9


def plate_limit_m(params: PlatformParams) -> float:
    """Largest plate command l_max = min(operational_max_m, L / (m_S/m)) [m].

    Args:
        params: platform parameters.

    Returns:
        Upper plate limit [m]; the lower limit is 0.
    """
    return min(params.plate.operational_max_m, params.geometry.arm_x_m / params.com_ratio)


def plate_step(
    l_cmd: float, target: float, *, max_step: float, l_max: float, allowed: bool
) -> tuple[float, bool]:
    """Advance the plate command by one control step.

    Args:
        l_cmd: current plate command [m].
        target: requested plate position [m]; clamped to [0, l_max].
        max_step: largest move this step, speed * dt [m] (negative counts as 0).
        l_max: upper plate limit [m].
        allowed: whether the plate may move this step.

    Returns:
        (new command [m], blocked): ``blocked`` is True when the command differs from the
        clamped target but may not move.
    """
    goal = min(max(target, 0.0), l_max)
    delta = goal - l_cmd
    if abs(delta) <= PLATE_TOL_M:
        return (goal if allowed else l_cmd), False
    if not allowed:
        return l_cmd, True
    step = max(max_step, 0.0)
    return l_cmd + min(max(delta, -step), step), False
