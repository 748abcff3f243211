"""``comshift analyze wrench|hf|envelope`` (being written)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``analyze`` command group."""
    p = sub.add_parser("analyze", help="static analyses: wrench, hf, envelope")
    psub = p.add_subparsers(dest="analyze_command", metavar="ANALYSIS")
    psub.required = True
