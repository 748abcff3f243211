"""Static analyses: planar wrench analysis, the h_f comparison and the push-force envelope.

Figures live in :mod:`comshift.analysis.plots` (imported on demand, it loads matplotlib). The
names below are imported on first use: the envelope needs SciPy's optimizers, which a command
that only builds its parser (``comshift simulate`` names ``analysis.identify``'s unknowns in its
``--help``) must not pay for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

#: Public name -> the submodule defining it.
_HOME = {
    "Envelope": "envelope",
    "EnvelopePoint": "envelope",
    "make_problem": "envelope",
    "max_push": "envelope",
    "planar_envelope": "envelope",
    "push_envelope": "envelope",
    "solve_at_tilt": "envelope",
    "thrust_map": "envelope",
    "PAPER_ROWS": "hf",
    "HfRow": "hf",
    "force_factor": "hf",
    "hf_table": "hf",
    "read_rows": "hf",
    "WrenchAnalysis": "static_wrench",
    "planar_push_force": "static_wrench",
    "wrench_analysis": "static_wrench",
}

if TYPE_CHECKING:
    from comshift.analysis.envelope import (
        Envelope,
        EnvelopePoint,
        make_problem,
        max_push,
        planar_envelope,
        push_envelope,
        solve_at_tilt,
        thrust_map,
    )
    from comshift.analysis.hf import PAPER_ROWS, HfRow, force_factor, hf_table, read_rows
    from comshift.analysis.static_wrench import WrenchAnalysis, planar_push_force, wrench_analysis


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_HOME})


__all__ = [
    "PAPER_ROWS",
    "Envelope",
    "EnvelopePoint",
    "HfRow",
    "WrenchAnalysis",
    "force_factor",
    "hf_table",
    "make_problem",
    "max_push",
    "planar_envelope",
    "planar_push_force",
    "push_envelope",
    "read_rows",
    "solve_at_tilt",
    "thrust_map",
    "wrench_analysis",
]
