"""Sweeps and stability maps: one scenario over a grid of keys, locally or on a Ray cluster.

:func:`make_sweep` resolves ``--vary``/``--draw``/``--set`` texts into a :class:`SweepDef`;
:func:`run_sweep` runs its unfinished runs into a :class:`SweepDir` (``local`` process pool or
``ray`` tasks), appending each finished row to disk, and writes the table, the per-cell summary
and the plots. ``comshift sweep`` is the command-line face of these.
"""

from comshift.scenarios.keys import ALIASES
from comshift.sweep.driver import SweepResult, run_sweep, table_of
from comshift.sweep.spec import SweepDef, make_sweep, parse_draw, parse_vary
from comshift.sweep.store import SweepDir
from comshift.sweep.study import Study, load_study
from comshift.sweep.verdict import VERDICTS, add_derived, cell_table, verdict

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
