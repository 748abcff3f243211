"""``comshift simulate SCENARIO|FILE``: run one scenario in closed loop."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from comshift.cli._common import (
    add_force_arg,
    add_params_arg,
    check_out_dir,
    check_out_file,
    format_table,
    safe_name,
)
from comshift.errors import ComshiftInputError
from comshift.sim.engines import ENGINES

#: Files of a finished run; an output folder holding one is not overwritten without --force.
RESULTS = ("summary.json", "log.parquet")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command."""
    p = sub.add_parser(
        "simulate",
        help="run a scenario in closed loop and write log.parquet and summary.json",
        description=(
            "Run a bundled scenario (see the scenarios folder) or a scenario YAML file. "
            "--set takes scenario keys (duration of a phase: phases.2.duration_s=4, wall.x_m=1.2) "
            "or parameter keys prefixed params. (both copies), plant. or controller. (one copy)."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO|FILE")
    p.add_argument("--engine", default=ENGINES[0], choices=ENGINES,
                   help="physics engine (default: mujoco)")
    add_params_arg(p)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario or parameter key (repeatable)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/SCENARIO)")
    p.add_argument("--video", metavar="FILE.mp4",
                   help="render offscreen to an MP4 (mujoco engine; needs MUJOCO_GL=egl or osmesa)")
    p.add_argument("--no-figures", action="store_true",
                   help="do not write figures.png (comshift plot RUN_DIR draws it later)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    add_force_arg(p, "the results in the output folder")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from comshift.params.load import parse_assignment
    from comshift.scenarios import load_scenario
    from comshift.sim import interrupts
    from comshift.sim.outcomes import Outcome
    from comshift.sim.run import run
    from comshift.sim.setup import resolve
    from comshift.sim.summary import write_outputs

    sets = dict(parse_assignment(text) for text in args.sets)
    setup = resolve(load_scenario(args.scenario), params_file=args.params, sets=sets,
                    engine=args.engine, seed=args.seed)
    scenario = setup.scenario
    out = Path(args.out) if args.out else Path("runs") / safe_name(scenario.name)
    check_out_dir(out, results=RESULTS, force=args.force)  # before the run, not after it
    recorder = None
    if args.video:
        if setup.engine != "mujoco":
            raise ComshiftInputError("--video needs --engine mujoco")
        check_out_file(args.video, "--video", suffix=".mp4")
        from comshift.sim.video import VideoRecorder

        recorder = VideoRecorder(args.video)
    try:
        result = run(setup, progress=not args.quiet and sys.stderr.isatty(), on_step=recorder)
    finally:
        if recorder is not None:
            recorder.close()
    with interrupts.saving():  # a stop signal now waits for the files (figures included)
        log_path, sum_path = write_outputs(result, out)
        if not args.no_figures:
            from comshift.cli.plot import write_figures

            print(f"wrote {write_figures(result.log, result.summary, setup, out / 'figures.png')}")
    s = result.summary
    if not args.quiet:
        rows = [
            (ph["name"], ph["mode"], ph["dp_m"], ph["plate_l_m"], ph["f_contact_mean_N"],
             ph["f_contact_std_N"], ph["f_est_mean_N"], ph["pos_rmse_m"], ph["att_rmse_rad"])
            for ph in s["phases"]
        ]
        print(format_table(["phase", "mode", "dp_m", "plate_l_m", "f_mean_N", "f_std_N",
                            "f_est_N", "pos_rmse_m", "att_rmse_rad"], rows))
    print(f"{s['scenario']} on {s['engine']}: {s['outcome']} ({s['outcome_message']}); "
          f"{s['sim_time_s']:.1f} s simulated in {s['wall_time_s']:.1f} s")
    print(f"wrote {log_path} and {sum_path}")
    if recorder is not None:
        print(f"wrote {args.video} ({recorder.frames} frames)")
    return 0 if s["outcome"] == Outcome.COMPLETE.value else 1
