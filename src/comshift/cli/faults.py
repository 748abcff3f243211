"""``comshift faults [STUDY]``: the fault matrix (every fault at every moment of a scenario)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from comshift.cli._common import add_force_arg, claim_out_dir

#: The study the command runs when none is named (in the repository's studies folder).
DEFAULT_STUDY = "studies/faults.yaml"
RESULTS = ("matrix.csv", "matrix.json", "matrix.md", "matrix.png")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``faults`` command."""
    p = sub.add_parser(
        "faults",
        help="run a fault matrix: each fault at each chosen moment of a scenario",
        description=(
            "Run the study's scenario once without faults and once per (fault, moment), and "
            "report per cell the outcome, the push force lost against the fault-free run, the "
            "time to recover (force back within 10 %% for 1 s) or to fail, and whether the "
            "flight supervisor, replayed on the log, raises a failsafe. Writes matrix.csv, "
            "matrix.json, matrix.md and matrix.png to --out."),
    )
    p.add_argument("study", nargs="?", default=DEFAULT_STUDY, metavar="STUDY.yaml",
                   help=f"fault study (default: {DEFAULT_STUDY})")
    p.add_argument("--engine", choices=("mujoco", "reference"),
                   help="physics engine (default: the study's)")
    p.add_argument("--out", default="runs/faults", metavar="DIR",
                   help="output folder (default: runs/faults)")
    p.add_argument("--workers", type=int, metavar="N", help="processes (default: all cores)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    add_force_arg(p, "the matrix in --out")
    p.set_defaults(func=_faults)


def _faults(args: argparse.Namespace) -> int:
    from comshift.errors import ComshiftInputError
    from comshift.sweep.faults import load_fault_study

    if args.workers is not None and not 1 <= args.workers <= 256:
        raise ComshiftInputError(f"--workers {args.workers}: must lie in [1, 256]")
    study = load_fault_study(args.study)
    if args.engine:
        study = study.model_copy(update={"engine": args.engine})
    out = Path(args.out)
    # one command at a time in the folder (a second one is refused), until this one ends
    with claim_out_dir(out, results=RESULTS, force=args.force):
        rows, md = _matrix(study, args, out)
    if not args.quiet:
        print(f"fault-free run: {rows[0]['outcome']}")
        print(md, end="")
        print(f"written: {out}/matrix.csv, matrix.json, matrix.md, matrix.png")
    return 0


def _matrix(study: object, args: argparse.Namespace, out: Path) -> tuple[list[dict], str]:
    """Run the matrix and write its files: the tables together (all or none), then the figure."""
    import pandas as pd

    from comshift.sim.summary import atomic_write_all
    from comshift.sweep.faults import figure, run_matrix, table

    rows = []
    order = {name: i for i, name in enumerate(study.moments)}
    for row in run_matrix(study, workers=args.workers, progress=not args.quiet):
        rows.append(row)
    rows.sort(key=lambda r: (r["fault"], order.get(r["moment"], -1)))
    moments = list(study.moments)
    text = json.dumps({"study": study.model_dump(), "rows": rows}, indent=2, default=str)
    md = table(rows, moments)
    atomic_write_all([
        (out / "matrix.json", lambda p: Path(p).write_text(text + "\n")),
        (out / "matrix.csv", lambda p: pd.DataFrame(rows).to_csv(p, index=False)),
        (out / "matrix.md", lambda p: Path(p).write_text(md)),
    ])
    title = study.title or f"fault matrix, {study.scenario} ({study.engine})"
    figure(rows, moments, title, out / "matrix.png")
    return rows, md
