"""Helpers shared by the sub-commands: JSON output, tables, parameter loading."""

from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import os
import re
import stat
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

from comshift.errors import ComshiftInputError

if TYPE_CHECKING:
    from comshift.params import PlatformParams


def add_params_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--params FILE`` (partial YAML over the bundled default)."""
    p.add_argument(
        "--params", metavar="FILE", help="platform parameter YAML (partial, over the default)"
    )


def add_plugin_args(p: argparse.ArgumentParser) -> None:
    """Add ``--controller module:Class`` and ``--allocator pinv|bounded|module:Class``."""
    p.add_argument(
        "--controller", metavar="MODULE:CLASS",
        help="a controller of your own instead of the compiled law (module:Class or "
        "file.py:Class; protocol: comshift.control.controller.ControllerPlugin)")
    p.add_argument(
        "--allocator", metavar="NAME|MODULE:CLASS",
        help="pinv (the paper's, clipped), bounded, or an allocator of your own for the steps "
        "whose pseudo-inverse leaves the rotor box (module:Class or file.py:Class; protocol: "
        "comshift.control.allocation.AllocatorPlugin; example: "
        "examples/prioritised_allocator.py:PrioritisedAllocator)")


def plugin_options(args: argparse.Namespace, sets: dict[str, Any]) -> dict[str, Any]:
    """``resolve`` keywords of ``--controller``/``--allocator`` (pinv, bounded: into ``sets``)."""
    alloc = getattr(args, "allocator", None)
    if alloc in ("pinv", "bounded"):
        sets["allocator"] = alloc
        alloc = None
    return {"controller": getattr(args, "controller", None), "allocator": alloc}


def params_from_args(args: argparse.Namespace, overrides: Sequence[str] = ()) -> PlatformParams:
    """Resolve the platform parameters named by ``--params`` plus ``key=value`` overrides."""
    from comshift.params import load_params
    from comshift.params.load import parse_assignment

    over = dict(parse_assignment(s) for s in overrides)
    return load_params(getattr(args, "params", None), over)


def print_json(obj: Any) -> None:
    """Print ``obj`` as indented JSON (NaN and inf rejected: they are not JSON)."""
    print(json.dumps(obj, indent=2, allow_nan=False))


def format_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A plain aligned text table; floats with 4 significant digits."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "nan" if math.isnan(v) else f"{v:.4g}"
        if isinstance(v, list | tuple):
            return "[" + ", ".join(cell(x) for x in v) + "]"
        return str(v)

    body = [[cell(v) for v in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h)
              for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in body]
    return "\n".join(out)


def check_png_path(path: str | None) -> Path | None:
    """Validate a ``--plot`` target before any work: a .png name in an existing, writable folder.

    An existing PNG is overwritten (a figure, rewritten atomically).
    """
    if path is None:
        return None
    return check_out_file(path, "--plot", suffix=".png")


def add_force_arg(p: argparse.ArgumentParser, what: str) -> None:
    """Add ``--force``: overwrite ``what`` where it exists already."""
    p.add_argument("--force", action="store_true",
                   help=f"overwrite {what} (without it an existing result is never replaced)")


def safe_name(name: str) -> str:
    """``name`` as one harmless path component (scenario names become folder names).

    Characters other than letters, digits, ``.``, ``_`` and ``-`` become ``_``; leading dots are
    dropped (no ``..``, no hidden folders); an empty result is ``run``. So ``../../x`` is
    ``_.._x`` and ``/abs`` is ``_abs``: a default output folder stays under ``runs/``.
    """
    text = re.sub(r"[^A-Za-z0-9._-]", "_", str(name))[:100].lstrip(".")
    return text or "run"


def _probe_writable(folder: Path, option: str, path: Path) -> None:
    """Create and remove a temporary folder in ``folder``: can this process write there?"""
    try:
        tempfile.TemporaryDirectory(dir=folder, prefix=".comshift-probe-").cleanup()
    except OSError as exc:
        raise ComshiftInputError(
            f"{option} {path}: cannot write in {folder} ({exc.strerror})") from None


def _existing_ancestor(path: Path, option: str) -> Path:
    """The nearest existing folder above ``path``; a file on the way is an error."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ComshiftInputError(f"{option} {path}: {parent} is a file, not a folder")
    return parent


def check_out_dir(path: str | Path, option: str = "--out", *, results: Sequence[str] = (),
                  force: bool = False) -> Path:
    """Validate an output folder before any work is done; creates nothing.

    Args:
        path: the folder (it may not exist yet; missing parents are made later).
        option: the option's name for messages.
        results: file names that mark a finished result there (``summary.json``).
        force: whether such results may be overwritten.

    Returns:
        ``path`` as a Path.

    Raises:
        ComshiftInputError: ``path`` or a folder above it is a file, the place is not writable,
            or it holds results and ``force`` is false.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ComshiftInputError(f"{option} {p}: is a file, not a folder")
    if p.is_dir():
        odd = [r for r in results if (p / r).exists() and not (p / r).is_file()
               and r != "runs"]
        if odd:
            raise ComshiftInputError(f"{option} {p}: {odd[0]} there is not a regular file")
        found = [r for r in results if (p / r).exists()]
        if found and not force:
            raise ComshiftInputError(
                f"{option} {p}: holds results already ({', '.join(found)}); pass --force to "
                "overwrite them or choose another folder")
        _probe_writable(p, option, p)
    else:
        _probe_writable(_existing_ancestor(p, option), option, p)
    return p


def check_out_file(path: str | Path, option: str, *, suffix: str | None = None,
                   force: bool = True) -> Path:
    """Validate an output file before any work is done; creates nothing.

    Args:
        path: the file.
        option: the option's name for messages.
        suffix: the suffix the name must end in (``.xml``), or None.
        force: whether an existing file may be overwritten.

    Raises:
        ComshiftInputError: a folder of that name, a missing or unwritable folder, a file on the
            way, the wrong suffix, or an existing file without ``force``.
    """
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise ComshiftInputError(f"{option} {path}: the file name must end in {suffix}")
    if p.is_dir():
        raise ComshiftInputError(f"{option} {p}: is a folder, not a file")
    if not p.parent.exists():
        raise ComshiftInputError(f"{option} {p}: folder {p.parent} does not exist")
    if not p.parent.is_dir():
        raise ComshiftInputError(f"{option} {p}: {p.parent} is a file, not a folder")
    if p.exists() and not p.is_file():  # a device, a pipe: never replaced, even with --force
        raise ComshiftInputError(f"{option} {p}: exists and is not a regular file")
    if p.exists() and not force:
        raise ComshiftInputError(f"{option} {p}: exists already; pass --force to overwrite it")
    _probe_writable(p.parent, option, p)
    return p


#: The lock file of an output folder (:func:`lock_out_dir`); it exists while a command writes
#: there and is removed when it ends (a killed command leaves it unlocked: flock ends with the
#: process).
LOCK_NAME = ".comshift.lock"


class FolderLock:
    """An exclusive lock on an output folder: ``fcntl.flock`` on ``DIR/.comshift.lock``.

    The operating system releases it when the process ends, however it ends, so a crashed or
    killed run never leaves a stale lock. :meth:`release` (or leaving the ``with`` block)
    removes the lock file, and the folder too when this lock made it and it is still empty.
    """

    def __init__(self, folder: Path, fd: int, made: Path | None) -> None:
        self.folder = folder
        self.path = folder / LOCK_NAME
        self._fd: int | None = fd
        self._made = made

    def release(self) -> None:
        """Remove the lock file (while still holding the lock), then unlock."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            st = os.fstat(fd)
            with contextlib.suppress(OSError):
                now = os.stat(self.path, follow_symlinks=False)
                if (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino):
                    os.unlink(self.path)
        finally:
            os.close(fd)
        if self._made is not None:  # made for this run and nothing written: leave no trace
            with contextlib.suppress(OSError):
                for d in (self.folder, *self.folder.parents):
                    d.rmdir()
                    if d == self._made:
                        break

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.release()


def _holder(fd: int) -> str:
    """`` (pid N)`` from a lock file's content, or "" when it holds no pid."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return ""
    return f" (pid {int(text)})" if text.isdigit() else ""


def lock_out_dir(path: str | Path, option: str = "--out") -> FolderLock:
    """Create the output folder ``path`` (and its parents) and lock it for this process.

    Two commands never write into one folder at once: the second one is refused in one line.
    The lock is ``fcntl.flock`` on ``path/.comshift.lock`` (:class:`FolderLock`), held until
    :meth:`FolderLock.release` or the end of the process.

    Raises:
        ComshiftInputError: the folder cannot be made, its lock file is not a regular file, or
            another process holds the lock.
    """
    import fcntl

    p = Path(path)
    top = p
    while not top.parent.exists() and top.parent != top.parent.parent:
        top = top.parent
    made = None if p.exists() else top
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ComshiftInputError(f"{option} {p}: cannot make the folder "
                                 f"({exc.strerror or exc})") from None
    lock = p / LOCK_NAME
    for _ in range(100):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
        except OSError as exc:
            why = "a link" if exc.errno == errno.ELOOP else exc.strerror
            raise ComshiftInputError(f"{option} {p}: cannot open its lock file {lock} ({why})"
                                     ) from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            os.close(fd)
            raise ComshiftInputError(f"{option} {p}: its lock file {lock} is not a regular file")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            who = _holder(fd)
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise ComshiftInputError(
                    f"{option} {p}: in use by another comshift process{who} (lock {lock}); "
                    "wait for it to end or choose another folder") from None
            raise ComshiftInputError(f"{option} {p}: cannot lock {lock} ({exc.strerror})"
                                     ) from None
        try:  # the holder before us may have removed the file after we opened it: look again
            now = os.stat(lock, follow_symlinks=False)
            same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
        except OSError:
            same = False
        if same:
            break
        os.close(fd)
    else:  # pragma: no cover - a lock file replaced 100 times in a row
        raise ComshiftInputError(f"{option} {p}: its lock file {lock} keeps changing")
    with contextlib.suppress(OSError):  # who holds it, for the message of the next one
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return FolderLock(p, fd, made)


def claim_out_dir(path: str | Path, option: str = "--out", *, results: Sequence[str] = (),
                  force: bool = False) -> FolderLock:
    """:func:`check_out_dir`, then :func:`lock_out_dir`, then the results checked again.

    The second look, under the lock, catches a command that finished its results in the folder
    between the first look and the lock (without ``force`` they are not overwritten either).
    """
    check_out_dir(path, option, results=results, force=force)
    lock = lock_out_dir(path, option)
    try:
        check_out_dir(path, option, results=results, force=force)
    except BaseException:
        lock.release()
        raise
    return lock


def plugin_label(controller: Any = None, allocator: Any = None) -> str:
    """How messages name the plug-ins given: ``--controller X``, ``--allocator Y`` or both."""
    said = [f"--{kind} {spec}" for kind, spec in (("controller", controller),
                                                  ("allocator", allocator))
            if isinstance(spec, str)]
    return " and ".join(said) or "a plug-in"


@contextlib.contextmanager
def plugin_exit_is_an_error(what: str = "a plug-in") -> Iterator[None]:
    """Within: ``sys.exit`` from user code (a plug-in imported or built) is one line, exit 2.

    Without it a plug-in that calls ``sys.exit(0)`` while being loaded ends the command with
    status 0 and nothing written.

    Args:
        what: the plug-in, for the message (:func:`plugin_label`).
    """
    try:
        yield
    except SystemExit as exc:
        raise ComshiftInputError(f"{what}: the plug-in called sys.exit({exc.code!r}) while "
                                 "being loaded") from None
