"""``comshift params show|check``."""

from __future__ import annotations

import argparse

from comshift.cli._common import add_params_arg, format_table, print_json


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``params`` command group."""
    p = sub.add_parser("params", help="show or check platform parameter files")
    psub = p.add_subparsers(dest="params_command", metavar="ACTION")
    psub.required = True

    show = psub.add_parser("show", help="print the fully resolved parameter set")
    add_params_arg(show)
    show.add_argument("--json", action="store_true", help="print JSON (itself a valid file)")
    show.set_defaults(func=_show)

    check = psub.add_parser("check", help="validate a parameter file")
    check.add_argument("file", metavar="FILE")
    check.set_defaults(func=_check)


def _show(args: argparse.Namespace) -> int:
    from comshift.params import field_table, load_params

    sources: dict[str, str] = {}
    params = load_params(args.params, sources=sources)
    if args.json:
        print_json(params.model_dump(mode="json"))
        return 0
    print(f"# platform: {params.name}  (source: paper | assumed: the bundled default; given "
          "(FILE): your file; derived: computed from what you gave, by the rule shown; layout: "
          "the inertia from the masses and geometry)")
    print(format_table(["key", "value", "unit", "source"], field_table(params, sources)))
    return 0


def _check(args: argparse.Namespace) -> int:
    import numpy as np

    from comshift.analysis.feasibility import vehicle_check
    from comshift.errors import ComshiftInputError
    from comshift.params import load_params

    params = load_params(args.file)
    chk = vehicle_check(params)
    i = chk.worst
    l_top = float(chk.plate_l_m[-1])
    if not chk.hovers:
        raise ComshiftInputError(
            f"{args.file}: rotor.thrust_max_n = {chk.thrust_max_n:.4g} N (k_t Omega_max^2): "
            f"cannot hover at plate l = {chk.plate_l_m[i]:.4g} m, rotor {chk.hover_rotor[i]} "
            f"needs {chk.hover_thrust_n[i]:.4g} N (the rule: level hover at every plate "
            f"position 0..{l_top:g} m); raise the thrust limit, lighten the vehicle or shorten "
            "plate.operational_max_m")
    print(f"{args.file}: ok ({params.name})")
    print(f"hover: at every plate position 0..{l_top:g} m; the most loaded rotor needs "
          f"{chk.hover_thrust_n[i]:.3g} N of {chk.thrust_max_n:.3g} N "
          f"({100 * chk.hover_thrust_n[i] / chk.thrust_max_n:.0f} %, rotor "
          f"{chk.hover_rotor[i]} at l = {chk.plate_l_m[i]:.3g} m)")
    ok = np.isfinite(chk.f_max_n)
    if not ok.any():
        print("push: no steady push at any plate position (static envelope)")
        return 0
    j = int(np.nanargmax(chk.f_max_n))
    print(f"push (static envelope, frictionless, rotor and tilt limits): "
          f"{chk.f_max_n[0]:.3g} N at l = 0, {chk.f_max_n[-1]:.3g} N at l = {l_top:g} m, "
          f"at most {chk.f_max_n[j]:.3g} N at l = {chk.plate_l_m[j]:.3g} m (set-point depth "
          f"dp = {chk.dp_max_m[j]:.3g} m with K_x = {params.control.K_p[0]:g} N/m and foam "
          f"k = {params.contact.stiffness_n_m:g} N/m); comshift analyze envelope --params "
          f"{args.file} for the curve")
    return 0
