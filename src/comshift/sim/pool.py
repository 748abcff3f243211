"""Batch API: one scenario over a list of variations (overrides and seeds), a table of summaries.

Each variation is a dict of dotted keys: scenario keys (``phases.2.dp_m``, ``wall.friction``) or
parameter keys prefixed ``params.`` (both copies), ``plant.`` or ``controller.`` (one copy, for
model error). Runs are independent and go to a process pool; each returns one flat row.
:func:`run_chunk` runs several specs in one call (one task of a sweep backend) and
:func:`iter_batch` streams rows from a process pool as chunks finish (``comshift sweep``).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import pandas as pd

from comshift.scenarios.load import load_scenario

PHASE_FIELDS = ("f_contact_mean_N", "f_contact_std_N", "f_contact_max_N", "contact_fraction",
                "pos_rmse_m", "att_rmse_rad", "plate_l_m", "saturated_fraction",
                "f_contact_peak_N", "thrust_margin", "tip_slip_m", "yaw_drift_rad",
                "pitch_drift_rad")
#: Impact metrics of the first contact episode in a row (``impact.<field>``).
IMPACT_FIELDS = ("t_touch_s", "peak_force_N", "bounces", "settle_time_s", "phase", "peak_g")
#: Provenance columns of a row (the full parameters are behind their hashes and the file; a
#: sweep adds its command line, the same for every row).
PROVENANCE_FIELDS = ("comshift_version", "engine", "params_file", "params_file_sha1",
                     "plant_params_hash", "controller_params_hash", "scenario_hash",
                     "controller", "allocator")


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a batch: the scenario (name or file), its overrides, seed and engine."""

    scenario: str
    overrides: Mapping[str, Any]
    seed: int
    engine: str = "mujoco"
    params_file: str | None = None
    index: int = 0
    controller: str | None = None  # plug-in ``module:Class`` (see comshift.sim.setup.resolve)
    allocator: str | None = None


def flatten_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """One flat row from a run summary: outcome and ``<phase>.<field>`` for every phase."""
    row: dict[str, Any] = {
        "outcome": summary["outcome"],
        "outcome_message": summary.get("outcome_message", ""),
        "outcome_time_s": summary["outcome_time_s"],
        "sim_time_s": summary["sim_time_s"],
        "wall_time_s": summary["wall_time_s"],
    }
    for ph in summary["phases"]:
        for f in PHASE_FIELDS:
            row[f"{ph['name']}.{f}"] = ph.get(f)
    contacts = summary.get("contacts") or []
    first = contacts[0] if contacts else {}
    row["contacts"] = len(contacts)
    for f in IMPACT_FIELDS:
        row[f"impact.{f}"] = first.get(f)
    prov = summary.get("provenance") or {}
    for f in PROVENANCE_FIELDS:
        row[f] = prov.get(f)
    for key, value in (prov.get("derived_sets") or {}).items():  # target_force's dp_m
        row[key] = value
    return row


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one :class:`RunSpec` and return its flat row (errors become an ``error`` row)."""
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    base = {"run": spec.index, "seed": spec.seed, **dict(spec.overrides)}
    try:
        setup = resolve(load_scenario(spec.scenario), params_file=spec.params_file,
                        sets=spec.overrides, engine=spec.engine, seed=spec.seed,
                        controller=spec.controller, allocator=spec.allocator)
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


def run_chunk(specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """Run ``specs`` one after another in this process; one row each (see :func:`run_one`).

    A run stopped by Ctrl-C (outcome ``interrupted``) ends the chunk: its row is the last one
    returned, so a caller can tell finished runs from the interrupted one.
    """
    rows: list[dict[str, Any]] = []
    for spec in specs:
        rows.append(run_one(spec))
        if rows[-1]["outcome"] == "interrupted":
            break
    return rows


def chunked(specs: Sequence[RunSpec], size: int) -> list[list[RunSpec]]:
    """``specs`` in consecutive chunks of ``size`` (the last one may be shorter)."""
    size = max(int(size), 1)
    return [list(specs[i : i + size]) for i in range(0, len(specs), size)]


_INTERRUPTIBLE = False  # in a pool worker: whether Ctrl-C may stop a running simulation


#: PR_SET_PDEATHSIG of Linux's prctl(2): a signal the kernel sends when the parent exits.
_PR_SET_PDEATHSIG = 1
#: Seconds between two looks at the parent process (where prctl is not available).
PARENT_POLL_S = 1.0


def exit_with_parent(parent_pid: int) -> None:
    """Make this (worker) process end when the process ``parent_pid`` ends, however it ends.

    On Linux the kernel kills it when its parent exits (``prctl(PR_SET_PDEATHSIG, SIGKILL)``);
    a daemon thread that checks the parent every :data:`PARENT_POLL_S` seconds covers the other
    systems and the race where the parent died before the call. A killed sweep (SIGKILL of its
    parent) so leaves no worker behind holding memory and the caller's pipes.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(PARENT_POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="comshift-parent-watch", daemon=True).start()


def _init_worker(interruptible: bool, parent_pid: int | None = None) -> None:
    """Pool initializer: an idle worker ignores Ctrl-C (the parent decides what stops).

    A running one is interrupted only if the parent itself reacts to Ctrl-C (a parent started
    with SIGINT ignored, e.g. in the background of a script, keeps its workers running too).
    SIGTERM ends a worker at once (a handler inherited from the parent is dropped), and the
    worker ends with its parent (:func:`exit_with_parent`).
    """
    global _INTERRUPTIBLE
    _INTERRUPTIBLE = interruptible
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if parent_pid is not None:
        exit_with_parent(parent_pid)


def _pool_chunk(specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """:func:`run_chunk` in a pool worker: Ctrl-C interrupts the running simulation only.

    The rows finished before Ctrl-C are returned, then one ``interrupted`` row.
    """
    old = signal.signal(signal.SIGINT,
                        signal.default_int_handler if _INTERRUPTIBLE else signal.SIG_IGN)
    rows: list[dict[str, Any]] = []
    try:
        for spec in specs:
            rows.append(run_one(spec))
            if rows[-1]["outcome"] == "interrupted":
                break
    except KeyboardInterrupt:  # outside the run's loop (setup, summary): nothing of it is kept
        rows.append({"run": specs[min(len(rows), len(specs) - 1)].index, "outcome": "interrupted"})
    finally:
        signal.signal(signal.SIGINT, old)
    return rows


#: Seconds to wait, after Ctrl-C, for running chunks to hand back what they finished.
GRACE_S = 30.0


def iter_batch(
    specs: Sequence[RunSpec],
    *,
    workers: int | None = None,
    chunk: int = 1,
) -> Iterator[dict[str, Any]]:
    """Rows of ``specs`` as they finish, from a process pool of ``workers`` (1: this process).

    Each pool task runs ``chunk`` specs (:func:`run_chunk`). On Ctrl-C (KeyboardInterrupt in the
    caller's process) queued chunks are cancelled, running ones are interrupted, the rows they
    finished are still yielded (rows with outcome ``interrupted`` mark the stopped runs), then
    KeyboardInterrupt is raised again. In this process (``workers == 1``) a run stopped by Ctrl-C
    is yielded, then KeyboardInterrupt is raised.

    Args:
        specs: runs from :func:`make_specs` (or a sweep).
        workers: processes (default: all cores).
        chunk: specs per pool task.

    Yields:
        One row per run (see :func:`run_one`), in order of completion.
    """
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        for spec in specs:
            row = run_one(spec)
            yield row
            if row["outcome"] == "interrupted":
                raise KeyboardInterrupt
        return
    interruptible = signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                               initargs=(interruptible, os.getpid()))
    pending: set[Future[list[dict[str, Any]]]] = set()
    finished = False
    try:
        pending = {pool.submit(_pool_chunk, c) for c in chunked(specs, chunk)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield from fut.result()
        finished = True
    except KeyboardInterrupt:
        for fut in pending:
            fut.cancel()
        running = {f for f in pending if not f.cancelled()}
        for proc in _workers(pool):
            try:
                os.kill(proc.pid, signal.SIGINT)
            except (OSError, TypeError):
                pass
        done, _ = wait(running, timeout=GRACE_S)
        for fut in done:
            if not fut.cancelled() and fut.exception() is None:
                yield from fut.result()
        raise
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted, failed or abandoned by the caller: stop the workers now
            procs = _workers(pool)
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                if proc.is_alive():
                    proc.terminate()


def _workers(pool: ProcessPoolExecutor) -> list[Any]:
    """The pool's worker processes (a CPython detail; empty where it is not available)."""
    procs = getattr(pool, "_processes", None) or {}
    return list(procs.values())
