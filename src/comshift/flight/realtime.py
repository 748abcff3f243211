"""Real-time scheduling for the flight loops (``realtime_priority`` of the flight configuration).

A companion computer that also runs other work (a mapping stack, a logger, a user's load) can
take the CPU from the flight node for milliseconds; Linux's ``SCHED_FIFO`` class runs the node's
threads before any ordinary process. :func:`hold` puts every thread of this process (the loop,
Cyclone DDS's receive and send threads, the plate servo's thread) in ``SCHED_FIFO`` at a given
priority for the duration of a ``with`` block, then back to ``SCHED_OTHER``. A runaway loop at a
real-time priority would starve the machine, so ``RLIMIT_RTTIME`` bounds the CPU time a thread
may take without blocking (:data:`RTTIME_LIMIT_US`); the flight loops block every cycle (a sleep
or a DDS wait), far below it. A thread over it is not killed: the kernel's ``SIGXCPU`` puts the
whole process back to ``SCHED_OTHER`` (:data:`demoted` says when), and only a thread that keeps
running another :data:`RTTIME_HARD_US` is killed. Needs root or ``CAP_SYS_NICE`` (one line says
so otherwise).
"""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import threading
from collections.abc import Iterator

#: CPU time a real-time thread may run without blocking before the kernel signals it [us]
#: (SIGXCPU at the soft limit, a kill at the hard one).
RTTIME_LIMIT_US = 500_000
#: The kernel's hard limit: a thread still running without blocking this long is killed [us].
RTTIME_HARD_US = 5_000_000
#: Set when SIGXCPU demoted the process (the flight goes on at normal priority); a message.
demoted: list[str] = []


class RealtimeError(RuntimeError):
    """Real-time scheduling could not be set (one line: why, and what to do)."""


def _threads() -> list[int]:
    """Thread ids of this process (Linux ``/proc/self/task``)."""
    return [int(t) for t in os.listdir("/proc/self/task")]


@contextlib.contextmanager
def hold(priority: int) -> Iterator[None]:
    """Every thread of this process in ``SCHED_FIFO`` at ``priority`` (1..98) inside the block.

    ``priority`` 0 does nothing. Threads started inside the block inherit the class.

    Raises:
        RealtimeError: not permitted (no root, no ``CAP_SYS_NICE``) or not supported.
    """
    if priority == 0:
        yield
        return
    if not hasattr(os, "sched_setscheduler"):
        raise RealtimeError("realtime_priority: this system has no SCHED_FIFO (Linux only)")
    old = resource.getrlimit(resource.RLIMIT_RTTIME)
    done: list[int] = []
    main = threading.current_thread() is threading.main_thread()
    old_handler = signal.signal(signal.SIGXCPU, _demote) if main else None
    try:
        resource.setrlimit(resource.RLIMIT_RTTIME, (RTTIME_LIMIT_US, RTTIME_HARD_US))
        for tid in _threads():
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
                done.append(tid)
            except ProcessLookupError:  # the thread ended meanwhile
                continue
    except PermissionError:
        _restore(done, old)
        if main:
            signal.signal(signal.SIGXCPU, old_handler)
        raise RealtimeError(f"realtime_priority {priority}: not permitted (SCHED_FIFO needs root "
                            "or CAP_SYS_NICE; set realtime_priority: 0 to fly without it)")\
            from None
    try:
        yield
    finally:
        _restore(_threads(), old)
        if main:
            signal.signal(signal.SIGXCPU, old_handler)


def _demote(signum: int, frame: object) -> None:
    """SIGXCPU: a thread ran too long at real-time priority; all threads back to normal."""
    _restore(_threads(), (resource.RLIM_INFINITY, resource.RLIM_INFINITY))
    demoted.append(f"a thread ran {RTTIME_LIMIT_US / 1e6:g} s at real-time priority without "
                   "blocking: the process went back to normal priority")


def _restore(tids: list[int], rttime: tuple[int, int]) -> None:
    """Threads back to ``SCHED_OTHER`` and the CPU-time limit as it was."""
    for tid in tids:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
    with contextlib.suppress(OSError, ValueError):
        resource.setrlimit(resource.RLIMIT_RTTIME, rttime)
