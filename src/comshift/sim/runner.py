"""Closed-loop runner: a scenario's phases, the controller at its rate over a plant at its own.

The controller sees an :class:`~comshift.control.types.Estimate` built by the sensor model; the
plant and the controller hold separate parameter copies. One row is logged per control step.

:func:`run` has two implementations of its loop with the same log, summary and outcomes. The plain
one (``fast=False``) calls the plant, sensor and controller objects step by step and is the
reference. The fast one (the default) runs the same loop in the compiled kernels of
:mod:`comshift.vec` (:class:`comshift.vec.run.FastLoop`), a chunk of control periods per call on
either plant (on MuJoCo, ``mj_step`` is called from the kernel and the wall's force on the tip is
read from a contact sensor of the compiled model). It is used where the kernels cover the setup
(the ``pinv`` allocator); otherwise, or with ``fast=False``, the plain loop runs.
"""

from __future__ import annotations

import enum
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from comshift.control.controller import Controller
from comshift.control.types import Estimate, Mode, Reference
from comshift.errors import ComshiftInputError
from comshift.model.rotations import R_to_quat, R_to_rpy, rpy_to_R
from comshift.model.wrench import hover_speeds
from comshift.params import PlatformParams, load_params, with_overrides
from comshift.scenarios.schema import PhaseSpec, Scenario
from comshift.sim.contact import Wall, WallContact
from comshift.sim.reference import InitialState, ReferencePlant, TrueState
from comshift.sim.sensors import Readings, SensorSuite

if TYPE_CHECKING:
    from comshift.sim.mujoco_plant import MujocoPlant

    Plant = ReferencePlant | MujocoPlant

F64 = NDArray[np.float64]
ENGINES = ("mujoco", "reference")


class Outcome(enum.Enum):
    """How a run ended, with a message a person can act on."""

    COMPLETE = "complete"
    DIVERGED = "diverged"
    NON_FINITE = "non_finite_state"
    CONTACT_LOST = "contact_lost"
    SATURATED = "saturated"
    FLIPPED = "flipped"
    PHYSICS_WARNING = "physics_warning"
    INTERRUPTED = "interrupted"

    @property
    def terminal(self) -> bool:
        """Whether the run stops at this event."""
        return self in (Outcome.DIVERGED, Outcome.NON_FINITE, Outcome.FLIPPED,
                        Outcome.PHYSICS_WARNING, Outcome.INTERRUPTED)


ADVICE = {
    Outcome.COMPLETE: "run completed",
    Outcome.DIVERGED: (
        "position error exceeded {lim} m: the controller lost the vehicle; check gains, "
        "controller/plant parameter differences and set points"
    ),
    Outcome.NON_FINITE: (
        "the state became non-finite: the integration blew up; lower the physics step or soften "
        "the contact (wall.stiffness_n_m)"
    ),
    Outcome.CONTACT_LOST: (
        "the tip left the wall for more than {lim} s while pushing: push depth too small, "
        "friction too low or the push bounced"
    ),
    Outcome.SATURATED: (
        "rotors stayed saturated for more than {lim} s: the demand exceeds the thrust limits; "
        "lower dp or raise rotor.omega_max_rad_s"
    ),
    Outcome.FLIPPED: (
        "the vehicle tilted beyond {lim} deg: likely an over-displaced CoM or an unstable push"
    ),
    Outcome.PHYSICS_WARNING: (
        "the physics engine reported a warning ({lim}): the simulation became unreliable; lower "
        "the physics step or soften the contact"
    ),
    Outcome.INTERRUPTED: "interrupted by the user; the log up to this point was kept",
}

#: Limits of the outcome monitor.
DIVERGE_M = 3.0
FLIP_DEG = 60.0
CONTACT_LOST_S = 0.5
SATURATED_S = 1.0


# -------------------------------------------------------------------------------------------
# Set points
# -------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class PhasePlan:
    """A phase resolved to absolute set points: start values ramp to end values over ramp_s."""

    spec: PhaseSpec
    t_start: float
    t_end: float
    mode: Mode
    p_start: F64
    p_end: F64
    pitch_start: float
    pitch_end: float
    yaw_start: float
    yaw_end: float
    plate_target: float
    plate_speed: float | None
    dp: float | None

    def reference(self, t: float) -> Reference:
        """The controller reference at time ``t`` within this phase."""
        ramp = self.spec.ramp_s
        s = 1.0 if ramp <= 0.0 else min(max((t - self.t_start) / ramp, 0.0), 1.0)
        return Reference(
            mode=self.mode,
            p_WD=self.p_start + s * (self.p_end - self.p_start),
            yaw_rad=self.yaw_start + s * (self.yaw_end - self.yaw_start),
            pitch_rad=self.pitch_start + s * (self.pitch_end - self.pitch_start),
            plate_target_m=self.plate_target,
            plate_speed_m_s=self.plate_speed,
        )


def wall_of(scn: Scenario) -> Wall:
    """The scenario's wall as a :class:`Wall`."""
    w = scn.wall
    return Wall(p_W0=(w.x_m, w.y_m, 0.0), yaw_rad=math.radians(w.yaw_deg))


def plan_phases(scn: Scenario, tip_x_m: float) -> list[PhasePlan]:
    """Resolve every phase to absolute set points (dp measured at the tip, CONVENTIONS)."""
    wall = wall_of(scn)
    n, p0 = wall.n_W, np.array(wall.p_W0)
    p = np.array(scn.initial.p_WB_m, dtype=float)
    pitch = math.radians(scn.initial.rpy_deg[1])
    yaw = math.radians(scn.initial.rpy_deg[2])
    plate = scn.initial.plate_l_m
    dp: float | None = None
    plans, t = [], 0.0
    for ph in scn.phases:
        p_end = np.array(ph.position_m, dtype=float) if ph.position_m is not None else p.copy()
        yaw_end = math.radians(ph.yaw_deg) if ph.yaw_deg is not None else yaw
        pitch_end = math.radians(ph.pitch_deg) if ph.pitch_deg is not None else pitch
        if ph.dp_m is not None or ph.position_m is not None:  # else the depth carries over
            dp = ph.dp_m
        if ph.dp_m is not None:
            b1 = np.array([math.cos(yaw_end), math.sin(yaw_end), 0.0])
            p_dp = p0 - ph.dp_m * n - tip_x_m * b1
            p_end = p_end + float(n @ (p_dp - p_end)) * n
        plate = ph.plate_target_m if ph.plate_target_m is not None else plate
        plans.append(
            PhasePlan(
                spec=ph, t_start=t, t_end=t + ph.duration_s, mode=Mode(ph.mode),
                p_start=p, p_end=p_end, pitch_start=pitch, pitch_end=pitch_end,
                yaw_start=yaw, yaw_end=yaw_end, plate_target=plate,
                plate_speed=ph.plate_speed_m_s, dp=dp,
            )
        )
        p, pitch, yaw, t = p_end, pitch_end, yaw_end, t + ph.duration_s
    return plans


# -------------------------------------------------------------------------------------------
# Setup
# -------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class RunSetup:
    """Everything a run needs, resolved: the two parameter copies, the scenario, the engine."""

    scenario: Scenario
    plant_params: PlatformParams
    controller_params: PlatformParams
    engine: str
    seed: int


def resolve(
    scenario: Scenario,
    *,
    params_file: str | Path | None = None,
    param_sets: Mapping[str, Any] | None = None,
    engine: str = "mujoco",
    seed: int | None = None,
) -> RunSetup:
    """Build the plant's and the controller's parameter copies for a scenario.

    Order: default, ``params_file``, scenario ``params`` (both copies), scenario ``plant`` or
    ``controller`` (one copy), then ``param_sets`` (dotted keys ``params.X``, ``plant.X`` or
    ``controller.X``).
    """
    if engine not in ENGINES:
        raise ComshiftInputError(f"--engine {engine}: choose one of {', '.join(ENGINES)}")
    both, plant, ctrl = dict(scenario.params), dict(scenario.plant), dict(scenario.controller)
    for key, value in (param_sets or {}).items():
        head, _, rest = key.partition(".")
        target = {"params": both, "plant": plant, "controller": ctrl}.get(head)
        if target is None or not rest:
            raise ComshiftInputError(
                f"override '{key}': parameter keys start with params., plant. or controller."
            )
        target[rest] = value
    plant_params = load_params(params_file, {**both, **plant})
    ctrl_params = load_params(params_file, {**both, **ctrl})
    return RunSetup(scenario, plant_params, ctrl_params, engine,
                    scenario.seed if seed is None else seed)


def contact_params(setup: RunSetup) -> PlatformParams:
    """The plant's parameters with the scenario's wall contact values folded in."""
    w, pp = setup.scenario.wall, setup.plant_params
    over = {f"contact.{k}": v for k, v in (("stiffness_n_m", w.stiffness_n_m),
                                           ("damping_ns_m", w.damping_ns_m),
                                           ("friction", w.friction)) if v is not None}
    return with_overrides(pp, over) if over else pp


def make_plant(setup: RunSetup, dt: float) -> Plant:
    """The plant of ``setup.engine``, initialised from the scenario."""
    scn = setup.scenario
    pp = contact_params(setup)
    ini = scn.initial
    R0 = rpy_to_R(*np.radians(ini.rpy_deg))
    omega0 = hover_speeds(pp, ini.plate_l_m) if ini.hover else np.zeros(8)
    init = InitialState(
        p_WB=tuple(ini.p_WB_m), q_WB=tuple(R_to_quat(R0)), v_WB_W=tuple(ini.v_WB_W_m_s),
        plate_l_m=ini.plate_l_m, omega=tuple(omega0),
    )
    wall = wall_of(scn) if scn.wall.enabled else None
    if setup.engine == "mujoco":
        from comshift.sim.mujoco_plant import MujocoPlant

        return MujocoPlant(pp, dt, init, wall)
    contact = None
    if wall is not None:
        c = pp.contact
        contact = WallContact(wall, stiffness_n_m=c.stiffness_n_m, damping_ns_m=c.damping_ns_m,
                              friction=c.friction, v_eps_m_s=scn.wall.friction_v_eps_m_s)
    return ReferencePlant(pp, dt, init, contact)


# -------------------------------------------------------------------------------------------
# Log
# -------------------------------------------------------------------------------------------
def log_columns() -> list[str]:
    """Names of the log columns (frame and unit in each name), in order."""
    xyz = ("x", "y", "z")
    rpy = ("roll", "pitch", "yaw")
    cols = ["t_s", "phase_index", "mode_interaction"]
    cols += [f"p_WB_W_{a}_m" for a in xyz] + [f"v_WB_W_{a}_m_s" for a in xyz]
    cols += [f"rpy_WB_{a}_rad" for a in rpy] + [f"w_WB_B_{a}_rad_s" for a in xyz]
    cols += [f"p_WD_W_{a}_m" for a in xyz] + [f"rpy_WD_{a}_rad" for a in rpy]
    cols += ["dp_m", "tilt_rad", "tilt_cmd_rad", "plate_l_m", "plate_cmd_m", "plate_target_m"]
    cols += [f"omega_{i}_rad_s" for i in range(1, 9)]
    cols += [f"omega_cmd_{i}_rad_s" for i in range(1, 9)]
    cols += [f"f_C_W_{a}_N" for a in xyz] + ["f_n_N", "in_contact"]
    cols += [f"F_des_W_{a}_N" for a in xyz] + [f"F_des_B_{a}_N" for a in xyz]
    cols += [f"Gamma_des_B_{a}_Nm" for a in xyz] + [f"e_R_{a}_rad" for a in xyz]
    cols += [f"wrench_residual_{k}" for k in ("Fx_N", "Fy_N", "Fz_N", "Mx_Nm", "My_Nm", "Mz_Nm")]
    cols += ["rotor_saturated", "tilt_saturated", "plate_blocked", "att_err_rad"]
    # what the vehicle measured (the controller's estimate and raw readings)
    cols += [f"est_p_WB_W_{a}_m" for a in xyz] + [f"est_v_WB_W_{a}_m_s" for a in xyz]
    cols += [f"est_rpy_WB_{a}_rad" for a in rpy] + [f"est_w_WB_B_{a}_rad_s" for a in xyz]
    cols += [f"meas_omega_{i}_rad_s" for i in range(1, 9)]
    cols += ["meas_tilt_rad", "meas_plate_l_m", "est_in_contact"]
    return cols


COLUMNS = log_columns()
COL = {c: i for i, c in enumerate(COLUMNS)}


def _att_err(R: F64, R_D: F64) -> float:
    """Geodesic angle between R and R_D [rad]."""
    c = 0.5 * (float(np.trace(R_D.T @ R)) - 1.0)
    return math.acos(min(max(c, -1.0), 1.0))


# -------------------------------------------------------------------------------------------
# Run
# -------------------------------------------------------------------------------------------
@dataclass
class RunResult:
    """A finished (or stopped) run: its log, summary and the setup that made it."""

    log: pd.DataFrame
    summary: dict[str, Any]
    setup: RunSetup


def run(
    setup: RunSetup,
    *,
    progress: bool = False,
    on_step: Callable[[Any, float], None] | None = None,
    fast: bool = True,
) -> RunResult:
    """Run a scenario in closed loop.

    Args:
        setup: from :func:`resolve`.
        progress: show a progress bar on stderr (after 2 s of wall time).
        on_step: optional callback ``(plant, t)`` after each control step (viewer, video).
        fast: run the loop in the compiled kernels where they cover the setup (same results);
            False runs the plain loop.

    Returns:
        The log (one row per control step, columns :data:`COLUMNS`) and the summary dict.
    """
    scn = setup.scenario
    ctrl_rate = scn.control_rate_hz or setup.controller_params.control.rate_hz
    ratio = scn.physics_rate_hz / ctrl_rate
    if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
        raise ComshiftInputError(
            f"physics_rate_hz = {scn.physics_rate_hz} must be an integer multiple of the control "
            f"rate {ctrl_rate} Hz"
        )
    n_sub = round(ratio)
    dt = 1.0 / scn.physics_rate_hz
    plant = make_plant(setup, dt)
    cparams = setup.controller_params
    if scn.control_rate_hz is not None and scn.control_rate_hz != cparams.control.rate_hz:
        cparams = with_overrides(cparams, {"control.rate_hz": scn.control_rate_hz})
    controller = Controller(cparams, allocator=scn.allocator,
                            plate_requires_contact=scn.plate_requires_contact)
    plans = plan_phases(scn, setup.plant_params.tip_x_m)
    n_ctrl = round(scn.duration_s * ctrl_rate)
    log = np.full((n_ctrl, len(COLUMNS)), np.nan)
    state = plant.state
    sensors = SensorSuite(setup.plant_params, setup.seed, ideal=scn.sensors == "ideal")
    controller.reset(sensors.estimate(state), mode=plans[0].mode)
    if fast and controller.fast and scn.allocator == "pinv":
        from comshift.vec.run import FastLoop  # Numba is there: the controller uses it

        loop = FastLoop.create(setup, plant, controller, sensors, plans, n_ctrl,
                                         ctrl_rate, n_sub)
        if loop is not None:
            return loop.run(progress=progress, on_step=on_step)

    outcome, detail, t_event = Outcome.COMPLETE, "", None
    lost_since: float | None = None
    sat_since: float | None = None
    bar = _progress(n_ctrl, scn.name, progress)
    wall_t0 = time.perf_counter()
    k_plan = 0
    rows = 0
    try:
        for k in range(n_ctrl):
            t = k / ctrl_rate
            while k_plan < len(plans) - 1 and t >= plans[k_plan].t_end - 1e-12:
                k_plan += 1
            plan = plans[k_plan]
            ref = plan.reference(t)
            est = sensors.estimate(state)
            cmd, diag = controller.step(t, est, ref)
            _log_row(log[k], t, k_plan, plan, ref, state, cmd, diag)
            _log_measured(log[k], est, sensors.readings(state))
            rows = k + 1
            for _ in range(n_sub):
                state = plant.step(cmd.omega_rad_s, cmd.tilt_rad, cmd.plate_target_m,
                                   ref.plate_speed_m_s)
                sensors.sample(state)
            # ---- outcome monitor -------------------------------------------------------
            event = _terminal_event(state, ref)
            if event is not None:
                outcome, detail, t_event = event, _advice(event), state.t
                break
            pushing = (plan.mode is Mode.INTERACTION and plan.dp is not None and plan.dp > 0
                       and t - plan.t_start > max(plan.spec.ramp_s, 1.0))
            if pushing and not state.in_contact:
                lost_since = t if lost_since is None else lost_since
                if t - lost_since > CONTACT_LOST_S and outcome is Outcome.COMPLETE:
                    outcome, t_event = Outcome.CONTACT_LOST, t
                    detail = _advice(outcome) + f" (phase '{plan.spec.name}')"
            else:
                lost_since = None
            if diag.rotor_saturated:
                sat_since = t if sat_since is None else sat_since
                if t - sat_since > SATURATED_S and outcome is Outcome.COMPLETE:
                    outcome, t_event = Outcome.SATURATED, t
                    detail = _advice(outcome) + f" (phase '{plan.spec.name}')"
            else:
                sat_since = None
            if bar is not None:
                bar.update(1)
            if on_step is not None:
                on_step(plant, t)
    except KeyboardInterrupt:
        outcome, detail, t_event = Outcome.INTERRUPTED, _advice(Outcome.INTERRUPTED), state.t
    except RuntimeError as exc:  # MuJoCo warnings (MujocoError)
        if type(exc).__name__ != "MujocoError":
            raise
        outcome, t_event = Outcome.PHYSICS_WARNING, state.t
        detail = ADVICE[outcome].format(lim=str(exc))
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall_t0
    df = _frame(log[:rows])
    summary = summarize(df, plans, setup, outcome=outcome, detail=detail, t_event=t_event,
                        wall_time_s=wall, sim_time_s=rows / ctrl_rate)
    return RunResult(df, summary, setup)


def _progress(total: int, name: str, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=f"simulate {name}", unit="step", delay=2.0, leave=False)


def _advice(outcome: Outcome) -> str:
    lim = {Outcome.DIVERGED: DIVERGE_M, Outcome.CONTACT_LOST: CONTACT_LOST_S,
           Outcome.SATURATED: SATURATED_S, Outcome.FLIPPED: FLIP_DEG}.get(outcome, "")
    return ADVICE[outcome].format(lim=lim)


def _terminal_event(s: TrueState, ref: Reference) -> Outcome | None:
    if not (np.all(np.isfinite(s.p_WB)) and np.all(np.isfinite(s.R_WB))
            and np.all(np.isfinite(s.v_WB_W)) and np.all(np.isfinite(s.w_WB_B))):
        return Outcome.NON_FINITE
    if s.R_WB[2, 2] < math.cos(math.radians(FLIP_DEG)):
        return Outcome.FLIPPED
    if float(np.linalg.norm(s.p_WB - ref.p_WD)) > DIVERGE_M:
        return Outcome.DIVERGED
    return None


def _log_row(row: F64, t: float, k_plan: int, plan: PhasePlan, ref: Reference, s: TrueState,
             cmd: Any, diag: Any) -> None:
    row[0], row[1], row[2] = t, k_plan, float(plan.mode is Mode.INTERACTION)
    row[3:6] = s.p_WB
    row[6:9] = s.v_WB_W
    row[9:12] = R_to_rpy(s.R_WB)
    row[12:15] = s.w_WB_B
    row[15:18] = ref.p_WD
    row[18:21] = (diag.roll_des_rad, diag.pitch_des_rad, diag.yaw_des_rad)
    row[21] = np.nan if plan.dp is None else plan.dp
    row[22], row[23] = s.tilt_rad, cmd.tilt_rad
    row[24], row[25], row[26] = s.plate_l_m, cmd.plate_target_m, ref.plate_target_m
    row[27:35] = s.omega
    row[35:43] = cmd.omega_rad_s
    row[43:46] = s.f_C_W
    row[46], row[47] = s.f_n_N, float(s.in_contact)
    row[48:51] = diag.F_des_W
    row[51:54] = diag.F_des_B
    row[54:57] = diag.Gamma_des_B
    row[57:60] = diag.e_R
    row[60:66] = diag.wrench_residual_B
    row[66], row[67], row[68] = diag.rotor_saturated, diag.tilt_saturated, diag.plate_blocked
    R_D = rpy_to_R(diag.roll_des_rad, diag.pitch_des_rad, diag.yaw_des_rad)
    row[69] = _att_err(s.R_WB, R_D)


_MEAS0 = COL["est_p_WB_W_x_m"]


def _log_measured(row: F64, est: Estimate, rd: Readings) -> None:
    i = _MEAS0
    row[i:i + 3] = est.p_WB
    row[i + 3:i + 6] = est.v_WB_W
    row[i + 6:i + 9] = R_to_rpy(est.R_WB)
    row[i + 9:i + 12] = est.w_WB_B
    row[i + 12:i + 20] = rd.omega_rad_s
    row[i + 20], row[i + 21], row[i + 22] = rd.tilt_rad, rd.plate_l_m, float(est.in_contact)


def _frame(log: F64) -> pd.DataFrame:
    df = pd.DataFrame(log, columns=COLUMNS)
    for c in ("phase_index",):
        df[c] = df[c].astype(np.int32)
    for c in ("mode_interaction", "in_contact", "rotor_saturated", "tilt_saturated",
              "plate_blocked", "est_in_contact"):
        df[c] = df[c].astype(bool)
    return df


# -------------------------------------------------------------------------------------------
# Summary
# -------------------------------------------------------------------------------------------
def phase_stats(df: pd.DataFrame, plan: PhasePlan, n_W: F64 | None) -> dict[str, Any]:
    """Statistics of one phase over its settled window [t_start + settle, t_end)."""
    t0 = plan.t_start + plan.spec.stats_start_s
    win = df[(df.t_s >= t0 - 1e-9) & (df.t_s < plan.t_end - 1e-9)]
    out: dict[str, Any] = {
        "name": plan.spec.name,
        "t_start_s": plan.t_start,
        "t_end_s": plan.t_end,
        "stats_from_s": t0,
        "mode": plan.mode.value,
        "dp_m": plan.dp,
        "plate_l_m": None,
        "f_contact_mean_N": None,
        "f_contact_std_N": None,
        "f_contact_max_N": None,
        "contact_fraction": None,
        "pos_rmse_m": None,
        "att_rmse_rad": None,
        "saturated_fraction": None,
        "samples": len(win),
    }
    if win.empty:
        return out
    f = win.f_n_N.to_numpy()
    e = win[["p_WB_W_x_m", "p_WB_W_y_m", "p_WB_W_z_m"]].to_numpy() - win[
        ["p_WD_W_x_m", "p_WD_W_y_m", "p_WD_W_z_m"]].to_numpy()
    in_contact = win.in_contact.to_numpy()
    if n_W is not None and plan.mode is Mode.INTERACTION and plan.dp is not None and plan.dp > 0:
        e = e - np.outer(e @ n_W, n_W)  # pushing: the normal offset is intended; tangential only
    out.update(
        plate_l_m=float(win.plate_l_m.mean()),
        f_contact_mean_N=float(f.mean()),
        f_contact_std_N=float(f.std()),
        f_contact_max_N=float(f.max()),
        contact_fraction=float(in_contact.mean()),
        pos_rmse_m=float(np.sqrt(np.mean(np.sum(e * e, axis=1)))),
        att_rmse_rad=float(np.sqrt(np.mean(win.att_err_rad.to_numpy() ** 2))),
        saturated_fraction=float(win.rotor_saturated.to_numpy().mean()),
    )
    return out


def summarize(
    df: pd.DataFrame,
    plans: Sequence[PhasePlan],
    setup: RunSetup,
    *,
    outcome: Outcome,
    detail: str,
    t_event: float | None,
    wall_time_s: float,
    sim_time_s: float,
) -> dict[str, Any]:
    """The run summary (the ``summary.json`` schema)."""
    scn = setup.scenario
    n_W = wall_of(scn).n_W if scn.wall.enabled else None
    return {
        "scenario": scn.name,
        "fast": scn.fast,
        "engine": setup.engine,
        "seed": setup.seed,
        "outcome": outcome.value,
        "outcome_message": detail or _advice(outcome),
        "outcome_time_s": t_event,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s,
        "real_time_factor": sim_time_s / wall_time_s if wall_time_s > 0 else None,
        "stats_window": "each phase from t_start_s + settle_s (default: half its duration) to "
        "t_end_s; pos_rmse_m is tangential only while pushing",
        "phases": [phase_stats(df, p, n_W) for p in plans],
    }


def write_outputs(result: RunResult, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``log.parquet`` and ``summary.json`` to ``out_dir``; returns both paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log_path, sum_path = out / "log.parquet", out / "summary.json"
    result.log.to_parquet(log_path, index=False)
    sum_path.write_text(json.dumps(result.summary, indent=2, allow_nan=False) + "\n")
    return log_path, sum_path
