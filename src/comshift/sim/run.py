"""One closed-loop run: a scenario's phases, the controller at its rate over a plant at its own.

:func:`run` packs the setup into one vehicle row (:func:`pack_vehicle`), advances it in chunks of
:data:`CHUNK_S` through the kernels of :mod:`comshift.sim.loop` (reference plant) or
:mod:`comshift.sim.mujoco_loop` (MuJoCo), hands the steps that need the bounded allocator to
SciPy, then builds the log, the summary and the wrench observer's estimate. A plug-in controller
or allocator that fails (raises, calls ``sys.exit``, returns the wrong shape) ends the run with
outcome ``plugin_error`` and the log so far (:class:`PluginError`). The controller sees
only the sensors' estimate; the plant and the controller hold separate parameter copies. Ctrl-C
(or SIGTERM under the CLI) keeps the log so far (outcome ``interrupted``); later signals wait
until the result is built (:mod:`comshift.sim.interrupts`).

The data flow: scenario -> :func:`~comshift.sim.setup.resolve` (setup) -> :func:`pack_vehicle`
(packed rows) -> loop kernels -> log (:mod:`comshift.sim.log`) -> summary
(:mod:`comshift.sim.summary`) -> report.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.control import law
from comshift.control.allocation import bounded_lambda, plugin_lambda
from comshift.control.types import ESTIMATE, REFERENCE, Mode, estimate_of
from comshift.errors import ComshiftInputError, PluginError
from comshift.model.wrench import WrenchMap
from comshift.params import with_overrides
from comshift.sim import interrupts
from comshift.sim import loop as lp
from comshift.sim import sensors as sn
from comshift.sim.background import BackgroundImports
from comshift.sim.faults import FaultInjector, max_extra_mocap_latency_s
from comshift.sim.faults import record as record_faults
from comshift.sim.faults import schedule as schedule_faults
from comshift.sim.log import LOG, frame, new_log
from comshift.sim.outcomes import OC_COMPLETE, OUTCOMES, Outcome, advice
from comshift.sim.phases import PhasePlan, pack_plans, plan_phases, wall_of
from comshift.sim.setup import RunSetup, check_setup, contact_params, initial_state
from comshift.sim.state import TRUTH, TrueState
from comshift.sim.summary import RunResult, summarize

#: Simulated time per kernel call [s] (Ctrl-C and the progress bar act between calls: about
#: 20 ms of wall time on MuJoCo, 2 ms on the reference plant). Not shorter: each return to
#: Python waits for the GIL while :mod:`comshift.sim.background` imports beside the loop.
CHUNK_S = 2.0

V = lp.V


@dataclass
class Vehicle:
    """One run packed for the loop kernels (see :func:`pack_vehicle`).

    Attributes:
        setup: the run's setup.
        row: the vehicle row (:data:`comshift.sim.loop.VEHICLE` then the sensor rows).
        plans: the phases.
        table: (n_phases, PLAN.size) the packed phases.
        n_ctrl: control steps of the run.
        rate: control rate [Hz].
        n_sub: physics steps per control step.
        rng: the sensor noise generator (undrawn).
        plant: the MuJoCo plant (model and data the kernel steps), or None on the reference.
        wmap: the controller's wrench map, for the bounded allocator (None with ``pinv``).
        controller: the plug-in controller of the run, or None (the compiled law).
        allocator: the plug-in allocator of the run, or None.
    """

    setup: RunSetup
    row: np.ndarray
    plans: list[PhasePlan]
    table: np.ndarray
    n_ctrl: int
    rate: float
    n_sub: int
    rng: np.random.Generator
    plant: Any
    wmap: WrenchMap | None
    controller: Any = None
    allocator: Any = None

    def part(self, name: str, size: int) -> np.ndarray:
        """A view of the vehicle row's block ``name`` (of :data:`comshift.sim.loop.VEHICLE`)."""
        off = lp.VEHICLE.offset(name)
        return self.row[off:off + size]

    @property
    def truth(self) -> TrueState:
        """The true state, a view of the vehicle row."""
        return TrueState(self.part("tr", TRUTH.size))

    def fix_allocation(self) -> None:
        """Finish a step the kernel handed to Python, in the output row.

        With a plug-in controller: its step replaces the compiled law's output (every step).
        Else the allocation is replaced: the plug-in allocator's or the bounded solver's (one
        step in SciPy).
        """
        cc, co = self.part("cc", law.CONFIG.size), self.part("co", law.OUTPUT.size)
        o = law.O
        if self.controller is not None:
            co[:] = 0.0
            name = f"controller {self.setup.controller_name}"
            try:
                self.controller.step_rows(self.part("est", ESTIMATE.size),
                                          self.part("ref", REFERENCE.size), co)
            except (Exception, SystemExit) as exc:
                raise plugin_failure(name, "step_rows", exc) from None
            co[law.O.needs_bounded] = 0.0
            return
        a = float(co[o.tilt_cmd])
        wrench = co[o.wrench_des_B:o.wrench_des_B + 6]
        lam_max = float(cc[law.C.lambda_max])
        if self.allocator is not None:
            try:
                lam = plugin_lambda(self.allocator, lam_max, a, wrench)
            except (Exception, SystemExit) as exc:
                raise plugin_failure(f"allocator {self.setup.allocator_name}", "allocate",
                                     exc) from None
        else:
            assert self.wmap is not None
            lam = bounded_lambda(self.wmap, lam_max, a, wrench)
        co[o.lambda_cmd:o.lambda_cmd + 8] = lam
        co[o.omega:o.omega + 8] = np.sqrt(lam)
        law.allocation_residual(cc, a, wrench, co[o.lambda_cmd:o.lambda_cmd + 8],
                                co[o.wrench_residual_B:o.wrench_residual_B + 6],
                                self.part("cs", law.STATE.size)[law.S.scratch:])
        co[o.needs_bounded] = 0.0


def control_rate(setup: RunSetup) -> tuple[float, int]:
    """(control rate [Hz], physics steps per control step) of a setup.

    Raises:
        ComshiftInputError: the physics rate is not an integer multiple of the control rate.
    """
    scn = setup.scenario
    rate = scn.control_rate_hz or setup.controller_params.control.rate_hz
    ratio = scn.physics_rate_hz / rate
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ComshiftInputError(
            f"physics_rate_hz = {scn.physics_rate_hz} must be an integer multiple of the control "
            f"rate {rate} Hz"
        )
    return rate, round(ratio)


def pack_vehicle(setup: RunSetup, *, record: bool = True) -> Vehicle:
    """Pack a setup into one vehicle row at the scenario's initial state.

    Args:
        setup: from :func:`~comshift.sim.setup.resolve`.
        record: write log rows.

    Raises:
        ComshiftInputError: rates that do not divide, or sensor settings the loop rejects.
    """
    from comshift.sim.mujoco_plant import MujocoPlant, mujoco_config
    from comshift.sim.reference import reference_config, reference_state

    setup = check_setup(setup, "pack_vehicle")
    scn = setup.scenario
    rate, n_sub = control_rate(setup)
    dt = 1.0 / scn.physics_rate_hz
    cparams = setup.controller_params
    if scn.control_rate_hz is not None and scn.control_rate_hz != cparams.control.rate_hz:
        cparams = with_overrides(cparams, {"control.rate_hz": scn.control_rate_hz})
    plans = plan_phases(scn, setup.plant_params.tip_x_m)
    n_ctrl = round(scn.duration_s * rate)
    try:
        sc = sn.sensor_config(setup.plant_params, scn.sensors == "ideal",
                              max_extra_mocap_latency_s(scn))
    except ValueError as exc:
        raise ComshiftInputError(f"sensors: {exc}") from None
    ss = sn.sensor_state(sc)
    row = np.zeros(lp.vehicle_size(ss.size))
    row[lp.V_SC:lp.V_SS] = sc
    row[lp.V_SS:] = ss
    plugin = setup.controller is not None or setup.allocator is not None
    veh = Vehicle(setup, row, plans, pack_plans(plans), n_ctrl, rate, n_sub,
                  np.random.default_rng(setup.seed), None,
                  WrenchMap(cparams) if scn.allocator == "bounded" else None)
    lp.LOOP_CONFIG.pack(veh.part("lc", lp.LOOP_CONFIG.size), rate=rate, n_sub=n_sub,
                        n_ctrl=n_ctrl, record=record)
    cc = veh.part("cc", law.CONFIG.size)
    cc[:] = law.config(cparams, bounded=scn.allocator == "bounded" or plugin,
                       plate_requires_contact=scn.plate_requires_contact)
    if setup.controller is not None:
        veh.controller = _plugin(setup.controller, setup.controller_name, cparams,
                                 plate_requires_contact=scn.plate_requires_contact)
        cc[law.C.box_tol] = -np.inf  # every finite step is handed to Python (fix_allocation)
    elif setup.allocator is not None:
        veh.allocator = _plugin(setup.allocator, setup.allocator_name, cparams)
    pp = contact_params(setup)
    init = initial_state(setup)
    wall = wall_of(scn) if scn.wall.enabled else None
    tr = veh.part("tr", TRUTH.size)
    if setup.engine == "mujoco":
        plant = MujocoPlant(pp, dt, init, wall)
        veh.part("mc", lp.MJ_CONFIG.size)[:] = mujoco_config(plant)
        veh.part("ms", lp.MJ_STATE.size)[:] = plant.actuator_row
        tr[:] = plant.state.row
        plant.state = TrueState(tr)  # the kernel writes the plant's state in place
        veh.plant = plant
    else:
        from comshift.sim.reference import plant_truth

        pc = veh.part("pc", lp.PLANT_CONFIG.size)
        c = pp.contact
        pc[:] = reference_config(pp, dt, wall, stiffness_n_m=c.stiffness_n_m,
                                 damping_ns_m=c.damping_ns_m, friction=c.friction,
                                 v_eps_m_s=scn.wall.friction_v_eps_m_s)
        ps = veh.part("ps", lp.PLANT_STATE.size)
        ps[:] = reference_state(pp, init)
        plant_truth(pc, ps, tr, True, veh.part("pw", lp.PLANT_WORK.size))
    est = veh.part("est", ESTIMATE.size)
    sn.sensors_estimate(row[lp.V_SC:lp.V_SS], row[lp.V_SS:], tr, est)
    law.reset_state(veh.part("cs", law.STATE.size), veh.part("cc", law.CONFIG.size),
                    plans[0].mode is Mode.INTERACTION, float(est[ESTIMATE.ix.plate_l]))
    if veh.controller is not None:
        try:
            veh.controller.reset(estimate_of(est), plans[0].mode)
        except PluginError:  # already names the plug-in and its method
            raise
        except (Exception, SystemExit) as exc:
            raise ComshiftInputError(f"plug-in {setup.controller_name}: reset failed "
                                     f"({_plugin_text(exc)})") from None
    return veh


def plugin_failure(name: str, call: str, what: BaseException | str) -> PluginError:
    """The :class:`~comshift.errors.PluginError` of a plug-in that failed during a run.

    It raised, called ``sys.exit`` or returned the wrong shape: :func:`run` ends the run there
    with outcome ``plugin_error`` and keeps the log so far. An error that already is a
    PluginError (the guard of :mod:`comshift.control.controller` names the plug-in and the
    method) is kept as it is.

    Args:
        name: ``controller module:Class`` or ``allocator module:Class``.
        call: the method that failed (``step_rows``, ``allocate``).
        what: the exception it raised, or a description of what it returned.
    """
    if isinstance(what, PluginError):
        return what
    return PluginError(f"{name}: {call} {_plugin_text(what)}")


#: Longest text of a plug-in's error kept in a summary.
PLUGIN_TEXT_MAX = 300


def _plugin_text(what: BaseException | str) -> str:
    """What a plug-in did wrong, as one bounded line (its exception's type and message)."""
    if isinstance(what, SystemExit):
        text = f"called sys.exit({what.code!r})"
    elif isinstance(what, BaseException):
        text = f"raised {type(what).__name__}: {what}"
    else:
        text = what
    text = " ".join(str(text).split())
    return text if len(text) <= PLUGIN_TEXT_MAX else text[:PLUGIN_TEXT_MAX - 3] + "..."


def _plugin(factory: Any, name: str, params: Any, **options: Any) -> Any:
    """Build a plug-in for one run; a failing constructor is an input error naming it."""
    try:
        return factory(params, **options)
    except ComshiftInputError:
        raise
    except (Exception, SystemExit) as exc:
        raise ComshiftInputError(f"plug-in {name}: construction failed "
                                 f"({_plugin_text(exc)})") from None


class _Noise:
    """Standard normals of the sensors' generator, drawn in blocks, read by a kernel's cursor."""

    def __init__(self, rng: np.random.Generator, block: int) -> None:
        self.rng = rng
        self.block = block
        self.data = rng.standard_normal(block)

    def refill(self, ss: np.ndarray) -> None:
        """Keep the unread numbers, draw a new block behind them, reset the cursor."""
        cur = sn.noise_cursor(ss)
        self.data = np.concatenate([self.data[cur:], self.rng.standard_normal(self.block)])
        sn.reset_noise_cursor(ss)


def _kernel(veh: Vehicle, noise: _Noise, log: np.ndarray) -> Callable[[int], int]:
    """The engine's kernel as ``call(k_end) -> status``, loaded (or compiled) now."""
    if veh.plant is None:
        kernel = lp.reference_vehicle
        kernel(veh.row, veh.table, noise.data, log, 0)
        return lambda k_end: kernel(veh.row, veh.table, noise.data, log, k_end)
    from comshift.sim.mujoco_loop import mujoco_vehicle

    m, d = veh.plant.model, veh.plant.data
    views = (d.qpos, d.qvel, d.act, d.ctrl, d.sensordata, d.warning.number)
    mujoco_vehicle(veh.row, veh.table, noise.data, log, 0, *views, 0, 0)
    return lambda k_end: mujoco_vehicle(veh.row, veh.table, noise.data, log, k_end, *views,
                                        m._address, d._address)


def stepper(veh: Vehicle, log: np.ndarray, chunk: int) -> Callable[[int], int]:
    """The engine's kernel for one vehicle as ``advance(k_end) -> status``, loaded now.

    ``advance`` runs the vehicle to control step ``k_end`` (or its stop), refilling the sensor
    noise from ``veh.rng`` and handing the steps that need it to the bounded allocator, and
    returns :data:`comshift.sim.loop.ST_OK` or :data:`comshift.sim.loop.ST_WARNING` (MuJoCo
    raised a warning). :func:`run` and the environments of :mod:`comshift.envs` drive a vehicle
    through it.

    Args:
        veh: from :func:`pack_vehicle`.
        log: (n_ctrl, LOG.size) log (or (1, LOG.size) when the vehicle does not record).
        chunk: control steps per call the noise buffer is sized for.
    """
    noise = _Noise(veh.rng, 2 * chunk * veh.n_sub * sn.NOISE_PER_STEP)
    call = _kernel(veh, noise, log)
    ss = veh.row[lp.V_SS:]
    ls = veh.part("ls", lp.LOOP_STATE.size)
    # the scenario's faults start and end at control-period boundaries (comshift.sim.faults)
    faults = FaultInjector(veh) if veh.setup.scenario.faults else None
    if faults is not None:
        faults.apply(int(ls[lp.LS.k]))

    def advance(k_end: int) -> int:
        while True:
            stop = k_end if faults is None else faults.stop(int(ls[lp.LS.k]), k_end)
            status = call(stop)
            while status != lp.ST_OK and status != lp.ST_WARNING:
                if status == lp.ST_NEED_NOISE:
                    noise.refill(ss)
                else:
                    veh.fix_allocation()
                status = call(stop)
            if faults is None:
                return status
            faults.apply(int(ls[lp.LS.k]))
            if status == lp.ST_WARNING or ls[lp.LS.done] != 0.0 or ls[lp.LS.k] >= k_end:
                return status

    return advance


def run(
    setup: RunSetup,
    *,
    progress: bool = False,
    on_step: Callable[[Any, float], None] | None = None,
    observer: bool = True,
    preload: Sequence[str] = (),
) -> RunResult:
    """Run a scenario in closed loop.

    Args:
        setup: from :func:`~comshift.sim.setup.resolve`.
        progress: show a progress bar on stderr (after 2 s of wall time).
        on_step: optional callback ``(plant, t)`` after each control step (viewer, video); the
            plant is the MuJoCo plant, or an object with the true ``state`` on the reference.
        observer: add the wrench observer's estimate to the log and the summary
            (:func:`comshift.sim.summary.attach_observer`).
        preload: modules the caller needs after the run (a file writer, a plotting library),
            imported in a thread while the loop runs (:mod:`comshift.sim.background`); pandas
            and the observer always are.

    Returns:
        The log (one row per control step, columns :data:`comshift.sim.log.COLUMNS`), the
        summary and the setup.

    Raises:
        ComshiftInputError: ``setup`` is not a RunSetup, or its rates or sensors do not fit.
    """
    veh = pack_vehicle(check_setup(setup, "run"))
    log = new_log(veh.n_ctrl)
    chunk = 1 if on_step is not None else max(1, round(CHUNK_S * veh.rate))
    advance = stepper(veh, log, chunk)
    ls = veh.part("ls", lp.LOOP_STATE.size)
    LS = lp.LS
    bar = _progress(veh.n_ctrl, setup.scenario.name, progress)
    warning: str | None = None
    interrupted = False
    failure: PluginError | None = None
    shown = _Shown(veh) if on_step is not None else None
    wall_t0 = time.perf_counter()
    # the loop releases the GIL: what comes after it is imported meanwhile
    with BackgroundImports(("pandas", "comshift.estimation.observer", *preload)):
        try:
            while ls[LS.done] == 0.0 and ls[LS.k] < veh.n_ctrl:
                if interrupts.stop_requested():  # stopped earlier in this command: stop here too
                    raise KeyboardInterrupt
                k0 = int(ls[LS.k])
                k_end = min(k0 + chunk, veh.n_ctrl)
                status = advance(k_end)
                if bar is not None:
                    bar.update(int(ls[LS.k]) - k0)
                if status == lp.ST_WARNING:
                    warning = veh.plant.warning_text()
                    break
                if on_step is not None and not OUTCOMES[int(ls[LS.outcome])].terminal:
                    on_step(veh.plant if veh.plant is not None else shown,
                            (int(ls[LS.k]) - 1) / veh.rate)
        except KeyboardInterrupt:
            interrupted = True
        except PluginError as exc:  # the user's code failed: the log so far is the result
            failure = exc
        finally:
            if bar is not None:
                bar.close()
    wall = time.perf_counter() - wall_t0
    with interrupts.saving():  # a second Ctrl-C (or SIGTERM) must not lose the partial run
        result = _result(veh, log, ls, wall, warning, interrupted, observer, failure)
        if setup.scenario.faults:
            record_faults(result, schedule_faults(setup.scenario), veh.rate)
        return result


@dataclass
class _Shown:
    """What ``on_step`` gets on the reference plant: the engine and the true state."""

    veh: Vehicle
    engine: str = "reference"

    @property
    def state(self) -> TrueState:
        return self.veh.truth


def _result(veh: Vehicle, log: np.ndarray, ls: np.ndarray, wall: float, warning: str | None,
            interrupted: bool, observer: bool,
            failure: PluginError | None = None) -> RunResult:
    """The log, the outcome and the summary of a finished (or stopped) vehicle."""
    LS = lp.LS
    rows = int(ls[LS.rows])
    code = int(ls[LS.outcome])
    outcome = OUTCOMES[code]
    t_event: float | None = None if code == OC_COMPLETE else float(ls[LS.t_event])
    detail = ""
    if outcome in (Outcome.CONTACT_LOST, Outcome.SATURATED):
        detail = advice(outcome) + f" (phase '{veh.plans[int(ls[LS.event_phase])].spec.name}')"
    t_now = float(veh.truth.t)
    if warning is not None:
        outcome, t_event, detail = Outcome.PHYSICS_WARNING, t_now, advice(
            Outcome.PHYSICS_WARNING, warning)
    if failure is not None:
        outcome, t_event = Outcome.PLUGIN_ERROR, t_now
        detail = advice(Outcome.PLUGIN_ERROR, f"{failure} at t = {t_now:.3f} s")
    if interrupted:
        outcome, t_event, detail = Outcome.INTERRUPTED, t_now, advice(Outcome.INTERRUPTED)
    df = frame(log[:rows])
    summary = summarize(df, veh.plans, veh.setup, outcome=outcome, detail=detail,
                        t_event=t_event, wall_time_s=wall, sim_time_s=rows / veh.rate)
    result = RunResult(df, summary, veh.setup)
    if observer:
        from comshift.sim.summary import attach_observer

        result = attach_observer(result)
    return result


def _progress(total: int, name: str, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"simulate {name}", unit="step", delay=2.0, leave=False)


__all__ = ["CHUNK_S", "LOG", "PluginError", "Vehicle", "control_rate", "pack_vehicle", "run",
           "stepper"]
