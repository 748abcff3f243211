"""``comshift px4-config``: the PX4 parameters and DDS topic entry this vehicle needs."""

from __future__ import annotations

import argparse

from comshift.cli._common import add_force_arg, add_params_arg, check_out_dir, params_from_args
from comshift.errors import ComshiftInputError

#: Largest |PX4's effectiveness - comshift's wrench map| a written configuration may have.
GEOMETRY_TOL = 1e-4


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``px4-config``."""
    p = sub.add_parser(
        "px4-config",
        help="write the PX4 parameters (control allocation, outputs, thrust model, offboard loss) "
        "and the dds_topics.yaml entry for esc_status")
    add_params_arg(p)
    p.add_argument("--config", metavar="FLIGHT.yaml",
                   help="flight configuration (motor and servo maps, supervisor); default: "
                   "the defaults of comshift fly")
    p.add_argument("--out", metavar="DIR", default="px4-config",
                   help="output folder (default: px4-config)")
    p.add_argument("--plate-m", default="0", metavar="M",
                   help="plate position PX4 flies with: rotor positions are taken from the CoM "
                   "there [m] (default 0)")
    p.add_argument("--offboard-loss-s", default=None, metavar="S",
                   help="COM_OF_LOSS_T [s] (default 0.5, as comshift sitl emulates PX4)")
    p.add_argument("--output-bank", default="PWM_MAIN", metavar="PREFIX",
                   help="output functions of PWM_MAIN (default) or PWM_AUX (boards with an IO "
                   "processor carry the flight controller's own outputs as AUX)")
    p.add_argument("--servo-channel", default="9", metavar="N",
                   help="channel of the tilt servo on that bank, 9..16 (default 9; channels "
                   "1..8 carry rotors 1..8)")
    add_force_arg(p, "the files in --out")
    p.set_defaults(func=_px4_config)


def _number(option: str, text: str, kind: type = float) -> float:
    """``text`` as a number of ``kind``; otherwise a one-line input error.

    (argparse's own type errors print the usage too.)
    """
    try:
        return kind(text)
    except (TypeError, ValueError):
        what = "a whole number" if kind is int else "a number"
        raise ComshiftInputError(f"{option} {text!r}: not {what}") from None


def _px4_config(args: argparse.Namespace) -> int:
    from comshift.flight import px4_config as pc
    from comshift.flight.config import load_flight_config
    from comshift.flight.supervisor import SupervisorConfig

    plate_m = _number("--plate-m", args.plate_m)
    servo_channel = int(_number("--servo-channel", args.servo_channel, int))
    loss = (pc.OFFBOARD_LOSS_S if args.offboard_loss_s is None
            else _number("--offboard-loss-s", args.offboard_loss_s))
    out = check_out_dir(args.out, results=pc.RESULTS, force=args.force)
    params = params_from_args(args)
    cfg = load_flight_config(args.config)
    sup = SupervisorConfig.from_mapping(cfg.supervisor)
    plist = pc.px4_parameters(params, cfg, sup, plate_m=plate_m, offboard_loss_s=loss,
                              output_bank=args.output_bank, servo_channel=servo_channel)
    err = pc.geometry_error(plist, params, cfg, plate_m)
    if not err <= GEOMETRY_TOL:  # a guard: the formulas are tested, but never write a wrong map
        raise ComshiftInputError(
            f"the PX4 geometry does not reproduce comshift's wrench map (error {err:.3g}); "
            "nothing written")
    readme = pc.readme_text(plist, platform=params.name, config=args.config or "defaults",
                            plate_m=plate_m, cfg=cfg, geometry_err=err)
    paths = pc.write_px4_config(out, plist, readme)
    print(f"wrote {len(plist)} PX4 parameters for {params.name} to {out}/ "
          f"({', '.join(p.name for p in paths)}); see {out}/README.txt")
    return 0
