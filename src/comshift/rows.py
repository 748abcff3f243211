"""Packed float64 rows declared once: name, size, unit and frame of every field.

The hot code (:mod:`comshift.jit`) passes its configuration, state, inputs and outputs as flat
float64 arrays ("rows") so that one function serves one vehicle or a fleet of them, compiled or
interpreted. A row is declared once with :func:`row`; everything else is generated from that
declaration:

* ``R.ix``: a named tuple of offsets (plus ``SIZE``) that kernels index with, ``x[R.ix.p_WB + i]``
  (Numba freezes it into compile-time constants);
* ``R.size``, ``R.slice(name)``, ``R.view(buf, name)``: the Python side, by name;
* ``R.table()``: the Markdown table of the fields (name, size, unit, frame, meaning), for the docs.

Adding a gain, a state or a diagnostic is one :class:`Field` line in its row plus its use.

Example::

    TRUTH = row("true state",
                Field("t", 1, "s", "", "time"),
                Field("p_WB", 3, "m", "W", "body origin"))
    TRUTH.ix.p_WB == 1; TRUTH.size == 4
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True)
class Field:
    """One field of a packed row.

    Attributes:
        name: Python identifier (frame-explicit where it is a vector: ``p_WB``, ``w_WB_B``).
        size: number of float64 slots.
        unit: SI unit of every slot (``"-"`` for pure numbers, ``"0/1"`` for flags).
        frame: frame the values are expressed in (``"W"``, ``"B"``), or ``""``.
        doc: one line: what it is; a shape for matrices (``"(3, 3) row-major"``).
        parts: names of the components in table columns (``("x", "y", "z")``); default
            ``x, y, z`` for size 3, ``1 .. n`` otherwise.
    """

    name: str
    size: int = 1
    unit: str = "-"
    frame: str = ""
    doc: str = ""
    parts: tuple[str, ...] = ()


class Row:
    """A declared layout of a packed float64 row (see the module docstring).

    Attributes:
        name: what the row holds, for messages and the docs.
        fields: the declared fields, in storage order.
        ix: named tuple of field offsets, and ``SIZE`` (for kernels).
        n: named tuple of field sizes, and ``SIZE``.
        size: total number of slots.
    """

    def __init__(self, name: str, fields: Sequence[Field]) -> None:
        names = [f.name for f in fields]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"row '{name}': duplicate fields {dup}")
        if "SIZE" in names:
            raise ValueError(f"row '{name}': 'SIZE' is reserved")
        offsets, k = [], 0
        for f in fields:
            if f.size < 1:
                raise ValueError(f"row '{name}': field '{f.name}' has size {f.size}")
            offsets.append(k)
            k += f.size
        self.name = name
        self.fields = tuple(fields)
        self.size = k
        self._by_name = {f.name: (off, f) for off, f in zip(offsets, fields, strict=True)}
        cls = namedtuple("_".join(name.title().split()) + "Index", [*names, "SIZE"])  # type: ignore[misc]
        self.ix: Any = cls(*offsets, k)
        self.n: Any = cls(*(f.size for f in fields), k)

    def offset(self, name: str) -> int:
        """Offset of field ``name``."""
        return self._by_name[name][0]

    def field(self, name: str) -> Field:
        """The declaration of field ``name``."""
        return self._by_name[name][1]

    def slice(self, name: str) -> slice:
        """Slice of field ``name`` in a row."""
        off, f = self._by_name[name]
        return slice(off, off + f.size)

    def view(self, buf: np.ndarray, name: str) -> np.ndarray:
        """A view of field ``name`` in ``buf`` (a row, or (..., size) rows)."""
        return buf[..., self.slice(name)]

    def zeros(self, *lead: int) -> np.ndarray:
        """A new zero row, or ``lead + (size,)`` rows."""
        return np.zeros((*lead, self.size))

    def pack(self, buf: np.ndarray, **values: Any) -> np.ndarray:
        """Write ``values`` (by field name; scalars, sequences or booleans) into ``buf``.

        Raises:
            KeyError: an unknown field name.
            ValueError: a value of the wrong size.
        """
        for name, v in values.items():
            off, f = self._by_name[name]
            a = np.asarray(v, dtype=float).ravel()
            if a.size != f.size:
                raise ValueError(f"row '{self.name}': field '{name}' takes {f.size} values, "
                                 f"got {a.size}")
            buf[..., off:off + f.size] = a
        return buf

    def get(self, buf: np.ndarray, name: str) -> float | np.ndarray:
        """Field ``name`` of one row: a float for size-1 fields, else a copy of the array."""
        off, f = self._by_name[name]
        return float(buf[off]) if f.size == 1 else buf[off:off + f.size].copy()

    def columns(self) -> list[str]:
        """Table column names of every slot, in order (:func:`column_names`)."""
        return [c for f in self.fields for c in column_names(f)]

    def table(self) -> str:
        """The fields as a Markdown table (offset, name, size, unit, frame, meaning)."""
        lines = [f"**{self.name}** ({self.size} slots)", "",
                 "| offset | field | size | unit | frame | meaning |", "|---|---|---|---|---|---|"]
        for name, (off, f) in self._by_name.items():
            lines.append(f"| {off} | `{name}` | {f.size} | {f.unit} | {f.frame} | {f.doc} |")
        return "\n".join(lines)


#: Column-name suffix of each unit (units without one: pure numbers, flags, indices).
UNIT_SUFFIX = {"m": "_m", "m/s": "_m_s", "m/s^2": "_m_s2", "rad": "_rad", "rad/s": "_rad_s",
               "N": "_N", "N m": "_Nm", "s": "_s", "kg": "_kg", "Hz": "_Hz"}


def column_names(f: Field) -> list[str]:
    """Table column names of a field: name, component, unit suffix (``p_WB_W_x_m``)."""
    suffix = UNIT_SUFFIX.get(f.unit, "")
    if f.size == 1:
        return [f.name + suffix]
    parts = f.parts or (("x", "y", "z") if f.size == 3 else tuple(str(i + 1)
                                                                 for i in range(f.size)))
    if len(parts) != f.size:
        raise ValueError(f"field '{f.name}': {len(parts)} part names for size {f.size}")
    return [f"{f.name}_{p}{suffix}" for p in parts]


def row(name: str, *fields: Field) -> Row:
    """Declare a packed row (see :class:`Row`)."""
    return Row(name, fields)


def concat(name: str, *parts: tuple[str, Row]) -> Row:
    """A row made of whole sub-rows one after the other (each a field of its size).

    Args:
        name: what the combined row holds.
        parts: (field name, sub-row) in storage order.
    """
    return Row(name, [Field(n, r.size, "", "", r.name) for n, r in parts])
