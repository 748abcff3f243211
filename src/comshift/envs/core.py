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

Observation (float64, :data:`OBS_FIELDS`), all from what the controller sees (the sensors'
:data:`~comshift.control.types.ESTIMATE` of the last control period of the step, the set point
and the command it produced), never the truth:

=============  ====  =======================================================================
e_p_W          3     measured p_WB - p_WD [m], W
v_WB_W         3     measured velocity [m/s], W
R_WB           9     measured attitude, row-major
w_WB_B         3     gyro rate [rad/s], B
plate_l        1     plate encoder [m]
in_contact     1     tip contact switch 0/1
tilt           1     tilt encoder [rad]
omega_cmd      8     rotor speed commands / omega_max [-] (1 = the rotor limit)
dp             1     set-point push depth at the tip [m] (0 without a wall)
plate_goal     1     the plate target of the set point [m]
time           1     t / scenario duration [-]
=============  ====  =======================================================================

Rewards, per step of duration ``h`` = periods / control rate [s], from the truth:

* push task (a wall): ``r = h f_n / 10 N`` with f_n the true normal force on the wall [N], so
  an episode's return is the time integral of the push force in units of 10 N s;
* hover task (no wall): ``r = -h (|p_WB - p_WD| / 1 m + 0.1 |w_WB_B| / 1 rad/s)``;
* both: ``-TERMINAL_PENALTY`` on the step that terminates the episode.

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
#: Control periods per environment step by default.
STEP_PERIODS = 25
#: Reward on the step that terminates an episode is lowered by this much.
TERMINAL_PENALTY = 10.0
#: Force scale of the push reward [N].
FORCE_SCALE_N = 10.0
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

V, VN, LS, LC = lp.V, lp.VN, lp.LS, lp.LC
_E, _RF, _O, _C, _A, _T = (ESTIMATE.ix, REFERENCE.ix, OUTPUT.ix, CONFIG.ix, ACTION.ix, TRUTH.ix)


@dataclass(frozen=True)
class Task:
    """A scenario made an environment: overrides, randomisation, engine, action interface.

    Attributes:
        scenario: the base scenario (before the per-episode overrides).
        action: one of :data:`ACTIONS`.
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

    @property
    def action_low_high(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the action space: (low, high) arrays."""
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
    that are not numbers, and non-finite entries are not.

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
    space = f"the {task.action} action [{entries}]{'' if n is None else ' per vehicle'}"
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


def make_task(scenario: str | Scenario, *, action: str = "high", engine: str = "reference",
              periods: int = STEP_PERIODS, sets: Mapping[str, Any] | None = None,
              draws: Sequence[str] = (), params_file: str | None = None,
              residual_m: float = RESIDUAL_M, residual_plate_m: float = RESIDUAL_PLATE_M,
              residual: str = "setpoint", residual_force_n: float = RESIDUAL_FORCE_N,
              residual_torque_nm: float = RESIDUAL_TORQUE_NM) -> Task:
    """Check and build a :class:`Task` (the keywords of the environments).

    Args:
        scenario: bundled scenario name, YAML file or :class:`Scenario`.
        action: ``high``, ``residual`` or ``low``.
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
                residual_torque_nm=float(residual_torque_nm), base=base)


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


#: Keys of ``reset(options=...)`` (the vector environment adds ``mask``).
RESET_OPTIONS = ("sets", "noise_seed")


def check_options(options: Any, extra: Sequence[str] = ()) -> dict[str, Any]:
    """``reset`` options as a dict, checked: a mapping of known keys with values of their type.

    Args:
        options: None or ``{"sets": {key: value}, "noise_seed": int}`` (and ``extra`` keys).
        extra: further keys allowed (``mask`` of the vector environment; checked there).

    Raises:
        ComshiftInputError: not a mapping, an unknown key, ``sets`` not a mapping of text keys,
            ``noise_seed`` not a whole number in [0, 2^63 - 1].
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ComshiftInputError(f"reset(options=...): must be a mapping ({{'sets': {{...}}, "
                                 f"'noise_seed': 0}}), not a {type(options).__name__}")
    known = (*RESET_OPTIONS, *extra)
    for key in options:
        if key not in known:
            raise ComshiftInputError(f"reset(options=...): unknown option "
                                     f"{printable(repr(key))} (known: {', '.join(known)})")
    out = dict(options)
    out["sets"] = check_keyed(out.get("sets"), "reset(options=...) sets")
    if out.get("noise_seed") is not None:
        check_whole(out["noise_seed"], "reset(options=...) noise_seed", 0, MAX_SEED)
    return out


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


def set_action(rows: np.ndarray, task: Task, actions: np.ndarray) -> None:
    """Write actions (N, action size) into the vehicles' ACTION blocks, clipped to the space."""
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


def observe(rows: np.ndarray) -> np.ndarray:
    """(N, OBS_SIZE) observations of the vehicles (N, vehicle size): see the module's table.

    Non-finite entries (the last observation of a ``non_finite_state`` episode) become 0.
    """
    est = rows[:, V.est:V.est + VN.est]
    ref = rows[:, V.ref:V.ref + VN.ref]
    co = rows[:, V.co:V.co + VN.co]
    cc = rows[:, V.cc:V.cc + VN.cc]
    lc, ls = rows[:, V.lc:V.lc + VN.lc], rows[:, V.ls:V.ls + VN.ls]
    w_max = np.sqrt(cc[:, _C.lambda_max])
    obs = np.concatenate([
        est[:, _E.p_WB:_E.p_WB + 3] - ref[:, _RF.p_WD:_RF.p_WD + 3],
        est[:, _E.v_WB_W:_E.v_WB_W + 3], est[:, _E.R_WB:_E.R_WB + 9],
        est[:, _E.w_WB_B:_E.w_WB_B + 3], est[:, _E.plate_l:_E.plate_l + 1],
        est[:, _E.in_contact:_E.in_contact + 1], est[:, _E.tilt:_E.tilt + 1],
        co[:, _O.omega:_O.omega + 8] / w_max[:, None],
        push_depth(rows, ref)[:, None], ref[:, _RF.plate_goal:_RF.plate_goal + 1],
        (ls[:, LS.k] / lc[:, LC.n_ctrl])[:, None],
    ], axis=1)
    return np.nan_to_num(obs, nan=0.0, posinf=1e9, neginf=-1e9)


def finished(rows: np.ndarray, warned: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(terminated, truncated), (N,) bool each: an outcome other than complete; the end."""
    ls, lc = rows[:, V.ls:V.ls + VN.ls], rows[:, V.lc:V.lc + VN.lc]
    terminated = (ls[:, LS.outcome] != OC_COMPLETE) | warned
    truncated = ~terminated & (ls[:, LS.k] >= lc[:, LC.n_ctrl])
    return terminated, truncated


def reward(rows: np.ndarray, task: Task, terminated: np.ndarray) -> np.ndarray:
    """(N,) rewards of the step just run (see the module's docstring)."""
    tr = rows[:, V.tr:V.tr + VN.tr]
    h = task.periods / rows[:, V.lc + LC.rate]
    if task.pushing:
        r = h * tr[:, _T.f_n] / FORCE_SCALE_N
    else:
        ref = rows[:, V.ref:V.ref + VN.ref]
        e = np.linalg.norm(tr[:, _T.p_WB:_T.p_WB + 3] - ref[:, _RF.p_WD:_RF.p_WD + 3], axis=1)
        r = -h * (e + 0.1 * np.linalg.norm(tr[:, _T.w_WB_B:_T.w_WB_B + 3], axis=1))
    return r - TERMINAL_PENALTY * terminated


def outcome_names(rows: np.ndarray, warned: np.ndarray) -> list[str]:
    """The run outcome of each vehicle so far (``physics_warning`` where MuJoCo warned)."""
    codes = rows[:, V.ls + LS.outcome].astype(int)
    return ["physics_warning" if w else OUTCOMES[c].value for c, w in zip(codes, warned,
                                                                          strict=True)]


#: Truth fields of the info, from the TRUTH row.
INFO_FIELDS = ("t", "p_WB", "R_WB", "v_WB_W", "w_WB_B", "omega", "tilt", "plate_l", "f_C_W",
               "f_n", "in_contact")


def truth_info(rows: np.ndarray) -> dict[str, np.ndarray]:
    """The true state of each vehicle, ``{field: (N, size) or (N,)}`` (TRUTH's fields)."""
    tr = rows[:, V.tr:V.tr + VN.tr]
    out = {}
    for name in INFO_FIELDS:
        f = TRUTH.field(name)
        sl = TRUTH.slice(name)
        out[name] = tr[:, sl].copy() if f.size > 1 else tr[:, sl.start].copy()
    return out


def step_end(rows: np.ndarray, task: Task) -> np.ndarray:
    """(N,) int64: the control step each vehicle runs to in its next environment step."""
    k = rows[:, V.ls + LS.k].astype(np.int64)
    n = rows[:, V.lc + LC.n_ctrl].astype(np.int64)
    return np.minimum(k + task.periods, n)


__all__ = ["ACTIONS", "OBS_FIELDS", "OBS_SIZE", "RESIDUALS", "STEP_PERIODS", "TERMINAL_PENALTY",
           "Task", "check_action", "draw_values", "episode_draws", "episode_vehicle", "finished",
           "make_task", "new_vehicle", "observe", "outcome_names", "push_depth", "reward",
           "scheduled_action", "set_action", "shares_pack", "start_episode", "started_template",
           "step_end", "truth_info"]
