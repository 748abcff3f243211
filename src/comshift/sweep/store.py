"""A sweep's output folder: definition, incremental rows, the table and the per-cell summary.

Layout of ``DIR``:

* ``sweep.json``: the resolved definition (:meth:`~comshift.sweep.spec.SweepDef.to_json`);
  ``--resume DIR`` lists the runs again from it.
* ``rows.jsonl``: one JSON line per finished run, appended and flushed as runs finish, so an
  interrupted (or killed) sweep keeps every finished row. A process killed while appending can
  leave a torn last line (no line end): :meth:`SweepDir.repair` cuts it off before a resume
  appends (its run is run again) and says so. Any other line that is not a row of this format
  (not UTF-8, not JSON, ill-typed) stops the resume with one line naming it.

Every other file is written whole or not at all (a temporary file, then a rename).
* ``table.parquet`` and ``table.csv``: one row per finished run, ordered by ``run``, with the
  derived columns of :mod:`comshift.sweep.verdict`; ``cells.csv``: one row per grid cell.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import pandas as pd

from comshift.errors import ComshiftInputError
from comshift.params.load import short_repr
from comshift.sim.engines import ENGINES
from comshift.sim.summary import atomic_write, atomic_write_text
from comshift.sweep.spec import SweepDef

SWEEP_JSON = "sweep.json"
ROWS = "rows.jsonl"
TABLE = "table.parquet"
TABLE_CSV = "table.csv"
CELLS_CSV = "cells.csv"
#: Largest ``sweep.json`` read back [bytes].
MAX_DEFINITION_BYTES = 16 << 20
#: Largest ``rows.jsonl`` read back [bytes].
MAX_ROWS_BYTES = 1 << 30


def _jsonable(v: Any) -> Any:
    """Plain JSON values (numpy scalars to Python; non-finite floats to None)."""
    if hasattr(v, "item") and not isinstance(v, list | dict | str):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


class SweepDir:
    """The output folder of one sweep."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._fh: IO[str] | None = None

    @property
    def rows_path(self) -> Path:
        """``rows.jsonl``."""
        return self.path / ROWS

    def exists(self) -> bool:
        """Whether the folder holds a sweep definition."""
        return (self.path / SWEEP_JSON).is_file()

    def create(self, defn: SweepDef) -> None:
        """Start a new sweep here.

        Raises:
            ComshiftInputError: the folder holds a sweep already, or its parent is missing.
        """
        if self.exists():
            raise ComshiftInputError(
                f"--out {self.path}: holds a sweep already; finish it with --resume {self.path} "
                "or choose another folder"
            )
        if not self.path.parent.exists():
            raise ComshiftInputError(f"--out {self.path}: folder {self.path.parent} does not exist")
        self.path.mkdir(exist_ok=True)
        text = json.dumps(defn.to_json(), indent=2, allow_nan=False, default=_jsonable)
        self.rows_path.touch()
        atomic_write_text(self.path / SWEEP_JSON, text + "\n")  # last: it marks a sweep

    def load(self) -> SweepDef:
        """The definition of the sweep in this folder, checked field by field.

        Raises:
            ComshiftInputError: no sweep here, or an unreadable, tampered or ill-typed
                definition (one line naming the file and the field).
        """
        f = self.path / SWEEP_JSON
        if not f.is_file():
            raise ComshiftInputError(f"--resume {self.path}: no {SWEEP_JSON} there (not a sweep)")
        if self.rows_path.exists() and not self.rows_path.is_file():
            raise ComshiftInputError(f"{self.rows_path}: not a regular file")
        data = _read_json(f, MAX_DEFINITION_BYTES)
        check_definition(data, str(f))
        return SweepDef.from_json(data, str(f))

    def repair(self) -> int:
        """Cut a torn last line (one without a line end) off ``rows.jsonl``.

        Returns:
            The number of bytes cut (0 when the file ends cleanly or is missing).
        """
        p = self.rows_path
        if not p.is_file():
            return 0
        size = p.stat().st_size
        if size == 0:
            return 0
        with p.open("rb+") as fh:
            fh.seek(size - 1)
            if fh.read(1) == b"\n":
                return 0
            keep = 0
            step = 1 << 16
            pos = size
            while pos > 0:  # the last line end, read backwards in blocks
                start = max(0, pos - step)
                fh.seek(start)
                i = fh.read(pos - start).rfind(b"\n")
                if i >= 0:
                    keep = start + i + 1
                    break
                pos = start
            fh.truncate(keep)
            fh.flush()
            os.fsync(fh.fileno())
        return size - keep

    def rows(self) -> list[dict[str, Any]]:
        """Every row of ``rows.jsonl`` (a torn last line, with no line end, is left out).

        Raises:
            ComshiftInputError: a line that is not a row (not UTF-8, not a JSON object, a
                ``run`` that is not a whole number, a ``key`` that is not text), named by number.
        """
        p = self.rows_path
        if not p.is_file():
            return []
        if p.stat().st_size > MAX_ROWS_BYTES:
            raise ComshiftInputError(f"{p}: larger than the limit of {MAX_ROWS_BYTES} bytes")
        data = p.read_bytes()
        lines = data.split(b"\n")
        lines.pop()  # after the last line end: empty, or a torn line
        out = []
        for n, raw in enumerate(lines, start=1):
            if not raw.strip():
                continue
            out.append(_row_of_line(raw, f"{p}: line {n}"))
        return out

    def finished(self, keys: Iterable[str]) -> dict[str, dict[str, Any]]:
        """The stored rows of the runs named by ``keys`` (last one wins), by key."""
        wanted = set(keys)
        return {r["key"]: r for r in self.rows() if r["key"] in wanted}

    def append(self, row: Mapping[str, Any]) -> None:
        """Append one finished row and flush it to disk (a torn last line is cut off first)."""
        if self._fh is None:
            self.repair()
            self._fh = self.rows_path.open("a", encoding="utf-8")
        clean = {k: _jsonable(v) for k, v in row.items()}
        try:
            self._fh.write(json.dumps(clean, allow_nan=False) + "\n")
            self._fh.flush()
        except OSError as exc:  # a full disk: the row may be torn (resume cuts it off)
            raise OSError(exc.errno, f"cannot append a row: {exc.strerror or exc}; the rows "
                          f"before it are kept (free space, then comshift sweep --resume "
                          f"{self.path})", str(self.rows_path)) from None

    def close(self) -> None:
        """Close ``rows.jsonl`` (a failing close, on a full disk, is not raised again)."""
        if self._fh is not None:
            fh, self._fh = self._fh, None
            try:
                fh.close()
            except OSError:  # the buffered rest could not be written: append raised already
                pass

    def write_tables(self, table: pd.DataFrame, cells: pd.DataFrame) -> list[Path]:
        """Write ``table.parquet``, ``table.csv`` and ``cells.csv``; returns their paths."""
        paths = [self.path / TABLE, self.path / TABLE_CSV, self.path / CELLS_CSV]
        atomic_write(paths[0], lambda p: table.to_parquet(p, index=False))
        atomic_write(paths[1], lambda p: table.to_csv(p, index=False))
        atomic_write(paths[2], lambda p: cells.to_csv(p, index=False))
        return paths


def _read_json(path: Path, limit: int) -> Any:
    """The JSON document of ``path``: one line for a file too large, not UTF-8 or not JSON."""
    try:
        raw = path.read_bytes() if path.stat().st_size <= limit else None
    except OSError as exc:
        raise ComshiftInputError(f"{path}: cannot read ({exc.strerror})") from None
    if raw is None:
        raise ComshiftInputError(f"{path}: larger than the limit of {limit} bytes")
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ComshiftInputError(f"{path}: not a UTF-8 text file ({exc.reason} at byte "
                                 f"{exc.start})") from None
    except json.JSONDecodeError as exc:
        raise ComshiftInputError(f"{path}: not valid JSON ({exc.msg} at line {exc.lineno})"
                                 ) from None
    except RecursionError:
        raise ComshiftInputError(f"{path}: not valid JSON (nested too deep)") from None


def _row_of_line(raw: bytes, where: str) -> dict[str, Any]:
    """One stored row from its line of ``rows.jsonl``, its types checked."""
    try:
        row = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ComshiftInputError(f"{where}: not UTF-8 text ({exc.reason} at byte {exc.start}); "
                                 "the file was changed outside comshift") from None
    except (json.JSONDecodeError, RecursionError):
        raise ComshiftInputError(f"{where}: not a JSON row; the file was changed outside "
                                 "comshift (delete the line to resume)") from None
    if not isinstance(row, dict):
        raise ComshiftInputError(f"{where}: a row must be a JSON object, got "
                                 f"{type(row).__name__}")
    run = row.get("run")
    if isinstance(run, bool) or not isinstance(run, int) or run < 0:
        raise ComshiftInputError(f"{where}: run = {short_repr(run)} must be a whole number >= 0")
    if not isinstance(row.get("key"), str):
        raise ComshiftInputError(f"{where}: key = {short_repr(row.get('key'))} must be text")
    if not isinstance(row.get("outcome", ""), str):
        raise ComshiftInputError(f"{where}: outcome = {short_repr(row.get('outcome'))} must be "
                                 "text")
    return row


#: Optional fields of ``sweep.json`` and the JSON types they must have (None: null).
_OPTIONAL: dict[str, tuple[Any, ...]] = {
    "controller": (str, None), "allocator": (str, None), "title": (str,), "command": (str,),
    "scenario_hash": (str,), "plot": (dict,), "limits": (dict,)}

#: Fields of ``sweep.json`` and the JSON types they must have.
_FIELDS: dict[str, tuple[type, ...]] = {
    "scenario": (str,), "engine": (str,), "params_file": (str, type(None)), "seeds": (int,),
    "seed0": (int,), "draw_seed": (int,), "steady_phase": (str,), "k_t": (int, float),
    "sets": (dict,), "set_texts": (list,), "axes": (list,), "draws": (list,),
}


def check_definition(data: Any, source: str) -> None:
    """Check the types and ranges of a ``sweep.json`` document before it is used.

    Raises:
        ComshiftInputError: one line naming the file, the field and the rule.
    """
    if not isinstance(data, dict):
        raise ComshiftInputError(f"{source}: must be a JSON object (a sweep definition), got "
                                 f"{type(data).__name__}")
    for name, types in _FIELDS.items():
        if name not in data:
            raise ComshiftInputError(f"{source}: not a complete sweep definition (no '{name}')")
        v = data[name]
        if isinstance(v, bool) or not isinstance(v, types):
            want = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise ComshiftInputError(f"{source}: {name} = {short_repr(v)} must be {want}")
    for name, types in _OPTIONAL.items():
        v = data.get(name)
        if name not in data or (v is None and None in types):
            continue
        if isinstance(v, bool) or not isinstance(v, tuple(t for t in types if t is not None)):
            want = " or ".join("null" if t is None else t.__name__ for t in types)
            raise ComshiftInputError(f"{source}: {name} = {short_repr(v)} must be {want}")
    if isinstance(data.get("limits"), dict):
        from comshift.sweep.verdict import check_limits

        check_limits(data["limits"], f"{source}: limits")
    if data["engine"] not in ENGINES:
        raise ComshiftInputError(f"{source}: engine = {short_repr(data['engine'])}: choose one "
                                 f"of {', '.join(ENGINES)}")
    from comshift.sweep.spec import MAX_RUNS

    if not 1 <= data["seeds"] <= MAX_RUNS:
        raise ComshiftInputError(f"{source}: seeds = {data['seeds']} must be in 1..{MAX_RUNS}")
    for name in ("seed0", "draw_seed"):
        if data[name] < 0:
            raise ComshiftInputError(f"{source}: {name} = {data[name]} must be >= 0")
    n = data["seeds"]
    for i, a in enumerate(data["axes"]):
        vals = a.get("values") if isinstance(a, dict) else None
        if not isinstance(vals, list) or not vals:
            raise ComshiftInputError(f"{source}: axes.{i}.values must be a non-empty list")
        for k in ("text", "name", "key", "transform"):
            if not isinstance(a.get(k), str):
                raise ComshiftInputError(f"{source}: axes.{i}.{k} must be text")
        n *= len(vals)
    if n > MAX_RUNS:
        raise ComshiftInputError(f"{source}: {n} runs is more than the limit of {MAX_RUNS}")
    for i, d in enumerate(data["draws"]):
        if not isinstance(d, dict) or not all(isinstance(d.get(k), str) for k in
                                              ("text", "name", "key", "transform", "dist")):
            raise ComshiftInputError(f"{source}: draws.{i} is not a draw definition")
        a, b = d.get("a"), d.get("b")
        if any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
               for v in (a, b)):
            raise ComshiftInputError(f"{source}: draws.{i}: a and b must be finite numbers")
        ok = {"uniform": a < b, "loguniform": 0 < a < b, "normal": b > 0}.get(d["dist"])
        if not ok:
            raise ComshiftInputError(f"{source}: draws.{i} = {short_repr(d['text'])}: "
                                     f"dist {short_repr(d['dist'])} with a = {a}, b = {b} is "
                                     "not a valid draw")
