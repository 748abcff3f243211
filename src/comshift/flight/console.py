"""The operator console of ``comshift fly``: a status line and single-key commands.

Keys (no Enter needed on a terminal): ``a`` arm (the operator's go: with ``--arm`` and a
terminal nothing arms before it; pressed again it does nothing), ``h`` hold, ``r`` retreat,
``l`` land, ``k`` kill (motors off, latched), ``q`` or Ctrl-C quit (the log is kept). The
status line shows the supervisor's state, the odometry age, the loop's period and compute time,
the commanded push force and the plate position, refreshed five times a second. Every event
(a failsafe, a mode switch, the engagement's steps) is printed on a line of its own the moment it
fires, with its reason (:func:`event_line`); without a terminal they go to stderr as they fire
(:func:`print_event`), unless ``--quiet``.
"""

from __future__ import annotations

import os
import select
import sys
import termios
import tty
from typing import Any

#: Key -> operator command of the supervisor (``Operator`` values).
KEYS = {"a": "arm", "h": "hold", "r": "retreat", "l": "land", "k": "kill"}


def fmt_us(x: float | None) -> str:
    """A duration in microseconds for a person: ``766 us``, ``26.6 ms``, ``-`` when unknown."""
    if x is None or x != x:
        return "-"
    return f"{x:.0f} us" if abs(x) < 10_000 else f"{x * 1e-3:.1f} ms"


def event_line(record: dict[str, Any]) -> str:
    """One event as a console line: time, state, cause and its message."""
    t = record.get("t_s")
    t_txt = f"{t:7.2f} s" if isinstance(t, int | float) and t == t else "      - s"
    return f"{t_txt}  {record.get('state', '-'):11s} {record.get('cause', '?')}: " \
           f"{record.get('message', '')}"


def print_event(record: dict[str, Any]) -> None:
    """Print an event on stderr as it fires (no terminal: one line each, flushed)."""
    sys.stderr.write(event_line(record) + "\n")
    sys.stderr.flush()


class Console:
    """Single keys from the terminal (cbreak mode) and a status line on stderr."""

    def __init__(self) -> None:
        self._fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        self._shown = -(1 << 30)

    def key(self) -> str | None:
        """The operator command of a key pressed since the last call, or None.

        Raises:
            KeyboardInterrupt: on ``q``.
        """
        if not select.select([self._fd], [], [], 0.0)[0]:
            return None
        ch = os.read(self._fd, 1).decode(errors="ignore").lower()
        if ch == "q":
            raise KeyboardInterrupt
        return KEYS.get(ch)

    def event(self, record: dict[str, Any]) -> None:
        """An event the moment it fires: on its own line, the status line redrawn after it."""
        sys.stderr.write("\r\x1b[K" + event_line(record) + "\n")
        sys.stderr.flush()
        self._shown = -(1 << 30)  # redraw the status line at the next cycle

    def show(self, node: Any, k: int) -> None:
        """Refresh the status line every 50 cycles (and right after an event)."""
        if k - self._shown < 50:
            return
        self._shown = k
        sys.stderr.write("\r\x1b[K" + status_line(node, k))
        sys.stderr.flush()

    def close(self) -> None:
        """Restore the terminal."""
        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
        sys.stderr.write("\n")


def status_line(node: Any, k: int) -> str:
    """The console's status line at cycle ``k`` of ``node`` (numbers rounded, ages >= 0)."""
    from comshift.control.types import OUTPUT
    from comshift.flight.node import FROZEN_STATES, STATE_CODES, TIMING_COLUMNS

    tm = dict(zip(TIMING_COLUMNS, node.timing[k], strict=True))
    o = OUTPUT.ix
    state = next((s for s, c in STATE_CODES.items() if c == tm["supervisor_state"]), "?")
    age = max(0.0, float(tm["odometry_age_ms"]))
    f_est = getattr(node, "f_n_est_N", float("nan"))
    frozen = " (held)" if state in FROZEN_STATES else ""
    keys = "[a]rm " if state == "idle" and node.arm and not node.go_given else ""
    return (f"{k * node.dt:7.1f} s  {state:11s} odom {age:5.1f} ms  "
            f"period {fmt_us(tm['period_us']):>8s}  compute {fmt_us(tm['compute_us']):>8s}  "
            f"F1* {node.out[o.F_des_B]:6.1f} N{frozen}  F_est {f_est:6.1f} N  "
            f"plate {node.est[_E.plate_l]:.3f} m  {keys}[h]old [r]etreat [l]and [k]ill [q]uit ")


from comshift.control.types import ESTIMATE  # noqa: E402

_E = ESTIMATE.ix
