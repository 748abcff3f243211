"""N closed loops at once: every vehicle with its own parameters, noise seed and state.

:class:`BatchRun` runs one scenario (phases, rates, wall) for N vehicles on the reference plant
or on MuJoCo, controller, sensors and outcome monitor included, each vehicle exactly as
:func:`comshift.sim.runner.run` would run it alone (tested: same log to round-off):

* reference plant: :func:`comshift.vec.loop.run_reference` advances all vehicles in parallel
  (Numba ``prange``, one vehicle per task), :data:`CHUNK_S` of simulated time per call;
* MuJoCo: one ``mujoco.batch.Batch`` holds the N simulations (one ``MjModel`` per vehicle, or
  per-simulation fields); per control period a kernel runs the N controllers and writes the
  period's controls, ``Batch.rollout`` steps every simulation ``n_sub`` times on MuJoCo's
  thread pool recording the state, and a kernel samples the sensors and runs the monitor.

Vehicles come either from full setups (:meth:`BatchRun.from_setups`: any parameters, built
through the plain objects, ~5 ms a vehicle) or from one base setup whose packed rows are varied
per vehicle (:meth:`BatchRun.perturbed`: controller gains, wall contact and friction, initial
position and seed; built in milliseconds for thousands). A *vehicle-step* is one physics step
of one vehicle with its share of control and sensing (the controller runs every ``n_sub``-th).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from comshift.control.controller import Controller
from comshift.sim import runner as rn
from comshift.sim.sensors import SensorSuite
from comshift.vec import control as vc
from comshift.vec import loop as vl
from comshift.vec import plant as vp
from comshift.vec import sensors as vs
from comshift.vec._jit import jit
from comshift.vec.mj import mj_controls, mj_truth
from comshift.vec.run import FastLoop

#: Simulated time per kernel call on the reference plant [s].
CHUNK_S = 0.25


@dataclass
class BatchResult:
    """Outcome of a :class:`BatchRun`.

    Attributes:
        outcome: (N,) outcome values (``runner.Outcome`` values) per vehicle.
        outcome_time_s: (N,) time of the outcome event [s] (nan where complete).
        sim_time_s: (N,) simulated time per vehicle [s] (up to its stop).
        final: (N, TS_SIZE) true state rows at the end (:mod:`comshift.vec.plant` layout).
        logs: (N, n_ctrl, len(runner.COLUMNS)) logs when recorded, else None.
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


class BatchRun:
    """N vehicles of one scenario, packed for the batched kernels.

    Build with :meth:`from_setups` or :meth:`perturbed`, then :meth:`run`.
    """

    def __init__(self, engine: str, vehs: np.ndarray, table: np.ndarray, rngs: list,
                 plans: list, n_ctrl: int, ctrl_rate: float, n_sub: int, record: bool,
                 mj_models: Any = None, mj_states: np.ndarray | None = None,
                 friction: np.ndarray | None = None) -> None:
        self.engine = engine
        self.vehs = vehs
        self.table = table
        self.rngs = rngs
        self.plans = plans
        self.n_ctrl, self.ctrl_rate, self.n_sub = n_ctrl, ctrl_rate, n_sub
        self.record = record
        self._mj_models = mj_models
        self._mj_states = mj_states
        self._friction = friction

    @property
    def n(self) -> int:
        """Number of vehicles."""
        return self.vehs.shape[0]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_setups(cls, setups: Sequence[rn.RunSetup], *, record: bool = False) -> BatchRun:
        """One vehicle per setup (same scenario phases and rates; any parameters and seeds).

        Args:
            setups: from :func:`comshift.sim.runner.resolve`, one per vehicle, one engine.
            record: keep every vehicle's log (memory: N x n_ctrl x 93 floats).

        Raises:
            ValueError: mixed engines, or a setup the kernels do not cover.
        """
        engines = {s.engine for s in setups}
        if len(engines) != 1:
            raise ValueError(f"one engine per batch, got {sorted(engines)}")
        rows, rngs, models, states, loops = [], [], [], [], []
        for s in setups:
            loop = _fast_loop(s)
            rows.append(loop.veh)
            rngs.append(np.random.default_rng(s.seed))  # SensorSuite's generator, undrawn
            loops.append(loop)
            if s.engine == "mujoco":
                models.append(loop.plant.model)
                states.append(_mj_state(loop.plant))
        first = loops[0]
        if any(lp.n_ctrl != first.n_ctrl or lp.n_sub != first.n_sub
               or not np.array_equal(lp.table, first.table) for lp in loops):
            raise ValueError("the vehicles of a batch must share the scenario's phases and rates")
        vehs = np.stack(rows)
        vehs[:, vl.V_LC + vl.LC_RECORD] = float(record)
        return cls(setups[0].engine, vehs, first.table, rngs, first.plans, first.n_ctrl,
                   first.ctrl_rate, first.n_sub, record, models or None,
                   np.stack(states) if states else None)

    @classmethod
    def perturbed(cls, setup: rn.RunSetup, n: int, *, seed: int = 0, spread: float = 0.1,
                  record: bool = False) -> BatchRun:
        """N variants of one setup: gains, contact and noise seed per vehicle.

        Each vehicle i gets, drawn from ``default_rng(seed)``: the controller gains K_p, D,
        K_R, K_w, K_I scaled by factors in [1 - spread, 1 + spread] (per component); on the
        reference plant the wall stiffness, damping and friction scaled likewise, on MuJoCo the
        tip-wall friction; and the noise seed ``setup.seed + i``. The same vehicle built through
        :meth:`from_setups` with these values as overrides (:func:`perturbed_setup`) runs
        identically (tested).

        Args:
            setup: the base setup.
            n: number of vehicles.
            seed: seed of the variations.
            spread: relative half-range of the scaled values.
            record: keep every vehicle's log.
        """
        base = _fast_loop(setup)
        vehs = np.repeat(base.veh[None, :], n, axis=0)
        vehs[:, vl.V_LC + vl.LC_RECORD] = float(record)
        var = variations(n, seed=seed, spread=spread)
        cc = vehs[:, vl.V_CC:vl.V_CC + vc.CC_SIZE]
        for key, off in (("K_p", vc.CC_KP), ("D", vc.CC_D), ("K_R", vc.CC_KR),
                         ("K_w", vc.CC_KW), ("K_I", vc.CC_KI)):
            cc[:, off:off + 3] *= var[key]
        friction = None
        if setup.engine == "reference":
            pc = vehs[:, vl.V_PC:vl.V_PC + vp.PC_SIZE]
            if pc[0, vp.PC_HAS_CONTACT]:
                pc[:, vp.PC_K] *= var["stiffness"]
                pc[:, vp.PC_C] *= var["damping"]
                pc[:, vp.PC_MU] *= var["friction"]
            models = states = None
        else:  # one model for all, the friction expanded per simulation
            friction = var["friction"] * contact_params_of(setup).contact.friction
            states = np.repeat(_mj_state(base.plant)[None, :], n, axis=0)
            models = base.plant.model
        rngs = [np.random.default_rng(setup.seed + i) for i in range(n)]
        return cls(setup.engine, vehs, base.table, rngs, base.plans, base.n_ctrl,
                   base.ctrl_rate, base.n_sub, record, models, states, friction)

    # ------------------------------------------------------------------ run
    def run(self, *, max_steps: int | None = None) -> BatchResult:
        """Run every vehicle to the end of the scenario (or its stop).

        Args:
            max_steps: run at most this many control steps (a shortened run).

        Returns:
            The batch's :class:`BatchResult`.
        """
        n_ctrl = self.n_ctrl if max_steps is None else min(self.n_ctrl, max_steps)
        logs = (np.full((self.n, n_ctrl, vl.N_COLUMNS), np.nan) if self.record
                else np.zeros((self.n, 1, vl.N_COLUMNS)))
        if self.engine == "reference":
            wall = self._run_reference(n_ctrl, logs)
        else:
            wall = self._run_mujoco(n_ctrl, logs)
        ls = self.vehs[:, vl.V_LS:vl.V_LS + vl.LS_SIZE]
        codes = ls[:, vl.LS_OUTCOME].astype(int)
        rows = ls[:, vl.LS_ROWS]
        t_event = np.where(codes == vl.OC_COMPLETE, np.nan, ls[:, vl.LS_T_EVENT])
        return BatchResult(
            outcome=[vl.OUTCOMES[c].value for c in codes], outcome_time_s=t_event,
            sim_time_s=rows / self.ctrl_rate,
            final=self.vehs[:, vl.V_TR:vl.V_TR + vp.TS_SIZE].copy(),
            logs=logs if self.record else None, wall_time_s=wall,
            vehicle_steps=int(rows.sum()) * self.n_sub)

    def _noise(self, periods: int) -> tuple[np.ndarray, int]:
        """A fresh (N, M) noise block covering ``periods`` control periods per vehicle."""
        ideal = self.vehs[0, vl.V_SC + vs.SC_IDEAL] != 0.0
        m = 0 if ideal else periods * self.n_sub * vs.NOISE_PER_STEP
        return np.empty((self.n, m)), m

    def _fill_noise(self, noise: np.ndarray, keep: np.ndarray) -> None:
        """Per vehicle: keep its unread numbers, draw the rest of the row, reset its cursor."""
        cur = self.vehs[:, vl.V_SS + vs.SS_CURSOR]
        m = noise.shape[1]
        for i in np.nonzero(keep)[0]:
            c = int(cur[i])
            rest = m - c
            noise[i, :rest] = noise[i, c:]
            noise[i, rest:] = self.rngs[i].standard_normal(m - rest)
            cur[i] = 0.0

    def _run_reference(self, n_ctrl: int, logs: np.ndarray) -> float:
        chunk = max(1, round(CHUNK_S * self.ctrl_rate))
        noise, m = self._noise(chunk)
        for i in range(self.n):
            noise[i] = self.rngs[i].standard_normal(m)
        status = np.zeros(self.n, dtype=np.int64)
        vl.run_reference(self.vehs[:1].copy(), self.table, noise[:1].copy(), logs[:1].copy(), 0,
                         status[:1].copy())  # load (or compile) before the clock starts
        ls = self.vehs[:, vl.V_LS:vl.V_LS + vl.LS_SIZE]
        t0 = time.perf_counter()
        k = 0
        while k < n_ctrl:
            k = min(k + chunk, n_ctrl)
            while True:
                vl.run_reference(self.vehs, self.table, noise, logs, k, status)
                short = status == vl.ST_NEED_NOISE
                if not short.any():
                    break
                self._fill_noise(noise, short)
            if (ls[:, vl.LS_DONE] != 0.0).all():
                break
            if m:
                self._fill_noise(noise, ls[:, vl.LS_DONE] == 0.0)
        return time.perf_counter() - t0

    def _run_mujoco(self, n_ctrl: int, logs: np.ndarray) -> float:
        import mujoco
        from mujoco import batch as mjb

        models = self._mj_models
        model = models if isinstance(models, mujoco.MjModel) else models[0]
        b = mjb.Batch(model, self.n, nthread=os.cpu_count() or 1)
        if isinstance(models, list):
            b.set_models(models)
        if self._friction is not None:
            f = b.expand("geom_friction")
            for name in ("tip", "wall"):
                f[:, model.geom(name).id, 0] = self._friction
        b.state[:] = self._mj_states
        n_sub, nu = self.n_sub, model.nu
        spec_t = mujoco.mjtState.mjSTATE_TIME
        records = ("qpos", "qvel", "act", "sensordata", spec_t)
        out = {"qpos": np.empty((self.n, n_sub, model.nq)),
               "qvel": np.empty((self.n, n_sub, model.nv)),
               "act": np.empty((self.n, n_sub, model.na)),
               "sensordata": np.empty((self.n, n_sub, model.nsensordata)),
               spec_t: np.empty((self.n, n_sub, 1))}
        control = np.empty((self.n, n_sub, nu))
        noise, m = self._noise(1)
        noise = np.empty((self.n, 2 * m)) if m else noise
        for i in range(self.n):
            noise[i] = self.rngs[i].standard_normal(noise.shape[1])
        active = np.ones(self.n, dtype=np.int64)
        warn0 = np.empty(self.n, dtype=np.int64)
        ls = self.vehs[:, vl.V_LS:vl.V_LS + vl.LS_SIZE]
        # load (or compile) before the clock starts
        dry = self.vehs[:1].copy()
        dry[:, vl.V_LC + vl.LC_RECORD] = 0.0
        mjb_control(dry, self.table, noise[:1], logs[:1], control[:1], np.zeros(1, np.int64))
        mjb_sense(dry, self.table, noise[:1], out["qpos"][:1], out["qvel"][:1], out["act"][:1],
                  out["sensordata"][:1], out[spec_t][:1], np.zeros(1, np.int64),
                  np.zeros(1, np.int64))
        t0 = time.perf_counter()
        for _ in range(n_ctrl):
            if m and (self.vehs[:, vl.V_SS + vs.SS_CURSOR] + m > noise.shape[1]).any():
                self._fill_noise(noise, ls[:, vl.LS_DONE] == 0.0)
            mjb_control(self.vehs, self.table, noise, logs, control, active)
            warn0[:] = b.warning[:, :, 1].sum(axis=1)
            ids = None if active.all() else np.nonzero(active)[0]
            if ids is not None and len(ids) == 0:
                break
            if ids is None:
                b.rollout(n_sub, control, record=records, out=out)
            else:
                rec = b.rollout(n_sub, control[ids], record=records, ids=ids)
                for key in records:
                    out[key][ids] = rec[key]
            warned = (b.warning[:, :, 1].sum(axis=1) > warn0).astype(np.int64)
            mjb_sense(self.vehs, self.table, noise, out["qpos"], out["qvel"], out["act"],
                      out["sensordata"], out[spec_t], warned, active)
        return time.perf_counter() - t0


def variations(n: int, *, seed: int = 0, spread: float = 0.1) -> dict[str, np.ndarray]:
    """The per-vehicle variations of :meth:`BatchRun.perturbed` (factors and offsets).

    Returns:
        ``K_p``, ``D``, ``K_R``, ``K_w``, ``K_I``: (n, 3) factors; ``stiffness``, ``damping``,
        ``friction``: (n,) factors.
    """
    rng = np.random.default_rng(seed)
    f = lambda *shape: rng.uniform(1.0 - spread, 1.0 + spread, shape)  # noqa: E731
    return {"K_p": f(n, 3), "D": f(n, 3), "K_R": f(n, 3), "K_w": f(n, 3), "K_I": f(n, 3),
            "stiffness": f(n), "damping": f(n), "friction": f(n)}


def perturbed_setup(setup: rn.RunSetup, i: int, var: dict[str, np.ndarray]) -> rn.RunSetup:
    """The full setup of vehicle ``i`` of :meth:`BatchRun.perturbed` (for checks)."""
    from comshift.params import with_overrides

    c = setup.controller_params.control
    ctrl = with_overrides(setup.controller_params, {
        f"control.{k}": [float(v) for v in np.array(getattr(c, k)) * var[k][i]]
        for k in ("K_p", "D", "K_R", "K_w", "K_I")})
    pp = contact_params_of(setup)
    scn = setup.scenario
    wall = scn.wall.model_copy(update={"friction": float(pp.contact.friction
                                                         * var["friction"][i])})
    if setup.engine == "reference":
        wall = wall.model_copy(update={
            "stiffness_n_m": float(pp.contact.stiffness_n_m * var["stiffness"][i]),
            "damping_ns_m": float(pp.contact.damping_ns_m * var["damping"][i])})
    scn = scn.model_copy(update={"wall": wall})
    return replace(setup, scenario=scn, controller_params=ctrl, seed=setup.seed + i)


def contact_params_of(setup: rn.RunSetup) -> Any:
    """The plant parameters with the scenario's wall values folded in (runner.contact_params)."""
    return rn.contact_params(setup)


def _fast_loop(setup: rn.RunSetup) -> FastLoop:
    """Build one vehicle as the runner does and pack it (the runner's fast loop)."""
    scn = setup.scenario
    ctrl_rate = scn.control_rate_hz or setup.controller_params.control.rate_hz
    n_sub = round(scn.physics_rate_hz / ctrl_rate)
    plant = rn.make_plant(setup, 1.0 / scn.physics_rate_hz)
    cparams = setup.controller_params
    if scn.control_rate_hz is not None and scn.control_rate_hz != cparams.control.rate_hz:
        from comshift.params import with_overrides

        cparams = with_overrides(cparams, {"control.rate_hz": scn.control_rate_hz})
    controller = Controller(cparams, allocator=scn.allocator,
                            plate_requires_contact=scn.plate_requires_contact)
    plans = rn.plan_phases(scn, setup.plant_params.tip_x_m)
    sensors = SensorSuite(setup.plant_params, setup.seed, ideal=scn.sensors == "ideal")
    controller.reset(sensors.estimate(plant.state), mode=plans[0].mode)
    if not controller.fast or scn.allocator != "pinv":
        raise ValueError("the batched kernels need the 'pinv' allocator")
    loop = FastLoop.create(setup, plant, controller, sensors, plans,
                           round(scn.duration_s * ctrl_rate), ctrl_rate, n_sub)
    if loop is None:
        raise ValueError("the sensor latencies exceed the kernels' delay lines")
    return loop


def _mj_state(plant: Any) -> np.ndarray:
    import mujoco

    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    st = np.empty(mujoco.mj_stateSize(plant.model, spec))
    mujoco.mj_getState(plant.model, plant.data, st, spec)
    return st


# ------------------------------------------------------------------------------------------
# MuJoCo batch kernels: before and after the rollout of one control period
# ------------------------------------------------------------------------------------------
@jit
def mjb_control(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, logs: np.ndarray,
                control: np.ndarray, active: np.ndarray) -> None:
    """Steps 1-2 of a period for every active vehicle, and its controls for the rollout.

    Args:
        vehs: (N, V_SIZE) vehicle rows.
        plans: (n_phases, PL_SIZE) phase table.
        noise: (N, M) noise rows (read by the estimate only for priming: no draws).
        logs: (N, n_ctrl, N_COLUMNS) logs or (N, 1, N_COLUMNS).
        control: (N, n_sub, nu) controls of the period's physics steps, written.
        active: (N,) int64, 1 for vehicles still running (0 after their stop), written.
    """
    # serial: a parallel kernel here slows MuJoCo's own thread pool more than it gains
    for i in range(vehs.shape[0]):
        veh = vehs[i]
        if veh[vl.V_LS + vl.LS_DONE] != 0.0:
            active[i] = 0
            continue
        active[i] = 1
        vl.period_control(veh, plans, logs[i])
        period_mj_controls(veh, control[i])


@jit
def mjb_sense(vehs: np.ndarray, plans: np.ndarray, noise: np.ndarray, qpos: np.ndarray,
              qvel: np.ndarray, act: np.ndarray, sensordata: np.ndarray, t: np.ndarray,
              warned: np.ndarray, active: np.ndarray) -> None:
    """Steps 3-4 of a period from the rollout's records: true state, sensors, monitor.

    Args:
        vehs: (N, V_SIZE) vehicle rows.
        plans: (n_phases, PL_SIZE) phase table.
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
        _mj_sense_one(vehs[i], plans, noise[i], qpos[i], qvel[i], act[i], sensordata[i], t[i],
                      warned[i] != 0)


@jit
def period_mj_controls(veh: np.ndarray, control: np.ndarray) -> None:
    """MujocoPlant.step's controls for each physics step of the period into control (n_sub, nu)."""
    ci, co = veh[vl.V_CI:vl.V_CI + vc.CI_SIZE], veh[vl.V_CO:vl.V_CO + vc.CO_SIZE]
    mc, ms = veh[vl.V_MC:vl.V_MC + vl.MC_SIZE], veh[vl.V_MS:vl.V_MS + vl.MS_SIZE]
    has_speed = ci[vc.CI_HAS_SPEED] != 0.0
    omega = co[vc.CO_OMEGA:vc.CO_OMEGA + 8]
    for j in range(control.shape[0]):
        mj_controls(mc, ms, omega, co[vc.CO_TILT], co[vc.CO_PLATE], has_speed,
                    ci[vc.CI_PLATE_SPEED], control[j])


@jit
def _mj_sense_one(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, qpos: np.ndarray,
                  qvel: np.ndarray, act: np.ndarray, sensordata: np.ndarray, t: np.ndarray,
                  warned: bool) -> None:
    mc = veh[vl.V_MC:vl.V_MC + vl.MC_SIZE]
    tr = veh[vl.V_TR:vl.V_TR + vp.TS_SIZE]
    sc, ss = veh[vl.V_SC:vl.V_SC + vs.SC_SIZE], veh[vl.V_SS:vl.V_SS + vs.SS_SIZE]
    ls = veh[vl.V_LS:vl.V_LS + vl.LS_SIZE]
    n_sub = qpos.shape[0]
    last = n_sub - 1
    if warned:  # the records repeat after the step that raised the warning
        last = 0
        while last + 1 < n_sub and t[last + 1, 0] > t[last, 0]:
            last += 1
    for j in range(last + 1):
        mj_truth(mc, qpos[j], qvel[j], act[j], sensordata[j], t[j, 0], tr)
        if warned and j == last:
            ls[vl.LS_OUTCOME], ls[vl.LS_T_EVENT], ls[vl.LS_DONE] = vl.OC_WARNING, t[j, 0], 1.0
            ls[vl.LS_K] += 1
            return
        vs.sensors_sample(sc, ss, tr, noise)
    vl.period_monitor(veh, plans)
