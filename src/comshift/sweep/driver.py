"""Run a sweep into its folder: skip finished runs, stream new rows to disk, write the results.

Each finished row is appended to ``rows.jsonl`` as soon as it arrives (see
:mod:`comshift.sweep.store`); the table, the cell summary and the plots are written at the end,
also after Ctrl-C, from every row finished so far. Resuming lists the runs again from
``sweep.json`` and runs only those whose identity (index, overrides, seed) has no row yet.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import BrokenExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from comshift.errors import ComshiftInputError
from comshift.sim import interrupts
from comshift.sweep.backends import (
    BACKENDS,
    BackendReport,
    cpu_count,
    default_chunk,
    local_rows,
    ray_rows,
)
from comshift.sweep.spec import SweepDef, SweepRun
from comshift.sweep.store import SweepDir
from comshift.sweep.verdict import STEADY_NAMES, add_derived, cell_table, check_limits

#: Columns that differ between identical runs (timing): left out of row comparisons.
TIMING_COLUMNS = ("wall_time_s",)


@dataclass
class SweepResult:
    """What :func:`run_sweep` did and produced."""

    out: Path
    defn: SweepDef
    table: pd.DataFrame
    cells: pd.DataFrame
    n_runs: int
    n_skipped: int
    n_ran: int
    interrupted: bool = False
    report: BackendReport = field(default_factory=BackendReport)
    files: list[Path] = field(default_factory=list)

    @property
    def n_done(self) -> int:
        """Finished runs in the table."""
        return len(self.table)

    @property
    def complete(self) -> bool:
        """Whether every run of the sweep has a row."""
        return self.n_done == self.n_runs


class Progress:
    """Runs done, failures and time left: a tqdm bar on a terminal, else progress lines.

    Off a terminal, a line comes at the first finished run and then every 15 s.
    """

    def __init__(self, total: int, initial: int, failed: int, label: str, enabled: bool,
                 stream: Any = None) -> None:
        self.total, self.done, self.failed = total, initial, failed
        self.events = 0
        self.initial = initial
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.t0 = time.monotonic()
        self.last = -math.inf  # the first finished run prints at once
        self.bar = None
        if enabled and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=label, unit="run",
                            file=self.stream, dynamic_ncols=True, smoothing=0.1)
            self.bar.set_postfix_str(f"failed={failed}")

    def update(self, row: Mapping[str, Any]) -> None:
        """Count one finished row (only runs that stopped or could not run count as failed)."""
        self.done += 1
        if failed_row(row):
            self.failed += 1
        elif row.get("outcome") in EVENT_OUTCOMES:
            self.events += 1
        if self.bar is not None:
            self.bar.set_postfix_str(f"failed={self.failed}, {self.events_text()}",
                                     refresh=False)
            self.bar.update(1)
        elif self.enabled and (time.monotonic() - self.last > 15.0 or self.done == self.total):
            self.last = time.monotonic()
            print(f"sweep: {self.line()}", file=self.stream, flush=True)

    def events_text(self) -> str:
        """``2 saturated or lost contact`` (runs that completed with a recorded event)."""
        return f"{self.events} saturated or lost contact"

    def line(self) -> str:
        """``12/77 runs, 1 failed, 2 saturated or lost contact, 1m05s elapsed, about 4m10s left``.

        Saturated and contact-lost runs completed (the outcome is recorded, the run went on):
        they are counted apart, not as failed.
        """
        el = time.monotonic() - self.t0
        new = self.done - self.initial
        left = (self.total - self.done) * el / new if new else float("nan")
        eta = _dur(left) if left == left else "?"
        return (f"{self.done}/{self.total} runs, {self.failed} failed, {self.events_text()}, "
                f"{_dur(el)} elapsed, about {eta} left")

    def close(self) -> None:
        """Close the bar."""
        if self.bar is not None:
            self.bar.close()


#: Outcomes recorded by a run that went on to its end (not failures of the run).
EVENT_OUTCOMES = ("saturated", "contact_lost")


def failed_row(row: Mapping[str, Any]) -> bool:
    """Whether a row is a failed run: it stopped early or could not run (not saturated)."""
    return row.get("outcome") not in ("complete", *EVENT_OUTCOMES)


def _dur(s: float) -> str:
    s = max(round(s), 0)
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def table_of(rows: list[dict[str, Any]], defn: SweepDef) -> pd.DataFrame:
    """The sweep table: one row per run (ordered by ``run``), derived columns, tidy order."""
    if not rows:
        cols = ["run", "cell", "replicate", "seed", *defn.names, "outcome", "key"]
        return add_derived(pd.DataFrame(columns=cols), defn.steady_phase)
    df = pd.DataFrame(rows).sort_values("run").reset_index(drop=True)
    df = add_derived(df, defn.steady_phase, check_limits(defn.limits))
    labels = [a.name for a in defn.axes] + [d.name for d in defn.draws]
    keys = list(defn.sets) + [a.key for a in defn.axes] + [d.key for d in defn.draws]
    front = ["run", "cell", "replicate", "seed", *labels, *keys, "outcome", "verdict", "stable",
             "f_steady_N", *STEADY_NAMES, "outcome_message", "outcome_time_s", "sim_time_s",
             "wall_time_s"]
    front = list(dict.fromkeys(c for c in front if c in df.columns))
    rest = [c for c in df.columns if c not in front and c not in ("key", "error")]
    tail = [c for c in ("error", "key") if c in df.columns]
    return df[front + rest + tail]


RowIter = Callable[..., Iterator[dict[str, Any]]]


def run_sweep(
    store: SweepDir,
    defn: SweepDef,
    *,
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    chunk: int | None = None,
    retries: int = 2,
    progress: bool = False,
    on_event: Callable[[str], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    task: Callable[..., list[dict[str, Any]]] | None = None,
    plots: bool = True,
    plot_keys: Mapping[str, str | None] | None = None,
) -> SweepResult:
    """Run the unfinished runs of ``defn`` into ``store`` and write the results.

    Args:
        store: the sweep's folder (created with :meth:`SweepDir.create`, or an existing one).
        defn: its definition.
        backend: ``local`` or ``ray``.
        workers: processes (local) or CPUs of a local Ray instance (default: all cores).
        address: Ray cluster address (``ray`` only); None starts a local instance.
        chunk: runs per task (default :func:`~comshift.sweep.backends.default_chunk`).
        retries: Ray task retries.
        progress: show progress on stderr.
        on_event: one line per backend event (Ray failures and retries).
        on_row: called with each new row after it is on disk (raise KeyboardInterrupt to stop).
        task: Ray task function (tests).
        plots: write the plots.
        plot_keys: ``x``, ``y``, ``line`` choices for the plots.

    Returns:
        The table of every finished run (this call's and earlier ones) and what happened.
        ``interrupted`` is True after Ctrl-C; the finished rows are kept either way.

    Raises:
        ComshiftInputError: an unknown backend, Ray missing or unreachable, or a stored row
            that is not one (``rows.jsonl`` changed outside comshift). A torn last line of
            ``rows.jsonl`` is cut off first, and ``on_event`` says so.
    """
    if backend not in BACKENDS:
        raise ComshiftInputError(f"--backend {backend}: choose one of {', '.join(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ComshiftInputError("--address needs --backend ray")
    cut = store.repair()
    if cut and on_event is not None:
        on_event(f"{store.rows_path}: cut off a torn last line ({cut} bytes, a row whose write "
                 "was cut short); its run is run again")
    runs = defn.runs()
    by_index: dict[int, SweepRun] = {r.spec.index: r for r in runs}
    done = store.finished(r.key for r in runs)
    todo = [r.spec for r in runs if r.key not in done]
    n_workers = workers or cpu_count()
    size = chunk or default_chunk(len(todo), n_workers, backend)
    report = BackendReport()
    failed0 = sum(1 for r in done.values() if failed_row(r))
    bar = Progress(len(runs), len(done), failed0, f"sweep {Path(defn.scenario).stem}",
                   progress and bool(todo))
    n_ran, interrupted = 0, False
    rows: Iterator[dict[str, Any]] | None = None
    try:
        if todo:
            if backend == "ray":
                rows = ray_rows(todo, address=address, workers=workers, chunk=size,
                                retries=retries, on_event=on_event, report=report, task=task)
            else:
                rows = local_rows(todo, workers=n_workers, chunk=size)
            for row in rows:
                run = by_index.get(int(row.get("run", -1)))
                if row.get("outcome") == "interrupted" or run is None:
                    continue  # stopped runs are not finished: resume runs them again
                full = {**row, **run.extras(), "command": defn.command}
                store.append(full)
                n_ran += 1
                bar.update(full)
                if on_row is not None:
                    on_row(full)
    except KeyboardInterrupt:
        interrupted = True
    except BrokenExecutor as exc:  # a worker killed (the OOM killer, kill -9): keep the rows
        msg = (f"a worker process died ({type(exc).__name__}); the runs it held stay "
               "unfinished (--resume runs them again)")
        report.failed.append(msg)
        if on_event is not None:
            on_event(msg)
    finally:
        if rows is not None and hasattr(rows, "close"):
            rows.close()
        bar.close()
        store.close()
    with interrupts.saving():  # a second Ctrl-C (or SIGTERM) waits for the tables
        finished = store.finished(r.key for r in runs)
        table = table_of(list(finished.values()), defn)
        cells = cell_table(table, defn.names) if len(table) else pd.DataFrame()
        files = store.write_tables(table, cells)
        vector_axes = [a.name for a in defn.axes if any(isinstance(v, list) for v in a.values)]
        if plots and len(table) and vector_axes:
            import warnings

            from comshift.errors import ComshiftWarning

            warnings.warn(f"no map.png or lines.png: axis {', '.join(vector_axes)} has vector "
                          "values (compare them in cells.csv and table.csv)", ComshiftWarning,
                          stacklevel=2)
        elif plots and len(table):
            from comshift.sweep.plots import make_plots

            files += make_plots(table, cells, defn, store.path, **dict(plot_keys or {}))
    return SweepResult(store.path, defn, table, cells, len(runs), len(done), n_ran,
                       interrupted, report, files)
