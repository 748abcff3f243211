"""``comshift plot RUN_DIR``: draw ``figures.png`` of a run from its log and summary."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from comshift.cli._common import add_params_arg, check_png_path
from comshift.errors import ComshiftInputError

if TYPE_CHECKING:
    import pandas as pd

    from comshift.sim.setup import RunSetup


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``plot`` command."""
    p = sub.add_parser(
        "plot",
        help="draw figures.png of a run folder (log.parquet + summary.json)",
        description=(
            "Draw a run's figures.png: position and attitude against their set points, push force "
            "(true, estimated, K_x dp) with each contact's impact peak, plate position, tilt and "
            "per-rotor thrust in N against its limit. The platform and the wall are the run's own "
            "where summary.json records them (its provenance); otherwise, or when --scenario, "
            "--params or --set is given, those of the run's scenario (bundled, or --scenario "
            "FILE) with --params and --set as given to simulate."
        ),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by comshift simulate")
    p.add_argument("--scenario", metavar="SCENARIO|FILE",
                   help="the run's scenario (default: the one named in summary.json)")
    add_params_arg(p)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="the run's overrides, as given to simulate (repeatable)")
    p.add_argument("--out", metavar="FILE.png", help="output file (default: RUN_DIR/figures.png)")
    p.set_defaults(func=_plot)


def write_figures(log: pd.DataFrame, summary: Mapping[str, Any], setup: RunSetup,
                  path: str | Path) -> Path:
    """``figures.png`` of a run (:func:`comshift.report.run_figures.run_figure`).

    Rotor thrusts and limits come from the plant's parameter copy, K_x from the controller's, the
    wall from the scenario (none when it is disabled).
    """
    from comshift.report.run_figures import Wall, run_figure
    from comshift.sim.phases import wall_of
    from comshift.sim.setup import contact_params

    scn = setup.scenario
    wall = None
    if scn.wall.enabled:
        w = wall_of(scn)
        wall = Wall(tuple(float(v) for v in w.p_W0), tuple(float(v) for v in w.n_W))
    return run_figure(log, summary, contact_params(setup), path, wall=wall,
                      k_x_n_m=setup.controller_params.control.K_p[0])


def figures_note(log: pd.DataFrame, summary: Mapping[str, Any], setup: RunSetup,
                 path: Path) -> str:
    """Write ``figures.png`` after a run and return the line to print.

    A failure is reported in that line, not raised: the run's log and summary are written
    already, and ``comshift plot`` can try again.
    """
    try:
        return f"wrote {write_figures(log, summary, setup, path)}"
    except Exception as exc:  # a figure must not fail the run that it shows
        return (f"figures.png not written ({type(exc).__name__}: {exc}); "
                f"comshift plot {path.parent} draws it")


def read_run(run_dir: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """(log, summary) of a run folder.

    Raises:
        ComshiftInputError: no such folder, a missing or unreadable file, not a comshift log.
    """
    import pandas as pd

    if not run_dir.is_dir():
        raise ComshiftInputError(f"RUN_DIR {run_dir}: not a folder")
    log_path, sum_path = run_dir / "log.parquet", run_dir / "summary.json"
    for f in (log_path, sum_path):
        if not f.is_file():
            raise ComshiftInputError(f"RUN_DIR {run_dir}: no {f.name} (write one with simulate)")
    from comshift.sim.summary import check_summary, read_summary

    summary = check_summary(read_summary(sum_path), str(sum_path))
    try:
        log = pd.read_parquet(log_path)
    except Exception as exc:  # any parquet failure: truncated file, wrong format
        text = " ".join(str(exc).split())[:200]
        raise ComshiftInputError(f"{log_path}: not a readable parquet file ({text})") from None
    needed = {"t_s", "p_WB_W_x_m", "f_n_N", "omega_1_rad_s", "plate_l_m", "tilt_rad"}
    missing = sorted(needed - set(log.columns))
    if missing:
        raise ComshiftInputError(f"{log_path}: not a comshift log (no {', '.join(missing)})")
    from comshift.sim.log import COLUMNS

    for col in COLUMNS:  # the figure reads them as numbers
        if col in log.columns and not (pd.api.types.is_numeric_dtype(log[col])
                                       or pd.api.types.is_bool_dtype(log[col])):
            raise ComshiftInputError(f"{log_path}: column {col!r} holds {log[col].dtype} "
                                     "values, not numbers (not a comshift log)")
    return log, summary


def run_setup(summary: Mapping[str, Any], args: argparse.Namespace,
              run_dir: Path) -> RunSetup:
    """The run's setup: its recorded provenance, or the scenario with --params and --set."""
    from comshift.params.load import parse_assignment
    from comshift.scenarios import load_scenario
    from comshift.sim.setup import resolve

    prov = summary.get("provenance")
    if isinstance(prov, dict) and not (args.scenario or args.params or args.sets):
        from comshift.sim.summary import setup_of_record

        # only the platform and the wall: the plug-ins it names are never imported
        return setup_of_record(prov, str(run_dir / "summary.json"), runnable=False)
    name = args.scenario or summary.get("scenario")
    if not name:
        raise ComshiftInputError(f"{run_dir}/summary.json names no scenario: pass --scenario")
    sets = dict(parse_assignment(text) for text in args.sets)
    try:
        scenario = load_scenario(name)
    except ComshiftInputError as exc:
        raise ComshiftInputError(
            f"{exc}; pass the run's scenario file with --scenario FILE"
        ) from None
    from comshift.sim.engines import ENGINES

    engine = summary.get("engine", "mujoco")  # (a flight's: "fly", drawn with the model's)
    return resolve(scenario, params_file=args.params, sets=sets,
                   engine=engine if engine in ENGINES else "reference")


def _plot(args: argparse.Namespace) -> int:
    run_dir = Path(args.run_dir)
    out = check_png_path(args.out) or run_dir / "figures.png"
    log, summary = read_run(run_dir)
    setup = run_setup(summary, args, run_dir)
    try:
        path = write_figures(log, summary, setup, out)
    except OSError:
        raise
    except Exception as exc:  # values no run writes (a tampered log): one line, no trace
        text = " ".join(str(exc).split())[:200]
        raise ComshiftInputError(f"RUN_DIR {run_dir}: cannot draw its log and summary "
                                 f"({type(exc).__name__}: {text})") from None
    print(f"wrote {path}")
    return 0
