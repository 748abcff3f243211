"""N vehicles as one Gymnasium ``VectorEnv``, stepped inside the compiled batch loop.

The vehicles' rows are stacked into one (N, width) array and every step advances all of them
in the fleet kernels of :mod:`comshift.sim.fleet`, not N Python environments:

* reference plant: one parallel kernel (:func:`comshift.sim.fleet.run_reference_to`: the loop
  of :func:`comshift.sim.loop.reference_vehicle` under ``prange``), each vehicle to its own
  control step;
* MuJoCo: a :class:`comshift.sim.fleet.MujocoBatch`, as :class:`comshift.sim.fleet.Fleet` runs
  it: per control period the compiled controllers of all vehicles, one ``Batch.rollout`` of the
  N simulations on MuJoCo's thread pool, the compiled sensors and monitor. Every vehicle has
  its own ``MjModel`` (draws of masses, friction, thrust ... change the model; episodes
  without draws share one), all of one MjData layout and one number of physics steps per
  control period: a draw or set that changes either (a contact patch appearing,
  ``params.foam.patch_span_m`` from 0; ``physics_rate_hz``) is refused.

Each vehicle has its own parameters, draws and sensor-noise generator; environment i seeded
``s + i`` (``reset(seed=s)``) is the single environment
:class:`~comshift.envs.single.ComshiftEnv` seeded ``s + i`` on the same engine, step for step
(tested, bit for bit on both engines: ``mujoco.batch`` steps each simulation as ``mj_step``
on its own MjData). Vehicles whose sensor delay lines differ (a drawn latency) are padded to
the widest row (the sensor kernels index their own layout).

Autoreset: Gymnasium's ``NEXT_STEP`` mode; the step after a vehicle's episode ended resets it
(its own generator, its next draws) and returns its first observation with reward 0.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from comshift.envs import core
from comshift.errors import ComshiftInputError
from comshift.sim import loop as lp
from comshift.sim import sensors as sn
from comshift.sim.fleet import (
    MAX_VEHICLES,
    VEHICLES_WHY,
    MujocoBatch,
    layout,
    mj_state,
    run_reference_to,
)
from comshift.sim.log import LOG
from comshift.sim.setup import check_whole

V, LS = lp.V, lp.LS


def _mask(mask: Any, n: int) -> np.ndarray | None:
    """``reset(options={"mask": ...})`` as an (n,) bool array, or a one-line error."""
    if mask is None:
        return None
    arr = np.asarray(mask) if isinstance(mask, Sequence | np.ndarray) and not isinstance(
        mask, str | bytes) else None
    if arr is None or arr.shape != (n,) or arr.dtype != np.bool_:
        shape = "?" if arr is None else arr.shape
        raise ComshiftInputError(f"reset(options=...) mask: must be ({n},) booleans (one per "
                                 f"environment), not a {type(mask).__name__} of shape {shape}")
    return arr


class ComshiftVectorEnv(VectorEnv):
    """``num_envs`` vehicles of one task stepped together in the compiled fleet kernels.

    Args:
        num_envs: number of vehicles N.
        scenario, action, engine, periods, sets, draws, params_file, residual_m,
            residual_plate_m, residual, residual_force_n, residual_torque_nm: as
            :class:`~comshift.envs.single.ComshiftEnv`.

    Raises:
        ComshiftInputError: a bad keyword; on MuJoCo, a draw that changes the model's layout.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.NEXT_STEP,
                                          "render_modes": []}

    def __init__(self, num_envs: int, scenario: str = "push_map", action: str = "high", *,
                 engine: str = "reference", periods: int = core.STEP_PERIODS,
                 sets: Mapping[str, Any] | None = None, draws: Sequence[str] = (),
                 params_file: str | None = None, residual_m: float = core.RESIDUAL_M,
                 residual_plate_m: float = core.RESIDUAL_PLATE_M, residual: str = "setpoint",
                 residual_force_n: float = core.RESIDUAL_FORCE_N,
                 residual_torque_nm: float = core.RESIDUAL_TORQUE_NM,
                 render_mode: str | None = None) -> None:
        check_whole(num_envs, "num_envs", 1, MAX_VEHICLES, VEHICLES_WHY)
        self.task = core.make_task(scenario, action=action, engine=engine, periods=periods,
                                   sets=sets, draws=draws, params_file=params_file,
                                   residual_m=residual_m, residual_plate_m=residual_plate_m,
                                   residual=residual, residual_force_n=residual_force_n,
                                   residual_torque_nm=residual_torque_nm)
        self.num_envs = num_envs
        lo, hi = self.task.action_low_high
        self.single_action_space = spaces.Box(lo, hi, dtype=np.float64)
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (core.OBS_SIZE,),
                                                   dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.render_mode = render_mode
        self._rngs: list[np.random.Generator] = []
        self._vehicles: list[Any] = []
        self.vehs = np.zeros((0, 0))
        self._mj: MujocoBatch | None = None
        self._layout: tuple[int, ...] | None = None
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._draws: list[dict[str, Any]] = [{} for _ in range(num_envs)]

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every vehicle's episode.

        Args:
            seed: an int s seeds environment i with s + i; a list seeds each; None draws.
            options: as the single environment's (``sets``, ``noise_seed``), for every
                vehicle; ``mask`` ((N,) bool) resets only those vehicles.
        """
        options = core.check_options(options, ("mask",))
        mask = _mask(options.pop("mask", None), self.num_envs)
        if seed is None or (isinstance(seed, int) and not isinstance(seed, bool)):
            core.check_seed(seed)
            core.check_seed(None if seed is None else seed + self.num_envs - 1)
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            if isinstance(seed, str | bytes) or not isinstance(seed, Sequence | np.ndarray):
                raise ComshiftInputError(f"reset(seed=...): must be a whole number, a list of "
                                         f"{self.num_envs} or None, not a {type(seed).__name__}")
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ComshiftInputError(f"reset(seed=...): {len(seeds)} seeds for "
                                         f"{self.num_envs} environments")
            seeds = [core.check_seed(s, f"reset(seed=...)[{i}]") for i, s in enumerate(seeds)]
        first = not self._rngs
        if first:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            self._vehicles = [None] * self.num_envs
        ids = range(self.num_envs) if mask is None or first else np.nonzero(mask)[0]
        for i in ids:
            if not first and seeds[i] is not None:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._new([int(i) for i in ids], options)
        if first and self.task.engine == "mujoco":
            self._start_mujoco()
        self._autoreset[:] = False
        return core.observe(self.vehs), self._info(np.zeros(self.num_envs, bool))

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, dict[str, Any]]:
        """Advance every vehicle ``periods`` control periods (those due an autoreset restart).

        Raises:
            ComshiftInputError: (a ``ValueError``) actions of another shape than (N, action
                size) or with entries that are not finite numbers, before any vehicle moves
                (:func:`comshift.envs.core.check_action`).
        """
        actions = core.check_action(self.task, actions, self.num_envs)
        restart = np.nonzero(self._autoreset)[0]
        self._new([int(i) for i in restart], {})
        core.set_action(self.vehs, self.task, actions)
        k_end = core.step_end(self.vehs, self.task)
        k_end[restart] = self.vehs[restart, V.ls + LS.k].astype(np.int64)
        self._advance(k_end)
        warned = np.zeros(self.num_envs, bool)
        terminated, truncated = core.finished(self.vehs, warned)
        rew = core.reward(self.vehs, self.task, terminated)
        rew[restart] = 0.0
        terminated[restart] = False
        truncated[restart] = False
        self._autoreset = terminated | truncated
        return core.observe(self.vehs), rew, terminated, truncated, self._info(warned)

    def scheduled_actions(self) -> np.ndarray:
        """(N, action size): each vehicle's high-level action of the scenario's own schedule.

        See :meth:`comshift.envs.single.ComshiftEnv.scheduled_action`.
        """
        return np.stack([core.scheduled_action(self.vehs[i], self._table, self.task)
                         for i in range(self.num_envs)])

    # ------------------------------------------------------------------ internals
    def _new(self, ids: list[int], options: Mapping[str, Any]) -> None:
        """New episodes' vehicles in the slots ``ids`` (each from its own generator).

        An episode with draws or ``sets`` is resolved and packed alone
        (:func:`comshift.envs.core.episode_vehicle`); the others are the task's base setup
        with their own noise seed, one packed row (:func:`comshift.envs.core.started_template`)
        copied into all their slots at once.
        """
        shared: list[tuple[int, int]] = []
        for i in ids:
            drawn, seed, extra = core.episode_draws(self.task, self._rngs[i], options)
            if core.shares_pack(self.task, drawn, extra):
                shared.append((i, seed))
                continue
            veh = core.episode_vehicle(self.task, drawn, seed, extra, shared=True)
            self._fit(veh)
            self.vehs[i] = 0.0
            self.vehs[i, :veh.row.size] = veh.row
            self._start_slot(i, veh, {**drawn, **extra, "noise_seed": seed})
        if not shared:
            return
        t = core.started_template(self.task, record=False)
        self._fit(t)
        slots = np.array([i for i, _ in shared])
        self.vehs[slots, t.row.size:] = 0.0
        self.vehs[slots, :t.row.size] = t.row
        state = mj_state(t.plant) if t.plant is not None and self._mj is not None else None
        base = self.task.base
        for i, seed in shared:  # the row stays the template's (read-only): the slot's is vehs[i]
            veh = replace(t, setup=replace(base, seed=seed), rng=np.random.default_rng(seed))
            self._start_slot(i, veh, {"noise_seed": seed}, state)

    def _fit(self, veh: Any) -> None:
        """Make room for ``veh``'s row and check that it can join the others.

        The first vehicle allocates the rows, a wider one pads them; the phases must be the
        others', and on MuJoCo the model's layout and physics steps per period.
        """
        width = max(veh.row.size, self.vehs.shape[1] if self.vehs.size else 0)
        if not self.vehs.size:
            self.vehs = np.zeros((self.num_envs, width))
            # MuJoCo: the batch holds the noise rows
            self._noise = np.zeros((self.num_envs, 0 if self.task.engine == "mujoco"
                                    else self._noise_size(veh)))
            self._table = veh.table
            self._status = np.zeros(self.num_envs, dtype=np.int64)
            self._logs = np.zeros((self.num_envs, 1, LOG.size))
        elif width > self.vehs.shape[1]:
            self.vehs = np.pad(self.vehs, ((0, 0), (0, width - self.vehs.shape[1])))
            if self._mj is not None:
                self._mj.vehs = self.vehs
        if not np.array_equal(veh.table, self._table):
            raise ComshiftInputError("the vehicles of a vector environment must share the "
                                     "scenario's phases (a draw or set changed them)")
        if self.task.engine == "mujoco":
            shape = (*layout(veh.plant.model), veh.n_sub)
            if self._layout is None:
                self._layout = shape
            if shape != self._layout:
                raise ComshiftInputError(
                    f"draws {', '.join(d.text for d in self.task.draws) or 'none'}: the "
                    f"vehicles' MuJoCo models differ in layout or physics steps per period (nq, "
                    f"nv, na, nu, nsensordata, n_sub {shape} against {self._layout}); one "
                    "mujoco.batch rollout needs one (fix the draw or set that changes it)")

    def _start_slot(self, i: int, veh: Any, draws: dict[str, Any],
                    state: np.ndarray | None = None) -> None:
        """Slot i's new vehicle, its row already in ``vehs[i]``: generator and noise row.

        On MuJoCo a running batch gets its state (``state`` where the caller knows it) and model.
        """
        self._vehicles[i] = veh
        self._draws[i] = draws
        if self.task.engine == "mujoco":
            if self._mj is not None:  # a later episode: into the running batch
                self._mj.rngs[i] = veh.rng
                self._mj.load(i, mj_state(veh.plant) if state is None else state,
                              veh.plant.model)
            return
        veh.rng.standard_normal(out=self._noise[i])
        sn.reset_noise_cursor(self.vehs[i, lp.V_SS:])

    def _start_mujoco(self) -> None:
        """The batch of the N MuJoCo simulations, at the vehicles of the first reset."""
        vehs = self._vehicles
        states: dict[int, np.ndarray] = {}  # episodes without draws share a plant
        for v in vehs:
            if id(v.plant) not in states:
                states[id(v.plant)] = mj_state(v.plant)
        self._mj = MujocoBatch(self.vehs, self._table, [v.plant.model for v in vehs],
                               np.stack([states[id(v.plant)] for v in vehs]),
                               [v.rng for v in vehs], self._fix, self._logs,
                               noise_size=self._noise_size(vehs[0]))
        for i in range(self.num_envs):
            sn.reset_noise_cursor(self.vehs[i, lp.V_SS:])

    def _fix(self, ids: np.ndarray) -> None:
        """The bounded allocation of the vehicles ``ids`` (their controllers asked for it)."""
        for i in ids:
            replace(self._vehicles[i], row=self.vehs[i]).fix_allocation()

    def _noise_size(self, veh: Any) -> int:
        return 2 * self.task.periods * veh.n_sub * sn.NOISE_PER_STEP

    def _advance(self, k_end: np.ndarray) -> None:
        """Run the kernel to ``k_end`` (N,), refilling noise and allocating where asked."""
        if self._mj is not None:
            self._mj.advance(k_end)
            return
        while True:
            run_reference_to(self.vehs, self._table, self._noise, self._logs, k_end,
                             self._status)
            if (self._status == lp.ST_OK).all():
                return
            for i in np.nonzero(self._status == lp.ST_NEED_NOISE)[0]:
                self._refill(int(i))
            self._fix(np.nonzero(self._status == lp.ST_NEED_ALLOCATION)[0])

    def _refill(self, i: int) -> None:
        """Vehicle i's noise row: its unread numbers, then new ones from its generator."""
        ss = self.vehs[i, lp.V_SS:]
        c = sn.noise_cursor(ss)
        m = self._noise.shape[1]
        self._noise[i, :m - c] = self._noise[i, c:]
        self._noise[i, m - c:] = self._vehicles[i].rng.standard_normal(c)
        sn.reset_noise_cursor(ss)

    def _info(self, warned: np.ndarray) -> dict[str, Any]:
        info: dict[str, Any] = core.truth_info(self.vehs)
        info["outcome"] = np.array(core.outcome_names(self.vehs, warned))
        return info
