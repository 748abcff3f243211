"""A CPU load generator for the tests: busy processes beside the test run.

``python -m pytest --cpu-load N ...`` (``conftest.py``) keeps N processes spinning for the whole
session, at the niceness of the test process itself (``nice python -m pytest --cpu-load 2``
loads both cores of a 2-core machine at the tests' own priority), so timing-sensitive tests (the
flight node, DDS between processes, the plate servo on a pseudo-terminal) are run as on a user's
loaded machine. ``python tests/cpu_load.py N -- CMD ...`` does the same around any command.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator

#: What each load process runs: a pure-Python spin (one core each, no memory) that ends by itself
#: once its parent is gone (a test run killed without its teardown leaves nothing spinning).
SPIN = ("import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n"
        "    for _ in range(200000):\n        pass\n")


@contextlib.contextmanager
def cpu_load(n: int) -> Iterator[list[subprocess.Popen]]:
    """``n`` busy processes while the block runs; each ended by its own id afterwards."""
    if n < 0:
        raise ValueError(f"cpu load {n}: must be >= 0 processes")
    procs = [subprocess.Popen([sys.executable, "-c", SPIN], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(timeout=30)


def main(argv: list[str]) -> int:
    """``cpu_load.py N -- CMD ...``: CMD's exit status, run beside N busy processes."""
    if len(argv) < 3 or argv[1] != "--" or not argv[0].isdigit():
        print("usage: python tests/cpu_load.py N -- CMD [ARG ...]", file=sys.stderr)
        return 2
    with cpu_load(int(argv[0])):
        return subprocess.call(argv[2:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
