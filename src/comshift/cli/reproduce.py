"""``comshift reproduce``: the paper's analyses and experiments, re-run, in one report."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from comshift.cli._common import add_force_arg, check_out_dir
from comshift.sim.engines import ENGINES

#: Files of an earlier reproduction; a folder holding one is not overwritten without --force.
RESULTS = ("results.json", "report.md", "report.html", "runs")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``reproduce`` command."""
    p = sub.add_parser(
        "reproduce",
        help="re-run the paper's wrench analysis, free flight and both push scenarios; report",
        description=(
            "Runs every stage (wrench analysis, free flight, Scenario 1, Scenario 2, sensitivity "
            "reruns, h_f) and writes DIR/report.md, DIR/report.html, DIR/results.json and each "
            "run's log and summary under DIR/runs. Exit status 0 only if every stage passed."
        ),
    )
    p.add_argument("--out", metavar="DIR", default="reproduction", help="output folder")
    p.add_argument("--fast", action="store_true",
                   help="fast forms: shorter holds, plate at 10 mm/s (labelled in the report)")
    p.add_argument("--engine", default=ENGINES[0], choices=ENGINES)
    p.add_argument("--params", metavar="FILE",
                   help="run every stage on this platform (partial parameter YAML over the "
                   "default); the report names it and lists the values that differ from the "
                   "paper's")
    add_force_arg(p, "an earlier report in the output folder")
    p.set_defaults(func=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from comshift.report.reproduce import reproduce

    check_out_dir(args.out, results=RESULTS, force=args.force)  # before hours of runs
    if args.params is not None:
        from comshift.params import load_params

        load_params(args.params)  # a bad file stops here, before any stage runs
    data = reproduce(Path(args.out), fast=args.fast, engine=args.engine,
                     say=lambda s: print(s, file=sys.stderr, flush=True),
                     params_file=args.params)
    failed = [s["name"] for s in data["stages"] if not s["ok"]]
    if failed:
        print(f"stages that failed: {'; '.join(failed)}")
        return 1
    print(f"all stages passed; open {Path(args.out) / 'report.html'} in a browser")
    return 0
