"""``comshift simulate SCENARIO|FILE``: run one scenario in closed loop."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from comshift.cli._common import (
    add_force_arg,
    add_params_arg,
    add_plugin_args,
    check_out_dir,
    check_out_file,
    claim_out_dir,
    format_table,
    plugin_exit_is_an_error,
    plugin_label,
    plugin_options,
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
            "or parameter keys prefixed params. (both copies), plant. or controller. (one copy); "
            "a bare parameter key (rotor.thrust_max_n=9) sets both copies, an index a vector "
            "element (controller.control.K_p.0=30). Every summary.json records its provenance: "
            "comshift rerun RUN_DIR runs it again."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO|FILE")
    p.add_argument("--engine", default=ENGINES[0], choices=ENGINES,
                   help="physics engine (default: mujoco)")
    add_params_arg(p)
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario or parameter key (repeatable)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    add_plugin_args(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/SCENARIO)")
    p.add_argument("--video", metavar="FILE.mp4",
                   help="render offscreen to an MP4 (mujoco engine; needs MUJOCO_GL=egl or osmesa)")
    p.add_argument("--no-figures", action="store_true",
                   help="do not write figures.png (comshift plot RUN_DIR draws it later)")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no table")
    add_force_arg(p, "the results in the output folder")
    p.set_defaults(func=_simulate)

    r = sub.add_parser(
        "rerun",
        help="run again what a summary.json records (scenario, both parameter copies, engine, "
        "seed) and say whether the log is the same",
        description="Reads the provenance of RUN_DIR/summary.json (or a summary file) and runs "
        "exactly that setup again: the recorded resolved parameters are used, not the parameter "
        "file (a changed file does not change the rerun). Writes DIR (default RUN_DIR/rerun) "
        "and compares the new log with RUN_DIR/log.parquet when it is there. Code named in a "
        "run folder is never run from it: a run made with a plug-in controller or allocator is "
        "rerun only with --controller or --allocator given here (the record says which).")
    r.add_argument("run", metavar="RUN_DIR|SUMMARY.json")
    r.add_argument("--controller", metavar="MODULE:CLASS",
                   help="the plug-in controller to rerun with (module:Class or file.py:Class); "
                   "needed when the run used one: the record's is never imported")
    r.add_argument("--allocator", metavar="MODULE:CLASS",
                   help="the plug-in allocator to rerun with (module:Class or file.py:Class); "
                   "needed when the run used one")
    r.add_argument("--out", metavar="DIR", help="output folder (default: RUN_DIR/rerun)")
    add_force_arg(r, "the results in the output folder")
    r.set_defaults(func=_rerun)


def _simulate(args: argparse.Namespace) -> int:
    from comshift.params.load import parse_assignment
    from comshift.scenarios import load_scenario
    from comshift.sim import interrupts
    from comshift.sim.outcomes import Outcome
    from comshift.sim.run import run
    from comshift.sim.setup import derived_notes, resolve
    from comshift.sim.summary import write_outputs

    sets = dict(parse_assignment(text) for text in args.sets)
    plugins = plugin_options(args, sets)
    with plugin_exit_is_an_error(plugin_label(args.controller, args.allocator)):
        setup = resolve(load_scenario(args.scenario), params_file=args.params, sets=sets,
                        engine=args.engine, seed=args.seed, **plugins)
    scenario = setup.scenario
    for note in derived_notes(setup):
        print(note)
    out = Path(args.out) if args.out else Path("runs") / safe_name(scenario.name)
    check_out_dir(out, results=RESULTS, force=args.force)  # before the run, not after it
    if args.video:
        if setup.engine != "mujoco":
            raise ComshiftInputError("--video needs --engine mujoco")
        check_out_file(args.video, "--video", suffix=".mp4")
    # one command at a time in a folder (a second one is refused), until this one ends
    with claim_out_dir(out, results=RESULTS, force=args.force):
        recorder = None
        if args.video:
            from comshift.sim.video import VideoRecorder

            recorder = VideoRecorder(args.video)
        try:
            result = run(setup, progress=not args.quiet and sys.stderr.isatty(),
                         on_step=recorder, preload=_after_run(args.no_figures))
        finally:
            if recorder is not None:
                recorder.close()
        with interrupts.saving():  # a stop signal now waits for the files (figures included)
            log_path, sum_path = write_outputs(result, out)
            if not args.no_figures:
                from comshift.cli.plot import figures_note

                print(figures_note(result.log, result.summary, setup, out / "figures.png"))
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
    if s["outcome"] == Outcome.PLUGIN_ERROR.value:  # the user's code: said where errors go
        print(f"comshift: {s['outcome_message']}", file=sys.stderr)
    for c in [] if args.quiet else s.get("contacts", []):
        settle = "never settles" if c["settle_time_s"] is None else \
            f"settles in {c['settle_time_s']:.2f} s"
        g = f" ({c['peak_g']:.2f} m g)" if c.get("peak_g") is not None else ""
        print(f"contact at {c['t_touch_s']:.2f} s ({c['phase']}): impact peak "
              f"{c['peak_force_N']:.1f} N{g} at {c['t_peak_s']:.2f} s, {c['bounces']} bounces, "
              f"{settle}")
    print(f"wrote {log_path} and {sum_path}")
    if recorder is not None:
        print(f"wrote {args.video} ({recorder.frames} frames)")
    return 0 if s["outcome"] == Outcome.COMPLETE.value else 1


def _after_run(no_figures: bool) -> tuple[str, ...]:
    """Modules ``simulate`` imports after the run (loaded while the loop runs)."""
    writer = ("pyarrow.parquet", "pyarrow.pandas_compat")
    if no_figures:
        return writer
    return (*writer, "matplotlib.figure", "matplotlib.backends.backend_agg",
            "comshift.cli.plot", "comshift.report.run_figures")


def _rerun(args: argparse.Namespace) -> int:
    import pandas as pd

    from comshift.sim import interrupts
    from comshift.sim.outcomes import Outcome
    from comshift.sim.run import run
    from comshift.sim.summary import (
        check_provenance,
        check_summary,
        read_summary,
        recorded_plugins,
        setup_of_record,
        write_outputs,
    )

    src = Path(args.run)
    path = src / "summary.json" if src.is_dir() else src
    if not path.is_file():
        raise ComshiftInputError(f"{args.run}: no summary.json there")
    summary = check_summary(read_summary(path), str(path))
    prov = check_provenance(summary.get("provenance"), str(path))
    given = {"controller": args.controller, "allocator": args.allocator}
    if args.allocator in ("pinv", "bounded"):
        raise ComshiftInputError(f"--allocator {args.allocator}: the recorded scenario sets "
                                 "pinv or bounded; --allocator here takes a plug-in "
                                 "(module:Class or file.py:Class)")
    for kind, name in recorded_plugins(prov).items():
        if given[kind] is None:  # code named by data is never imported: the user names it
            raise ComshiftInputError(
                f"{path}: the run used the plug-in {kind} {_shown(name)}; code named in a run "
                f"folder is never run from it: pass --{kind} MODULE:CLASS (the code you trust) "
                "to rerun it")
    out = Path(args.out) if args.out else path.parent / "rerun"
    if out.resolve() == path.parent.resolve():
        raise ComshiftInputError(f"--out {out}: is the recorded run's own folder; choose "
                                 "another (the rerun is compared with it)")
    check_out_dir(out, results=RESULTS, force=args.force)  # before the run, not after it
    old_log = path.parent / "log.parquet"
    old = None
    if old_log.is_file():
        try:
            old = pd.read_parquet(old_log)
        except Exception as exc:  # any parquet failure: truncated, not parquet, tampered
            raise ComshiftInputError(f"{old_log}: not a readable parquet file "
                                     f"({type(exc).__name__})") from None
    with plugin_exit_is_an_error(plugin_label(args.controller, args.allocator)):
        setup = setup_of_record(prov, str(path), **given)
    with claim_out_dir(out, results=RESULTS, force=args.force):
        try:
            result = run(setup)
        except ComshiftInputError as exc:
            raise ComshiftInputError(f"{path}: {exc}") from None
        except (ArithmeticError, IndexError, KeyError, TypeError, ValueError) as exc:
            text = " ".join(str(exc).split())[:200]
            raise ComshiftInputError(f"{path}: the recorded setup cannot be run "
                                     f"({type(exc).__name__}: {text})") from None
        with interrupts.saving():
            write_outputs(result, out)
    s = result.summary
    print(f"{s['scenario']} on {s['engine']} (seed {s['seed']}): {s['outcome']}; wrote {out}")
    if s["outcome"] == Outcome.PLUGIN_ERROR.value:
        print(f"comshift: {s['outcome_message']}", file=sys.stderr)
    if old is not None:
        same = old.equals(result.log)
        print(f"log {'identical to' if same else 'DIFFERS from'} {old_log}")
        if not same:
            return 1
    return 0 if s["outcome"] == Outcome.COMPLETE.value else 1


def _shown(text: str) -> str:
    """A name read from a file, printable on one line (control characters escaped)."""
    out = text.encode("unicode_escape").decode("ascii")
    return out if len(out) <= 200 else out[:197] + "..."
