"""Fleets: N closed loops in one kernel, every vehicle with its own parameters, seed and state.

A :class:`Fleet` runs one scenario (phases, rates, wall) for N vehicles on the reference plant or
on MuJoCo, controller, sensors and outcome monitor included, each vehicle exactly as
:func:`comshift.sim.run.run` runs it alone (tested: same log to round-off), through the same
kernels:

* reference plant: :func:`comshift.sim.loop.run_reference` advances all vehicles in parallel
  (Numba ``prange``, one vehicle per task), :data:`FLEET_CHUNK_S` of simulated time per call;
* MuJoCo: one ``mujoco.batch.Batch`` holds the N simulations (one ``MjModel`` per vehicle, or
  per-simulation fields); per control period a kernel runs the N controllers and writes the
  period's controls, ``Batch.rollout`` steps every simulation ``n_sub`` times on MuJoCo's thread
  pool recording the state, and a kernel samples the sensors and runs the monitor
  (:class:`MujocoBatch`, which the MuJoCo vector environment of :mod:`comshift.envs` drives
  too, each vehicle to its own control step).

Vehicles come from full setups (:meth:`Fleet.from_setups`: any parameters) or from one base setup
whose packed rows are varied per vehicle (:meth:`Fleet.perturbed`: controller gains, wall contact
and friction, seed; built in milliseconds for thousands). A *vehicle-step* is one physics step of
one vehicle with its share of control and sensing. (Process-pool batches of whole runs are
:mod:`comshift.sim.pool`.)
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from comshift.control import law
from comshift.control.types import OUTPUT, REFERENCE
from comshift.errors import ComshiftInputError
from comshift.jit import jit, pjit, prange
from comshift.params import with_overrides
from comshift.sim import loop as lp
from comshift.sim import sensors as sn
from comshift.sim.contact import contact_points
from comshift.sim.log import LOG
from comshift.sim.mujoco_loop import warning_stop
from comshift.sim.mujoco_plant import MJ_CONFIG, mj_controls, mj_truth
from comshift.sim.outcomes import OC_COMPLETE, OUTCOMES
from comshift.sim.reference import PLANT_CONFIG
from comshift.sim.run import Vehicle, pack_vehicle
from comshift.sim.setup import (
    MAX_LOG_ROWS,
    MAX_SEED,
    RunSetup,
    check_real,
    check_setup,
    check_whole,
    contact_params,
)
from comshift.sim.state import TRUTH

V, VN, LS, O, RF = lp.V, lp.VN, lp.LS, OUTPUT.ix, REFERENCE.ix
MC, T = MJ_CONFIG.ix, TRUTH.ix


@dataclass
class FleetResult:
    """Outcome of a :class:`Fleet` run.

    Attributes:
        outcome: (N,) outcome values per vehicle.
        outcome_time_s: (N,) time of the outcome event [s] (nan where complete).
        sim_time_s: (N,) simulated time per vehicle [s] (up to its stop).
        final: (N, TRUTH.size) true state rows at the end.
        logs: (N, n_ctrl, LOG.size) logs when recorded, else None.
        wall_time_s: wall time of the run, set-up excluded [s].
        vehicle_steps: physics steps run, all vehicles together.
    """

    outcome: list[str]
    outcome_time_s: np.ndarray
    sim_time_s: np.ndarray
    final: np.ndarray
    logs: np.ndarray | None
    wall_time_s: float
    vehicle_steps: int

    @property
    def vehicle_steps_per_s(self) -> float:
        """Throughput: physics steps of all vehicles per wall-clock second."""
        return self.vehicle_steps / self.wall_time_s if self.wall_time_s > 0 else math.nan


#: Simulated time per call of the reference fleet's kernel [s] (Ctrl-C acts between calls;
#: N vehicles take N times as long as one).
FLEET_CHUNK_S = 0.25

class Fleet:
    """N vehicles of one scenario, packed for the fleet kernels.

    Build with :meth:`from_setups` or :meth:`perturbed`, then :meth:`run`.
    """

    def __init__(self, engine: str, vehs: np.ndarray, base: Vehicle, rngs: list,
                 record: bool, mj_models: Any = None, mj_states: np.ndarray | None = None,
                 friction: tuple[list[int], np.ndarray] | None = None,
                 wmaps: list | None = None) -> None:
        self.engine = engine
        self.vehs = vehs
        self.base = base
        self.table = base.table
        self.rngs = rngs
        self.plans = base.plans
        self.n_ctrl, self.ctrl_rate, self.n_sub = base.n_ctrl, base.rate, base.n_sub
        self.record = record
        self._mj_models = mj_models
        self._mj_states = mj_states
        self._friction = friction
        self._wmaps = wmaps

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.vehs.shape[0]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_setups(cls, setups: Sequence[RunSetup], *, record: bool = False) -> Fleet:
        """One vehicle per setup (same scenario phases and rates; any parameters and seeds).

        Args:
            setups: from :func:`comshift.sim.setup.resolve`, one per vehicle, one engine.
            record: keep every vehicle's log (memory: N x n_ctrl x LOG.size floats).

        Raises:
            ValueError: mixed engines, or vehicles with other phases, rates or sensor rows.
            ComshiftInputError: a scenario with faults, or plug-in control (single runs only).
        """
        if isinstance(setups, RunSetup | str | bytes) or not isinstance(setups, Sequence):
            raise ComshiftInputError(f"Fleet.from_setups: setups must be a list of RunSetup, "
                                     f"not a {type(setups).__name__}")
        check_whole(len(setups), "Fleet.from_setups: number of setups", 1, MAX_VEHICLES,
                    VEHICLES_WHY)
        for i, s in enumerate(setups):
            check_setup(s, f"Fleet.from_setups: setups[{i}]")
            _no_faults(s)
        if record:
            _check_record(len(setups), setups[0], "Fleet.from_setups")
        engines = {s.engine for s in setups}
        if len(engines) != 1:
            raise ValueError(f"one engine per fleet, got {sorted(engines)}")
        vehs = [pack_vehicle(s, record=record) for s in setups]
        first = vehs[0]
        if any(v.n_ctrl != first.n_ctrl or v.n_sub != first.n_sub or v.row.size != first.row.size
               or not np.array_equal(v.table, first.table) for v in vehs):
            raise ValueError("the vehicles of a fleet must share the scenario's phases, rates "
                             "and sensor delay lines")
        models = [v.plant.model for v in vehs] if first.plant is not None else None
        states = (np.stack([mj_state(v.plant) for v in vehs])
                  if first.plant is not None else None)
        return cls(first.setup.engine, np.stack([v.row for v in vehs]), first,
                   [v.rng for v in vehs], record, models, states,
                   wmaps=[v.wmap for v in vehs])

    @classmethod
    def perturbed(cls, setup: RunSetup, n: int, *, seed: int = 0, spread: float = 0.1,
                  record: bool = False) -> Fleet:
        """N variants of one setup: gains, contact and noise seed per vehicle.

        Each vehicle i gets, drawn from ``default_rng(seed)``: the controller gains K_p, D,
        K_R, K_w, K_I scaled by factors in [1 - spread, 1 + spread] (per component); on the
        reference plant the wall stiffness, damping and friction scaled likewise, on MuJoCo the
        tip-wall friction (on the tip or every corner of a patch, and the wall:
        :func:`friction_geoms`); and the noise seed ``setup.seed + i``. The same vehicle built
        through :meth:`from_setups` with these values as overrides (:func:`perturbed_setup`)
        runs identically (tested).

        Args:
            setup: the base setup.
            n: number of vehicles.
            seed: seed of the variations.
            spread: relative half-range of the scaled values.
            record: keep every vehicle's log.

        Raises:
            ComshiftInputError: a scenario with faults, or plug-in control (single runs only).
        """
        check_setup(setup, "Fleet.perturbed")
        n = check_whole(n, "Fleet.perturbed: n", 1, MAX_VEHICLES, VEHICLES_WHY)
        seed = check_whole(seed, "Fleet.perturbed: seed", 0, MAX_SEED)
        spread = check_real(spread, "Fleet.perturbed: spread", 0.0, 0.9,
                            "a relative half-range: the gains stay positive")
        _no_faults(setup)
        if record:
            _check_record(n, setup, "Fleet.perturbed")
        base = pack_vehicle(setup, record=record)
        vehs = np.repeat(base.row[None, :], n, axis=0)
        var = variations(n, seed=seed, spread=spread)
        cc = vehs[:, V.cc:V.cc + VN.cc]
        for key in ("K_p", "D", "K_R", "K_w", "K_I"):
            cc[:, law.CONFIG.slice(key)] *= var[key]
        friction = models = states = None
        if setup.engine == "reference":
            pc = vehs[:, V.pc:V.pc + VN.pc]
            x = PLANT_CONFIG.ix
            if pc[0, x.has_wall]:
                pc[:, x.k] *= var["stiffness"]
                pc[:, x.c] *= var["damping"]
                pc[:, x.mu] *= var["friction"]
                if _shear_follows(setup):  # as a single run's contact_params derives them
                    pc[:, x.ks] *= var["stiffness"]
                    pc[:, x.cs] *= np.sqrt(var["stiffness"])
        else:  # one model for all, the friction expanded per simulation
            geoms = friction_geoms(base.plant.model, len(contact_points(setup.plant_params)))
            friction = (geoms, var["friction"] * contact_params(setup).contact.friction)
            states = np.repeat(mj_state(base.plant)[None, :], n, axis=0)
            models = base.plant.model
        rngs = [np.random.default_rng(setup.seed + i) for i in range(n)]
        return cls(setup.engine, vehs, base, rngs, record, models, states, friction,
                   wmaps=[base.wmap] * n)

    # ------------------------------------------------------------------ run
    def run(self, *, max_steps: int | None = None) -> FleetResult:
        """Run every vehicle to the end of the scenario (or its stop).

        Args:
            max_steps: run at most this many control steps (a shortened run).
        """
        n_ctrl = self.n_ctrl if max_steps is None else min(self.n_ctrl, max_steps)
        logs = (np.full((self.n, n_ctrl, LOG.size), np.nan) if self.record
                else np.zeros((self.n, 1, LOG.size)))
        wall = (self._run_reference(n_ctrl, logs) if self.engine == "reference"
                else self._run_mujoco(n_ctrl, logs))
        ls = self.vehs[:, V.ls:V.ls + VN.ls]
        codes = ls[:, LS.outcome].astype(int)
        rows = ls[:, LS.rows]
        t_event = np.where(codes == OC_COMPLETE, np.nan, ls[:, LS.t_event])
        return FleetResult(
            outcome=[OUTCOMES[c].value for c in codes], outcome_time_s=t_event,
            sim_time_s=rows / self.ctrl_rate,
            final=self.vehs[:, V.tr:V.tr + VN.tr].copy(),
            logs=logs if self.record else None, wall_time_s=wall,
            vehicle_steps=int(rows.sum()) * self.n_sub)

    def _noise(self, periods: int) -> tuple[np.ndarray, int]:
        """A fresh (N, M) noise block covering ``periods`` control periods per vehicle."""
        sc = self.vehs[0, lp.V_SC:lp.V_SS]
        m = periods * self.n_sub * sn.noise_per_step(sc)
        return np.empty((self.n, m)), m

    def _fill_noise(self, noise: np.ndarray, keep: np.ndarray) -> None:
        """Per vehicle: keep its unread numbers, draw the rest of the row, reset its cursor."""
        m = noise.shape[1]
        for i in np.nonzero(keep)[0]:
            ss = self.vehs[i, lp.V_SS:]
            c = sn.noise_cursor(ss)
            rest = m - c
            noise[i, :rest] = noise[i, c:]
            noise[i, rest:] = self.rngs[i].standard_normal(m - rest)
            sn.reset_noise_cursor(ss)

    def _fix_allocations(self, ids: np.ndarray) -> None:
        """Hand the vehicles ``ids`` whose controller asked for it to the bounded allocator."""
        for i in ids:
            veh = replace(self.base, row=self.vehs[i], wmap=self._wmaps[i])
            veh.fix_allocation()

    def _run_reference(self, n_ctrl: int, logs: np.ndarray) -> float:
        chunk = max(1, round(FLEET_CHUNK_S * self.ctrl_rate))
        noise, m = self._noise(chunk)
        for i in range(self.n):
            noise[i] = self.rngs[i].standard_normal(m)
        status = np.zeros(self.n, dtype=np.int64)
        lp.run_reference(self.vehs[:1].copy(), self.table, noise[:1].copy(), logs[:1].copy(), 0,
                         status[:1].copy())  # load (or compile) before the clock starts
        ls = self.vehs[:, V.ls:V.ls + VN.ls]
        t0 = time.perf_counter()
        k = 0
        while k < n_ctrl:
            k = min(k + chunk, n_ctrl)
            while True:
                lp.run_reference(self.vehs, self.table, noise, logs, k, status)
                if (status == lp.ST_OK).all():
                    break
                self._fill_noise(noise, status == lp.ST_NEED_NOISE)
                self._fix_allocations(np.nonzero(status == lp.ST_NEED_ALLOCATION)[0])
            if (ls[:, LS.done] != 0.0).all():
                break
            if m:
                self._fill_noise(noise, ls[:, LS.done] == 0.0)
        return time.perf_counter() - t0

    def mujoco_batch(self, logs: np.ndarray) -> MujocoBatch:
        """The :class:`MujocoBatch` of this fleet's vehicles at their current rows (MuJoCo).

        Args:
            logs: (N, n_ctrl, LOG.size) logs, or (N, 1, LOG.size) when not recording.
        """
        m = self.n_sub * sn.noise_per_step(self.vehs[0, lp.V_SC:lp.V_SS])
        return MujocoBatch(self.vehs, self.table, self._mj_models, self._mj_states, self.rngs,
                           self._fix_allocations, logs, noise_size=2 * m,
                           friction=self._friction)

    def _run_mujoco(self, n_ctrl: int, logs: np.ndarray) -> float:
        batch = self.mujoco_batch(logs)
        t0 = time.perf_counter()
        batch.advance(np.full(self.n, n_ctrl, dtype=np.int64))
        return time.perf_counter() - t0


class MujocoBatch:
    """N closed loops on MuJoCo: one ``mujoco.batch.Batch`` and the fleet kernels around it.

    Per control period, for every *active* vehicle (not stopped, its control step below its
    ``k_end``): :func:`fleet_control` (set point, estimate, controller), the bounded allocator
    where a controller asks for it (``fix``), :func:`fleet_controls` (log row and the period's
    MuJoCo controls), ``Batch.rollout`` (``n_sub`` physics steps of the active simulations on
    MuJoCo's thread pool, recording the state after each), :func:`fleet_sense` (true state,
    sensors, outcome monitor). :class:`Fleet` runs every vehicle to the end through it; the
    vector environment of :mod:`comshift.envs` runs each vehicle to its own step and replaces
    vehicles between calls (:meth:`load`).

    Args:
        vehs: (N, vehicle size) vehicle rows, advanced in place.
        plans: (n_phases, PLAN.size) phase table, shared.
        models: one ``MjModel`` for all simulations, or one per vehicle (same MjData layout).
        states: (N, mjSTATE_INTEGRATION size) initial MuJoCo states.
        rngs: per vehicle, the sensor-noise generator (read when its noise row runs short;
            the list may be changed between calls).
        fix: ``fix(ids)`` writes the bounded allocation of the vehicles ``ids`` (int array).
        logs: (N, n_ctrl, LOG.size) logs, or (N, 1, LOG.size) when the vehicles do not record.
        noise_size: standard normals held per vehicle (>= n_sub NOISE_PER_STEP unless the
            sensors are ideal; 0 for ideal sensors).
        friction: (geom ids, (N,) values): a tip-wall friction per simulation on the shared
            model, written on those geoms (:func:`friction_geoms`), or None.
    """

    def __init__(self, vehs: np.ndarray, plans: np.ndarray, models: Any, states: np.ndarray,
                 rngs: list, fix: Any, logs: np.ndarray, *, noise_size: int,
                 friction: tuple[list[int], np.ndarray] | None = None) -> None:
        import mujoco
        from mujoco import batch as mjb

        n = vehs.shape[0]
        self.vehs, self.plans, self.rngs, self.fix, self.logs = vehs, plans, rngs, fix, logs
        self.model = models if isinstance(models, mujoco.MjModel) else models[0]
        self.models = None if isinstance(models, mujoco.MjModel) else list(models)
        self.batch = mjb.Batch(self.model, n, nthread=os.cpu_count() or 1)
        if self.models is not None:
            self.batch.set_models(self.models)
        self._models_dirty = False
        if friction is not None:
            f = self.batch.expand("geom_friction")
            geoms, values = friction
            for g in geoms:
                f[:, g, 0] = values
        self.batch.state[:] = states
        model = self.model
        self.n_sub = n_sub = int(vehs[0, V.lc + lp.LC.n_sub])
        spec_t = mujoco.mjtState.mjSTATE_TIME
        self._spec_t = spec_t
        self._records = ("qpos", "qvel", "act", "sensordata", spec_t)
        self._out = {"qpos": np.empty((n, n_sub, model.nq)),
                     "qvel": np.empty((n, n_sub, model.nv)),
                     "act": np.empty((n, n_sub, model.na)),
                     "sensordata": np.empty((n, n_sub, model.nsensordata)),
                     spec_t: np.empty((n, n_sub, 1))}
        self._control = np.empty((n, n_sub, model.nu))
        self.noise = np.empty((n, noise_size))
        for i in range(n):
            self.noise[i] = rngs[i].standard_normal(noise_size)
        self._active = np.ones(n, dtype=np.int64)
        self._needs = np.zeros(n, dtype=np.int64)
        self._short = np.zeros(n, dtype=np.int64)
        self._warn0 = np.empty(n, dtype=np.int64)
        self._load_kernels()

    def _load_kernels(self) -> None:
        """Load (or compile) the kernels on a copy of vehicle 0 (no log row, no physics)."""
        out, st = self._out, self._spec_t
        dry = self.vehs[:1].copy()
        dry[:, V.lc + lp.LC.record] = 0.0
        zero, k0 = np.zeros(1, np.int64), np.zeros(1, np.int64)
        fleet_noise_short(dry, self.noise[:1], k0, zero)
        fleet_control(dry, self.plans, self.logs[:1], k0, zero, np.zeros(1, np.int64))
        fleet_controls(dry, self.plans, self.logs[:1], self._control[:1], zero)
        fleet_sense(dry, self.plans, self.noise[:1], out["qpos"][:1], out["qvel"][:1],
                    out["act"][:1], out["sensordata"][:1], out[st][:1], zero, zero)

    def load(self, i: int, state: np.ndarray, model: Any = None) -> None:
        """Put a new vehicle in slot ``i``: its MuJoCo state, model (or the slot's) and noise.

        The caller has written the vehicle's row into ``vehs[i]`` and its generator into
        ``rngs[i]``; the slot's noise row is drawn afresh from it. The slot's MuJoCo warning
        counters restart at zero, as a new ``MjData``'s do: after a ``mjWARN_BADQACC`` MuJoCo
        resets the data, counters included, and counts that warning again (1), so a slot that
        kept its count would not see the next vehicle's first warning rise it, and the rollout
        would step on through it.

        Raises:
            ComshiftInputError: ``model`` does not have the batch's MjData layout.
        """
        if model is not None and self.models is not None and model is not self.models[i]:
            if layout(model) != layout(self.model):
                from comshift.errors import ComshiftInputError

                raise ComshiftInputError(
                    f"MuJoCo vehicles of one batch must share the model's layout (nq, nv, na, "
                    f"nu, nsensordata): {layout(model)} against {layout(self.model)}")
            self.models[i] = model
            self._models_dirty = True
        self.batch.state[i] = state
        self.batch.warning[i] = 0
        self.noise[i] = self.rngs[i].standard_normal(self.noise.shape[1])
        sn.reset_noise_cursor(self.vehs[i, lp.V_SS:])

    def advance(self, k_end: np.ndarray) -> None:
        """Run every vehicle to its control step ``k_end`` (N,) int64 (or its stop)."""
        b, out, vehs = self.batch, self._out, self.vehs
        active, needs, short, warn0 = self._active, self._needs, self._short, self._warn0
        if self._models_dirty:
            b.set_models(self.models)
            self._models_dirty = False
        n_sub, records, st = self.n_sub, self._records, self._spec_t
        while True:
            if self.noise.shape[1]:
                fleet_noise_short(vehs, self.noise, k_end, short)
                for i in np.nonzero(short)[0]:
                    self._refill(int(i))
            fleet_control(vehs, self.plans, self.logs, k_end, active, needs)
            if needs.any():
                self.fix(np.nonzero(needs)[0])
            ids = None if active.all() else np.nonzero(active)[0]
            if ids is not None and len(ids) == 0:
                return
            fleet_controls(vehs, self.plans, self.logs, self._control, active)
            warn0[:] = b.warning[:, :, 1].sum(axis=1)
            if ids is None:
                b.rollout(n_sub, self._control, record=records, out=out)
            else:
                rec = b.rollout(n_sub, self._control[ids], record=records, ids=ids)
                for key in records:
                    out[key][ids] = rec[key]
            warned = (b.warning[:, :, 1].sum(axis=1) > warn0).astype(np.int64)
            fleet_sense(vehs, self.plans, self.noise, out["qpos"], out["qvel"], out["act"],
                        out["sensordata"], out[st], warned, active)

    def _refill(self, i: int) -> None:
        """Vehicle i's noise row: its unread numbers, then new ones from its generator."""
        ss = self.vehs[i, lp.V_SS:]
        c = sn.noise_cursor(ss)
        m = self.noise.shape[1]
        self.noise[i, :m - c] = self.noise[i, c:]
        self.noise[i, m - c:] = self.rngs[i].standard_normal(c)
        sn.reset_noise_cursor(ss)


def layout(model: Any) -> tuple[int, ...]:
    """The sizes that make an ``MjModel``'s MjData: (nq, nv, na, nu, nsensordata)."""
    return (model.nq, model.nv, model.na, model.nu, model.nsensordata)


def friction_geoms(model: Any, n_tips: int) -> list[int]:
    """Ids of the geoms that carry the tip-wall friction: every foam carrier and the wall.

    One carrier (``tip``) or a patch's corners (:func:`comshift.sim.mujoco_model.tip_names`,
    ``n_tips`` = the number of contact points, :func:`comshift.sim.contact.contact_points`), and
    ``wall`` where the model has one. MuJoCo's contact takes the larger friction of the two
    geoms, so a varied friction must be on all of them.
    """
    from comshift.sim.mujoco_model import tip_names

    ids = [model.geom(nm).id for nm in tip_names(n_tips)]
    try:
        ids.append(model.geom("wall").id)
    except KeyError:
        pass
    return ids


def _no_faults(setup: RunSetup) -> None:
    """Refuse what only single runs do: faults (comshift.sim.faults) and plug-in control."""
    if setup.controller is not None or setup.allocator is not None:
        from comshift.errors import ComshiftInputError

        raise ComshiftInputError(
            "plug-in controllers and allocators run in single runs and sweeps, not in fleets "
            "(comshift.Fleet): one Python object cannot serve N compiled vehicles")
    if setup.scenario.faults:
        from comshift.errors import ComshiftInputError

        raise ComshiftInputError(
            f"scenario '{setup.scenario.name}': faults are injected in single runs, sweeps and "
            "process-pool batches, not in fleets (comshift.Fleet); remove 'faults' or use "
            "comshift.run")


#: Most vehicles of a fleet or a vector environment: each is a packed row of about 9 kB (and, on
#: MuJoCo, a model and a simulation of its own); 100 000 vehicles are about 1 GB of rows.
MAX_VEHICLES = 100_000
VEHICLES_WHY = "each vehicle is a packed row of about 9 kB: 100 000 are about 1 GB"


def _check_record(n: int, setup: Any, where: str) -> None:
    """Refuse a recorded fleet whose logs would pass a single run's log limit in all."""
    from comshift.sim.setup import control_steps

    rows = n * control_steps(setup)
    if rows > MAX_LOG_ROWS:
        raise ComshiftInputError(
            f"{where}: record=True keeps {n} logs of {rows // n} rows, {rows:.4g} rows in all, "
            f"more than the limit of {MAX_LOG_ROWS} (about 1.5 GB): fewer vehicles or "
            "record=False")


def variations(n: int, *, seed: int = 0, spread: float = 0.1) -> dict[str, np.ndarray]:
    """The per-vehicle variations of :meth:`Fleet.perturbed` (factors).

    Returns:
        ``K_p``, ``D``, ``K_R``, ``K_w``, ``K_I``: (n, 3) factors; ``stiffness``, ``damping``,
        ``friction``: (n,) factors.
    """
    rng = np.random.default_rng(seed)

    def f(*shape: int) -> np.ndarray:
        return rng.uniform(1.0 - spread, 1.0 + spread, shape)

    return {"K_p": f(n, 3), "D": f(n, 3), "K_R": f(n, 3), "K_w": f(n, 3), "K_I": f(n, 3),
            "stiffness": f(n), "damping": f(n), "friction": f(n)}


def _shear_follows(setup: RunSetup) -> bool:
    """Whether the plant's foam shear values follow the wall's stiffness.

    They do unless the parameters give them (:mod:`comshift.params.derive`: k_s = k, c_s =
    30 sqrt(k_s / 3000)): a wall stiffness scaled by s then scales k_s by s and c_s by sqrt(s),
    as :func:`~comshift.sim.setup.contact_params` of :func:`perturbed_setup` gives them.
    """
    pp = contact_params(setup)
    probe = with_overrides(pp, {"contact.stiffness_n_m": 2.0 * pp.contact.stiffness_n_m})
    return probe.foam.shear_stiffness_n_m != pp.foam.shear_stiffness_n_m


def perturbed_setup(setup: RunSetup, i: int, var: dict[str, np.ndarray]) -> RunSetup:
    """The full setup of vehicle ``i`` of :meth:`Fleet.perturbed` (for checks)."""
    c = setup.controller_params.control
    ctrl = with_overrides(setup.controller_params, {
        f"control.{k}": [float(v) for v in np.array(getattr(c, k)) * var[k][i]]
        for k in ("K_p", "D", "K_R", "K_w", "K_I")})
    pp = contact_params(setup)
    scn = setup.scenario
    wall = scn.wall.model_copy(update={"friction": float(pp.contact.friction
                                                         * var["friction"][i])})
    if setup.engine == "reference":
        wall = wall.model_copy(update={
            "stiffness_n_m": float(pp.contact.stiffness_n_m * var["stiffness"][i]),
            "damping_ns_m": float(pp.contact.damping_ns_m * var["damping"][i])})
    scn = scn.model_copy(update={"wall": wall})
    return replace(setup, scenario=scn, controller_params=ctrl, seed=setup.seed + i)


def mj_state(plant: Any) -> np.ndarray:
    """The plant's MuJoCo state, (mjSTATE_INTEGRATION size,): what a ``mujoco.batch`` row holds."""
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    st = np.empty(mujoco.mj_stateSize(plant.model, spec))
    mujoco.mj_getState(plant.model, plant.data, st, spec)
    return st


@pjit
def run_reference_to(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, logs: np.ndarray,
                     k_end: np.ndarray, status: np.ndarray) -> None:
    """:func:`comshift.sim.loop.reference_vehicle` for N vehicles, each to its own step.

    :func:`comshift.sim.loop.run_reference` with a control step per vehicle (vehicles that
    restart at different times, as in the vector environment of :mod:`comshift.envs`).

    Args:
        vehs: (N, vehicle size) vehicle rows.
        plans: (n_phases, PLAN.size) phase table, shared.
        noise: (N, M) standard normals, one row per vehicle.
        logs: (N, n_ctrl, LOG.size) logs, or (N, 1, LOG.size) when not recording.
        k_end: (N,) int64, first control step not to run, per vehicle.
        status: (N,) int64, written: the status of each vehicle.
    """
    for i in prange(vehs.shape[0]):
        status[i] = lp.reference_vehicle(vehs[i], plans, noise[i], logs[i], k_end[i])


# ------------------------------------------------------------------------------------------
# MuJoCo fleet kernels: before and after the rollout of one control period
# ------------------------------------------------------------------------------------------
@jit
def fleet_noise_short(vehs: np.ndarray, noise: np.ndarray, k_end: np.ndarray,
                      short: np.ndarray) -> None:
    """Which vehicles due another period hold too few normals for it (``short``, written).

    Args:
        vehs: (N, vehicle size) vehicle rows.
        noise: (N, M) noise rows.
        k_end: (N,) int64, first control step not to run, per vehicle.
        short: (N,) int64, written: 1 where :func:`comshift.sim.loop.noise_short`.
    """
    for i in range(vehs.shape[0]):
        veh = vehs[i]
        due = veh[V.ls + LS.done] == 0.0 and veh[V.ls + LS.k] < k_end[i]
        short[i] = 1 if due and lp.noise_short(veh, noise[i]) else 0


@jit
def fleet_control(vehs: np.ndarray, plans: np.ndarray, logs: np.ndarray, k_end: np.ndarray,
                  active: np.ndarray, needs: np.ndarray) -> None:
    """Steps 1-2 of a period for every active vehicle (set point, estimate, controller).

    Args:
        vehs: (N, vehicle size) vehicle rows.
        plans: (n_phases, PLAN.size) phase table.
        logs: (N, n_ctrl, LOG.size) logs or (N, 1, LOG.size).
        k_end: (N,) int64, first control step not to run, per vehicle.
        active: (N,) int64, written: 1 for vehicles that run this period (not stopped, their
            step below their k_end).
        needs: (N,) int64, written: 1 where the controller asks for the bounded allocator.
    """
    # serial: a parallel kernel here slows MuJoCo's own thread pool more than it gains
    for i in range(vehs.shape[0]):
        veh = vehs[i]
        needs[i] = 0
        if veh[V.ls + LS.done] != 0.0 or veh[V.ls + LS.k] >= k_end[i]:
            active[i] = 0
            continue
        active[i] = 1
        if lp.period_control(veh, plans):
            needs[i] = 1


@jit
def fleet_controls(vehs: np.ndarray, plans: np.ndarray, logs: np.ndarray, control: np.ndarray,
                   active: np.ndarray) -> None:
    """Step 3 (the log row) and the period's MuJoCo controls (N, n_sub, nu) of active vehicles."""
    for i in range(vehs.shape[0]):
        if active[i] == 0:
            continue
        veh = vehs[i]
        lp.period_log(veh, plans, logs[i])
        ref, co = veh[V.ref:V.ref + VN.ref], veh[V.co:V.co + VN.co]
        mc, ms = veh[V.mc:V.mc + VN.mc], veh[V.ms:V.ms + VN.ms]
        tr = veh[V.tr:V.tr + VN.tr]
        has_speed = ref[RF.has_plate_speed] != 0.0
        omega = co[O.omega:O.omega + 8]
        for j in range(control.shape[1]):
            mj_controls(mc, ms, omega, co[O.tilt_cmd], co[O.plate_cmd], has_speed,
                        ref[RF.plate_speed], tr, control[i, j])


@jit
def fleet_sense(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, qpos: np.ndarray,
                qvel: np.ndarray, act: np.ndarray, sensordata: np.ndarray, t: np.ndarray,
                warned: np.ndarray, active: np.ndarray) -> None:
    """Steps 4-5 of a period from the rollout's records: true state, sensors, monitor.

    Args:
        vehs: (N, vehicle size) vehicle rows.
        plans: (n_phases, PLAN.size) phase table.
        noise: (N, M) noise rows, consumed.
        qpos: (N, n_sub, nq) records after each physics step.
        qvel: (N, n_sub, nv) records.
        act: (N, n_sub, na) records.
        sensordata: (N, n_sub, nsensordata) records.
        t: (N, n_sub, 1) simulation time after each step [s].
        warned: (N,) int64, 1 where MuJoCo raised a warning in this period's steps.
        active: (N,) int64, the vehicles that ran this period.
    """
    for i in range(vehs.shape[0]):
        if active[i] == 0:
            continue
        _sense_one(vehs[i], plans, noise[i], qpos[i], qvel[i], act[i], sensordata[i], t[i],
                   warned[i] != 0)


@jit
def _sense_one(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, qpos: np.ndarray,
               qvel: np.ndarray, act: np.ndarray, sensordata: np.ndarray, t: np.ndarray,
               warned: bool) -> None:
    mc = veh[V.mc:V.mc + VN.mc]
    tr = veh[V.tr:V.tr + VN.tr]
    sc, ss = veh[lp.V_SC:lp.V_SS], veh[lp.V_SS:]
    ls = veh[V.ls:V.ls + VN.ls]
    n_sub = qpos.shape[0]
    last = warned_step(t, qpos, qvel, tr[T.t], mc[MC.dt]) if warned else n_sub - 1
    for j in range(last + 1):
        if warned and j == last:  # as mujoco_vehicle: the data after that step, the step's time
            mj_truth(mc, qpos[j], qvel[j], act[j], sensordata[j], tr[T.t] + mc[MC.dt], tr)
            warning_stop(ls, tr[T.t])
            return
        mj_truth(mc, qpos[j], qvel[j], act[j], sensordata[j], t[j, 0], tr)
        sn.sensors_sample(sc, ss, tr, noise)
    lp.period_monitor(veh, plans)


@jit
def warned_step(t: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, t0: float,
                dt: float) -> int:
    """Which physics step of a rollout period raised the MuJoCo warning (the batch saw one).

    After ``mjWARN_BADQACC`` MuJoCo resets the data (time 0) and finishes the step, so that
    step's record has time ``dt`` where ``t0 + (j + 1) dt`` was due; ``mujoco.batch`` then
    stops stepping the simulation and repeats that record. The first record whose time went
    back is the step, unless it repeats the one before: then that one warned (the first step
    of an episode, at ``t0 = 0``, whose reset time is the one due).

    Args:
        t: (n_sub, 1) simulation time after each step [s].
        qpos: (n_sub, nq) records.
        qvel: (n_sub, nv) records.
        t0: simulation time before the period [s].
        dt: physics step [s].

    Returns:
        The step's index in 0..n_sub - 1 (the last where no record tells).
    """
    n_sub = t.shape[0]
    due = t0
    for j in range(n_sub):
        due += dt
        if j >= 1 and t[j, 0] == t[j - 1, 0]:
            same = True
            for q in range(qpos.shape[1]):
                same = same and qpos[j, q] == qpos[j - 1, q]
            for q in range(qvel.shape[1]):
                same = same and qvel[j, q] == qvel[j - 1, q]
            if same:
                return j - 1
        if t[j, 0] < due - 0.5 * dt:
            return j
    return n_sub - 1
