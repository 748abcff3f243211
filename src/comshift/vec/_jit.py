"""Numba set-up shared by the kernels of :mod:`comshift.vec`.

Every kernel is compiled with ``cache=True`` (the machine code is stored beside the source, in
``__pycache__``, and reloaded by the next process) and ``error_model="numpy"`` (a division by zero
gives inf or nan as in NumPy instead of raising, so a non-finite state gives a non-finite command,
as on the plain path). ``fastmath`` stays off: the kernels evaluate the plain implementation's
expressions in the same order and must agree with it to round-off.

Numba invalidates a cached kernel when its own source file changes, not when a kernel it calls
from another file does. :func:`purge_stale_cache` therefore stamps the cache folder with a hash of
every kernel source and deletes the cached kernels when the hash changes; it runs once, when this
module is imported, before any kernel module is.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

_HERE = Path(__file__).parent
#: Modules whose kernels call one another; a change to any of them invalidates all caches.
KERNEL_SOURCES = ("_jit.py", "control.py", "plant.py", "sensors.py", "loop.py", "mj.py",
                  "batch.py")


def _source_hash() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for name in KERNEL_SOURCES:
        path = _HERE / name
        if path.exists():
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def purge_stale_cache() -> None:
    """Delete cached kernels compiled from other sources than the present ones.

    Silently does nothing where the cache folder is not writable (numba then falls back to its
    own per-user cache folder, which it keys by the source file's time stamp).
    """
    cache = _HERE / "__pycache__"
    stamp = cache / "comshift-kernels.stamp"
    want = _source_hash()
    try:
        if stamp.exists() and stamp.read_text() == want:
            return
        cache.mkdir(exist_ok=True)
        for f in cache.iterdir():
            if f.suffix in (".nbi", ".nbc"):
                f.unlink()
        stamp.write_text(want)
    except OSError:
        return


purge_stale_cache()

# Numba's default OpenMP layer (GNU libgomp, spin-then-sleep waiting) costs milliseconds per
# parallel call on small virtual machines; the work-queue layer costs tens of microseconds.
# Honour a layer the user chose.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

#: Decorator of a serial kernel.
jit = numba.njit(cache=True, error_model="numpy", nogil=True)
#: Decorator of a helper inlined into its callers at Numba's level (no call, no reference
#: counting of the arrays it receives: what the hot loops call per physics step).
ijit = numba.njit(cache=True, error_model="numpy", nogil=True, inline="always")
#: Decorator of a kernel that runs a ``numba.prange`` loop on all cores.
pjit = numba.njit(cache=True, error_model="numpy", parallel=True)
prange = numba.prange


def layout(*fields: tuple[str, int]) -> tuple[int, ...]:
    """Offsets of packed fields, then the total size.

    Args:
        fields: (name, size) in storage order; the names document the call site only.

    Returns:
        The offset of every field, in order, followed by the total length.
    """
    out, k = [], 0
    for _, size in fields:
        out.append(k)
        k += size
    out.append(k)
    return tuple(out)
