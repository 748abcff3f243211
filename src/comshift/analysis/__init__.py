"""Static analyses: planar wrench analysis, the h_f comparison and the push-force envelope.

Figures live in :mod:`comshift.analysis.plots` (imported on demand, it loads matplotlib).
"""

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
