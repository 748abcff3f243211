"""Sweeps and stability maps: one scenario over a grid of keys, locally or on a Ray cluster.

:func:`make_sweep` resolves ``--vary``/``--draw``/``--set`` texts into a :class:`SweepDef`;
:func:`run_sweep` runs its unfinished runs into a :class:`SweepDir` (``local`` process pool or
``ray`` tasks), appending each finished row to disk, and writes the table, the per-cell summary
and the plots. ``comshift sweep`` is the command-line face of these.

The names below are imported on first use: the command line's parser reads constants of
:mod:`comshift.sweep.plants` for its ``--help``, which must not import the sweep driver (the
run's modules, pandas).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# imported now: ``verdict`` names a module of this package and its function (the function wins)
from comshift.sweep.verdict import VERDICTS, add_derived, cell_table, verdict

#: Public name -> the module defining it.
_HOME = {
    "ALIASES": "comshift.scenarios.keys",
    "SweepResult": "comshift.sweep.driver",
    "run_sweep": "comshift.sweep.driver",
    "table_of": "comshift.sweep.driver",
    "SweepDef": "comshift.sweep.spec",
    "make_sweep": "comshift.sweep.spec",
    "parse_draw": "comshift.sweep.spec",
    "parse_vary": "comshift.sweep.spec",
    "SweepDir": "comshift.sweep.store",
    "Study": "comshift.sweep.study",
    "load_study": "comshift.sweep.study",
}

if TYPE_CHECKING:
    from comshift.scenarios.keys import ALIASES
    from comshift.sweep.driver import SweepResult, run_sweep, table_of
    from comshift.sweep.spec import SweepDef, make_sweep, parse_draw, parse_vary
    from comshift.sweep.store import SweepDir
    from comshift.sweep.study import Study, load_study


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOME})


__all__ = [
    "ALIASES",
    "VERDICTS",
    "Study",
    "SweepDef",
    "SweepDir",
    "SweepResult",
    "add_derived",
    "cell_table",
    "load_study",
    "make_sweep",
    "parse_draw",
    "parse_vary",
    "run_sweep",
    "table_of",
    "verdict",
]
