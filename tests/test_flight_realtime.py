"""Real-time scheduling of the flight loops (comshift.flight.realtime): set, undone, guarded."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from comshift.flight import realtime

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


def test_priority_zero_changes_nothing():
    before = os.sched_getscheduler(0)
    with realtime.hold(0):
        assert os.sched_getscheduler(0) == before


def test_not_permitted_is_one_line(monkeypatch):
    def refuse(*a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    with pytest.raises(realtime.RealtimeError) as e, realtime.hold(10):
        pass
    assert "CAP_SYS_NICE" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.skipif(not ROOT, reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_every_thread_in_fifo_then_back():
    import threading

    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()  # a thread that exists before: it is moved too
    try:
        with realtime.hold(5):
            policies = {int(tid): os.sched_getscheduler(int(tid))
                        for tid in os.listdir("/proc/self/task")}
            assert set(policies.values()) == {os.SCHED_FIFO}
            assert os.sched_getparam(0).sched_priority == 5
        assert os.sched_getscheduler(0) == os.SCHED_OTHER
        assert os.sched_getscheduler(t.native_id) == os.SCHED_OTHER
    finally:
        stop.set()
        t.join()


@pytest.mark.skipif(not ROOT, reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_a_runaway_loop_is_demoted_not_killed():
    """A loop that never blocks at real-time priority: SIGXCPU after 0.5 s puts the process back
    to normal priority, and it lives on (a flight goes on; the summary warns)."""
    code = textwrap.dedent("""
        import os, time
        from comshift.flight import realtime
        with realtime.hold(3):
            t = time.process_time()
            while time.process_time() - t < 1.0 and not realtime.demoted:
                pass
            print(os.sched_getscheduler(0) == os.SCHED_OTHER, len(realtime.demoted))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "1"]
