"""The operator console of ``comshift fly``: a status line and single-key commands.

Keys (no Enter needed on a terminal): ``a`` arm (the operator's go: with ``--arm`` and a
terminal nothing arms before it; pressed again it does nothing), ``h`` hold, ``r`` retreat,
``l`` land, ``k`` kill (motors off, latched), ``q`` or Ctrl-C quit (the log is kept). The
status line shows the supervisor's state, the odometry age, the loop's period and compute time,
the commanded push force and the plate position, refreshed five times a second.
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


class Console:
    """Single keys from the terminal (cbreak mode) and a status line on stderr."""

    def __init__(self) -> None:
        self._fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        self._shown = 0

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

    def show(self, node: Any, k: int) -> None:
        """Refresh the status line every 50 cycles."""
        if k - self._shown < 50:
            return
        self._shown = k
        from comshift.control.types import OUTPUT
        from comshift.flight.node import STATE_CODES, TIMING_COLUMNS

        tm = dict(zip(TIMING_COLUMNS, node.timing[k], strict=True))
        o = OUTPUT.ix
        state = next((s for s, c in STATE_CODES.items() if c == tm["supervisor_state"]), "?")
        sys.stderr.write(
            f"\r{k * node.dt:7.1f} s  {state:11s} odom {tm['odometry_age_ms']:5.1f} ms  "
            f"period {tm['period_us']:7.0f} us  compute {tm['compute_us']:5.0f} us  "
            f"F1* {node.out[o.F_des_B]:6.1f} N  plate {node.est[_E.plate_l]:.3f} m  "
            f"{'[a]rm ' if state == 'idle' and node.arm and not node.go_given else ''}"
            "[h]old [r]etreat [l]and [k]ill [q]uit ")
        sys.stderr.flush()

    def close(self) -> None:
        """Restore the terminal."""
        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
        sys.stderr.write("\n")


from comshift.control.types import ESTIMATE  # noqa: E402

_E = ESTIMATE.ix
