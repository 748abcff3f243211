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

Autoreset (``autoreset_mode=``, :class:`gymnasium.vector.AutoresetMode`), as Gymnasium's
``SyncVectorEnv`` over single environments (tested against it):

* ``NEXT_STEP`` (default): the step after a vehicle's episode ended resets it (its own generator,
  its next draws) and returns its first observation, reward 0, not terminated or truncated;
* ``SAME_STEP``: the step that ends an episode resets the vehicle at once and returns the new
  episode's first observation; the last one is ``info["final_obs"]`` (an object array, None
  for the other slots, mask ``info["_final_obs"]``) and the last info ``info["final_info"]``
  (its own ``_key`` masks);
* ``DISABLED``: nothing restarts by itself; an ended slot must be reset with
  ``reset(options={"reset_mask": mask})`` before the next step.

``reset(options={"reset_mask": mask})`` ((N,) bool ndarray) resets only the masked slots (with
``seed``, only their generators are seeded again); the others keep their episodes.

Info (every key with its Gymnasium ``_key`` mask): the truth (:func:`comshift.envs.core.
truth_info`, (N, ...)), ``running`` ((N,) bool: the slot's episode goes on), ``outcome``
((N,) str: ``"running"`` where it goes on, else the run's outcome: an outcome only for the
ended slots), ``action_physical`` ((N, action size): the physical actions applied, before
clipping; not of slots a ``NEXT_STEP`` autoreset restarted); at the start of an episode
``action_low``, ``action_high`` (the physical box, (N, action size)).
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
    MujocoBatch,
    layout,
    mj_state,
    run_reference_to,
)
from comshift.sim.log import LOG

V, LS = lp.V, lp.LS


def autoreset_mode_of(mode: Any) -> AutoresetMode:
    """``autoreset_mode=`` as the enum, or one line naming the choices.

    Args:
        mode: an :class:`~gymnasium.vector.AutoresetMode`, its value (``"NextStep"``,
            ``"SameStep"``, ``"Disabled"``) or its name.
    """
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if isinstance(mode, str) and mode in (m.value, m.name):
            return m
    raise ComshiftInputError(f"autoreset_mode={mode!r}: choose one of "
                             f"{', '.join(m.name for m in AutoresetMode)} (gymnasium.vector."
                             "AutoresetMode or its value)")


class ComshiftVectorEnv(VectorEnv):
    """``num_envs`` vehicles of one task stepped together in the compiled fleet kernels.

    Args:
        num_envs: number of vehicles N, 1 to :data:`comshift.envs.core.MAX_ENVS`.
        scenario, action, action_scale, reward, engine, periods, sets, draws, params_file,
            residual_m, residual_plate_m, residual, residual_force_n, residual_torque_nm: as
            :class:`~comshift.envs.single.ComshiftEnv`.
        autoreset_mode: ``NEXT_STEP`` (default), ``SAME_STEP`` or ``DISABLED`` (see the
            module's docstring).

    Raises:
        ComshiftInputError: a bad keyword; on MuJoCo, a draw that changes the model's layout.
    """

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.NEXT_STEP,
                                          "render_modes": []}

    def __init__(self, num_envs: int, scenario: str = "push_map", action: str = "high", *,
                 action_scale: str = "unit", reward: str = "hold", engine: str = "reference",
                 periods: int = core.STEP_PERIODS,
                 sets: Mapping[str, Any] | None = None, draws: Sequence[str] = (),
                 params_file: str | None = None, residual_m: float = core.RESIDUAL_M,
                 residual_plate_m: float = core.RESIDUAL_PLATE_M, residual: str = "setpoint",
                 residual_force_n: float = core.RESIDUAL_FORCE_N,
                 residual_torque_nm: float = core.RESIDUAL_TORQUE_NM,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 render_mode: str | None = None) -> None:
        num_envs = core.check_num_envs(num_envs)
        self.autoreset_mode = autoreset_mode_of(autoreset_mode)
        self.task = core.make_task(scenario, action=action, action_scale=action_scale,
                                   reward=reward, engine=engine, periods=periods, sets=sets,
                                   draws=draws,
                                   params_file=params_file, residual_m=residual_m,
                                   residual_plate_m=residual_plate_m, residual=residual,
                                   residual_force_n=residual_force_n,
                                   residual_torque_nm=residual_torque_nm)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.num_envs = num_envs
        lo, hi = self.task.space_low_high
        self.single_action_space = spaces.Box(lo.astype(np.float32), hi.astype(np.float32),
                                              dtype=np.float32)
        self.single_observation_space = spaces.Box(core.OBS_LOW, core.OBS_HIGH,
                                                   dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.render_mode = render_mode
        self._rngs: list[np.random.Generator] = []
        self._vehicles: list[Any] = []
        self.vehs = np.zeros((0, 0))
        self._mj: MujocoBatch | None = None
        self._layout: tuple[int, ...] | None = None
        self._ended = np.zeros(num_envs, dtype=bool)  # the slot's episode has ended
        self._draws: list[dict[str, Any]] = [{} for _ in range(num_envs)]
        self._obs = np.zeros((num_envs, core.OBS_SIZE), dtype=np.float32)
        self._phys = np.zeros((num_envs, lo.size))
        self._no_warning = np.zeros(num_envs, dtype=bool)
        self._restart = np.zeros(0, dtype=np.int64)

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start every vehicle's episode, or those of ``options["reset_mask"]``.

        Args:
            seed: an int s seeds environment i with s + i; a list of N ints or None seeds
                each; None draws. With a mask only the masked slots are seeded.
            options: as the single environment's (``sets``, ``noise_seed``), for every reset
                vehicle; ``reset_mask`` ((N,) bool ndarray, at least one True) resets only those
                (not at the first reset).

        Returns:
            (observations (N, OBS_SIZE) float32, info: see the module's docstring; the masks
            mark the reset slots).

        Raises:
            ComshiftInputError: bad seeds or options (:func:`comshift.envs.core.check_options`).
        """
        options = core.check_options(options, self.num_envs)
        mask = options.pop("reset_mask", None)
        seeds = self._seeds(seed)
        first = not self._rngs
        if first and mask is not None:
            raise ComshiftInputError("reset(options={'reset_mask': ...}): the first reset() "
                                     "starts every slot (call it without a mask)")
        if first:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            self._vehicles = [None] * self.num_envs
            mask = np.ones(self.num_envs, dtype=bool)
        elif mask is None:
            mask = np.ones(self.num_envs, dtype=bool)
        ids = [int(i) for i in np.flatnonzero(mask)]
        if not first:
            for i in ids:
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._new(ids, options)
        if first and self.task.engine == "mujoco":
            self._start_mujoco()
        self._ended[mask] = False
        core.observe(self.vehs, out=self._obs)
        info = self._info(self._no_warning, mask)
        self._box_info(info, mask)
        return self._obs.copy(), info

    def _box_info(self, info: dict[str, Any], mask: np.ndarray) -> None:
        """Write the physical action box, ``action_low``, ``action_high``, for the slots mask."""
        lo, hi = self.task.action_low_high
        for k, v in (("action_low", lo), ("action_high", hi)):
            info[k] = np.broadcast_to(v, (self.num_envs, v.size))
            info[f"_{k}"] = mask

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                  np.ndarray, dict[str, Any]]:
        """Advance every vehicle ``periods`` control periods (autoreset: the module docstring).

        Args:
            actions: (N, action size) in the agent's units (``action_scale``).

        Returns:
            (observations (N, OBS_SIZE) float32, rewards (N,) float64, terminated (N,) bool,
            truncated (N,) bool, info).

        Raises:
            ComshiftInputError: (a ``ValueError``) actions of another shape than (N, action
                size) or with entries that are not finite numbers, before any vehicle moves
                (:func:`comshift.envs.core.check_action`); with ``DISABLED``, a step with an
                ended slot not reset.
        """
        rew, te, tr, ended, final = self._step(actions, final_info=True)
        running = ~ended if self.autoreset_mode != AutoresetMode.SAME_STEP \
            else np.ones(self.num_envs, dtype=bool)
        info = self._info(self._no_warning, np.ones(self.num_envs, dtype=bool), running)
        info["action_physical"] = self._phys.copy()
        applied = np.ones(self.num_envs, dtype=bool)  # NEXT_STEP restarts apply no action
        applied[self._restart] = False
        if final is not None:  # SAME_STEP: an ended slot's info is its new episode's
            applied[ended] = False
            info.update(final)
            self._box_info(info, ended)
        info["_action_physical"] = applied
        return self._obs.copy(), rew, te, tr, info

    def _step(self, actions: np.ndarray, *, final_info: bool
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any] | None]:
        """One step into ``self._obs``: (rewards, terminated, truncated, ended, final).

        ``ended`` ((N,) bool) marks the slots whose episode ended in this step. With
        ``SAME_STEP`` those slots are restarted and ``final`` holds ``final_obs`` (an object
        array of (OBS_SIZE,) float32 or None) and ``final_info`` with the masks (when
        ``final_info``; else ``final_outcome``, the ended slots' outcomes in order); else
        ``final`` is None.
        """
        task = self.task
        a = core.check_action(task, actions, self.num_envs)
        self._phys[:] = core.to_physical(task, a)
        mode = self.autoreset_mode
        restart = np.flatnonzero(self._ended) if mode == AutoresetMode.NEXT_STEP \
            else np.zeros(0, dtype=np.int64)
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise ComshiftInputError(
                f"ComshiftVectorEnv.step: slot {int(np.flatnonzero(self._ended)[0])} ended and "
                "autoreset_mode is DISABLED: reset it first (reset(options={'reset_mask': "
                "mask}))")
        self._restart = restart
        self._new([int(i) for i in restart], {})
        core.set_action(self.vehs, task, self._phys)
        k_end = core.step_end(self.vehs, task)
        k_end[restart] = self.vehs[restart, V.ls + LS.k].astype(np.int64)
        self._advance(k_end)
        terminated, truncated = core.finished(self.vehs, self._no_warning)
        rew = core.reward(self.vehs, task, terminated)
        rew[restart] = 0.0
        terminated[restart] = False
        truncated[restart] = False
        ended = terminated | truncated
        self._ended[:] = ended
        core.observe(self.vehs, out=self._obs)
        final = None
        if mode == AutoresetMode.SAME_STEP and ended.any():
            ids = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in ids:
                final_obs[i] = self._obs[i].copy()
            final = {"final_obs": final_obs, "_final_obs": ended.copy()}
            if final_info:
                fin = self._info(self._no_warning, ended, ~ended)
                fin["action_physical"] = self._phys.copy()
                fin["_action_physical"] = ended.copy()
                final["final_info"], final["_final_info"] = fin, ended.copy()
            else:
                final["final_outcome"] = core.outcome_names(self.vehs[ids], self._no_warning[ids])
            self._new([int(i) for i in ids], {})
            self._ended[ids] = False
            self._obs[ids] = core.observe(self.vehs[ids])
        return rew, terminated, truncated, ended, final

    def _seeds(self, seed: Any) -> list[int | None]:
        """Per-slot seeds of ``reset(seed=...)``, or one line saying what is wrong."""
        n = self.num_envs
        if seed is None or (isinstance(seed, int | np.integer) and not isinstance(seed, bool)):
            core.check_seed(seed)
            core.check_seed(None if seed is None else int(seed) + n - 1)
            return [None if seed is None else int(seed) + i for i in range(n)]
        if isinstance(seed, Sequence) and not isinstance(seed, str) and len(seed) == n and all(
                s is None or (isinstance(s, int | np.integer) and not isinstance(s, bool))
                for s in seed):
            return [core.check_seed(s, f"reset(seed=...)[{i}]") for i, s in enumerate(seed)]
        what = f"{len(seed)} entries" if isinstance(seed, Sequence) else type(seed).__name__
        raise ComshiftInputError(f"reset(seed=...): expected None, an int or a list of {n} ints "
                                 f"or None (one per environment), got {what}")

    def scheduled_actions(self) -> np.ndarray:
        """(N, action size): each vehicle's high-level action of the scenario's own schedule.

        See :meth:`comshift.envs.single.ComshiftEnv.scheduled_action`. In the agent's units
        (``action_scale``).
        """
        return core.from_physical(self.task, np.stack([
            core.scheduled_action(self.vehs[i], self._table, self.task)
            for i in range(self.num_envs)]))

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

    def _info(self, warned: np.ndarray, mask: np.ndarray,
              running: np.ndarray | None = None) -> dict[str, Any]:
        """The info of the slots ``mask`` (each key with its ``_key`` mask; see the module).

        Args:
            warned: (N,) bool: MuJoCo warned.
            mask: (N,) bool: the slots the info is of.
            running: (N,) bool: the slots whose episode goes on (all when None).
        """
        info: dict[str, Any] = {}
        for k, v in core.truth_info(self.vehs).items():
            info[k], info[f"_{k}"] = v, mask
        running = np.ones(self.num_envs, dtype=bool) if running is None else running
        outcome = np.array(core.outcome_names(self.vehs, warned), dtype=object)
        outcome[running] = "running"
        info["running"], info["_running"] = running.copy(), mask
        info["outcome"], info["_outcome"] = outcome, mask
        return info
