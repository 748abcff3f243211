"""``comshift export-mjcf`` and ``comshift view``."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

from comshift.cli._common import add_force_arg, add_params_arg, check_out_file, params_from_args
from comshift.errors import ComshiftInputError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``export-mjcf`` and ``view``."""
    p = sub.add_parser("export-mjcf", help="write the MuJoCo scene (MJCF) for other MuJoCo tools")
    add_params_arg(p)
    p.add_argument("--out", metavar="FILE", default="comshift_scene.xml",
                   help="output file (default: comshift_scene.xml)")
    p.add_argument("--wall-x", type=float, default=1.0, metavar="M",
                   help="x_W of the wall face [m] (default 1.0)")
    p.add_argument("--no-wall", action="store_true", help="free flight scene")
    add_force_arg(p, "the output file")
    p.set_defaults(func=_export)

    v = sub.add_parser("view", help="run a scenario in MuJoCo's viewer (needs a display)")
    v.add_argument("scenario", metavar="SCENARIO|FILE")
    add_params_arg(v)
    v.set_defaults(func=_view)


def _export(args: argparse.Namespace) -> int:
    from comshift.sim.contact import Wall
    from comshift.sim.mujoco_model import build_mjcf
    from comshift.sim.summary import atomic_write_text

    out = check_out_file(args.out, "--out", force=args.force)
    params = params_from_args(args)
    if not math.isfinite(args.wall_x) or abs(args.wall_x) > 1e3:
        raise ComshiftInputError(f"--wall-x {args.wall_x}: must be a finite position within "
                                 "1 km [m]")
    wall = None if args.no_wall else Wall((args.wall_x, 0.0, 0.0))
    atomic_write_text(out, build_mjcf(params, wall=wall))
    print(f"wrote {out} ({params.name}; load it with mujoco.MjModel.from_xml_path or simulate)")
    return 0


def _view(args: argparse.Namespace) -> int:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise ComshiftInputError(
            "comshift view needs a display (DISPLAY is not set); on a headless machine record a "
            "video instead: comshift simulate SCENARIO --video run.mp4"
        )
    import mujoco.viewer

    from comshift.scenarios import load_scenario
    from comshift.sim.run import run
    from comshift.sim.setup import resolve

    setup = resolve(load_scenario(args.scenario), params_file=args.params, engine="mujoco")
    state: dict[str, object] = {}
    wall0 = time.perf_counter()

    def sync(plant: object, t: float) -> None:
        if "viewer" not in state:
            viewer = mujoco.viewer.launch_passive(plant.model, plant.data)  # type: ignore
            state["viewer"] = viewer
        viewer = state["viewer"]
        if not viewer.is_running():  # type: ignore[attr-defined]
            raise KeyboardInterrupt
        viewer.sync()  # type: ignore[attr-defined]
        lag = t - (time.perf_counter() - wall0)
        if lag > 0:
            time.sleep(lag)

    result = run(setup, on_step=sync)
    print(f"{result.summary['scenario']}: {result.summary['outcome']}")
    return 0
