"""Import, while the compiled loop runs, the modules a command needs after it.

The loop kernels release the GIL (``nogil``), so on a machine with a second core the imports of
what comes after the loop (pandas for the log table, the Parquet writer, Matplotlib for the
figures: together about as long as the loop of a two-minute scenario) can run beside it instead
of after it. :class:`BackgroundImports` starts one daemon thread for the modules not yet
imported and shortens the interpreter's switch interval while it runs, so the loop's thread gets
the GIL back promptly between its chunks. An import that fails in the thread is left to fail
again, with its own error, where the module is really imported.
"""

from __future__ import annotations

import importlib
import sys
import threading
from collections.abc import Iterable
from types import TracebackType

#: Switch interval while the thread imports [s] (the interpreter's default is 5 ms).
SWITCH_INTERVAL_S = 2e-4


def _import_all(names: tuple[str, ...]) -> None:
    for name in names:
        try:
            importlib.import_module(name)
        except Exception:  # the real import, later, reports it
            return


class BackgroundImports:
    """``with BackgroundImports(["pandas", ...]):`` imports those modules in a thread.

    Leaving the block does not wait for the thread: the first real import of a module it is
    still importing waits for it (Python's per-module import lock).

    Args:
        names: module names, imported in this order.
    """

    def __init__(self, names: Iterable[str]) -> None:
        self.names = tuple(n for n in dict.fromkeys(names) if n not in sys.modules)
        self._thread: threading.Thread | None = None
        self._interval = sys.getswitchinterval()

    def __enter__(self) -> BackgroundImports:
        if self.names:
            self._thread = threading.Thread(target=_import_all, args=(self.names,),
                                            name="comshift-imports", daemon=True)
            self._interval = sys.getswitchinterval()
            sys.setswitchinterval(min(self._interval, SWITCH_INTERVAL_S))
            self._thread.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._thread is not None:
            sys.setswitchinterval(self._interval)

    def wait(self) -> None:
        """Wait until the thread has imported every module (or given up)."""
        if self._thread is not None:
            self._thread.join()
