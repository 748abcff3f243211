"""Find, load and override scenarios: bundled names or YAML files, then ``key=value`` sets."""

from __future__ import annotations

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


def _library_text(name: str) -> str:
    return resources.files("comshift.scenarios").joinpath("library", f"{name}.yaml").read_text(
        encoding="utf-8"
    )


def scenario_dict(name_or_path: str) -> tuple[dict[str, Any], str]:
    """Raw scenario data and a label for messages, from a bundled name or a file path."""
    if name_or_path in library_names():
        return load_yaml_text(_library_text(name_or_path)), f"scenario '{name_or_path}'"
    path = Path(name_or_path)
    if path.suffix in {".yaml", ".yml"} or path.exists():
        return read_yaml(path), str(path)
    from comshift.params.load import did_you_mean

    names = library_names()
    raise ComshiftInputError(
        f"unknown scenario '{name_or_path}': not a bundled name ({', '.join(names)}) "
        f"nor a YAML file{did_you_mean(name_or_path, names)}"
    )


def _list_index(node: list[Any], part: str, where: str, key: str) -> int:
    """The index ``part`` names in ``node``: a number, or the ``name`` of one of its mappings."""
    names = [x.get("name") for x in node if isinstance(x, dict)]
    if part.isdigit() and int(part) < len(node):
        return int(part)
    if not part.isdigit() and part in names:
        return names.index(part)
    head = where.rsplit(".", 1)[0] if "." in where else where
    if not part.isdigit() and any(isinstance(n, str) for n in names):
        known = ", ".join(str(n) for n in names)
        what = "phase" if head.endswith("phases") else "entry"
        raise ComshiftInputError(f"'{where}' in '{key}': unknown {what} '{part}' ({head}: "
                                 f"{known})")
    raise ComshiftInputError(f"'{where}' in '{key}': index out of range (0..{len(node) - 1})")


def set_path(data: Any, key: str, value: Any) -> None:
    """Set ``data`` at dotted ``key`` in place; integers or ``name`` values index lists.

    ``phases.2.dp_m`` and ``phases.hold.dp_m`` (the phase named ``hold``) both work; an unknown
    name is reported as an unknown phase, with the names there.
    """
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            i = _list_index(node, part, where, key)
            if last:
                node[i] = value
            else:
                node = node[i]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                if part not in node or node[part] is None:
                    node[part] = {}
                node = node[part]
        else:
            raise ComshiftInputError(f"'{where}' in '{key}': cannot index a {type(node).__name__}")


def load_scenario(name_or_path: str, sets: dict[str, Any] | None = None) -> Scenario:
    """Load and validate a scenario, applying dotted ``sets`` (scenario keys) first.

    Raises:
        ComshiftInputError: one line naming the field, the value and the rule.
    """
    data, label = scenario_dict(name_or_path)
    for key, value in (sets or {}).items():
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
