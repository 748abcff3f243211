"""An external action on the closed loop: the hook through which a learning agent acts.

:data:`ACTION` is one block of the vehicle row (:data:`comshift.sim.loop.VEHICLE`). Its
``kind`` selects how the control period of :func:`comshift.sim.loop.period_control` is changed;
the default, :data:`ACT_NONE` (a zero row), changes nothing, so every run without an agent is
bit for bit what it was. The other kinds (used by :mod:`comshift.envs`):

* :data:`ACT_HIGH`: on top of the paper's controller, the push depth dp and the plate target
  replace the scenario's. The push depth is measured at the tip as in
  :func:`comshift.sim.phases.plan_phases`: the set point's component along the wall normal
  n_W becomes ``n_W . p_W0 - dp - (L + L0) n_W . b1(psi*)``, with b1 = (cos psi*, sin psi*, 0),
  in every phase whose plan pushes at a depth (``PLAN.has_dp``); other phases keep their set
  point. The plate target applies in every phase (the controller clamps and rate-limits it).
* :data:`ACT_RESIDUAL`: residuals on the paper's law following the scenario's schedule: a
  set-point residual (dp_W [m] in W added to p_WD, dplate [m] added to the plate target) and a
  wrench residual (dwrench_B = [F; Gamma] [N, N m] in B, written into the set point's
  ``dwrench_B``, which the law adds to its commanded wrench before the tilt formula and the
  allocation, :func:`comshift.control.law.ctrl_step`); either may be zero; the bounds are the
  caller's.
* :data:`ACT_LOW`: the controller is bypassed at the actuators: rotor speed commands
  Omega_i = u_i sqrt(lambda_max) with u_i in [0, 1], tilt command
  a = a_min + (u_tilt + 1) / 2 (a_max - a_min) with u_tilt in [-1, 1]; the controller still runs
  (its state, the plate command and the diagnostics stay defined) but its rotor and tilt
  commands are replaced, ``lambda_cmd`` becomes Omega^2 and no step asks for the bounded
  allocator or counts as saturated (the command is inside the box by construction).
"""

from __future__ import annotations

import math

import numpy as np

from comshift.control.law import CONFIG
from comshift.control.types import OUTPUT, REFERENCE
from comshift.jit import jit
from comshift.rows import Field, row
from comshift.sim.phases import PLAN

#: Kinds of action.
ACT_NONE, ACT_HIGH, ACT_RESIDUAL, ACT_LOW = 0, 1, 2, 3

ACTION = row(
    "external action",
    Field("kind", 1, "-", "", "0 none, 1 high (dp, plate), 2 residual, 3 low level"),
    Field("dp", 1, "m", "", "push depth at the tip (high)"),
    Field("plate_goal", 1, "m", "B", "plate target (high)"),
    Field("dp_W", 3, "m", "W", "set-point residual added to p_WD (residual)"),
    Field("dplate", 1, "m", "B", "residual added to the plate target (residual)"),
    Field("dwrench_B", 6, "N, N m", "B", "wrench residual [F; Gamma] for the law (residual)"),
    Field("u_rotor", 8, "-", "", "rotor speeds Omega_i / omega_max in [0, 1] (low)"),
    Field("u_tilt", 1, "-", "", "tilt in [-1, 1] over [a_min, a_max] (low)"),
    Field("n_W", 3, "-", "W", "unit outward wall normal"),
    Field("wall_c", 1, "m", "", "n_W . p_W0, the wall plane's offset"),
    Field("tip_x", 1, "m", "B", "x of the alignment-frame tip, L + L0"),
)
A, _RF, _O, _C, _P = ACTION.ix, REFERENCE.ix, OUTPUT.ix, CONFIG.ix, PLAN.ix


@jit
def action_reference(act: np.ndarray, pl: np.ndarray, ref: np.ndarray) -> None:
    """Apply a high-level or residual action to the period's set point ``ref`` (in place).

    Args:
        act: (ACTION.size,) the action row.
        pl: (PLAN.size,) the active phase.
        ref: (REFERENCE.size,) the scenario's set point of the period, changed in place.
    """
    kind = int(act[A.kind])
    if kind == ACT_HIGH:
        if pl[_P.has_dp] != 0.0:
            yaw = ref[_RF.yaw]
            nb1 = act[A.n_W] * math.cos(yaw) + act[A.n_W + 1] * math.sin(yaw)
            target = act[A.wall_c] - act[A.dp] - act[A.tip_x] * nb1
            s = 0.0
            for i in range(3):
                s += act[A.n_W + i] * ref[_RF.p_WD + i]
            for i in range(3):
                ref[_RF.p_WD + i] += (target - s) * act[A.n_W + i]
        ref[_RF.plate_goal] = act[A.plate_goal]
    elif kind == ACT_RESIDUAL:
        for i in range(3):
            ref[_RF.p_WD + i] += act[A.dp_W + i]
        ref[_RF.plate_goal] += act[A.dplate]
        for i in range(6):
            ref[_RF.dwrench_B + i] = act[A.dwrench_B + i]


@jit
def action_output(act: np.ndarray, cc: np.ndarray, co: np.ndarray, needs_bounded: bool) -> bool:
    """Apply a low-level action to the controller's command ``co`` (in place).

    Args:
        act: (ACTION.size,) the action row.
        cc: (CONFIG.size,) the controller's configuration (rotor and tilt limits).
        co: (OUTPUT.size,) the controller's output, changed in place.
        needs_bounded: what the controller step returned.

    Returns:
        Whether the bounded allocator must still run (never for a low-level action).
    """
    if int(act[A.kind]) != ACT_LOW:
        return needs_bounded
    w_max = math.sqrt(cc[_C.lambda_max])
    for i in range(8):
        u = min(max(act[A.u_rotor + i], 0.0), 1.0)
        co[_O.omega + i] = u * w_max
        co[_O.lambda_cmd + i] = (u * w_max) ** 2
    u = min(max(act[A.u_tilt], -1.0), 1.0)
    co[_O.tilt_cmd] = cc[_C.a_min] + 0.5 * (u + 1.0) * (cc[_C.a_max] - cc[_C.a_min])
    co[_O.rotor_saturated] = 0.0
    co[_O.needs_bounded] = 0.0
    return False
