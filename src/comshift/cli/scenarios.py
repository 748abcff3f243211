"""``comshift scenarios list|show``."""

from __future__ import annotations

import argparse

import yaml

from comshift.cli._common import format_table


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``scenarios`` command group."""
    p = sub.add_parser("scenarios", help="list or show the bundled scenarios")
    psub = p.add_subparsers(dest="scenarios_command", metavar="ACTION")
    psub.required = True
    lst = psub.add_parser("list", help="one line per bundled scenario")
    lst.set_defaults(func=_list)
    show = psub.add_parser("show", help="print a scenario, resolved, as YAML")
    show.add_argument("scenario", metavar="SCENARIO|FILE")
    show.set_defaults(func=_show)


def _list(args: argparse.Namespace) -> int:
    from comshift.scenarios import library_names, load_scenario

    rows = []
    for name in library_names():
        scn = load_scenario(name)
        title = scn.title or scn.description.split(". ")[0]
        label = f"{title} [fast form]" if scn.fast else title
        rows.append((name, f"{scn.duration_s:.0f} s", len(scn.phases), label))
    print(format_table(["scenario", "duration", "phases", "description"], rows))
    return 0


def _show(args: argparse.Namespace) -> int:
    from comshift.scenarios import load_scenario

    scn = load_scenario(args.scenario)
    print(yaml.safe_dump(scn.model_dump(mode="json"), sort_keys=False), end="")
    return 0
