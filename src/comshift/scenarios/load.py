"""Find, load and override scenarios: bundled names or YAML files, then ``key=value`` sets."""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from comshift.errors import ComshiftInputError
from comshift.params.load import load_yaml_text, read_yaml, validate
from comshift.scenarios.schema import Scenario


def library_names() -> list[str]:
    """Names of the bundled scenarios (the YAML files in ``scenarios/library``)."""
    lib = resources.files("comshift.scenarios").joinpath("library")
    return sorted(p.name[:-5] for p in lib.iterdir() if p.name.endswith(".yaml"))


def library_text(name: str) -> str:
    """The YAML text of a bundled scenario (comments and layout kept)."""
    return resources.files("comshift.scenarios").joinpath("library", f"{name}.yaml").read_text(
        encoding="utf-8"
    )


def scenario_dict(name_or_path: str) -> tuple[dict[str, Any], str]:
    """Raw scenario data and a label for messages, from a bundled name or a file path."""
    if name_or_path in library_names():
        return load_yaml_text(library_text(name_or_path)), f"scenario '{name_or_path}'"
    path = Path(name_or_path)
    if path.suffix in {".yaml", ".yml"} or path.exists():
        return read_yaml(path), str(path)
    from comshift.params.load import did_you_mean

    names = library_names()
    raise ComshiftInputError(
        f"unknown scenario '{name_or_path}': not a bundled name ({', '.join(names)}) "
        f"nor a YAML file{did_you_mean(name_or_path, names)}"
    )


def match_name(parts: Sequence[str], names: Sequence[Any]) -> int:
    """How many leading ``parts`` of a dotted key make the longest of ``names`` (0: none).

    A name may itself hold dots (the phase ``plate_to_0.18``): ``["plate_to_0", "18",
    "duration_s"]`` matches it with 2 parts. The longest known name is tried first, so of the
    names ``plate`` and ``plate.fast`` the key ``plate.fast.dp_m`` picks ``plate.fast``.
    Entries of ``names`` that are not strings are ignored.
    """
    known = {n for n in names if isinstance(n, str)}
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in known:
            return k
    return 0


def name_or_index(parts: Sequence[str], names: Sequence[Any]) -> tuple[int | None, int]:
    """(index into ``names``, parts used) of the entry that the leading ``parts`` address.

    A first part that is a whole number is an index (one part), unless a name of two or more
    parts starts with it (``0.5.dp_m`` with a phase named ``0.5``); otherwise the longest
    matching name (:func:`match_name`). (None, 0) when nothing matches.
    """
    k = match_name(parts, names)
    if parts and parts[0].isdigit() and k <= 1:
        return int(parts[0]), 1
    if k:
        return list(names).index(".".join(parts[:k])), k
    return None, 0


def _list_index(node: list[Any], parts: list[str], i: int, key: str) -> tuple[int, int]:
    """(index, parts used) that ``parts[i:]`` name in ``node``: a number or a ``name``."""
    names = [x.get("name") if isinstance(x, dict) else None for x in node]
    index, used = name_or_index(parts[i:], names)
    where = ".".join(parts[: i + max(used, 1)])
    if index is not None and index < len(node):
        return index, used
    part = parts[i]
    head = ".".join(parts[:i]) if i else where
    if not part.isdigit() and any(isinstance(n, str) for n in names):
        known = ", ".join(str(n) for n in names)
        what = "phase" if head.endswith("phases") else "entry"
        raise ComshiftInputError(f"'{where}' in '{key}': unknown {what} '{part}' ({head}: "
                                 f"{known})")
    raise ComshiftInputError(f"'{where}' in '{key}': index out of range (0..{len(node) - 1})")


def set_path(data: Any, key: str, value: Any) -> None:
    """Set ``data`` at dotted ``key`` in place; integers or ``name`` values index lists.

    ``phases.2.dp_m`` and ``phases.hold.dp_m`` (the phase named ``hold``) both work, and so do
    names with dots (``phases.plate_to_0.18.duration_s``: the longest known name first, see
    :func:`name_or_index`); an unknown name is reported as an unknown phase, with the names
    there.
    """
    parts = key.split(".")
    node = data
    i = 0
    while i < len(parts):
        part = parts[i]
        if isinstance(node, list):
            index, used = _list_index(node, parts, i, key)
            i += used
            if i == len(parts):
                node[index] = value
            else:
                node = node[index]
            continue
        where = ".".join(parts[: i + 1])
        if isinstance(node, dict):
            if i == len(parts) - 1:
                node[part] = value
            else:
                if part not in node or node[part] is None:
                    node[part] = {}
                node = node[part]
        else:
            raise ComshiftInputError(f"'{where}' in '{key}': cannot index a {type(node).__name__}")
        i += 1


def load_scenario(name_or_path: str, sets: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario, applying dotted ``sets`` (scenario keys) first.

    Raises:
        ComshiftInputError: one line naming the field, the value and the rule.
    """
    from comshift.params.load import check_keyed, check_path_arg

    check_path_arg(name_or_path, "load_scenario name_or_path")
    if name_or_path is None:
        raise ComshiftInputError("load_scenario: give a bundled scenario's name or a YAML path "
                                 "(comshift scenarios list)")
    sets = check_keyed(sets, "load_scenario sets")
    data, label = scenario_dict(name_or_path)
    for key, value in sets.items():
        set_path(data, key, value)
    scn = validate(Scenario, data, label)
    check_param_sections(scn, label)
    return scn


def check_param_sections(scn: Scenario, label: str) -> None:
    """Check a scenario's ``params``, ``plant`` and ``controller`` sections over the defaults.

    An unknown key or a bad value there is reported against the scenario's file (``label``),
    naming the section, not as an anonymous override.

    Raises:
        ComshiftInputError: ``label: params: <the parameter error>``.
    """
    from comshift.params.load import load_params

    for section, over in (("params", scn.params), ("plant", {**scn.params, **scn.plant}),
                          ("controller", {**scn.params, **scn.controller})):
        if section != "params" and not getattr(scn, section):
            continue
        if not over:
            continue
        try:
            load_params(None, over, source=f"{label}: {section}")
        except ComshiftInputError as exc:
            raise ComshiftInputError(str(exc)) from None
