"""Where a sweep's runs execute: this machine's cores (``local``) or a Ray cluster (``ray``).

Both backends take :class:`~comshift.sim.pool.RunSpec` lists and yield the rows of
:func:`~comshift.sim.pool.run_one` as runs finish, so the tables they produce are the same.

``ray`` submits one task per chunk of runs, streams each chunk's rows back as soon as it
finishes (:func:`ray.wait`), and resubmits a failed task up to ``retries`` times, reporting every
failure through ``on_event``. The runs of a task that fails every attempt are reported and left
unfinished (``--resume`` tries them again). A scenario or parameter file named by path travels
with the task, so workers on other machines need comshift installed but not the files.
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from comshift.errors import ComshiftInputError
from comshift.scenarios.load import library_names
from comshift.sim.pool import RunSpec, chunked, iter_batch, run_chunk

BACKENDS = ("local", "ray")
RAY_INSTALL = (
    "--backend ray needs Ray, an optional extra: pip install 'comshift[cluster]' "
    "(or pip install 'ray>=2.9')"
)

Event = Callable[[str], None]
#: Name prefix of a Ray task's temporary folder (removed when the task ends).
TMP_PREFIX = "comshift-sweep-"


@dataclass
class BackendReport:
    """What went wrong in a backend: retried and failed tasks, runs left unfinished."""

    retried: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    unfinished: list[int] = field(default_factory=list)


def default_chunk(n_runs: int, workers: int, backend: str) -> int:
    """Runs per task: 1 locally (finest streaming); on Ray about 4 tasks per CPU, at most 8."""
    if backend == "local":
        return 1
    return max(1, min(8, math.ceil(n_runs / (4 * max(workers, 1)))))


def local_rows(
    specs: Sequence[RunSpec], *, workers: int | None = None, chunk: int = 1
) -> Iterator[dict[str, Any]]:
    """Rows from a process pool on this machine (see :func:`comshift.sim.pool.iter_batch`)."""
    yield from iter_batch(specs, workers=workers, chunk=chunk)


# -------------------------------------------------------------------------------------------
# Ray
# -------------------------------------------------------------------------------------------
def import_ray() -> Any:
    """The ``ray`` module.

    Raises:
        ComshiftInputError: Ray is not installed (the message says how to install it).
    """
    try:
        import ray
    except ImportError:
        raise ComshiftInputError(RAY_INSTALL) from None
    return ray


def portable(specs: Sequence[RunSpec]) -> dict[str, str]:
    """Text of every scenario or parameter file the specs name by path (path -> text)."""
    files: dict[str, str] = {}
    names = set(library_names())
    for s in specs:
        for p in (s.scenario if s.scenario not in names else None, s.params_file):
            if p is not None and p not in files and Path(p).is_file():
                files[p] = Path(p).read_text(encoding="utf-8")
    return files


def materialize(specs: Sequence[RunSpec], files: Mapping[str, str],
                folder: str | Path | None = None) -> list[RunSpec]:
    """On a worker: write shipped files to a private folder and point the specs at them.

    Args:
        specs: the chunk's runs.
        files: path -> text, from :func:`portable`.
        folder: where to write them (default: a new temporary folder, the caller's to remove).
    """
    if not files:
        return list(specs)
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix=TMP_PREFIX))
    local = {}
    for i, (path, text) in enumerate(files.items()):
        target = folder / f"{i}{Path(path).suffix or '.yaml'}"
        target.write_text(text, encoding="utf-8")
        local[path] = str(target)
    return [replace(s, scenario=local.get(s.scenario, s.scenario),
                    params_file=local.get(s.params_file, s.params_file) if s.params_file else None)
            for s in specs]


def ray_chunk(specs: Sequence[RunSpec], files: Mapping[str, str]) -> list[dict[str, Any]]:
    """The Ray task: run a chunk of specs on a worker (files as :func:`portable` shipped them).

    The shipped files live in a temporary folder for the task's duration only.
    """
    if not files:
        return run_chunk(list(specs))
    with tempfile.TemporaryDirectory(prefix=TMP_PREFIX) as folder:
        return run_chunk(materialize(specs, files, folder))


def _one_line(exc: BaseException) -> str:
    """A one-line description of a (Ray) exception: the cause's type and first line."""
    cause = getattr(exc, "cause", None)
    inner = cause if isinstance(cause, BaseException) else exc
    text = str(inner).strip().splitlines()
    return f"{type(inner).__name__}: {text[0] if text else ''}".strip().rstrip(":")


def ray_note(dashboard_url: str | None, address: str | None, cpus: float) -> str:
    """The line a Ray sweep starts with: where it runs and where to watch it.

    Args:
        dashboard_url: the session's dashboard (``ray.init(...).dashboard_url``), or None.
        address: the ``--address`` given (None: a local instance started for the sweep).
        cpus: CPUs of the cluster (0: unknown).
    """
    where = "a local Ray instance" if address in (None, "local") else f"Ray at {address}"
    size = f" with {cpus:g} CPUs" if cpus else ""
    if dashboard_url:
        url = dashboard_url if "://" in dashboard_url else f"http://{dashboard_url}"
        return f"{where}{size}; its dashboard (tasks, workers, logs): {url}"
    return (f"{where}{size}; no dashboard for it (to watch the tasks: `ray start --head`, "
            "then --address auto, and open http://127.0.0.1:8265)")


def ray_rows(
    specs: Sequence[RunSpec],
    *,
    address: str | None = None,
    workers: int | None = None,
    chunk: int = 1,
    retries: int = 2,
    on_event: Event | None = None,
    report: BackendReport | None = None,
    task: Callable[..., list[dict[str, Any]]] | None = None,
) -> Iterator[dict[str, Any]]:
    """Rows from Ray tasks, one task per chunk, as tasks finish.

    Uses the running Ray session if there is one; otherwise ``ray.init(address=address)`` (no
    address: a local Ray instance, with ``workers`` CPUs when given) and shuts it down at the end.

    Args:
        specs: the runs.
        address: Ray cluster address (``auto``, ``ray://host:10001``, ...) or None.
        workers: CPUs of a local instance started here (ignored when connecting).
        chunk: runs per task.
        retries: attempts after the first for a failed task.
        on_event: called with one line per failure and retry.
        report: filled with retried and failed tasks and unfinished run indices.
        task: the task function ``(specs, files) -> rows`` (default :func:`ray_chunk`).

    Yields:
        One row per run of every task that succeeded.

    Raises:
        ComshiftInputError: Ray is not installed, or the cluster cannot be reached.
    """
    ray = import_ray()
    report = report if report is not None else BackendReport()
    say = on_event or (lambda _msg: None)
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"address": address, "include_dashboard": False,
                                  "log_to_driver": False, "logging_level": logging.WARNING}
        if address in (None, "local") and workers:
            kwargs["num_cpus"] = int(workers)
        try:
            ctx = ray.init(**kwargs)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            where = address or "a local instance"
            raise ComshiftInputError(f"--backend ray: cannot start or reach {where}: "
                                     f"{_one_line(exc)}") from None
        started = True
        try:
            cpus = float(ray.cluster_resources().get("CPU", 0))
        except Exception:  # the note does not depend on it
            cpus = 0.0
        say(ray_note(getattr(ctx, "dashboard_url", None), address, cpus))
    remote = ray.remote(num_cpus=1, max_retries=0)(task or ray_chunk)
    files = portable(specs)
    files_ref = ray.put(files)
    chunks = chunked(specs, chunk)
    attempts = [0] * len(chunks)
    pending: dict[Any, int] = {}

    def label(i: int) -> str:
        c = chunks[i]
        return f"runs {c[0].index}-{c[-1].index}" if len(c) > 1 else f"run {c[0].index}"

    try:
        for i, c in enumerate(chunks):
            pending[remote.remote(c, files_ref)] = i
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i = pending.pop(ref)
                try:
                    rows = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    attempts[i] += 1
                    why = _one_line(exc)
                    if attempts[i] <= retries:
                        msg = (f"ray task for {label(i)} failed ({why}); retry {attempts[i]} of "
                               f"{retries}")
                        report.retried.append(msg)
                        say(msg)
                        pending[remote.remote(chunks[i], files_ref)] = i
                    else:
                        msg = (f"ray task for {label(i)} failed {attempts[i]} times ({why}); its "
                               "runs stay unfinished (--resume tries them again)")
                        report.failed.append(msg)
                        report.unfinished.extend(s.index for s in chunks[i])
                        say(msg)
                    continue
                yield from rows
    finally:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # best effort on the way out
                pass
        if started:
            ray.shutdown()


def cpu_count() -> int:
    """Cores of this machine (at least 1)."""
    return os.cpu_count() or 1
