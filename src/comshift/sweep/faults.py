"""The fault matrix: every fault of a study at every chosen moment of a scenario.

A fault study (``studies/faults.yaml``; ``comshift faults``) names a scenario, the moments (a
phase and an offset into it, or an offset after the first contact of the fault-free run, which
the matrix finds from that run's log before it starts a cell) and the faults
(:mod:`comshift.scenarios.faults`, without their timing). Each cell runs the scenario with one
fault starting at one moment and is compared with
the same scenario run without faults, on the same engine and seed:

* the outcome and when it came (``fail_s`` after the fault for a terminal one);
* what a reader needs first (issue 24): the push force kept (the mean from the fault while the
  vehicle flies, and its share of the fault-free run's), the time until
  the push is lost (the force below half the fault-free run's for a second) and the time until
  the vehicle is lost (a terminal outcome); then the push force lost: the largest shortfall
  against the fault-free run from the fault on (:func:`comshift.sim.faults.fault_metrics`);
* the time to recover: from the fault to the moment from which the force stays within 10 % of
  the fault-free run's;
* whether the flight supervisor (:mod:`comshift.monitor.supervisor`), **replayed on the run's log**
  with what the vehicle measured, raises a failsafe, when, and which. The replay shows what the
  supervisor would have seen and decided; in ``simulate`` it does not act, so the run goes on
  with the paper's controller alone (what it survives without a failsafe).

Cells run in a process pool; one row per cell is written to ``matrix.csv`` and ``matrix.json``
with a table (``matrix.md``) and a figure (``matrix.png``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictFloat, model_validator

from comshift.params.load import read_yaml, validate
from comshift.scenarios.faults import FaultSpec
from comshift.scenarios.load import library_names, load_scenario
from comshift.scenarios.schema import Scenario
from comshift.text import cell_text

_TIMING = ("at_s", "phase", "after_s")


class Moment(BaseModel):
    """When a fault starts.

    ``after_s`` seconds into phase ``phase``, or ``after_contact_s`` seconds after the first
    contact of the fault-free run (found from its log).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    phase: str | None = None
    after_s: Annotated[StrictFloat, Field(ge=0)] = 0.0
    after_contact_s: Annotated[StrictFloat | None, Field(ge=0, le=1e6)] = None

    @model_validator(mode="after")
    def _one_timing(self) -> Moment:
        if (self.phase is None) == (self.after_contact_s is None):
            raise ValueError("give exactly one of phase (with after_s) or after_contact_s")
        if self.after_contact_s is not None and "after_s" in self.model_fields_set:
            raise ValueError("after_s goes with phase, not with after_contact_s")
        return self


class FaultStudy(BaseModel):
    """A fault matrix written down as YAML (module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    title: str = ""
    description: str = ""
    scenario: str
    engine: str = "mujoco"
    seed: Annotated[int, Field(ge=0)] = 0
    moments: Annotated[dict[str, Moment], Field(min_length=1, max_length=20)]
    faults: Annotated[list[dict[str, Any]], Field(min_length=1, max_length=100)]


@dataclass(frozen=True)
class Cell:
    """One run of the matrix: fault ``fault`` (index) at moment ``moment`` (name)."""

    fault: int
    moment: str
    spec: FaultSpec


def load_fault_study(path: str | Path) -> FaultStudy:
    """Read a fault study; a relative scenario path is taken from the study's folder.

    Raises:
        ComshiftInputError: a malformed file, an unknown key, a fault that gives its own
            timing, a moment naming no phase of the scenario (one line).
    """
    from comshift.errors import ComshiftInputError

    p = Path(path)
    study = validate(FaultStudy, read_yaml(p), str(p))
    if study.scenario not in library_names() and not Path(study.scenario).is_absolute():
        study = study.model_copy(update={"scenario": str(p.parent / study.scenario)})
    scn = load_scenario(study.scenario)
    starts = scn.phase_starts_s
    for name, m in study.moments.items():
        if m.phase is not None and m.phase not in starts:
            raise ComshiftInputError(f"{p}: moments.{name}.phase: no phase '{m.phase}' in "
                                     f"scenario {scn.name} (phases: {', '.join(starts)})")
    for i, f in enumerate(study.faults):
        timing = [k for k in _TIMING if k in f]
        if timing:
            raise ComshiftInputError(f"{p}: faults.{i}: {', '.join(timing)}: the matrix sets "
                                     "the start from its moments")
    cells(study, scn, str(p))  # every fault valid at every moment
    return study


def first_contact_s(log: Any) -> float | None:
    """The first control step in contact of a run's log [s], or None (it never touched)."""
    c = log["in_contact"].to_numpy() > 0.5
    return float(log["t_s"].to_numpy()[int(np.argmax(c))]) if c.any() else None


def cells(study: FaultStudy, scn: Scenario, where: str = "fault study",
          t_contact_s: float | None = None) -> list[Cell]:
    """Every (fault, moment) of the study, validated against the scenario.

    ``t_contact_s``: the fault-free run's first contact [s] (:func:`first_contact_s`), which
    moments given by ``after_contact_s`` count from (0 while only validating the study).
    """
    from pydantic import ValidationError

    from comshift.errors import ComshiftInputError

    out = []
    for i, f in enumerate(study.faults):
        for name, m in study.moments.items():
            try:
                if m.after_contact_s is not None:
                    spec = FaultSpec(**f, at_s=(t_contact_s or 0.0) + m.after_contact_s)
                else:
                    spec = FaultSpec(**f, phase=m.phase, after_s=m.after_s)
                faults = [spec.model_dump(exclude_unset=True)]
                Scenario.model_validate({**scn.model_dump(), "faults": faults})
            except ValidationError as exc:
                err = exc.errors()[0]
                raise ComshiftInputError(f"{where}: faults.{i} at moment {name}: "
                                         f"{err['msg']}") from None
            out.append(Cell(i, name, spec))
    return out


# --------------------------------------------------------------------------- supervisor replay
def supervisor_replay(log: Any, setup: Any, events: Sequence[Any]) -> dict[str, Any]:
    """The flight supervisor stepped over a run's log with what the vehicle measured.

    Odometry: the estimate's pose and rate; its stamp is the control step's time less the mocap
    latency, frozen while a mocap dropout acts (a frozen tracker keeps fresh stamps, so the
    supervisor cannot tell a freeze). Contact: the tip switch. Plate: command and measurement.

    Args:
        log: the run's log (:data:`comshift.sim.log.COLUMNS`).
        setup: the run's setup (phases, mocap latency).
        events: the run's faults (:class:`comshift.sim.faults.FaultEvent`).

    Returns:
        ``caught`` (a failsafe was raised after the first fault started), ``caught_s`` (its
        delay after the fault), ``failsafe`` (the state entered, e.g. ``retreat``, ``hold``),
        ``cause`` (what raised it).
    """
    from comshift.model.rotations import rpy_to_R
    from comshift.monitor.supervisor import (
        PlanState,
        Supervisor,
        SupervisorConfig,
        SupervisorInput,
        SupervisorState,
    )
    from comshift.sim.phases import plan_phases, wall_of

    scn = setup.scenario
    plans = plan_phases(scn, setup.plant_params.tip_x_m)
    wall = wall_of(scn) if scn.wall.enabled else None
    push_dir = None if wall is None else -np.asarray(wall.n_W)
    lat = setup.plant_params.sensors.mocap.latency_s
    t0_fault = min((e.t_start_s for e in events), default=math.inf)
    drops = [(e.t_start_s, e.t_end_s) for e in events if e.spec.kind == "mocap_dropout"]
    sup = Supervisor(SupervisorConfig())
    cols = {c: log[c].to_numpy() for c in (
        "t_s", "phase_index", "est_p_WB_W_x_m", "est_p_WB_W_y_m", "est_p_WB_W_z_m",
        "est_rpy_WB_roll_rad", "est_rpy_WB_pitch_rad", "est_rpy_WB_yaw_rad", "est_w_WB_B_x_rad_s",
        "est_w_WB_B_y_rad_s", "est_w_WB_B_z_rad_s", "est_in_contact", "plate_cmd_m",
        "meas_plate_l_m", "rotor_saturated")}
    stamp = -math.inf
    out: dict[str, Any] = {"caught": False, "caught_s": None, "failsafe": None, "cause": None}
    failsafe = {SupervisorState.RETREAT, SupervisorState.HOLD, SupervisorState.LAND,
                SupervisorState.PX4, SupervisorState.KILLED}
    for i, t in enumerate(cols["t_s"]):
        if not any(a <= t < b for a, b in drops):
            stamp = t - lat
        plan = plans[int(cols["phase_index"][i])]
        rpy = (cols["est_rpy_WB_roll_rad"][i], cols["est_rpy_WB_pitch_rad"][i],
               cols["est_rpy_WB_yaw_rad"][i])
        d = sup.step(SupervisorInput(
            t=float(t), odom_stamp_s=float(stamp), odom_new=stamp == t - lat,
            p_WB=np.array([cols["est_p_WB_W_x_m"][i], cols["est_p_WB_W_y_m"][i],
                           cols["est_p_WB_W_z_m"][i]]),
            R_WB=rpy_to_R(*rpy),
            w_WB_B=np.array([cols["est_w_WB_B_x_rad_s"][i], cols["est_w_WB_B_y_rad_s"][i],
                             cols["est_w_WB_B_z_rad_s"][i]]),
            in_contact=bool(cols["est_in_contact"][i]),
            plan=PlanState.of_phase(plan, push_dir),
            plate_cmd_m=float(cols["plate_cmd_m"][i]),
            plate_meas_m=float(cols["meas_plate_l_m"][i]),
            saturated=bool(cols["rotor_saturated"][i]), armed=True, offboard=True))
        if d.entered and d.state in failsafe and t >= t0_fault:
            cause = next((e for e in d.events if getattr(e, "cause", None) is not None), None)
            out.update(caught=True, caught_s=float(t - t0_fault), failsafe=d.state.value,
                       cause=None if cause is None else cause.cause.value)
            break
        if d.plate_hold and t >= t0_fault and not out["caught"]:
            cause = next((e for e in d.events if getattr(e, "cause", None) is not None), None)
            out.update(caught=True, caught_s=float(t - t0_fault), failsafe="plate_hold",
                       cause=None if cause is None else cause.cause.value)
            break
    return out


# --------------------------------------------------------------------------- running
def _run(scn: Scenario, engine: str, seed: int) -> Any:
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    return run(resolve(scn, engine=engine, seed=seed), observer=False)


def run_cell(study: FaultStudy, cell: Cell, t_ref: np.ndarray,
             f_ref: np.ndarray) -> dict[str, Any]:
    """One cell: the scenario with the cell's fault, compared with the fault-free push force.

    Args:
        study: the study.
        cell: the cell.
        t_ref: (n,) times of the fault-free run's log [s].
        f_ref: (n,) its push force [N].
    """
    from comshift.sim.faults import fault_metrics, schedule

    scn = load_scenario(study.scenario).model_copy(update={"faults": [cell.spec]})
    row: dict[str, Any] = {"fault": cell.fault, "label": cell.spec.label(),
                           "kind": cell.spec.kind, "moment": cell.moment}
    try:
        result = _run(scn, study.engine, study.seed)
    except Exception as exc:  # a failed run is a row
        return {**row, "outcome": "error", "error": f"{type(exc).__name__}: {exc}"}
    s, log = result.summary, result.log
    ev = schedule(scn)
    t = log["t_s"].to_numpy()
    terminal = s["outcome"] in ("flipped", "diverged", "non_finite_state", "physics_warning")
    n = min(t.size, t_ref.size)
    ref = np.interp(t, t_ref[:n], f_ref[:n])
    m = fault_metrics(t, log["f_n_N"].to_numpy(), ev[0],
                      s["outcome_time_s"] if terminal else None, ref)
    sup = supervisor_replay(log, result.setup, ev)
    return {**row, "t_fault_s": ev[0].t_start_s, "outcome": s["outcome"], **m,
            **{f"supervisor_{k}": v for k, v in sup.items()}}


def _init_worker(parent_pid: int) -> None:
    """Pool initializer: the worker ends with its parent, even a SIGKILLed one (as a sweep's).

    :func:`comshift.sim.pool.exit_with_parent`: ``PR_SET_PDEATHSIG`` on Linux, a watch thread
    elsewhere; SIGTERM ends it at once.
    """
    import signal

    from comshift.sim.pool import exit_with_parent

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    exit_with_parent(parent_pid)


def run_matrix(study: FaultStudy, *, workers: int | None = None,
               progress: bool = False) -> Iterator[dict[str, Any]]:
    """The baseline row, then one row per cell as they finish (a process pool of ``workers``).

    Rows are dicts (see :func:`run_cell`); the first has ``label`` "none".
    """
    scn = load_scenario(study.scenario)
    base = _run(scn, study.engine, study.seed)
    t_ref = base.log["t_s"].to_numpy()
    f_ref = base.log["f_n_N"].to_numpy()
    t_contact = first_contact_s(base.log)
    yield {"fault": -1, "label": "none", "kind": "none", "moment": "-",
           "outcome": base.summary["outcome"], "t_contact_s": t_contact}
    if t_contact is None and any(m.after_contact_s is not None
                                 for m in study.moments.values()):
        from comshift.errors import ComshiftInputError

        raise ComshiftInputError(f"fault study: moments after_contact_s: the fault-free run of "
                                 f"{study.scenario} never touches the wall")
    todo = cells(study, scn, t_contact_s=t_contact)
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="fault matrix", unit="run", leave=False)
    try:
        if n_workers == 1:
            for c in todo:
                yield run_cell(study, c, t_ref, f_ref)
                if bar is not None:
                    bar.update(1)
            return
        with ProcessPoolExecutor(n_workers, initializer=_init_worker,
                                 initargs=(os.getpid(),)) as pool:
            futs = [pool.submit(run_cell, study, c, t_ref, f_ref) for c in todo]
            for fut in as_completed(futs):
                yield fut.result()
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()


# --------------------------------------------------------------------------- reporting
def _by_fault(rows: Sequence[Mapping[str, Any]]
              ) -> tuple[dict[int, str], dict[tuple[int, str], Mapping[str, Any]]]:
    """(label of each fault by its index, each row by (fault, moment)) of the matrix's rows.

    The fault-free reference row (fault -1) has no label.
    """
    faults: dict[int, str] = {}
    for r in rows:
        if r["fault"] >= 0:
            faults.setdefault(r["fault"], r["label"])
    return faults, {(r["fault"], r["moment"]): r for r in rows}


def table(rows: Sequence[Mapping[str, Any]], moments: Sequence[str]) -> str:
    """A Markdown table: one line per fault, per moment what the fault cost.

    The outcome, the push force kept (and its share of the fault-free run's), the time until
    the push is lost and until the vehicle is lost (after the fault), or the recovery time.
    """
    head = "| fault | " + " | ".join(moments) + " |"
    lines = [head, "|" + "---|" * (len(moments) + 1)]
    faults, by = _by_fault(rows)
    for i in sorted(faults):
        cells_ = []
        for m in moments:
            r = by.get((i, m))
            if r is None:
                cells_.append("-")
                continue
            if r["outcome"] == "error":
                cells_.append("error")
                continue
            text = r["outcome"].replace("_", " ")
            if r.get("f_kept_N") is not None:
                frac = r.get("f_kept_frac")
                text += (f", keeps {cell_text(r['f_kept_N'], 1)} N"
                         + (f" ({cell_text(100 * frac, 0)} %)" if frac is not None else ""))
            if r.get("push_lost_s") is not None:
                text += f", push lost +{cell_text(r['push_lost_s'], 1)} s"
            if r.get("vehicle_lost_s") is not None:
                text += f", vehicle lost +{cell_text(r['vehicle_lost_s'], 1)} s"
            elif r.get("push_lost_s") is None and r.get("recover_s") is not None:
                text += f", back {cell_text(r['recover_s'], 1)} s"
            if r.get("supervisor_caught"):
                caught = cell_text(r["supervisor_caught_s"], 2)
                text += f"; sup. {r['supervisor_failsafe']} +{caught} s"
            cells_.append(text)
        lines.append(f"| {faults[i]} | " + " | ".join(cells_) + " |")
    return "\n".join(lines) + "\n"


#: Colour of each outcome in the matrix figure.
OUTCOME_COLOURS = {"complete": "#4daf4a", "saturated": "#ffbf00", "contact_lost": "#ff7f00",
                   "diverged": "#e41a1c", "flipped": "#984ea3", "non_finite_state": "#984ea3",
                   "physics_warning": "#999999", "error": "#000000", "interrupted": "#cccccc"}


def figure(rows: Sequence[Mapping[str, Any]], moments: Sequence[str], title: str,
           path: Path) -> None:
    """The matrix as a grid: colour = outcome, text = what the fault cost.

    Force kept [N], push lost or recovered and vehicle lost [s] after the fault.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle

    faults, by = _by_fault(rows)
    order = sorted(faults)
    # a figure of its own (no pyplot): the caller's Matplotlib backend and state are untouched
    fig = Figure(figsize=(2.2 + 2.6 * len(moments), 0.9 + 0.42 * len(order)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for yi, i in enumerate(order):
        for xi, m in enumerate(moments):
            r = by.get((i, m), {"outcome": "error"})
            colour = OUTCOME_COLOURS.get(r["outcome"], "#000000")
            ax.add_patch(Rectangle((xi, yi), 0.96, 0.9, color=colour))
            text = "" if r.get("f_kept_N") is None else f"{r['f_kept_N']:.1f} N kept"
            if r.get("push_lost_s") is not None:
                text += f" lost +{r['push_lost_s']:.1f} s"
            elif r.get("recover_s") is not None:
                text += f" back {r['recover_s']:.1f} s"
            if r.get("vehicle_lost_s") is not None:
                text += f" fail +{r['vehicle_lost_s']:.1f} s"
            if r.get("supervisor_caught"):
                text += " S"
            ax.text(xi + 0.48, yi + 0.45, text.strip(), ha="center", va="center", fontsize=7,
                    color="white" if r["outcome"] in ("diverged", "flipped", "error",
                                                      "non_finite_state") else "black")
    ax.set_xlim(0, len(moments))
    ax.set_ylim(len(order), 0)
    ax.set_xticks(np.arange(len(moments)) + 0.48, moments)
    ax.set_yticks(np.arange(len(order)) + 0.45, [faults[i] for i in order], fontsize=8)
    ax.set_xlabel("moment of the fault (phase of the scenario)")
    ax.tick_params(length=0)
    for s in ax.spines.values():
        s.set_visible(False)
    seen = sorted({r["outcome"] for r in rows if r["fault"] >= 0})
    ax.legend(handles=[Patch(color=OUTCOME_COLOURS.get(o, "#000"), label=o.replace("_", " "))
                       for o in seen], loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              title="outcome", title_fontsize=8, frameon=False)
    ax.set_title(f"{title}\ntext: push force kept [N], push lost / back and vehicle lost "
                 "(fail) [s after the fault]; S: the supervisor (replayed) raised a failsafe",
                 fontsize=9)
    fig.tight_layout()
    from comshift.sim.summary import atomic_write

    atomic_write(path, lambda p: fig.savefig(p, dpi=130, format="png"))


__all__ = ["Cell", "FaultStudy", "Moment", "cells", "figure", "load_fault_study", "run_cell",
           "run_matrix", "supervisor_replay", "table"]
