"""``comshift fly PLAN`` and ``comshift sitl SCENARIO``: fly a plan on PX4, or play PX4's part."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from comshift.cli._common import (
    add_force_arg,
    add_params_arg,
    check_out_dir,
    claim_out_dir,
    safe_name,
)
from comshift.errors import ComshiftInputError

FLY_HELP = """\
Fly a plan (a scenario file, the same YAML that `comshift simulate` runs) on a PX4 vehicle over
PX4's uXRCE-DDS bridge (Cyclone DDS; no ROS 2 needed). Navigation phases are flown by PX4's
position control (trajectory set points), interaction phases by comshift's controller at 250 Hz
(direct actuator control); the supervisor hands the vehicle back to PX4 on stale or non-finite
odometry, attitude or rate beyond limits, and retreats when contact is lost. Nothing arms and
nothing is sent without --arm (the node only monitors); --dry-run also follows the plan from the
start. With --arm the node streams set points, asks PX4 for offboard, then arms, once: on a
terminal only after the operator presses a; a disarm, kill or PX4 failsafe it did not command
ends its part (it never re-arms). Operator keys (on a terminal): a arm, h hold, r retreat,
l land, k kill (motors off), q quit. Writes log.parquet (the columns of simulate plus the loop
timing) and summary.json to --out. Exit status: 0 when the plan was followed to its end within
every failsafe threshold (outcome complete) or only monitored, 1 for any other outcome (a
failsafe, a refused engagement, no vehicle, an interruption), 2 for bad input.
"""


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``fly`` and ``sitl`` commands."""
    p = sub.add_parser("fly", help="fly a plan on PX4 over DDS (the real-time control node)",
                       description=FLY_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("plan", metavar="PLAN", nargs="?",
                   help="bundled scenario name or a scenario YAML file")
    add_params_arg(p)
    p.add_argument("--config", metavar="FLIGHT.yaml", help="flight configuration (DDS, actuators)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--arm", action="store_true", help="arm the vehicle and take offboard")
    mode.add_argument("--dry-run", dest="dry_run", action="store_true",
                      help="send no actuator command and no set point")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="override a plan or controller key (as simulate --set)")
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/fly_PLAN)")
    p.add_argument("--quiet", action="store_true", help="no console")
    mode.add_argument("--check", action="store_true",
                      help="pre-flight check, nothing sent: DDS and the vehicle's topics (rates, "
                      "ages), PX4's clock, arming state, the plate servo, the plan against the "
                      "servo and the push envelope, the rotor margin, the supervisor's "
                      "thresholds, the log folder; one line per item, exit 0 only if all pass")
    p.add_argument("--print-config", dest="print_config", action="store_true",
                   help="print every key of the flight configuration (--config) with its "
                   "default, unit, range and meaning, then exit")
    add_force_arg(p, "the flight log in the output folder")
    p.set_defaults(func=_fly)

    s = sub.add_parser("sitl", help="a simulated vehicle speaking PX4's DDS topics (MuJoCo)",
                       description="Play PX4's part for `comshift fly`: the MuJoCo plant of the "
                       "scenario in real time, odometry in NED/FRD with the motion-capture model, "
                       "arming and offboard semantics, PX4's offboard-loss hold, a stand-in "
                       "position controller. Start it first, then `comshift fly` in another "
                       "terminal.")
    s.add_argument("scenario", metavar="SCENARIO", help="bundled scenario name or YAML file")
    add_params_arg(s)
    s.add_argument("--config", metavar="FLIGHT.yaml", help="flight configuration (DDS, actuators)")
    s.add_argument("--duration", type=float, metavar="S",
                   help="seconds to run from the node's first heartbeat (default: the "
                   "scenario's duration plus 10 s)")
    s.add_argument("--wait-for-node", dest="wait_for_node", type=float, default=600.0,
                   metavar="S", help="how long to wait for the node's first heartbeat (an armed "
                   "`comshift fly`; the vehicle hovers under PX4 meanwhile, its topics "
                   "published) before --duration starts counting; 0: count from the start "
                   "(default 600 s; no heartbeat by then: sitl stops, exit 1)")
    s.add_argument("--seed", type=int, metavar="N", help="sensor noise seed")
    s.add_argument("--plate-link", dest="plate_link", metavar="PATH",
                   help="emulate the plate's Dynamixel servo on a pseudo-terminal linked at PATH "
                   "(give the same PATH as plate.port in the node's flight configuration); "
                   "PATH must not exist (nothing there is ever replaced, even with --force) and "
                   "the link is removed when sitl ends")
    s.add_argument("--out", metavar="DIR", help="folder for the vehicle's truth (truth.parquet)")
    add_force_arg(s, "the truth in the --out folder")
    s.set_defaults(func=_sitl)

    c = sub.add_parser("compare", help="a flown run beside its simulation: per-phase table and "
                       "figure", description="Set a run (a `comshift fly` folder) beside another "
                       "(SIM_DIR), or beside its simulation: without SIM_DIR the plan RUN_DIR's "
                       "summary.json records is simulated first (--engine, into "
                       "RUN_DIR/simulated). Per phase: mean push force of both and their "
                       "difference [%], plate, tangential position RMSE, contact fraction; "
                       "compare.md, compare.json and compare.png in --out (default RUN_DIR).")
    c.add_argument("run_dir", metavar="RUN_DIR", help="the flown run (log.parquet, summary.json)")
    c.add_argument("sim_dir", metavar="SIM_DIR", nargs="?",
                   help="the run to set beside it (default: simulate RUN_DIR's plan)")
    c.add_argument("--engine", choices=("mujoco", "reference"), default="mujoco",
                   help="the simulation's engine without SIM_DIR (default mujoco: the SITL "
                   "vehicle's plant)")
    c.add_argument("--truth", metavar="SITL_DIR", help="a `comshift sitl --out` folder of the "
                   "same flight: its true force per phase beside the flown (observer) one, "
                   "matched on the common time stamps")
    c.add_argument("--out", metavar="DIR", help="folder for compare.* (default RUN_DIR)")
    c.set_defaults(func=_compare)


def _dds(kind: str, cfg: Any, command: str) -> Any:
    """The DDS end ``kind`` of :mod:`comshift.flight.link`, or one line if the extra is missing."""
    try:
        from comshift.flight import link
    except ImportError as exc:
        raise ComshiftInputError(f"comshift {command} needs the flight extra "
                                 f"(pip install 'comshift[flight]'): {exc}") from None
    return getattr(link, kind)(cfg)


def _fly(args: argparse.Namespace) -> int:
    from comshift.flight.config import check_for_flight, load_flight_config
    from comshift.flight.node import FlightError, Node, add_run_record
    from comshift.flight.supervisor import Supervisor, SupervisorConfig
    from comshift.params.load import parse_assignment
    from comshift.scenarios import load_scenario
    from comshift.sim.setup import resolve
    from comshift.sim.summary import write_outputs

    if args.print_config:
        from comshift.flight.config import format_config_reference

        sys.stdout.write(format_config_reference())
        return 0
    if args.plan is None:
        raise ComshiftInputError("fly: PLAN is missing (a bundled scenario name or a YAML file)")
    cfg = load_flight_config(args.config)
    sets = dict(parse_assignment(t) for t in args.sets)
    setup = resolve(load_scenario(args.plan), params_file=args.params, sets=sets,
                    engine="reference")
    check_for_flight(setup.scenario, setup.controller_params, cfg)
    sup_cfg = SupervisorConfig.from_mapping(cfg.supervisor)
    out = Path(args.out) if args.out else Path("runs") / safe_name(f"fly_{setup.scenario.name}")
    if args.check:
        return _check(setup, cfg, sup_cfg, out, args)
    servo = _plate_servo_and_plan(setup, cfg, sup_cfg)  # refused before anything starts
    check_out_dir(out, results=("summary.json", "log.parquet"), force=args.force)
    if servo is None and not args.quiet:  # (also in summary.json's warnings)
        from comshift.flight.node import NO_PLATE_WARNING

        print(f"comshift: warning: {NO_PLATE_WARNING}", file=sys.stderr)
    sup = Supervisor(sup_cfg)
    link = _dds("DdsLink", cfg, "fly")
    plate = None
    if servo is not None:
        from comshift.flight.plate import PlateServoError
        from comshift.flight.plate_thread import PlateThread

        try:
            plate = PlateThread(servo)
        except PlateServoError as exc:
            print(f"comshift: {exc}", file=sys.stderr)
            return 1
        start = setup.scenario.initial.plate_l_m
        if abs(plate.info.l_m - start) > sup_cfg.plate_tolerance_m:
            plate.close()
            print(f"comshift: the plate servo reads l = {plate.info.l_m:.4f} m, the plan starts "
                  f"the plate at {start:.4f} m (initial.plate_l_m; tolerance "
                  f"{sup_cfg.plate_tolerance_m * 1e3:g} mm): move the plate or set the plan's "
                  "start", file=sys.stderr)
            return 1
    node = Node(setup.scenario, setup.controller_params, cfg, link, arm=args.arm,
                dry_run=args.dry_run, supervisor=sup, plate=plate)
    console = None
    if not args.quiet and sys.stdin.isatty():
        from comshift.flight.console import Console

        console = Console()
        node.on_event = console.event
    elif not args.quiet:
        from comshift.flight.console import print_event

        node.on_event = print_event
    try:
        # with a console the operator's go is the key ``a``; without one, --arm is the go
        res = node.run(operator=console.key if console else None,
                       on_cycle=console.show if console else None,
                       go=(lambda: False) if console is not None and args.arm else None)
    except FlightError as exc:
        print(f"comshift: {exc}", file=sys.stderr)
        return 1
    finally:
        if console is not None:
            console.close()
        if plate is not None:
            plate.close()
    from comshift.sim import interrupts

    add_run_record(res, setup, cfg)
    with interrupts.saving():
        log_path, sum_path = write_outputs(res, out)
    s = res.summary
    from comshift.flight.console import fmt_us

    print(f"{s['plan']}: {s['outcome']} after {s['flight_time_s']:.1f} s; period p99 jitter "
          f"{fmt_us(s['period_jitter_p99_us'])}, {s['deadline_misses']} deadline misses")
    print(f"wrote {log_path} and {sum_path}")
    if s["outcome"] not in ("complete", "monitored"):
        why = s["reason"] if s["reason"].startswith(s["outcome"]) \
            else f"{s['outcome']}: {s['reason']}"
        print(f"comshift: {why}", file=sys.stderr)
    return 0 if s["outcome"] in ("complete", "monitored") else 1


def _check(setup: Any, cfg: Any, sup_cfg: Any, out: Path, args: argparse.Namespace) -> int:
    """``fly PLAN --check``: one line per item on stdout; 0 only when every item passes."""
    from comshift.flight.plate import PlateServoConfig
    from comshift.flight.preflight import run_check

    try:
        __import__("cyclonedds")
    except ImportError as exc:
        raise ComshiftInputError(f"comshift fly --check needs the flight extra "
                                 f"(pip install 'comshift[flight]'): {exc}") from None
    servo = None if cfg.plate is None else PlateServoConfig.from_mapping(cfg.plate, where="plate")
    items = run_check(setup, cfg, sup_cfg, servo, out, ("summary.json", "log.parquet"),
                      args.force)
    for it in items:
        print(it.line(), flush=True)
    bad = [it.name for it in items if not it.ok]
    print(f"pre-flight check: {len(items) - len(bad)} of {len(items)} pass"
          + (f"; failed: {', '.join(bad)}" if bad else ""))
    return 0 if not bad else 1


def _plate_servo_and_plan(setup: Any, cfg: Any, sup_cfg: Any) -> Any:
    """The plate servo's configuration (None without ``plate:``), checked against the plan.

    Raises:
        ComshiftInputError: a bad ``plate:`` section, or a plate motion the servo cannot follow.
    """
    if cfg.plate is None:
        return None
    from comshift.flight.plate import PlateServoConfig
    from comshift.flight.preflight import check_plate_plan
    from comshift.sim.phases import plan_phases

    servo = PlateServoConfig.from_mapping(cfg.plate, where="plate")
    plans = plan_phases(setup.scenario, setup.controller_params.tip_x_m)
    check_plate_plan(plans, setup.controller_params, servo, sup_cfg,
                     setup.scenario.initial.plate_l_m)
    return servo


def _compare(args: argparse.Namespace) -> int:
    import json

    from comshift.cli.plot import read_run
    from comshift.flight import compare as cmp
    from comshift.sim.summary import atomic_write_text, jsonable

    run_dir = Path(args.run_dir)
    log_a, sum_a = read_run(run_dir)
    if args.sim_dir is not None:
        sim_dir = Path(args.sim_dir)
        log_b, sum_b = read_run(sim_dir)
    else:
        from comshift.sim.run import run
        from comshift.sim.summary import setup_of_record, write_outputs

        prov = sum_a.get("provenance")
        source = str(run_dir / "summary.json")
        if isinstance(prov, dict):
            prov = {**prov, "engine": args.engine}
        setup = setup_of_record(prov, source)
        sim_dir = run_dir / "simulated"
        print(f"simulating {setup.scenario.name} on {args.engine} into {sim_dir} ...",
              file=sys.stderr, flush=True)
        res = run(setup)
        write_outputs(res, sim_dir)
        log_b, sum_b = res.log, res.summary
    if args.truth is not None:
        import pandas as pd

        tpath = Path(args.truth) / "truth.parquet"
        try:
            truth = pd.read_parquet(tpath)
            log_a = cmp.with_truth(log_a, truth)
        except (OSError, ValueError) as exc:  # (pyarrow's errors are OSError or ValueError)
            text = " ".join(str(exc).split())[:200]
            raise ComshiftInputError(f"--truth {tpath}: {text}") from None
    rows = cmp.compare_phases(sum_a, sum_b, log_b, log_a)
    if not rows:
        raise ComshiftInputError(f"{run_dir} and {sim_dir}: no phase in common (by name)")
    out = Path(args.out) if args.out else run_dir
    out.mkdir(parents=True, exist_ok=True)
    labels = ("flown" if sum_a.get("engine") == "fly" else str(run_dir.name),
              "simulated" if args.sim_dir is None else str(sim_dir.name))
    table = cmp.format_table(rows, labels)
    atomic_write_text(out / "compare.md", f"# {sum_a.get('scenario', '')}: {labels[0]} "
                      f"({run_dir}) beside {labels[1]} ({sim_dir})\n\n{table}")
    atomic_write_text(out / "compare.json", json.dumps(jsonable(
        {"a": str(run_dir), "b": str(sim_dir), "labels": labels, "phases": rows},
        nonfinite_as_text=True), indent=2) + "\n")
    png = cmp.figure(cmp.in_plan(log_a, sum_a), log_b, sum_a, labels, out / "compare.png")
    sys.stdout.write(table)
    push = [r for r in rows if r["pushing"] and math.isfinite(r["f_diff_pct"])]
    if push:
        worst = max(push, key=lambda r: abs(r["f_diff_pct"]))
        print(f"pushing phases: largest force difference {worst['f_diff_pct']:+.2f} % "
              f"({worst['phase']})")
    print(f"wrote {out / 'compare.md'}, {out / 'compare.json'} and {png}")
    return 0


#: The files ``comshift sitl --out`` writes.
SITL_RESULTS = ("truth.parquet", "latency.json")


def _sitl(args: argparse.Namespace) -> int:
    import contextlib

    from comshift.flight.config import load_flight_config
    from comshift.flight.realtime import RealtimeError
    from comshift.flight.sitl import SitlVehicle, sitl_setup
    from comshift.scenarios import load_scenario

    cfg = load_flight_config(args.config)
    setup = sitl_setup(load_scenario(args.scenario), params_file=args.params, seed=args.seed)
    duration = args.duration if args.duration is not None else setup.scenario.duration_s + 10.0
    if not 0.0 < duration <= 24 * 3600:
        raise ComshiftInputError(f"--duration {duration}: must be in (0, 86400] s")
    wait = args.wait_for_node
    if not (math.isfinite(wait) and 0.0 <= wait <= 24 * 3600):
        raise ComshiftInputError(f"--wait-for-node {wait}: must be in [0, 86400] s")
    out = Path(args.out) if args.out else None
    if out is not None:  # before anything starts, not after the flight
        check_out_dir(out, results=SITL_RESULTS, force=args.force)
    link = _check_plate_link(args.plate_link) if args.plate_link else None
    with contextlib.ExitStack() as held:
        if out is not None:  # one command at a time in the folder, until this one ends
            held.enter_context(claim_out_dir(out, results=SITL_RESULTS, force=args.force))
        bus = _dds("DdsBus", cfg, "sitl")
        with contextlib.ExitStack() as plate_held:  # the emulator and its link end with the run
            plate = None if link is None else _plate_emulator(cfg, setup, link, plate_held)
            vehicle = SitlVehicle(setup, cfg, bus, plate)
            when = (f"{duration:g} s from the node's first heartbeat (waiting up to "
                    f"{wait:g} s for it)" if wait > 0 else f"{duration:g} s")

            def ready() -> None:
                print(f"sitl: {setup.scenario.name} on DDS domain {cfg.resolved_domain_id()}, "
                      f"{when}; start `comshift fly` now", file=sys.stderr, flush=True)

            def waiting(s: float) -> None:
                print(f"sitl: waiting for the node's heartbeat ({s:.0f} s; an armed `comshift "
                      "fly` sends it)", file=sys.stderr, flush=True)

            came = True
            try:
                came = vehicle.run(duration, wait_for_node_s=wait, on_wait=waiting,
                                   on_ready=ready,
                                   on_node=lambda s: print(
                                       f"sitl: the node's heartbeat after {s:.1f} s; "
                                       f"{duration:g} s from now", file=sys.stderr, flush=True))
            except KeyboardInterrupt:
                pass
            except RealtimeError as exc:
                print(f"sitl: {exc}", file=sys.stderr, flush=True)
                return 1
        if out is not None:
            vehicle.write_truth(out)
    if not came:
        print(f"sitl: no heartbeat from the node in {wait:g} s (an armed `comshift fly` sends "
              "it); stopped", file=sys.stderr, flush=True)
        return 1
    return 0


def _check_plate_link(path: str) -> Path:
    """The ``--plate-link`` path, checked before anything starts: nothing may be there.

    sitl never deletes or replaces what it did not make (a link, a file, a device of someone
    else's), not even with ``--force``: it refuses.

    Raises:
        ComshiftInputError: something exists at ``path``, or its folder does not.
    """
    import os

    p = Path(path)
    if os.path.lexists(p):
        if p.is_symlink():
            what = f"a link to {os.readlink(p)!r}"
        elif p.is_dir():
            what = "a folder"
        elif p.is_file():
            what = "a file"
        else:
            what = "a special file"
        raise ComshiftInputError(f"--plate-link {p}: exists already ({what}); sitl never "
                                 "replaces what it did not make: remove it yourself or give "
                                 "another PATH")
    if not p.parent.is_dir():
        raise ComshiftInputError(f"--plate-link {p}: folder {p.parent} does not exist")
    return p


def _plate_emulator(cfg: Any, setup: Any, link: Path, held: Any) -> tuple[Any, Any]:
    """Start the emulated plate servo, link it at ``link``; ``held`` undoes both at the end."""
    import os

    from comshift.flight.plate import PlateServoConfig
    from comshift.testing.dxl_emulator import DxlEmulator

    servo = PlateServoConfig.from_mapping({**(cfg.plate or {}), "port": str(link)})
    # a fast emulated servo (40,000 ticks/s): the servo configuration's speed sets the pace
    emulator = DxlEmulator(present_ticks=servo.ticks_of(setup.scenario.initial.plate_l_m),
                           speed_ticks_s=40000.0, velocity_limit=4000)
    emulator.start()
    held.callback(emulator.stop)
    target = str(emulator.path)
    try:
        os.symlink(target, link)  # never over anything: fails if something appeared meanwhile
    except FileExistsError:
        raise ComshiftInputError(f"--plate-link {link}: something was put there meanwhile; "
                                 "sitl never replaces it") from None
    except OSError as exc:
        raise ComshiftInputError(f"--plate-link {link}: cannot make the link "
                                 f"({exc.strerror or exc})") from None
    held.callback(_remove_plate_link, link, target)
    return emulator, servo


def _remove_plate_link(link: Path, target: str) -> None:
    """Remove the link sitl made, only if it is still that link (pointing at ``target``)."""
    import os

    try:
        if link.is_symlink() and os.readlink(link) == target:
            link.unlink()
    except OSError:
        pass
