"""Stop signals that never lose a run: Ctrl-C (SIGINT) and SIGTERM stop, later ones wait.

Within :func:`stop_signals` (the CLI holds it for a whole command) the first SIGINT or SIGTERM
raises :class:`KeyboardInterrupt` where the program is: a run's loop ends there and keeps its log
(outcome ``interrupted``), a sweep stops and keeps its rows. Every later signal is noted on stderr
and does not raise, so the partial run, its summary and a sweep's tables are written whole (a
second Ctrl-C used to land in the middle of that and lose the run). While :func:`saving` is held
(a result being built or written) even the first signal is only noted: the result is written,
then the command ends as interrupted (:func:`stop_requested`; exit status 130). A stop is
sticky for the command: a run that starts or goes on after it (the next stage of ``reproduce``,
the next run of an in-process sweep) ends at once as interrupted, so one Ctrl-C stops all work
even where a caller carries on after an interrupted run.

Outside :func:`stop_signals` (the library called from Python) nothing changes: Python's own
Ctrl-C handling applies and :func:`saving` only counts.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: The signals that stop a command.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    """Whether the handlers are installed, a stop was asked for, a save is under way."""

    installed = False
    stopping = False
    saving = 0
    noted = 0


_S = _State()


def _handler(signum: int, _frame: Any) -> None:
    """First stop signal outside a save: KeyboardInterrupt; any other: noted on stderr."""
    if _S.stopping or _S.saving:
        _S.stopping = True
        _S.noted += 1
        if _S.noted == 1:
            name = signal.Signals(signum).name
            print(f"comshift: {name}: writing what was done before stopping", file=sys.stderr,
                  flush=True)
        return
    _S.stopping = True
    raise KeyboardInterrupt


def _reset_in_child() -> None:
    """In a forked child (a pool worker): Python's own Ctrl-C handling, SIGTERM ends it."""
    if _S.installed:
        _S.installed, _S.stopping, _S.saving, _S.noted = False, False, 0, 0
        if signal.getsignal(signal.SIGINT) is _handler:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        if signal.getsignal(signal.SIGTERM) is _handler:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_reset_in_child)


@contextmanager
def stop_signals() -> Iterator[None]:
    """Within: SIGINT and SIGTERM stop the work once (see the module); restored at exit.

    A signal that was ignored when the block was entered (SIGINT of a background job) stays
    ignored. Outside the main thread this does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s in STOP_SIGNALS:
        if old[s] is not signal.SIG_IGN:
            signal.signal(s, _handler)
    _S.installed, _S.stopping, _S.saving, _S.noted = True, False, 0, 0
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)
        _S.installed, _S.stopping, _S.saving, _S.noted = False, False, 0, 0


@contextmanager
def saving() -> Iterator[None]:
    """Within: a stop signal is noted, not raised (the result being built or written is kept)."""
    _S.saving += 1
    try:
        yield
    finally:
        _S.saving -= 1


def stop_requested() -> bool:
    """Whether a stop signal arrived within :func:`stop_signals`."""
    return _S.stopping
