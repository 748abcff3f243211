"""A sweep's output folder: definition, incremental rows, the table and the per-cell summary.

Layout of ``DIR``:

* ``sweep.json``: the resolved definition (:meth:`~comshift.sweep.spec.SweepDef.to_json`);
  ``--resume DIR`` lists the runs again from it.
* ``rows.jsonl``: one JSON line per finished run, appended and flushed as runs finish, so an
  interrupted (or killed) sweep keeps every finished row; a torn last line is ignored.
* ``table.parquet`` and ``table.csv``: one row per finished run, ordered by ``run``, with the
  derived columns of :mod:`comshift.sweep.verdict`; ``cells.csv``: one row per grid cell.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import IO, Any

import pandas as pd

from comshift.errors import ComshiftInputError
from comshift.sweep.spec import SweepDef

SWEEP_JSON = "sweep.json"
ROWS = "rows.jsonl"
TABLE = "table.parquet"
TABLE_CSV = "table.csv"
CELLS_CSV = "cells.csv"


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
        (self.path / SWEEP_JSON).write_text(text + "\n")
        self.rows_path.touch()

    def load(self) -> SweepDef:
        """The definition of the sweep in this folder.

        Raises:
            ComshiftInputError: no sweep here, or an unreadable definition.
        """
        f = self.path / SWEEP_JSON
        if not f.is_file():
            raise ComshiftInputError(f"--resume {self.path}: no {SWEEP_JSON} there (not a sweep)")
        try:
            data = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ComshiftInputError(f"{f}: not valid JSON ({exc.msg})") from None
        return SweepDef.from_json(data, str(f))

    def rows(self) -> list[dict[str, Any]]:
        """Every complete line of ``rows.jsonl`` (a torn or foreign line is skipped)."""
        if not self.rows_path.is_file():
            return []
        out = []
        for line in self.rows_path.read_text().splitlines():
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(row, dict) and "key" in row and "run" in row:
                out.append(row)
        return out

    def finished(self, keys: Iterable[str]) -> dict[str, dict[str, Any]]:
        """The stored rows of the runs named by ``keys`` (last one wins), by key."""
        wanted = set(keys)
        return {r["key"]: r for r in self.rows() if r["key"] in wanted}

    def append(self, row: Mapping[str, Any]) -> None:
        """Append one finished row and flush it to disk."""
        if self._fh is None:
            self._fh = self.rows_path.open("a", encoding="utf-8")
        clean = {k: _jsonable(v) for k, v in row.items()}
        self._fh.write(json.dumps(clean, allow_nan=False) + "\n")
        self._fh.flush()

    def close(self) -> None:
        """Close ``rows.jsonl``."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def write_tables(self, table: pd.DataFrame, cells: pd.DataFrame) -> list[Path]:
        """Write ``table.parquet``, ``table.csv`` and ``cells.csv``; returns their paths."""
        paths = [self.path / TABLE, self.path / TABLE_CSV, self.path / CELLS_CSV]
        table.to_parquet(paths[0], index=False)
        table.to_csv(paths[1], index=False)
        cells.to_csv(paths[2], index=False)
        return paths
