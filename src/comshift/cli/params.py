"""``comshift params show|check``."""

from __future__ import annotations

import argparse

from comshift.cli._common import add_params_arg, format_table, params_from_args, print_json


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
    from comshift.params import field_table

    params = params_from_args(args)
    if args.json:
        print_json(params.model_dump(mode="json"))
        return 0
    print(f"# platform: {params.name}  (source: paper | assumed | override)")
    print(format_table(["key", "value", "unit", "source"], field_table(params)))
    return 0


def _check(args: argparse.Namespace) -> int:
    from comshift.params import load_params

    params = load_params(args.file)
    print(f"{args.file}: ok ({params.name})")
    return 0
