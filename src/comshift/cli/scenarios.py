"""``comshift scenarios list|show|keys|new``."""

from __future__ import annotations

import argparse
import json

import yaml

from comshift.cli._common import format_table, safe_name


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``scenarios`` command group."""
    p = sub.add_parser("scenarios", help="list, show or start scenarios; the scenario keys")
    psub = p.add_subparsers(dest="scenarios_command", metavar="ACTION")
    psub.required = True
    lst = psub.add_parser("list", help="one line per bundled scenario")
    lst.set_defaults(func=_list)
    show = psub.add_parser("show", help="print a scenario, resolved, as YAML")
    show.add_argument("scenario", metavar="SCENARIO|FILE")
    show.set_defaults(func=_show)
    keys = psub.add_parser("keys", help="every scenario key with its unit, type, default, "
                           "bounds and meaning (docs/scenarios.md)")
    keys.add_argument("--markdown", action="store_true",
                      help="the Markdown page (docs/scenarios.md) instead of a text table")
    keys.set_defaults(func=_keys)
    new = psub.add_parser(
        "new", help="start a scenario file from a bundled one (or another file)",
        description="Write NAME.yaml (or --out FILE): the text of --from SCENARIO (default "
        "push_map; a bundled name or a YAML file, comments kept) with its name set to NAME. "
        "Edit it (comshift scenarios keys lists every key), then run it: comshift simulate "
        "NAME.yaml.")
    new.add_argument("name", metavar="NAME", help="the new scenario's name")
    new.add_argument("--from", dest="source", default="push_map", metavar="SCENARIO|FILE",
                     help="the scenario to start from (default push_map)")
    new.add_argument("--out", metavar="FILE", help="the file to write (default NAME.yaml)")
    new.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    new.set_defaults(func=_new)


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


def _keys(args: argparse.Namespace) -> int:
    from comshift.scenarios.reference import markdown, rows

    if args.markdown:
        print(markdown(), end="")
        return 0
    print(format_table(["key", "unit", "type", "default", "bounds", "meaning"],
                       [(r.key, r.unit, r.type, r.default, r.bounds, r.meaning)
                        for r in rows()]))
    return 0


def _new(args: argparse.Namespace) -> int:
    import re
    from pathlib import Path

    from comshift.errors import ComshiftInputError
    from comshift.params.load import load_yaml_text, validate
    from comshift.params.schema import check_label
    from comshift.scenarios.load import check_param_sections, library_names, library_text
    from comshift.scenarios.schema import MAX_NAME, Scenario
    from comshift.sim.summary import atomic_write_text

    name = args.name
    if not name.strip() or len(name) > MAX_NAME:
        raise ComshiftInputError(f"NAME {name!r}: must be 1 to {MAX_NAME} characters")
    try:
        check_label("NAME", name)
    except ValueError as exc:
        raise ComshiftInputError(str(exc)) from None
    out = Path(args.out) if args.out else Path(f"{safe_name(name)}.yaml")
    if out.suffix not in (".yaml", ".yml"):
        raise ComshiftInputError(f"--out {out}: must end in .yaml or .yml (a scenario file)")
    if out.exists() and not args.force:
        raise ComshiftInputError(f"--out {out}: exists already (--force overwrites it)")
    if not out.parent.is_dir():
        raise ComshiftInputError(f"--out {out}: folder {out.parent} does not exist")
    if args.source in library_names():
        text = library_text(args.source)
    else:
        src = Path(args.source)
        if not src.is_file():
            raise ComshiftInputError(f"--from {args.source}: not a bundled scenario "
                                     f"({', '.join(library_names())}) nor a file")
        text = src.read_text(encoding="utf-8")
    line = f"name: {json.dumps(name)}"
    text, n = re.subn(r"^name:.*$", lambda _m: line, text, count=1, flags=re.MULTILINE)
    if not n:
        text = f"{line}\n{text}"
    data = load_yaml_text(text)
    scn = validate(Scenario, data, f"--from {args.source}")
    check_param_sections(scn, f"--from {args.source}")
    atomic_write_text(out, text)
    print(f"wrote {out} (scenario '{scn.name}' from {args.source}: {len(scn.phases)} phases, "
          f"{scn.duration_s:g} s); edit it (comshift scenarios keys lists every key), then: "
          f"comshift simulate {out}")
    return 0
