"""Batch API: one scenario over a list of variations (overrides and seeds), a table of summaries.

Each variation is a dict of dotted keys: scenario keys (``phases.2.dp_m``, ``wall.friction``) or
parameter keys prefixed ``params.`` (both copies), ``plant.`` or ``controller.`` (one copy, for
model error). Runs are independent and go to a process pool; each returns one flat row.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import pandas as pd

from comshift.scenarios.load import load_scenario

PARAM_HEADS = ("params", "plant", "controller")
PHASE_FIELDS = ("f_contact_mean_N", "f_contact_std_N", "f_contact_max_N", "contact_fraction",
                "pos_rmse_m", "att_rmse_rad", "plate_l_m")


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a batch: the scenario (name or file), its overrides, seed and engine."""

    scenario: str
    overrides: Mapping[str, Any]
    seed: int
    engine: str = "mujoco"
    params_file: str | None = None
    index: int = 0


def split_overrides(overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario sets, parameter sets) from one dict of dotted keys."""
    scn, par = {}, {}
    for key, value in overrides.items():
        (par if key.split(".", 1)[0] in PARAM_HEADS else scn)[key] = value
    return scn, par


def flatten_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """One flat row from a run summary: outcome and ``<phase>.<field>`` for every phase."""
    row: dict[str, Any] = {
        "outcome": summary["outcome"],
        "outcome_time_s": summary["outcome_time_s"],
        "sim_time_s": summary["sim_time_s"],
        "wall_time_s": summary["wall_time_s"],
    }
    for ph in summary["phases"]:
        for f in PHASE_FIELDS:
            row[f"{ph['name']}.{f}"] = ph[f]
    return row


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one :class:`RunSpec` and return its flat row (errors become an ``error`` row)."""
    from comshift.sim.runner import resolve, run

    base = {"run": spec.index, "seed": spec.seed, **dict(spec.overrides)}
    try:
        scn_sets, par_sets = split_overrides(spec.overrides)
        scenario = load_scenario(spec.scenario, scn_sets)
        setup = resolve(scenario, params_file=spec.params_file, param_sets=par_sets,
                        engine=spec.engine, seed=spec.seed)
        return {**base, **flatten_summary(run(setup).summary)}
    except Exception as exc:  # a failed run is a row, not a crash of the batch
        return {**base, "outcome": "error", "error": f"{type(exc).__name__}: {exc}"}


def make_specs(
    scenario: str,
    variations: Sequence[Mapping[str, Any]],
    seeds: Iterable[int] = (0,),
    *,
    engine: str = "mujoco",
    params_file: str | None = None,
) -> list[RunSpec]:
    """The cartesian product of variations and seeds as numbered :class:`RunSpec`."""
    specs = []
    for v in variations:
        for s in seeds:
            specs.append(RunSpec(scenario, dict(v), int(s), engine, params_file, len(specs)))
    return specs


def run_batch(
    specs: Sequence[RunSpec],
    *,
    workers: int | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> pd.DataFrame:
    """Run ``specs`` on a process pool; rows stream to ``on_row`` as runs finish.

    Args:
        specs: runs from :func:`make_specs`.
        workers: processes (default: all cores; 1 runs in this process).
        on_row: called with each finished row (progress, incremental saving).

    Returns:
        One row per run, ordered by ``run``.
    """
    workers = workers or os.cpu_count() or 1
    rows: list[dict[str, Any]] = []
    if workers == 1 or len(specs) <= 1:
        for spec in specs:
            rows.append(run_one(spec))
            if on_row:
                on_row(rows[-1])
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            pending: set[Future[dict[str, Any]]] = {pool.submit(run_one, s) for s in specs}
            try:
                while pending:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        rows.append(fut.result())
                        if on_row:
                            on_row(rows[-1])
            except KeyboardInterrupt:
                for fut in pending:
                    fut.cancel()
                raise
    return pd.DataFrame(rows).sort_values("run").reset_index(drop=True)
