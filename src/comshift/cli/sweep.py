"""``comshift sweep SCENARIO --vary KEY=START:STOP:N ...``: maps over a grid of keys."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import sys
from pathlib import Path
from typing import Any

from comshift.cli._common import (
    add_plugin_args,
    check_out_dir,
    format_table,
    lock_out_dir,
    plugin_exit_is_an_error,
    plugin_label,
    safe_name,
)
from comshift.errors import ComshiftInputError
from comshift.sim.engines import ENGINES

DESCRIPTION = """\
Run a scenario over the cartesian product of --vary axes (each cell --seeds times), one summary row
per run, on this machine (--backend local, a process pool) or a Ray cluster (--backend ray).
DIR (--out, default runs/sweep_SCENARIO) receives sweep.json (the definition), rows.jsonl (each
finished row, appended as it comes), table.parquet and table.csv (one row per run, with each
phase's figures), cells.csv (one row per cell: runs, stable runs, success rate, force), map.png
(heat maps of the steady push force and of the outcome over --x and --y) and lines.png (force and
success rate against --line). Ctrl-C keeps every finished row; --resume DIR runs only the rest.

A run is "stable" when its outcome is complete (no contact lost for 0.5 s, no rotor saturation for
1 s, no flip or divergence), the tip touched the wall throughout the steady phase's window
(contact_fraction = 1), the force's standard deviation there is at most max(0.5 N, 5 % of its
mean), the rotors kept off their limit there (saturated in at most 1 % of the steps, the most
loaded rotor at least 1 % below its thrust limit: thrust_margin), the first impact was not violent
(violent: a peak above both max(1.5 f, f + 5 N), f the steady force, and 1.2 times the vehicle's
weight; or more than 10 bounces), and the tip slid at most 5 mm along the wall with yaw and
pitch drifting at most 1 deg each. Otherwise its verdict is, first
match: unsteady, saturating (rotors at their limit in bursts), violent_impact, creeping (slip or
drift), or the outcome: contact_lost, saturated, flipped, failed, error. --limit NAME=VALUE
changes a limit (names and defaults below); the table repeats impact_peak_N, impact_bounces,
thrust_margin, saturated_fraction, tip_slip_m, yaw_drift_rad and pitch_drift_rad of each run.
The steady phase is --phase, by default the last interaction phase pushing at dp > 0.
"""

EPILOG_HEAD = """\
keys: scenario keys (phases.4.dp_m, or by phase name phases.hold.dp_m; wall.friction), parameter
keys (params.X for both copies, plant.X or controller.X for one: model error) or these aliases:
"""

EPILOG_TAIL = """
verdict limits (--limit NAME=VALUE; comshift.sweep.verdict.LIMITS):
{limits}

examples:
  comshift sweep push_map --vary plate=0:0.18:7 --vary dp=0.2:1.2:11
  comshift sweep push_map --vary plate=0,0.18 --vary dp=0.2:1.2:6 --seeds 10 \\
      --draw friction=uniform:0.2:0.8 --draw thrust_max=uniform:6:12 \\
      --draw latency=uniform:0.005:0.04
  comshift sweep --study studies/push_map.yaml --backend ray --address auto
  comshift sweep --resume runs/sweep_push_map
Draws (--draw KEY=uniform:LO:HI | normal:MEAN:STD | loguniform:LO:HI) are seeded by --draw-seed and
the replicate: replicate r draws the same values in every cell, so cells differ by their axes only.
"""

#: Most worker processes (local) or CPUs of a local Ray instance.
MAX_WORKERS = 1024
#: Most resubmissions of a failed Ray task.
MAX_RETRIES = 100
DEFINITION_OPTS = ("scenario", "study", "vary", "draw", "sets", "seeds", "draw_seed", "engine",
                   "params", "phase", "out", "limit")
OPTION_NAMES = {"scenario": "SCENARIO", "sets": "--set"}


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``sweep`` command."""
    p = sub.add_parser(
        "sweep",
        help="run a scenario over a grid of keys (maps of push force and stability)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.epilog_fn = _epilog
    p.add_argument("scenario", metavar="SCENARIO|FILE", nargs="?",
                   help="bundled scenario (push_map for the plate x dp map) or a YAML file")
    p.add_argument("--study", metavar="FILE",
                   help="a study file (studies/*.yaml) giving the options below")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=START:STOP:N",
                   help="an axis: N evenly spaced values from START to STOP, or KEY=V1,V2,...; "
                   "a vector element by index (controller.control.K_p.0=22:40:5), whole "
                   "vectors as KEY=[22,22,80];[40,40,80] (repeatable; the grid is their "
                   "cartesian product)")
    p.add_argument("--draw", action="append", default=[], metavar="KEY=DIST:A:B",
                   help="draw KEY per replicate: uniform:LO:HI, normal:MEAN:STD, loguniform:LO:HI")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="fix a key for every run (repeatable)")
    p.add_argument("--limit", action="append", default=[], metavar="NAME=VALUE",
                   help="change a verdict limit (list below; stored in sweep.json; repeatable)")
    p.add_argument("--seeds", type=int, metavar="N",
                   help="runs per cell, seeds scenario.seed .. + N - 1 (default 1)")
    p.add_argument("--draw-seed", dest="draw_seed", type=int, metavar="S",
                   help="seed of the --draw values (default 0)")
    p.add_argument("--engine", choices=ENGINES,
                   help="physics engine (default: mujoco)")
    p.add_argument("--params", metavar="FILE", help="platform parameter YAML (partial)")
    add_plugin_args(p)
    p.add_argument("--phase", metavar="NAME",
                   help="phase giving the steady push force (default: last pushing phase)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: process pool here (default); ray: a Ray cluster")
    p.add_argument("--address", metavar="ADDR",
                   help="Ray cluster address (auto, ray://host:10001); default: a local instance")
    p.add_argument("--workers", type=int, metavar="N",
                   help="processes (local) or CPUs of a local Ray instance (default: all cores)")
    p.add_argument("--chunk", type=int, metavar="N",
                   help="runs per task (default: 1 locally; on Ray ~4 tasks per CPU, at most 8)")
    p.add_argument("--retries", type=int, default=2, metavar="N",
                   help="Ray: resubmit a failed task up to N times (default 2)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", help="output folder (default runs/sweep_SCENARIO)")
    where.add_argument("--resume", metavar="DIR",
                       help="finish the interrupted sweep in DIR (finished rows are not rerun); "
                       "a sweep made with a plug-in needs the same --controller or --allocator "
                       "again: code named in sweep.json is never imported from it")
    p.add_argument("--x", metavar="KEY", help="heat-map x axis (default: the first --vary)")
    p.add_argument("--y", metavar="KEY", help="heat-map y axis (default: the second --vary)")
    p.add_argument("--line", metavar="KEY", help="line-plot axis (default: --x)")
    p.add_argument("--no-plots", dest="plots", action="store_false", help="write no figures")
    p.add_argument("--quiet", action="store_true", help="no progress and no tables")
    p.set_defaults(func=_sweep)


def _epilog() -> str:
    from comshift.scenarios.keys import alias_help
    from comshift.sweep.verdict import LIMIT_HELP, LIMITS

    limits = "\n".join(f"  {k:<24} {LIMITS[k]:<10.6g} {LIMIT_HELP[k]}" for k in LIMITS)
    return EPILOG_HEAD + alias_help() + "\n" + EPILOG_TAIL.replace("{limits}", limits)


def _pick(cli: Any, study: Any, default: Any) -> Any:
    if cli not in (None, []):
        return cli
    return default if study in (None, []) else study


def _definition(args: argparse.Namespace) -> tuple[Any, Path]:
    """The sweep definition and output folder of a new sweep."""
    from comshift.sweep.spec import make_sweep
    from comshift.sweep.study import load_study

    study = load_study(args.study) if args.study else None
    g = (lambda name: getattr(study, name)) if study else (lambda name: None)
    scenario = _pick(args.scenario, g("scenario"), None)
    if scenario is None:
        raise ComshiftInputError("comshift sweep: name a SCENARIO (or --study FILE, --resume DIR)")
    vary = _pick(args.vary, g("vary"), [])
    if not vary:
        raise ComshiftInputError("comshift sweep: give at least one --vary KEY=START:STOP:N")
    plot = study.plot.model_dump() if study else {}
    sets = list(_pick(args.sets, g("set"), []))
    alloc = args.allocator
    if alloc in ("pinv", "bounded"):
        sets.append(f"allocator={alloc}")
        alloc = None
    with plugin_exit_is_an_error(plugin_label(args.controller, alloc)):
        defn = _make(make_sweep, scenario, vary, args, study, g, sets, alloc, plot)
    if args.out:
        out = Path(args.out)
    else:
        stem = Path(args.study).stem if args.study else Path(scenario).stem
        out = Path("runs") / safe_name(f"sweep_{stem}")
        out.parent.mkdir(parents=True, exist_ok=True)
    return defn, out


def _make(make_sweep: Any, scenario: str, vary: list[str], args: argparse.Namespace, study: Any,
          g: Any, sets: list[str], alloc: str | None, plot: dict[str, Any]) -> Any:
    return make_sweep(
        scenario, vary,
        draws=_pick(args.draw, g("draw"), []),
        sets=sets,
        controller=args.controller, allocator=alloc,
        seeds=_pick(args.seeds, g("seeds"), 1),
        draw_seed=_pick(args.draw_seed, g("draw_seed"), 0),
        engine=_pick(args.engine, g("engine"), "mujoco"),
        params_file=_pick(args.params, g("params"), None),
        phase=_pick(args.phase, g("phase"), None),
        title=study.title if study else "",
        plot={k: v for k, v in plot.items() if v},
        limits=_pick(args.limit, g("limit"), []),
    )


def _plugin_text(spec: str | None) -> str | None:
    """A plug-in as a sweep records it: a ``file.py`` path made absolute (as make_sweep does)."""
    if spec is None or not spec.rpartition(":")[0].endswith(".py"):
        return spec
    mod, _, name = spec.rpartition(":")
    return f"{Path(mod).resolve()}:{name}"


def _resume_plugins(defn: Any, args: argparse.Namespace) -> Any:
    """``defn`` with the plug-ins of the command line; those ``sweep.json`` names never run.

    A sweep made with a plug-in resumes only with the same one given again on the command
    line (``--controller X``): code named in a folder is not imported from it, and rows of two
    different plug-ins never mix in one sweep.

    Raises:
        ComshiftInputError: a plug-in recorded and not given, given and not recorded, or a
            different one.
    """
    from comshift.control.controller import load_plugin

    where = f"--resume {args.resume}"
    chosen = {}
    for kind in ("controller", "allocator"):
        recorded, given = getattr(defn, kind), getattr(args, kind)
        if recorded is not None and not isinstance(recorded, str):
            raise ComshiftInputError(f"{where}: sweep.json: {kind} must be text or null")
        if recorded is not None and given is None:
            raise ComshiftInputError(
                f"{where}: the sweep runs the plug-in {kind} {_shown(recorded)}; code named in a "
                f"sweep folder is never run from it: pass --{kind} with it (the code you trust) "
                "to resume")
        if recorded is None and given is not None:
            raise ComshiftInputError(f"{where}: the sweep ran without a plug-in {kind}; leave "
                                     f"out --{kind} (or start a new sweep with --out)")
        if given is not None and _plugin_text(given) != recorded:
            raise ComshiftInputError(
                f"{where}: the sweep ran the plug-in {kind} {_shown(recorded)}, not "
                f"{_shown(_plugin_text(given))}: rows of two plug-ins would mix (start a new "
                "sweep with --out)")
        if given is not None:
            with plugin_exit_is_an_error(plugin_label(**{kind: given})):
                load_plugin(given, f"--{kind}")  # a bad name stops the resume before it runs
        chosen[kind] = _plugin_text(given)
    return dataclasses.replace(defn, **chosen)


def _shown(text: str | None) -> str:
    """A name read from a file, printable on one line (control characters escaped)."""
    out = str(text).encode("unicode_escape").decode("ascii")
    return out if len(out) <= 200 else out[:197] + "..."


def _sweep(args: argparse.Namespace) -> int:
    from comshift.sweep.backends import import_ray

    for opt, v in (("--workers", args.workers), ("--chunk", args.chunk)):
        if v is not None and v < 1:
            raise ComshiftInputError(f"{opt} {v}: must be at least 1")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise ComshiftInputError(f"--workers {args.workers}: at most {MAX_WORKERS} processes")
    if args.retries > MAX_RETRIES:
        raise ComshiftInputError(f"--retries {args.retries}: at most {MAX_RETRIES}")
    if args.retries < 0:
        raise ComshiftInputError(f"--retries {args.retries}: must be 0 or more")
    if args.backend == "ray":
        import_ray()  # a clear message before anything starts
    with contextlib.ExitStack() as held:
        return _sweep_locked(args, held)


def _sweep_locked(args: argparse.Namespace, held: contextlib.ExitStack) -> int:
    """The sweep, with its folder locked (one sweep or resume at a time per folder)."""
    from comshift.scenarios.keys import ALIASES, split_overrides
    from comshift.scenarios.load import load_scenario
    from comshift.sweep.driver import run_sweep
    from comshift.sweep.plots import pick_keys
    from comshift.sweep.spec import check_overrides, scenario_hash
    from comshift.sweep.store import SweepDir

    if args.resume:
        given = [o for o in DEFINITION_OPTS if getattr(args, o) not in (None, [])]
        if given:
            names = ", ".join(OPTION_NAMES.get(o, "--" + o.replace("_", "-")) for o in given)
            raise ComshiftInputError(
                f"--resume {args.resume} takes the sweep from its sweep.json; leave out {names}"
            )
        store = SweepDir(args.resume)
        if not store.exists():
            store.load()  # one line: no sweep there
        held.enter_context(lock_out_dir(args.resume, "--resume"))
        defn = _resume_plugins(store.load(), args)
        scn_sets, _ = split_overrides(defn.sets)
        if any(k in ALIASES for k in scn_sets):  # target_force: its dp needs the parameters
            now = scenario_hash(check_overrides(defn.scenario, defn.sets, defn.params_file,
                                                defn.engine))
        else:
            now = scenario_hash(load_scenario(defn.scenario, scn_sets))
        first = defn.runs()[0].spec  # a tampered definition stops here, not as error rows
        check_overrides(defn.scenario, first.overrides, defn.params_file, defn.engine)
        if defn.scenario_hash and now != defn.scenario_hash:
            print(f"comshift: warning: scenario '{defn.scenario}' changed since the sweep began; "
                  "new rows may not match the old ones", file=sys.stderr)
    else:
        if args.out:
            check_out_dir(args.out)
        defn, out = _definition(args)
        check_out_dir(out)
        store = SweepDir(out)
        if store.exists() or not out.parent.exists():
            store.create(defn)  # one line: a sweep is there already, or no folder above it
        held.enter_context(lock_out_dir(out))
    x, y, line = pick_keys(defn, args.x, args.y, args.line)
    if not args.resume:
        store.create(defn)
    loud = not args.quiet
    if loud:
        for note in _target_notes(defn):
            print(note, file=sys.stderr)
        shape = " x ".join(str(len(a.values)) for a in defn.axes)
        print(f"sweep {Path(defn.scenario).stem} on {defn.engine}: {defn.n_runs} runs "
              f"({shape} cells x {defn.seeds} seed{'s' if defn.seeds > 1 else ''}), "
              f"backend {args.backend}; folder {store.path}", file=sys.stderr)
    result = run_sweep(
        store, defn, backend=args.backend, workers=args.workers, address=args.address,
        chunk=args.chunk, retries=args.retries, progress=loud,
        on_event=lambda msg: print(f"comshift: {msg}", file=sys.stderr),
        plots=args.plots, plot_keys={"x": x, "y": y, "line": line},
    )
    if loud and len(result.table):
        print(summary_text(result, x, y))
    print(f"{result.n_done} of {result.n_runs} runs finished ({result.n_ran} now, "
          f"{result.n_skipped} before); wrote {', '.join(str(f) for f in result.files)}")
    for msg in result.report.failed:
        print(f"comshift: {msg}", file=sys.stderr)
    if result.interrupted:
        print(f"comshift: interrupted: {result.n_done} of {result.n_runs} runs are kept in "
              f"{store.path}; finish with: comshift sweep --resume {store.path}", file=sys.stderr)
        return 130
    # runs that could not run or whose plug-in failed (verdict error: outcome error,
    # plugin_error or one this version does not know)
    n_err = int((result.table["verdict"] == "error").sum()) if len(result.table) else 0
    if n_err:
        print(f"comshift: {n_err} of {result.n_done} runs ended in an error (see the error column "
              f"of {store.path / 'table.csv'})", file=sys.stderr)
        return 1
    if not result.complete:
        print(f"comshift: {result.n_runs - result.n_done} runs unfinished; finish with: "
              f"comshift sweep --resume {store.path}", file=sys.stderr)
        return 1
    return 0


ABBR = {"stable": "ok", "unsteady": "unst", "creeping": "creep", "violent_impact": "hit",
        "saturating": "sating", "contact_lost": "lost", "saturated": "sat", "flipped": "flip",
        "failed": "fail", "error": "err"}


def _cell_text(force: float, verdict: str, n: int, n_ok: int) -> str:
    f = "-" if not math.isfinite(force) else f"{force:.1f}"
    if n > 1:
        return f"{f} {round(100 * n_ok / n)}%"
    return f"{f} {ABBR.get(verdict, verdict)}"


def summary_text(result: Any, x: str | None, y: str | None) -> str:
    """Text tables of the map: force and verdict (or success rate) per cell, verdict counts."""
    from comshift.sweep.plots import grid

    t = result.table
    lines = []
    if x is not None and y is not None:
        g = grid(t, x, y)
        head = [f"{y} \\ {x}"] + [f"{v:.4g}" if isinstance(v, float) else str(v)
                                  for v in g["xs"]]
        body = []
        for i, yv in enumerate(g["ys"]):
            body.append([yv] + [_cell_text(g["force"][i, j], g["verdict"][i, j], g["n"][i, j],
                                           g["n_ok"][i, j]) for j in range(len(g["xs"]))])
        multi = bool((g["n"] > 1).any())
        what = "success rate" if multi else "verdict"
        lines.append(f"# steady push force [N] in '{result.defn.steady_phase}' and {what} "
                     f"({', '.join(f'{k}={v}' for k, v in ABBR.items())})")
        lines.append(format_table(head, body))
    counts = t["verdict"].value_counts()
    lines.append("verdicts: " + ", ".join(f"{v} {counts[v]}" for v in counts.index))
    return "\n".join(lines)


def _target_notes(defn: Any) -> list[str]:
    """The set-point depth of each ``target_force`` value of a sweep (first run's platform)."""
    from comshift.model.push import push_stiffnesses, set_point_depth_m
    from comshift.scenarios.load import load_scenario
    from comshift.sim.setup import resolve

    values = [v for k, v in defn.sets.items() if k == "target_force"]
    values += [v for a in defn.axes if a.name == "target_force" for v in a.values]
    if not values and not any(d.name == "target_force" for d in defn.draws):
        return []
    setup = resolve(load_scenario(defn.scenario), params_file=defn.params_file,
                    sets=defn.runs()[0].spec.overrides, engine=defn.engine)
    k_x, k_foam = push_stiffnesses(setup.controller_params, setup.plant_params,
                                   setup.scenario.wall.stiffness_n_m)
    (key,) = setup.derived or {"phases.dp_m": None}
    shown = ", ".join(f"{v:g} N -> {set_point_depth_m(float(v), k_x, k_foam):.4g} m"
                      for v in values)
    return [f"target_force sets {key} to dp = f (1/K_x + 1/k) with K_x = {k_x:g} N/m and foam "
            f"k = {k_foam:g} N/m (each run converts with its own): {shown or 'drawn per run'}"]
