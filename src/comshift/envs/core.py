"""What the environments share: the task, its vehicles, actions, observations and rewards.

A :class:`Task` is one bundled scenario (or YAML file) with fixed overrides (``sets``, the keys of
``comshift simulate --set``), domain randomisation (``draws``, the ``--draw`` texts of
``comshift sweep``), an engine and an action interface. Every episode resolves the scenario
with :func:`comshift.sim.setup.resolve` and packs it with :func:`comshift.sim.run.pack_vehicle`
exactly as ``comshift simulate`` does; the vehicle is advanced by the loop kernels of
:mod:`comshift.sim.loop`, the agent acting through the vehicle's :data:`~comshift.sim.action.ACTION`
block. One environment step is :attr:`Task.periods` control periods (default
:data:`STEP_PERIODS`: 0.1 s at the paper's 250 Hz).

Functions over stacked vehicle rows ((N, vehicle size) arrays) compute the observation, the
reward, the termination and the info, so the single and the vector environments use the same
code (:mod:`comshift.envs.single`, :mod:`comshift.envs.vector`).

Actions: with ``action_scale="unit"`` (the default) every entry is a float32 in [-1, 1],
mapped affinely onto the physical box of :attr:`Task.action_low_high` (``-1`` its low end,
``+1`` its high end; :func:`to_physical`); ``action_scale="physical"`` takes the physical box
itself (float32). Physical ranges: ``high`` [dp in [-0.5, 2.0] m, plate target in [0,
plate limit] m] (plate target alone without a wall); ``residual`` [-1, 1] times its bounds (both
scales are the same); ``low`` rotor speeds / omega_max in [0, 1], tilt in [-1, 1] over the servo
range. Actions outside the box are clipped.

Observation (float32, :data:`OBS_FIELDS`, clipped to the box :data:`OBS_LOW`, :data:`OBS_HIGH`),
all from what the controller sees (the sensors' :data:`~comshift.control.types.ESTIMATE` of the
last control period of the step, the set point and the command it produced), never the truth:

=============  ====  ==============  =====================================================
e_p_W          3     [-5, 5]         measured p_WB - p_WD [m], W
v_WB_W         3     [-10, 10]       measured velocity [m/s], W
R_WB           9     [-1, 1]         measured attitude, row-major
w_WB_B         3     [-35, 35]       gyro rate [rad/s], B
plate_l        1     [-0.5, 0.5]     plate encoder [m]
in_contact     1     [0, 1]          tip contact switch 0/1
tilt           1     [-pi, pi]       tilt encoder [rad]
omega_cmd      8     [0, 1.5]        rotor speed commands / omega_max [-] (1 = the limit)
dp             1     [-5, 5]         set-point push depth at the tip [m] (0 without a wall)
plate_goal     1     [-0.5, 0.5]     the plate target of the set point [m]
time           1     [0, 1]          t / scenario duration [-]
=============  ====  ==============  =====================================================

Rewards, per step of duration ``h`` = periods / control rate [s], from the truth at the step's
end (``reward=`` keyword, :data:`REWARDS`):

* push task, ``reward="hold"`` (the default, ``-v2``): the push force the vehicle *holds*,
  ``r = h f_n / 10 N`` counted only while the hold is one the paper's static model stands
  behind (:func:`push_held`, ``info["push_held"]``): the tip touches and is stuck (tangential
  tip speed < :data:`HOLD_TIP_SPEED_M_S`), the wall's friction carries at most
  :data:`HOLD_FRICTION_SHARE` of f_n (the model neglects friction: a push leaning on it is not
  counted), every rotor has thrust margin (``(Omega / Omega_max)^2 <= 1 -``
  :data:`HOLD_THRUST_MARGIN`) and the body is level within :data:`HOLD_LEVEL_DEG`; a
  terminating step costs the return of holding :data:`PENALTY_FORCE_N` for the scenario's whole
  duration T (``T PENALTY_FORCE_N / 10 N``: the scale of a whole episode's return, so no force
  held before a flip or a saturation pays for it). The quantity tracked is the paper's push
  force f_n (the wall's normal force at the tip, N), held in its quasi-static sense: an
  episode's return is the held push impulse in 10 N s (dimensionless; a steady 26 N, the
  paper's push, held 10 s returns 26), so the policy that scores best is the one that holds
  the largest push within the static envelope (``comshift analyze envelope``: rotor limits,
  friction neglected) for longest;
* push task, ``reward="force"`` (``-v1``): ``r = h f_n / 10 N`` however the force is held,
  ``-TERMINAL_PENALTY`` on termination (the loophole: leaning on friction, rotors at their
  limit; the reference plant's Coulomb stick holds such a lean wherever |f_t| < mu f_n,
  MuJoCo's default soft friction does not: ``comshift analyze plants``, README "Where the
  plants disagree");
* hover task (no wall; either): ``r = -h (|p_WB - p_WD| / 1 m + 0.1 |w_WB_B| / 1 rad/s)``,
  ``-TERMINAL_PENALTY`` on the step that terminates the episode.

Termination: any run outcome other than ``complete`` (:mod:`comshift.sim.outcomes`):
``flipped``, ``diverged``, ``non_finite_state``, a MuJoCo warning (which stop the run) and
``contact_lost``, ``saturated`` (which the run only records). Truncation: the scenario's end
(its duration).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from comshift.control.law import CONFIG, plate_limit_m
from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE
from comshift.errors import ComshiftInputError
from comshift.params.load import check_keyed
from comshift.scenarios.keys import target_key
from comshift.scenarios.load import load_scenario
from comshift.scenarios.schema import Scenario
from comshift.sim import loop as lp
from comshift.sim.action import ACT_HIGH, ACT_LOW, ACT_RESIDUAL, ACTION
from comshift.sim.engines import ENGINES
from comshift.sim.outcomes import OC_COMPLETE, OUTCOMES
from comshift.sim.phases import phase_index, reference_at, wall_of
from comshift.sim.run import Vehicle, pack_vehicle
from comshift.sim.setup import MAX_SEED, RunSetup, check_whole, resolve
from comshift.sim.state import TRUTH
from comshift.sweep.spec import Draw, parse_draw
from comshift.text import printable

#: The action interfaces (the ``action=`` keyword).
ACTIONS = ("high", "residual", "low")
#: How the agent's action maps onto the physical box (the ``action_scale=`` keyword).
ACTION_SCALES = ("unit", "physical")
#: Most vehicles of one vector environment (about 40 kB each on the reference plant).
MAX_ENVS = 16384
#: Control periods per environment step by default.
STEP_PERIODS = 25
#: Reward on the step that terminates an episode is lowered by this much.
TERMINAL_PENALTY = 10.0
#: Force scale of the push reward [N].
FORCE_SCALE_N = 10.0
#: The reward functions (the ``reward=`` keyword): see the module's docstring.
REWARDS = ("hold", "force")
#: ``hold``: tangential tip speed below which the tip counts as stuck [m/s].
HOLD_TIP_SPEED_M_S = 0.02
#: ``hold``: largest share of f_n the wall's friction may carry (|f_t| <= share f_n) [-].
HOLD_FRICTION_SHARE = 0.1
#: ``hold``: thrust margin every rotor keeps, (Omega / Omega_max)^2 <= 1 - margin [-].
HOLD_THRUST_MARGIN = 0.1
#: ``hold``: largest angle between z_B and the vertical [deg].
HOLD_LEVEL_DEG = 10.0
#: ``hold``: a termination costs holding this force for the scenario's duration [N].
PENALTY_FORCE_N = 30.0
#: Range of the high-level push depth [m] (the tip inside the wall is positive).
DP_RANGE_M = (-0.5, 2.0)
#: What the residual interface adds to the paper's law (the ``residual=`` keyword).
RESIDUALS = ("setpoint", "wrench")
#: Default bounds of the set-point residual: set point [m] and plate target [m].
RESIDUAL_M = 0.05
RESIDUAL_PLATE_M = 0.05
#: Default bounds of the wrench residual: force along x_B, z_B [N], torque about x_B, y_B, z_B
#: [N m].
RESIDUAL_FORCE_N = 2.0
RESIDUAL_TORQUE_NM = 0.2

#: Most control periods of one environment step (a step longer than any scenario ends it).
MAX_PERIODS = 10**7
#: Largest residual bounds: set point and plate [m], force [N], torque [N m].
RESIDUAL_MAX_M = 10.0
RESIDUAL_MAX_N = 1e4
RESIDUAL_MAX_NM = 1e3

#: Observation fields (name, size), in order.
OBS_FIELDS = (("e_p_W", 3), ("v_WB_W", 3), ("R_WB", 9), ("w_WB_B", 3), ("plate_l", 1),
              ("in_contact", 1), ("tilt", 1), ("omega_cmd", 8), ("dp", 1), ("plate_goal", 1),
              ("time", 1))
OBS_SIZE = sum(n for _, n in OBS_FIELDS)
#: Bounds of each observation field (low, high), in the units of the module's table.
OBS_BOUNDS = {"e_p_W": (-5.0, 5.0), "v_WB_W": (-10.0, 10.0), "R_WB": (-1.0, 1.0),
              "w_WB_B": (-35.0, 35.0), "plate_l": (-0.5, 0.5), "in_contact": (0.0, 1.0),
              "tilt": (-math.pi, math.pi), "omega_cmd": (0.0, 1.5), "dp": (-5.0, 5.0),
              "plate_goal": (-0.5, 0.5), "time": (0.0, 1.0)}
#: (OBS_SIZE,) float32: the observation box (observations are clipped into it).
OBS_LOW = np.concatenate([np.full(n, OBS_BOUNDS[f][0]) for f, n in OBS_FIELDS]).astype(np.float32)
OBS_HIGH = np.concatenate([np.full(n, OBS_BOUNDS[f][1]) for f, n in OBS_FIELDS]).astype(
    np.float32)

V, VN, LS, LC = lp.V, lp.VN, lp.LS, lp.LC
_E, _RF, _O, _C, _A, _T = (ESTIMATE.ix, REFERENCE.ix, OUTPUT.ix, CONFIG.ix, ACTION.ix, TRUTH.ix)


@dataclass(frozen=True)
class Task:
    """A scenario made an environment: overrides, randomisation, engine, action interface.

    Attributes:
        scenario: the base scenario (before the per-episode overrides).
        action: one of :data:`ACTIONS`.
        action_scale: one of :data:`ACTION_SCALES` (``unit``: the agent acts in [-1, 1]).
        reward: one of :data:`REWARDS` (the push task's reward; the module's docstring).
        engine: ``reference`` or ``mujoco``.
        periods: control periods per environment step.
        sets: fixed overrides of every episode (keys of ``comshift simulate --set``).
        draws: the ``--draw`` texts, parsed; drawn per episode from the environment's generator.
        params_file: platform parameter YAML or None.
        pushing: the scenario has a wall (push reward, a push depth in the high action).
        plate_max_m: the controller's plate limit [m] (with ``sets`` applied).
        residual_m: bound of the set-point residual [m].
        residual_plate_m: bound of the plate-target residual [m].
        residual: what the residual interface adds: ``setpoint`` or ``wrench``.
        residual_force_n: bound of the wrench residual's F_x, F_z in B [N].
        residual_torque_nm: bound of the wrench residual's Gamma_x, Gamma_y, Gamma_z in B [N m].
        base: the setup resolved with ``sets`` alone (episodes without draws or extra
            overrides reuse it with their own noise seed: resolving again gives the same).
        packed: the base setup's packed vehicle per ``record``, its episode start written
            (:func:`started_template`), copied for such episodes (packing does not depend on
            the noise seed, only its generator does).
    """

    scenario: Scenario
    action: str
    engine: str
    periods: int
    sets: dict[str, Any] = field(default_factory=dict)
    draws: tuple[Draw, ...] = ()
    params_file: str | None = None
    pushing: bool = True
    plate_max_m: float = 0.18
    residual_m: float = RESIDUAL_M
    residual_plate_m: float = RESIDUAL_PLATE_M
    residual: str = "setpoint"
    residual_force_n: float = RESIDUAL_FORCE_N
    residual_torque_nm: float = RESIDUAL_TORQUE_NM
    base: RunSetup | None = None
    packed: dict[bool, Vehicle] = field(default_factory=dict, compare=False, repr=False)
    action_scale: str = "unit"
    reward: str = "hold"

    @property
    def space_low_high(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the agent's action space: (low, high) float64 arrays (-1, 1 when unit)."""
        lo, hi = self.action_low_high
        if self.action_scale == "unit":
            return -np.ones(lo.size), np.ones(lo.size)
        return lo, hi

    @property
    def action_mid_half(self) -> tuple[np.ndarray, np.ndarray]:
        """(mid, half-width) of the physical box: physical = mid + half * unit action."""
        lo, hi = self.action_low_high
        return 0.5 * (lo + hi), 0.5 * (hi - lo)

    @property
    def action_low_high(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the physical action: (low, high) float64 arrays (units in the docstring)."""
        if self.action == "high":
            if self.pushing:
                return (np.array([DP_RANGE_M[0], 0.0]), np.array([DP_RANGE_M[1],
                                                                  self.plate_max_m]))
            return np.array([0.0]), np.array([self.plate_max_m])
        if self.action == "residual":
            n = 4 if self.residual == "setpoint" else 5
            return -np.ones(n), np.ones(n)
        return (np.r_[np.zeros(8), -1.0], np.ones(9))

    @property
    def action_names(self) -> tuple[str, ...]:
        """What each entry of the action is, in order (for messages and docs)."""
        if self.action == "high":
            return ("dp_m", "plate_target_m") if self.pushing else ("plate_target_m",)
        if self.action == "residual" and self.residual == "setpoint":
            return ("dp_W_x", "dp_W_y", "dp_W_z", "dplate")
        if self.action == "residual":
            return ("F_x", "F_z", "Gamma_x", "Gamma_y", "Gamma_z")
        return (*(f"omega_{i}" for i in range(1, 9)), "tilt")


def check_action(task: Task, action: Any, n: int | None = None) -> np.ndarray:
    """The action as a float64 array of the space's shape, or one line saying what is wrong.

    Values outside the box are accepted (:func:`set_action` clips them); a wrong shape, entries
    that are not numbers, and non-finite entries are not. The array is in the agent's units
    (``action_scale``): :func:`to_physical` maps it.

    Args:
        task: the task (its action interface gives the space).
        action: the agent's action: (size,) for a single environment, (n, size) for ``n``
            vehicles.
        n: number of vehicles (the vector environment) or None (a single environment).

    Returns:
        (size,) or (n, size) float64.

    Raises:
        ComshiftInputError: a ``ValueError`` naming the expected shape, the entries and the box.
    """
    lo, hi = task.action_low_high
    shape = (lo.size,) if n is None else (n, lo.size)
    who = "ComshiftEnv.step(action)" if n is None else "ComshiftVectorEnv.step(actions)"
    entries = ", ".join(f"{nm} in [{a:g}, {b:g}]"
                        for nm, a, b in zip(task.action_names, lo, hi, strict=True))
    unit = " in [-1, 1] for" if task.action_scale == "unit" else ""
    space = f"the {task.action} action{unit} [{entries}]{'' if n is None else ' per vehicle'}"
    expected = f"{who}: expected shape {shape} of finite numbers, {space}; got"
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError):
        raise ComshiftInputError(f"{expected} {type(action).__name__} that is not numeric") \
            from None
    if a.shape != shape:
        raise ComshiftInputError(f"{expected} shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        where = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ComshiftInputError(f"{expected} {a[where]} at index "
                                 f"{where if n is not None else where[0]}")
    return a


def make_task(scenario: str | Scenario, *, action: str = "high", action_scale: str = "unit",
              reward: str = "hold",
              engine: str = "reference",
              periods: int = STEP_PERIODS, sets: Mapping[str, Any] | None = None,
              draws: Sequence[str] = (), params_file: str | None = None,
              residual_m: float = RESIDUAL_M, residual_plate_m: float = RESIDUAL_PLATE_M,
              residual: str = "setpoint", residual_force_n: float = RESIDUAL_FORCE_N,
              residual_torque_nm: float = RESIDUAL_TORQUE_NM) -> Task:
    """Check and build a :class:`Task` (the keywords of the environments).

    Args:
        scenario: bundled scenario name, YAML file or :class:`Scenario`.
        action: ``high``, ``residual`` or ``low``.
        action_scale: ``unit`` (the agent acts in [-1, 1], mapped onto the physical box) or
            ``physical`` (the physical box).
        reward: ``hold`` (the force held without sliding, saturating or tipping) or ``force``
            (the force however held): the push task's reward (the module's docstring).
        engine: ``reference`` or ``mujoco``.
        periods: control periods per environment step (>= 1).
        sets: fixed overrides, ``{key: value}`` (scenario keys, parameter keys or aliases).
        draws: ``KEY=uniform:LO:HI`` (``normal:MEAN:STD``, ``loguniform:LO:HI``) texts.
        params_file: platform parameter YAML or None.
        residual_m: bound of the set-point residual [m] (> 0).
        residual_plate_m: bound of the plate-target residual [m] (>= 0).
        residual: ``setpoint`` (4 numbers: dp_W in W, dplate) or ``wrench`` (5 numbers: F_x,
            F_z, Gamma_x, Gamma_y, Gamma_z in B) for ``action="residual"``.
        residual_force_n: bound of the wrench residual's forces [N] (>= 0).
        residual_torque_nm: bound of the wrench residual's torques [N m] (>= 0).

    Raises:
        ComshiftInputError: one line naming the keyword and the rule.
    """
    if not isinstance(action, str) or action not in ACTIONS:
        raise ComshiftInputError(f"action={printable(repr(action))}: choose one of "
                                 f"{', '.join(ACTIONS)}")
    if not isinstance(action_scale, str) or action_scale not in ACTION_SCALES:
        raise ComshiftInputError(f"action_scale={printable(repr(action_scale))}: choose one of "
                                 f"{', '.join(ACTION_SCALES)}")
    if not isinstance(reward, str) or reward not in REWARDS:
        raise ComshiftInputError(f"reward={printable(repr(reward))}: choose one of "
                                 f"{', '.join(REWARDS)}")
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ComshiftInputError(f"engine={printable(repr(engine))}: choose one of "
                                 f"{', '.join(ENGINES)}")
    if (isinstance(periods, bool) or not isinstance(periods, int)
            or not 1 <= periods <= MAX_PERIODS):
        raise ComshiftInputError(f"periods={printable(repr(periods))}: must be a whole number "
                                 f"in [1, {MAX_PERIODS}] (control periods per step)")
    if not (_real(residual_m) and 0 < residual_m <= RESIDUAL_MAX_M and _real(residual_plate_m)
            and 0 <= residual_plate_m <= RESIDUAL_MAX_M):
        raise ComshiftInputError(f"residual_m = {printable(repr(residual_m))} and "
                                 f"residual_plate_m = {printable(repr(residual_plate_m))}: "
                                 f"residual_m must be in (0, {RESIDUAL_MAX_M:g}] m and "
                                 f"residual_plate_m in [0, {RESIDUAL_MAX_M:g}] m")
    if not isinstance(residual, str) or residual not in RESIDUALS:
        raise ComshiftInputError(f"residual={printable(repr(residual))}: choose one of "
                                 f"{', '.join(RESIDUALS)}")
    for name, v, top in (("residual_force_n", residual_force_n, RESIDUAL_MAX_N),
                         ("residual_torque_nm", residual_torque_nm, RESIDUAL_MAX_NM)):
        if not (_real(v) and 0 <= v <= top):
            raise ComshiftInputError(f"{name}={printable(repr(v))}: must be a finite number "
                                     f"in [0, {top:g}] (a multirotor's)")
    scn = load_scenario(scenario) if isinstance(scenario, str) else scenario
    sets = check_keyed(sets, "sets")
    if isinstance(draws, str | bytes) or not isinstance(draws, Sequence):
        raise ComshiftInputError(f"draws: must be a list of KEY=uniform:LO:HI texts, not a "
                                 f"{type(draws).__name__}")
    for text in draws:
        if not isinstance(text, str):
            raise ComshiftInputError(f"draws: {printable(repr(text))} must be a text "
                                     "KEY=uniform:LO:HI")
    parsed = []
    for text in draws:
        name, dist, a, b = parse_draw(text)
        key, transform = target_key(name, scn)
        if name in sets:
            raise ComshiftInputError(f"--draw '{text}': {name} is also fixed in sets")
        parsed.append(Draw(text, name, key, transform, dist, a, b))
    base = resolve(scn, params_file=params_file, sets=sets, engine=engine)
    for d in parsed:  # the ends of every draw must make a valid run
        for v in d.probes():
            try:
                resolve(scn, params_file=params_file, sets={**sets, d.name: v}, engine=engine)
            except ComshiftInputError as exc:
                raise ComshiftInputError(f"--draw '{d.text}': {exc}") from None
    return Task(base.scenario, action, engine, periods, sets, tuple(parsed), params_file,
                base.scenario.wall.enabled, plate_limit_m(base.controller_params),
                float(residual_m), float(residual_plate_m), residual=residual,
                residual_force_n=float(residual_force_n),
                residual_torque_nm=float(residual_torque_nm), base=base,
                action_scale=action_scale, reward=reward)


def check_num_envs(num_envs: Any) -> int:
    """``num_envs`` as an int in [1, :data:`MAX_ENVS`], or one line naming it and the bound."""
    return check_whole(num_envs, "num_envs", 1, MAX_ENVS, "MAX_ENVS; about 40 kB per vehicle")


#: Keys of ``reset(options=...)`` (the vector environment adds ``reset_mask``, alias ``mask``).
RESET_OPTIONS = ("sets", "noise_seed")


def check_options(options: Any, num_envs: int | None = None) -> dict[str, Any]:
    """``reset`` options checked: a copy, or one line naming the option and the rule.

    Args:
        options: None or a mapping of :data:`RESET_OPTIONS` (``sets``: a mapping of text keys,
            ``noise_seed``: None or a whole number in [0, 2^63 - 1]); the vector environment
            also takes ``reset_mask`` (Gymnasium's name; ``mask`` is the same), a (num_envs,)
            bool ndarray with at least one True. The copy has it as ``reset_mask``.
        num_envs: the vector environment's N, or None (a single environment).

    Raises:
        ComshiftInputError: a ``ValueError``.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ComshiftInputError(f"reset(options=...): must be a mapping ({{'sets': {{...}}, "
                                 f"'noise_seed': 0}}), not a {type(options).__name__}")
    allowed = RESET_OPTIONS + (() if num_envs is None else ("reset_mask", "mask"))
    for key in options:
        if key not in allowed:
            raise ComshiftInputError(f"reset(options=...): unknown option "
                                     f"{printable(repr(key))} (known: {', '.join(allowed)})")
    out = dict(options)
    out["sets"] = check_keyed(out.get("sets"), "reset(options=...) sets")
    if out.get("noise_seed") is not None:
        check_whole(out["noise_seed"], "reset(options=...) noise_seed", 0, MAX_SEED)
    if "mask" in out:
        if "reset_mask" in out:
            raise ComshiftInputError("reset(options=...): give reset_mask or mask (the same), "
                                     "not both")
        out["reset_mask"] = out.pop("mask")
    if "reset_mask" in out:
        mask = out["reset_mask"]
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ \
                or mask.shape != (num_envs,):
            what = (f"{mask.dtype} array of shape {mask.shape}" if isinstance(mask, np.ndarray)
                    else type(mask).__name__)
            raise ComshiftInputError(f"reset(options={{'reset_mask': ...}}): expected a bool "
                                     f"ndarray of shape ({num_envs},), got {what}")
        if not mask.any():
            raise ComshiftInputError("reset(options={'reset_mask': ...}): no slot is True "
                                     "(reset at least one)")
    return out


def draw_values(task: Task, rng: np.random.Generator) -> dict[str, float]:
    """One episode's randomised values ``{alias or key: value}``, in the draws' order."""
    return {d.name: d.sample(rng) for d in task.draws}


def episode_draws(task: Task, rng: np.random.Generator,
                  options: Mapping[str, Any] | None = None
                  ) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """What one episode takes from ``rng``: the draws, then the sensor-noise seed.

    ``rng`` gives, in this order, the draws (:func:`draw_values`) and the sensor-noise seed
    (``rng.integers(2**31 - 1)``), so a seeded generator gives the same episode.

    Args:
        task: the task.
        rng: the environment's generator (advanced).
        options: ``reset`` options: ``sets`` (overrides of this episode, over the draws),
            ``noise_seed`` (the sensor-noise seed instead of a drawn one, e.g. the scenario's
            ``seed`` to reproduce ``comshift simulate``).

    Returns:
        (draws ``{name: value}``, noise seed, the episode's extra ``sets``).
    """
    options = check_options(options)
    drawn: dict[str, Any] = draw_values(task, rng)
    seed = int(rng.integers(2**31 - 1))
    if options.get("noise_seed") is not None:
        seed = int(options["noise_seed"])
    return drawn, seed, dict(options.get("sets") or {})


def check_seed(seed: Any, where: str = "reset(seed=...)") -> int | None:
    """``seed`` if None or a whole number in [0, 2^63 - 1], else a one-line error."""
    if seed is None:
        return None
    return check_whole(seed, where, 0, MAX_SEED)


def _real(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, int | float) and math.isfinite(v)


def shares_pack(task: Task, drawn: Mapping[str, Any], extra: Mapping[str, Any]) -> bool:
    """Whether an episode is the task's base setup with its own noise seed (no draws, no sets).

    Such episodes have one vehicle row (packing does not depend on the noise seed, only the
    generator does): :func:`started_template`.
    """
    return not drawn and not extra and task.base is not None


def started_template(task: Task, record: bool) -> Vehicle:
    """The base setup's packed vehicle with the episode's start written (:func:`start_episode`).

    Packed once per ``record`` and kept in ``task.packed``; its row is read-only (episodes
    copy it). Its ``setup`` and ``rng`` are the base's: an episode replaces them.
    """
    if record not in task.packed:
        veh = pack_vehicle(task.base, record=record)
        start_episode(veh, task)
        veh.row.flags.writeable = False
        task.packed[record] = veh
    return task.packed[record]


def new_vehicle(task: Task, rng: np.random.Generator, options: Mapping[str, Any] | None = None,
                *, record: bool = False, shared: bool = False) -> tuple[Vehicle, dict[str, Any]]:
    """Pack one episode's vehicle: draws and noise seed from ``rng``, then resolve and pack.

    ``rng`` is read by :func:`episode_draws`.

    Args:
        task: the task.
        rng: the environment's generator (advanced).
        options: ``reset`` options (:func:`episode_draws`).
        record: keep the log rows.
        shared: the caller never steps the vehicle's MuJoCo plant (the vector environment
            steps copies of its initial state in a ``mujoco.batch``): episodes without draws
            or extra overrides then share one packed plant, as on the reference plant.

    Returns:
        The vehicle and the episode's draws ``{name: value}`` (with ``noise_seed``).
    """
    drawn, seed, extra = episode_draws(task, rng, options)
    return episode_vehicle(task, drawn, seed, extra, record=record, shared=shared), \
        {**drawn, **extra, "noise_seed": seed}


def episode_vehicle(task: Task, drawn: Mapping[str, Any], seed: int,
                    extra: Mapping[str, Any], *, record: bool = False,
                    shared: bool = False) -> Vehicle:
    """The vehicle of an episode of :func:`episode_draws`'s values (see :func:`new_vehicle`)."""
    if not shares_pack(task, drawn, extra):
        setup = resolve(task.scenario, params_file=task.params_file,
                        sets={**task.sets, **drawn, **extra}, engine=task.engine, seed=seed)
        veh = pack_vehicle(setup, record=record)
    elif task.engine == "reference" or shared:
        t = started_template(task, record)
        return replace(t, setup=replace(task.base, seed=seed), row=t.row.copy(),
                       rng=np.random.default_rng(seed))
    else:
        veh = pack_vehicle(replace(task.base, seed=seed), record=record)
    start_episode(veh, task)
    return veh


def start_episode(veh: Vehicle, task: Task) -> None:
    """Write an episode's start into a packed vehicle.

    The ACTION block (interface, wall) and the first period's set point and action (the first
    step writes both again).
    """
    setup = veh.setup
    act = veh.part("act", ACTION.size)
    kind = {"high": ACT_HIGH, "residual": ACT_RESIDUAL, "low": ACT_LOW}[task.action]
    scn = setup.scenario
    if scn.wall.enabled:
        w = wall_of(scn)
        n = np.asarray(w.n_W, dtype=float)
        ACTION.pack(act, n_W=n, wall_c=float(n @ np.asarray(w.p_W0, dtype=float)),
                    tip_x=setup.plant_params.tip_x_m)
    ACTION.pack(act, kind=float(kind))
    # the set point of the first period, so that the first observation is defined (the first
    # control period writes it again)
    reference_at(veh.table[0], 0.0, veh.part("ref", REFERENCE.size))
    first = (scheduled_action(veh.row, veh.table, task) if task.action == "high"
             else neutral_action(task))
    set_action(veh.row[None, :], task, first[None, :])  # until the first step writes one


def neutral_action(task: Task) -> np.ndarray:
    """The action an episode starts with: a zero residual; for ``low`` the middle of the box.

    For ``high`` the start is :func:`scheduled_action` (no fixed action follows the schedule).
    """
    lo, hi = task.action_low_high
    if task.action == "residual":
        return np.zeros(lo.size)
    return 0.5 * (lo + hi)


def scheduled_action(row: np.ndarray, table: np.ndarray, task: Task) -> np.ndarray:
    """The high-level action that reproduces the scenario's own schedule at the next period.

    The push depth of the set point the scenario gives at the vehicle's next control step
    (inverse of :func:`comshift.sim.action.action_reference`) and its plate target.

    Args:
        row: one vehicle row.
        table: (n_phases, PLAN.size) the scenario's phases.
        task: the task (``pushing`` decides the action's length).

    Returns:
        (2,) [dp m, plate target m] with a wall, else (1,) [plate target m].
    """
    lc, ls = row[V.lc:V.lc + VN.lc], row[V.ls:V.ls + VN.ls]
    t = int(ls[LS.k]) / lc[LC.rate]
    kp = phase_index(table, int(ls[LS.phase]), t)
    ref = REFERENCE.zeros()
    reference_at(table[kp], t, ref)
    plate = float(ref[_RF.plate_goal])
    if not task.pushing:
        return np.array([plate])
    return np.array([float(push_depth(row[None, :], ref[None, :])[0]), plate])


def push_depth(rows: np.ndarray, refs: np.ndarray) -> np.ndarray:
    """(N,) push depth at the tip [m] of the set points ``refs`` (N, REFERENCE.size).

    ``dp = n_W . p_W0 - n_W . p_WD - (L + L0) n_W . b1(psi*)``: 0 for vehicles without a wall.
    """
    act = rows[:, V.act:V.act + VN.act]
    n = act[:, _A.n_W:_A.n_W + 3]
    yaw = refs[:, _RF.yaw]
    nb1 = n[:, 0] * np.cos(yaw) + n[:, 1] * np.sin(yaw)
    return (act[:, _A.wall_c] - np.einsum("ij,ij->i", n, refs[:, _RF.p_WD:_RF.p_WD + 3])
            - act[:, _A.tip_x] * nb1)


def to_physical(task: Task, actions: np.ndarray) -> np.ndarray:
    """Agent actions (..., size) in the physical box's units (the identity when ``physical``).

    Unit actions map as ``mid + half a`` (:attr:`Task.action_mid_half`): exact where the box is
    [-1, 1] (the residual, the tilt).
    """
    if task.action_scale != "unit":
        return actions
    mid, half = task.action_mid_half
    return mid + half * actions


def from_physical(task: Task, actions: np.ndarray) -> np.ndarray:
    """Physical actions (..., size) in the agent's units (the inverse of :func:`to_physical`)."""
    if task.action_scale != "unit":
        return actions
    mid, half = task.action_mid_half
    return (actions - mid) / half


def set_action(rows: np.ndarray, task: Task, actions: np.ndarray) -> None:
    """Write physical actions (N, action size) into the vehicles' ACTION blocks, clipped."""
    lo, hi = task.action_low_high
    a = np.clip(np.asarray(actions, dtype=float).reshape(rows.shape[0], lo.size), lo, hi)
    act = rows[:, V.act:V.act + VN.act]
    if task.action == "high":
        if task.pushing:
            act[:, _A.dp] = a[:, 0]
        act[:, _A.plate_goal] = a[:, -1]
    elif task.action == "residual" and task.residual == "setpoint":
        act[:, _A.dp_W:_A.dp_W + 3] = task.residual_m * a[:, :3]
        act[:, _A.dplate] = task.residual_plate_m * a[:, 3]
    elif task.action == "residual":  # [F_x, F_z, Gamma_x, Gamma_y, Gamma_z] in B; F_y = 0
        w = act[:, _A.dwrench_B:_A.dwrench_B + 6]
        w[:, 0] = task.residual_force_n * a[:, 0]
        w[:, 1] = 0.0
        w[:, 2] = task.residual_force_n * a[:, 1]
        w[:, 3:6] = task.residual_torque_nm * a[:, 2:5]
    else:
        act[:, _A.u_rotor:_A.u_rotor + 8] = a[:, :8]
        act[:, _A.u_tilt] = a[:, 8]


def observe(rows: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(N, OBS_SIZE) float32 observations of the vehicles (N, vehicle size): the module's table.

    Non-finite entries (the last observation of a ``non_finite_state`` episode) become 0; all
    are clipped into [:data:`OBS_LOW`, :data:`OBS_HIGH`].

    Args:
        rows: (N, vehicle size) vehicle rows.
        out: (N, OBS_SIZE) float32 to write into (a new array when None).
    """
    est = rows[:, V.est:V.est + VN.est]
    ref = rows[:, V.ref:V.ref + VN.ref]
    co = rows[:, V.co:V.co + VN.co]
    cc = rows[:, V.cc:V.cc + VN.cc]
    lc, ls = rows[:, V.lc:V.lc + VN.lc], rows[:, V.ls:V.ls + VN.ls]
    w_max = np.sqrt(cc[:, _C.lambda_max])
    if out is None:
        out = np.empty((rows.shape[0], OBS_SIZE), dtype=np.float32)
    o = 0
    for part in (
        est[:, _E.p_WB:_E.p_WB + 3] - ref[:, _RF.p_WD:_RF.p_WD + 3],
        est[:, _E.v_WB_W:_E.v_WB_W + 3], est[:, _E.R_WB:_E.R_WB + 9],
        est[:, _E.w_WB_B:_E.w_WB_B + 3], est[:, _E.plate_l:_E.plate_l + 1],
        est[:, _E.in_contact:_E.in_contact + 1], est[:, _E.tilt:_E.tilt + 1],
        co[:, _O.omega:_O.omega + 8] / w_max[:, None],
        push_depth(rows, ref)[:, None], ref[:, _RF.plate_goal:_RF.plate_goal + 1],
        (ls[:, LS.k] / lc[:, LC.n_ctrl])[:, None]):
        out[:, o:o + part.shape[1]] = part
        o += part.shape[1]
    np.nan_to_num(out, copy=False, nan=0.0)
    return np.clip(out, OBS_LOW, OBS_HIGH, out=out)


def finished(rows: np.ndarray, warned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(terminated, truncated), (N,) bool each: an outcome other than complete; the end."""
    ls, lc = rows[:, V.ls:V.ls + VN.ls], rows[:, V.lc:V.lc + VN.lc]
    terminated = (ls[:, LS.outcome] != OC_COMPLETE) | warned
    truncated = ~terminated & (ls[:, LS.k] >= lc[:, LC.n_ctrl])
    return terminated, truncated


def push_held(rows: np.ndarray) -> np.ndarray:
    """(N,) bool: the vehicle holds its push as the paper's static model allows (``hold``).

    The tip touches the wall (f_n > 0) and is stuck (the tip's velocity along the wall below
    :data:`HOLD_TIP_SPEED_M_S`), the wall's tangential force is at most
    :data:`HOLD_FRICTION_SHARE` f_n, every rotor keeps :data:`HOLD_THRUST_MARGIN` of its thrust
    and z_B is within :data:`HOLD_LEVEL_DEG` of the vertical. False without a wall.
    """
    tr = rows[:, V.tr:V.tr + VN.tr]
    act = rows[:, V.act:V.act + VN.act]
    n = act[:, _A.n_W:_A.n_W + 3]
    f_n = tr[:, _T.f_n]
    R = tr[:, _T.R_WB:_T.R_WB + 9].reshape(-1, 3, 3)
    w = tr[:, _T.w_WB_B:_T.w_WB_B + 3]
    # tip T at (tip_x, 0, 0) in B (tip_z_m = 0, the default, neglected): v_T = v_WB + R (w x p_BT)
    w_x_p = np.stack([np.zeros_like(f_n), w[:, 2] * act[:, _A.tip_x],
                      -w[:, 1] * act[:, _A.tip_x]], axis=1)
    v_t = tr[:, _T.v_WB_W:_T.v_WB_W + 3] + np.einsum("nij,nj->ni", R, w_x_p)
    v_t -= np.einsum("ni,ni->n", v_t, n)[:, None] * n
    f = tr[:, _T.f_C_W:_T.f_C_W + 3]
    f_t = f - np.einsum("ni,ni->n", f, n)[:, None] * n
    lam = rows[:, V.cc + _C.lambda_max]
    omega2 = tr[:, _T.omega:_T.omega + 8] ** 2
    with np.errstate(invalid="ignore"):
        held = ((f_n > 0.0)
                & (np.linalg.norm(v_t, axis=1) < HOLD_TIP_SPEED_M_S)
                & (np.linalg.norm(f_t, axis=1) <= HOLD_FRICTION_SHARE * f_n)
                & np.all(omega2 <= (1.0 - HOLD_THRUST_MARGIN) * lam[:, None], axis=1)
                & (R[:, 2, 2] >= math.cos(math.radians(HOLD_LEVEL_DEG))))
    return held & (np.linalg.norm(n, axis=1) > 0.0)


def terminal_penalty(rows: np.ndarray, task: Task) -> np.ndarray:
    """(N,) the reward a terminating step loses (the module's docstring)."""
    if task.pushing and task.reward == "hold":
        lc = rows[:, V.lc:V.lc + VN.lc]
        return lc[:, LC.n_ctrl] / lc[:, LC.rate] * PENALTY_FORCE_N / FORCE_SCALE_N
    return np.full(rows.shape[0], TERMINAL_PENALTY)


def reward(rows: np.ndarray, task: Task, terminated: np.ndarray) -> np.ndarray:
    """(N,) rewards of the step just run (see the module's docstring)."""
    tr = rows[:, V.tr:V.tr + VN.tr]
    h = task.periods / rows[:, V.lc + LC.rate]
    if task.pushing:
        r = h * tr[:, _T.f_n] / FORCE_SCALE_N
        if task.reward == "hold":
            r = np.where(push_held(rows), r, 0.0)
    else:
        ref = rows[:, V.ref:V.ref + VN.ref]
        e = np.linalg.norm(tr[:, _T.p_WB:_T.p_WB + 3] - ref[:, _RF.p_WD:_RF.p_WD + 3], axis=1)
        r = -h * (e + 0.1 * np.linalg.norm(tr[:, _T.w_WB_B:_T.w_WB_B + 3], axis=1))
    return r - terminal_penalty(rows, task) * terminated


def outcome_names(rows: np.ndarray, warned: np.ndarray) -> list[str]:
    """The run outcome of each vehicle so far (``physics_warning`` where MuJoCo warned)."""
    codes = rows[:, V.ls + LS.outcome].astype(int)
    return ["physics_warning" if w else OUTCOMES[c].value for c, w in zip(codes, warned,
                                                                          strict=True)]


#: Truth fields of the info, from the TRUTH row.
INFO_FIELDS = ("t", "p_WB", "R_WB", "v_WB_W", "w_WB_B", "omega", "tilt", "plate_l", "f_C_W",
               "f_n", "in_contact")


def truth_info(rows: np.ndarray) -> dict[str, np.ndarray]:
    """The true state of each vehicle, ``{field: (N, size) or (N,)}`` (TRUTH's fields).

    With ``push_held`` ((N,) bool, :func:`push_held`): the push is held as the ``hold`` reward
    counts it.
    """
    tr = rows[:, V.tr:V.tr + VN.tr]
    out = {}
    for name in INFO_FIELDS:
        f = TRUTH.field(name)
        sl = TRUTH.slice(name)
        out[name] = tr[:, sl].copy() if f.size > 1 else tr[:, sl.start].copy()
    out["push_held"] = push_held(rows)
    return out


def step_end(rows: np.ndarray, task: Task) -> np.ndarray:
    """(N,) int64: the control step each vehicle runs to in its next environment step."""
    k = rows[:, V.ls + LS.k].astype(np.int64)
    n = rows[:, V.lc + LC.n_ctrl].astype(np.int64)
    return np.minimum(k + task.periods, n)


__all__ = [
    "ACTIONS",
    "ACTION_SCALES",
    "MAX_ENVS",
    "OBS_BOUNDS",
    "OBS_FIELDS",
    "OBS_HIGH",
    "OBS_LOW",
    "OBS_SIZE",
    "PENALTY_FORCE_N",
    "RESET_OPTIONS",
    "RESIDUALS",
    "REWARDS",
    "STEP_PERIODS",
    "TERMINAL_PENALTY",
    "Task",
    "check_action",
    "check_num_envs",
    "check_options",
    "draw_values",
    "episode_draws",
    "episode_vehicle",
    "finished",
    "from_physical",
    "make_task",
    "new_vehicle",
    "observe",
    "outcome_names",
    "push_depth",
    "push_held",
    "reward",
    "scheduled_action",
    "set_action",
    "shares_pack",
    "start_episode",
    "started_template",
    "step_end",
    "terminal_penalty",
    "to_physical",
    "truth_info",
]
