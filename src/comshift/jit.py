"""The one switch between compiled and interpreted hot code.

Every hot function of comshift (the control law, the reference plant, the sensors, the closed
loop, the wrench observer) is written once, as a plain function over float64 rows and scalars
that Numba accepts. The decorators below compile it (the default) or leave it as Python:

* ``COMSHIFT_JIT=1`` (default): Numba, ``cache=True`` (machine code stored beside the sources
  and reloaded by the next process), ``error_model="numpy"`` (a division by zero gives inf or nan
  instead of raising), ``fastmath`` off (compiled and interpreted agree to round-off).
* ``COMSHIFT_JIT=0``: the very same functions run in the Python interpreter, for pdb, coverage
  and plain tracebacks (slow: about 100 times slower than compiled).

The switch is read once, when this module is first imported. :data:`ENABLED` says which way it
went; :func:`comshift.jit.enabled` is the same as a function.

Numba invalidates a cached kernel when its own source file changes, not when a kernel it calls
from another file does, nor when a packed-row declaration (:mod:`comshift.rows`) it indexes with
changes. The caches are therefore stamped with a hash of every source file of the package and
cleared when the hash changes, once per process, before the first kernel is compiled or loaded.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_PKG = Path(__file__).parent


def _flag(value: str | None) -> bool:
    return (value or "1").strip().lower() not in ("0", "false", "no", "off")


#: Whether the hot code runs compiled (``COMSHIFT_JIT`` unset or not 0/false/no/off).
ENABLED: bool = _flag(os.environ.get("COMSHIFT_JIT"))


def enabled() -> bool:
    """Whether the hot code runs compiled (see :data:`ENABLED`)."""
    return ENABLED


def _sources() -> list[Path]:
    return sorted(_PKG.rglob("*.py"))


def _source_hash(numba_version: str, sources: list[Path]) -> str:
    h = hashlib.sha256(numba_version.encode())
    for path in sources:
        h.update(str(path.relative_to(_PKG)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


#: Name of the stamp file in each cache folder.
STAMP = "comshift-jit.stamp"


def purge_stale_cache(numba_version: str) -> None:
    """Delete cached kernels compiled from other sources than the present ones.

    Does nothing where a cache folder is not writable (Numba then falls back to its per-user
    cache folder, keyed by the source file's time stamp).
    """
    sources = _sources()
    want = _source_hash(numba_version, sources)
    for folder in sorted({path.parent / "__pycache__" for path in sources}):
        stamp = folder / STAMP
        try:
            if stamp.exists() and stamp.read_text() == want:
                continue
            folder.mkdir(exist_ok=True)
            for f in folder.iterdir():
                if f.suffix in (".nbi", ".nbc"):
                    f.unlink()
            stamp.write_text(want)
        except OSError:
            continue


def _identity(fn: F) -> F:
    return fn


def defer_blas_check() -> bool:
    """Import Numba's array module with its BLAS check deferred to the first kernel needing BLAS.

    ``numba.np.arraymath`` asks at import (on the first kernel compiled or loaded) whether
    SciPy's BLAS loads, by importing ``scipy.linalg`` (about 0.2 s of a command's start-up),
    whatever the kernels call; no kernel of comshift calls BLAS. Imported here with that check
    answered yes (SciPy is a dependency): a kernel that does use BLAS (``np.dot``,
    ``np.linalg``) still imports it, through Numba's own check, when it is compiled or first
    run. Does nothing where the module is imported already or Numba's layout differs.

    Returns:
        Whether the module was imported so.
    """
    import sys

    if "numba.np.arraymath" in sys.modules:
        return False
    try:
        from numba.np import linalg as nl
    except ImportError:
        return False
    real = getattr(nl, "ensure_blas", None)
    if real is None:
        return False
    nl.ensure_blas = _no_check
    try:
        from numba.np import arraymath
    finally:
        nl.ensure_blas = real
    if getattr(arraymath, "ensure_blas", None) is _no_check:
        arraymath.ensure_blas = real
    return True


def _no_check() -> None:
    return None


if ENABLED:
    import numba

    purge_stale_cache(numba.__version__)
    defer_blas_check()
    # Numba's default OpenMP layer (spin-then-sleep waiting) costs milliseconds per parallel
    # call on small virtual machines; the work-queue layer costs tens of microseconds. Honour a
    # layer the user chose.
    if "NUMBA_THREADING_LAYER" not in os.environ:
        numba.config.THREADING_LAYER = "workqueue"

    #: Decorator of a serial kernel.
    jit: Callable[[F], F] = numba.njit(cache=True, error_model="numpy", nogil=True)
    #: Decorator of a small helper inlined into its callers at Numba's level (no call, no
    #: reference counting of the arrays it receives).
    ijit: Callable[[F], F] = numba.njit(
        cache=True, error_model="numpy", nogil=True, inline="always"
    )
    #: Decorator of a kernel that runs a ``prange`` loop on all cores.
    pjit: Callable[[F], F] = numba.njit(cache=True, error_model="numpy", parallel=True)
    prange = numba.prange
else:
    jit = ijit = pjit = _identity
    prange = range
