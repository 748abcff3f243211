"""The runner's fast loop: :func:`comshift.sim.runner.run` on the kernels of :mod:`comshift.vec`.

:class:`FastLoop` packs the objects the runner built (plant, controller after its reset, sensor
suite with its seeded generator, phase plans) into one vehicle row, runs the compiled closed loop
and returns the same :class:`~comshift.sim.runner.RunResult` as the plain loop: same log columns
and values (to round-off), same summary, same outcomes and messages.

* Reference plant: :func:`comshift.vec.loop.run_reference_one` advances a chunk of control
  periods per call (:data:`CHUNK_S` of simulated time, so that Ctrl-C and the progress bar still
  respond), or one period per call when an ``on_step`` callback needs the plant after each.
* MuJoCo: :func:`comshift.vec.mj.mj_period` runs one period per call on the plant's ``MjData``;
  the contact force is read here with :meth:`MujocoPlant.contact_force_W` after each period,
  only when MuJoCo has contacts.

The sensor noise is drawn from the suite's own generator in blocks, in the order the plain suite
draws it, so a seed gives the same run on both loops.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.sim import runner as rn
from comshift.sim.reference import ReferencePlant, TrueState
from comshift.sim.sensors import SensorSuite
from comshift.vec import control as vc
from comshift.vec import loop as vl
from comshift.vec import plant as vp
from comshift.vec import sensors as vs

#: Simulated time per kernel call on the reference plant [s].
CHUNK_S = 0.5
_TERMINAL = (vl.OC_DIVERGED, vl.OC_NON_FINITE, vl.OC_FLIPPED)


def pack_truth(s: TrueState, tr: np.ndarray) -> None:
    """Write a :class:`TrueState` into a true-state row (:data:`comshift.vec.plant.TS_SIZE`,)."""
    tr[vp.TS_T] = s.t
    tr[vp.TS_P:vp.TS_P + 3] = s.p_WB
    tr[vp.TS_R:vp.TS_R + 9] = s.R_WB.ravel()
    tr[vp.TS_V:vp.TS_V + 3] = s.v_WB_W
    tr[vp.TS_W:vp.TS_W + 3] = s.w_WB_B
    tr[vp.TS_OMEGA:vp.TS_OMEGA + 8] = s.omega
    tr[vp.TS_TILT], tr[vp.TS_PLATE] = s.tilt_rad, s.plate_l_m
    tr[vp.TS_FC:vp.TS_FC + 3] = s.f_C_W
    tr[vp.TS_FN], tr[vp.TS_CONTACT] = s.f_n_N, float(s.in_contact)


def unpack_truth(tr: np.ndarray, s: TrueState) -> None:
    """Write a true-state row into a :class:`TrueState` (in place)."""
    s.t = float(tr[vp.TS_T])
    s.p_WB[:] = tr[vp.TS_P:vp.TS_P + 3]
    s.R_WB[:] = tr[vp.TS_R:vp.TS_R + 9].reshape(3, 3)
    s.v_WB_W[:] = tr[vp.TS_V:vp.TS_V + 3]
    s.w_WB_B[:] = tr[vp.TS_W:vp.TS_W + 3]
    s.omega[:] = tr[vp.TS_OMEGA:vp.TS_OMEGA + 8]
    s.tilt_rad, s.plate_l_m = float(tr[vp.TS_TILT]), float(tr[vp.TS_PLATE])
    s.f_C_W[:] = tr[vp.TS_FC:vp.TS_FC + 3]
    s.f_n_N, s.in_contact = float(tr[vp.TS_FN]), bool(tr[vp.TS_CONTACT])


class NoiseBuffer:
    """Standard normals of one generator, drawn in blocks and consumed by a kernel's cursor.

    Args:
        rng: the sensor suite's generator (drawn from here on; the plain suite would draw the
            same numbers in the same order).
        block: numbers per refill.
    """

    def __init__(self, rng: np.random.Generator, block: int) -> None:
        self.rng = rng
        self.block = block
        self.data = rng.standard_normal(block)

    def refill(self, ss: np.ndarray) -> None:
        """Keep the unread numbers, draw a new block behind them, reset the cursor in ``ss``."""
        cur = int(ss[vs.SS_CURSOR])
        self.data = np.concatenate([self.data[cur:], self.rng.standard_normal(self.block)])
        ss[vs.SS_CURSOR] = 0.0


@dataclass
class FastLoop:
    """One closed-loop run on the compiled kernels (built by :meth:`create`)."""

    setup: rn.RunSetup
    plant: Any
    plans: list
    veh: np.ndarray
    table: np.ndarray
    log: np.ndarray
    noise: NoiseBuffer
    n_ctrl: int
    ctrl_rate: float
    n_sub: int
    time_view: np.ndarray | None = None  # MuJoCo: (1,) view of mjData.time

    @classmethod
    def create(cls, setup: rn.RunSetup, plant: Any, controller: Any, sensors: SensorSuite,
               plans: list, n_ctrl: int, ctrl_rate: float, n_sub: int) -> FastLoop | None:
        """Pack a run; None where the kernels do not cover it (the plain loop runs then).

        Args:
            setup: the run's setup.
            plant: the plant built by the runner (reference or MuJoCo), at its initial state.
            controller: the controller after its reset (fast path).
            sensors: the sensor suite (primed by the controller's reset estimate).
            plans: the phase plans.
            n_ctrl: control steps.
            ctrl_rate: control rate [Hz].
            n_sub: physics steps per control step.
        """
        try:
            sc = vs.pack_config(setup.plant_params, sensors.ideal)
        except ValueError:
            return None
        time_view = None
        if not isinstance(plant, ReferencePlant):
            if plant._wall_geom >= 0 and not plant.has_contact_sensor:
                return None
            try:
                from comshift.vec import mj

                time_view = mj.time_view(plant.data)
            except (ImportError, RuntimeError):  # another MuJoCo build: the plain loop runs
                return None
        veh = np.zeros(vl.V_SIZE)
        lc = veh[vl.V_LC:vl.V_LC + vl.LC_SIZE]
        lc[vl.LC_RATE], lc[vl.LC_NSUB], lc[vl.LC_NCTRL], lc[vl.LC_RECORD] = (
            ctrl_rate, n_sub, n_ctrl, 1.0)
        veh[vl.V_CC:vl.V_CC + vc.CC_SIZE] = controller.kernel_config
        veh[vl.V_CS:vl.V_CS + vc.CS_SIZE] = controller._cs
        veh[vl.V_SC:vl.V_SC + vs.SC_SIZE] = sc
        pack_truth(plant.state, veh[vl.V_TR:vl.V_TR + vp.TS_SIZE])
        if isinstance(plant, ReferencePlant):
            veh[vl.V_PC:vl.V_PC + vp.PC_SIZE] = vp.pack_config(plant)
            veh[vl.V_PS:vl.V_PS + vp.PS_SIZE] = vp.pack_state(plant)
        else:
            from comshift.vec import mj

            veh[vl.V_MC:vl.V_MC + vl.MC_SIZE] = mj.pack_config(plant)
            ms = veh[vl.V_MS:vl.V_MS + vl.MS_SIZE]
            ms[vl.MS_TILT], ms[vl.MS_PLATE] = plant._tilt_cmd, plant._plate_cmd
        log = np.full((n_ctrl, len(rn.COLUMNS)), np.nan)
        chunk = max(1, round(CHUNK_S * ctrl_rate))
        noise = NoiseBuffer(sensors.rng, 2 * chunk * n_sub * vs.NOISE_PER_STEP)
        return cls(setup, plant, plans, veh, vl.pack_plans(plans), log, noise, n_ctrl, ctrl_rate,
                   n_sub, time_view)

    # --------------------------------------------------------------------------------------
    def run(self, *, progress: bool = False,
            on_step: Callable[[Any, float], None] | None = None) -> rn.RunResult:
        """Run to the end or the first terminal event; the runner's result."""
        ls = self.veh[vl.V_LS:vl.V_LS + vl.LS_SIZE]
        bar = rn._progress(self.n_ctrl, self.setup.scenario.name, progress)
        warning = None
        interrupted = False
        mujoco = not isinstance(self.plant, ReferencePlant)
        per_period = on_step is not None
        step = self._mujoco_stepper(per_period) if mujoco else self._reference_stepper(per_period)
        wall_t0 = time.perf_counter()
        try:
            while ls[vl.LS_DONE] == 0.0 and ls[vl.LS_K] < self.n_ctrl:
                k0 = int(ls[vl.LS_K])
                warning = step()
                if bar is not None:
                    bar.update(int(ls[vl.LS_K]) - k0)
                if warning is not None:
                    break
                if on_step is not None and int(ls[vl.LS_OUTCOME]) not in _TERMINAL:
                    self._sync_plant()
                    on_step(self.plant, (int(ls[vl.LS_K]) - 1) / self.ctrl_rate)
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - wall_t0
        self._sync_plant()
        rows = int(ls[vl.LS_ROWS])
        outcome = vl.OUTCOMES[int(ls[vl.LS_OUTCOME])]
        t_event: float | None = None if outcome is rn.Outcome.COMPLETE else float(
            ls[vl.LS_T_EVENT])
        detail = ""
        if outcome in (rn.Outcome.CONTACT_LOST, rn.Outcome.SATURATED):
            name = self.plans[int(ls[vl.LS_EVENT_PLAN])].spec.name
            detail = rn._advice(outcome) + f" (phase '{name}')"
        elif outcome is not rn.Outcome.COMPLETE:
            detail = rn._advice(outcome)
        if warning is not None:
            outcome, t_event = rn.Outcome.PHYSICS_WARNING, self.plant.state.t
            detail = rn.ADVICE[outcome].format(lim=warning)
        if interrupted:
            outcome, t_event = rn.Outcome.INTERRUPTED, self.plant.state.t
            detail = rn._advice(outcome)
        df = rn._frame(self.log[:rows])
        summary = rn.summarize(df, self.plans, self.setup, outcome=outcome, detail=detail,
                              t_event=t_event, wall_time_s=wall,
                              sim_time_s=rows / self.ctrl_rate)
        return rn.RunResult(df, summary, self.setup)

    def _reference_stepper(self, per_period: bool) -> Callable[[], str | None]:
        veh, table, log = self.veh, self.table, self.log
        kernel = vl.run_reference_one
        kernel(veh, table, self.noise.data, log, 0)  # load (or compile) before the clock starts
        return self._stepper(per_period, lambda k_end: kernel(veh, table, self.noise.data, log,
                                                              k_end))

    def _mujoco_stepper(self, per_period: bool) -> Callable[[], str | None]:
        from comshift.vec import mj

        plant = self.plant
        m, d = plant.model, plant.data
        veh, table, log = self.veh, self.table, self.log
        views = (d.qpos, d.qvel, d.act, d.ctrl, d.sensordata, self.time_view, d.warning.number)
        m_addr, d_addr = m._address, d._address
        kernel = mj.mj_vehicle
        kernel(veh, table, self.noise.data, log, 0, *views, 0, 0)  # load before the clock starts
        return self._stepper(per_period, lambda k_end: kernel(
            veh, table, self.noise.data, log, k_end, *views, m_addr, d_addr))

    def _stepper(self, per_period: bool,
                 call: Callable[[int], int]) -> Callable[[], str | None]:
        """A step function: run the kernel ``call(k_end)`` one chunk further, refilling noise."""
        ls = self.veh[vl.V_LS:vl.V_LS + vl.LS_SIZE]
        ss = self.veh[vl.V_SS:vl.V_SS + vs.SS_SIZE]
        chunk = 1 if per_period else max(1, round(CHUNK_S * self.ctrl_rate))

        def step() -> str | None:
            k_end = min(int(ls[vl.LS_K]) + chunk, self.n_ctrl)
            while True:
                status = call(k_end)
                if status == vl.ST_NEED_NOISE:
                    self.noise.refill(ss)
                    continue
                if status == vl.ST_WARNING:
                    self._sync_plant()
                    return self.plant._warning_text()
                return None

        return step

    def _sync_plant(self) -> None:
        """Bring the plant object to the kernel's state (for ``on_step`` and the caller)."""
        veh, plant = self.veh, self.plant
        unpack_truth(veh[vl.V_TR:vl.V_TR + vp.TS_SIZE], plant.state)
        if isinstance(plant, ReferencePlant):
            ps = veh[vl.V_PS:vl.V_PS + vp.PS_SIZE]
            plant.x[:] = ps[vp.PS_X:vp.PS_X + 13]
            plant.motors.omega[:] = ps[vp.PS_OMEGA:vp.PS_OMEGA + 8]
            plant.servo.angle = float(ps[vp.PS_TILT])
            plant.plate.position = float(ps[vp.PS_PLATE])
        else:
            ms = veh[vl.V_MS:vl.V_MS + vl.MS_SIZE]
            plant._tilt_cmd, plant._plate_cmd = float(ms[vl.MS_TILT]), float(ms[vl.MS_PLATE])
