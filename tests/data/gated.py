"""A plug-in controller that holds runs at a gate the test opens: signal races made certain.

comshift's own :class:`~comshift.control.controller.Controller`, except that at its first step
each run takes the next number 1, 2, ... (a file ``run-N`` created exclusively in the folder
``$COMSHIFT_TEST_GATE``, so two processes never take the same one); runs numbered above
``$COMSHIFT_TEST_GATE_FREE`` (default 0) then wait while the file ``closed`` is in that folder.
A test starts a command with the gate closed, waits for :func:`blocked`, signals or kills, then
:func:`release` lets the held runs go on. Used as ``--controller tests/data/gated.py:Gated``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from comshift.control.controller import Controller

SPEC = f"{Path(__file__)}:Gated"


def _take_number(folder: Path) -> int:
    n = 1
    while True:
        try:
            os.close(os.open(folder / f"run-{n}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return n
        except FileExistsError:
            n += 1


class Gated(Controller):
    """:class:`Controller`, held at its first step while the gate is closed (module doc)."""

    def step_rows(self, est: np.ndarray, ref: np.ndarray, out: np.ndarray) -> None:
        """The controller's step, after the gate on the first call."""
        if not getattr(self, "_through", False):
            folder = Path(os.environ["COMSHIFT_TEST_GATE"])
            if _take_number(folder) > int(os.environ.get("COMSHIFT_TEST_GATE_FREE", "0")):
                while (folder / "closed").exists():
                    time.sleep(0.02)
            self._through = True
        super().step_rows(est, ref, out)


def closed_gate(folder: Path, free: int = 0) -> dict[str, str]:
    """Make a closed gate in ``folder``; returns the environment variables a command needs."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "closed").touch()
    return {"COMSHIFT_TEST_GATE": str(folder), "COMSHIFT_TEST_GATE_FREE": str(free)}


def blocked(folder: Path, free: int = 0, *, timeout_s: float = 300.0, proc=None) -> bool:
    """Wait until a run waits at the gate (more than ``free`` numbers taken); False on timeout
    or when ``proc`` (a Popen) ended first."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if len(list(folder.glob("run-*"))) > free:
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def release(folder: Path) -> None:
    """Open the gate: held runs go on."""
    (folder / "closed").unlink(missing_ok=True)
