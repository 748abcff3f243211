"""Load, override and validate platform parameters.

Resolution order: bundled ``default.yaml``, then a user file (partial: only the keys it names),
then dotted ``key=value`` overrides. Every failure raises :class:`ComshiftInputError` with one line
that names the field, the value and the rule.
"""

from __future__ import annotations

import copy
import functools
import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from comshift.errors import ComshiftInputError
from comshift.params.schema import PlatformParams

M = TypeVar("M", bound=BaseModel)


class _Loader(yaml.SafeLoader):
    """Safe YAML loader: YAML 1.2 floats (``1e-5``, not only ``1.0e-5``), duplicate keys refused.

    A key given twice in one mapping is an error (PyYAML would silently keep the last).
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """The mapping of ``node``; a key given twice raises a ConstructorError at the second."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                dup = key in seen
            except TypeError:  # an unhashable key: the base class says so
                break
            if dup:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key '{key}'", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def load_yaml_text(text: str) -> Any:
    """Parse YAML text with :class:`_Loader` (safe, YAML 1.2 floats)."""
    return yaml.load(text, Loader=_Loader)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; one-line errors for missing or malformed files."""
    p = Path(path)
    if not p.is_file():
        raise ComshiftInputError(f"{p}: no such file")
    try:
        data = load_yaml_text(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ComshiftInputError(f"{p}: not a UTF-8 text file ({exc.reason})") from None
    except OSError as exc:
        raise ComshiftInputError(f"{p}: cannot read ({exc.strerror})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "not valid YAML"
        raise ComshiftInputError(f"{p}: YAML error{where}: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        kind = type(data).__name__
        raise ComshiftInputError(f"{p}: top level must be a mapping of keys, got {kind}")
    return data


def default_params_dict() -> dict[str, Any]:
    """The bundled default parameter set as a plain nested dict (a fresh copy per call)."""
    text = resources.files("comshift.params").joinpath("default.yaml").read_text(encoding="utf-8")
    return copy.deepcopy(_parsed(text))


@functools.lru_cache(maxsize=4)
def _parsed(text: str) -> Any:
    """``text`` parsed once (a resolve per episode of an environment parses it many times)."""
    return load_yaml_text(text)


def deep_merge(base: Mapping[str, Any], over: Mapping[str, Any], where: str = "") -> dict[str, Any]:
    """Recursively overlay ``over`` on ``base``; a mapping may only replace a mapping.

    Raises:
        ComshiftInputError: when a scalar or list is given where a section is expected.
    """
    out = copy.deepcopy(dict(base))
    for key, val in over.items():
        path = f"{where}{key}"
        if key in out and isinstance(out[key], dict):
            if not isinstance(val, dict):
                raise ComshiftInputError(
                    f"{path} = {val!r}: must be a mapping with keys {', '.join(out[key])}"
                )
            out[key] = deep_merge(out[key], val, f"{path}.")
        else:
            out[key] = copy.deepcopy(val)
    return out


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``key = 'a.b'``, in place; unknown paths are errors."""
    parts = key.split(".")
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if not isinstance(node, dict) or part not in node:
            raise ComshiftInputError(f"unknown key '{'.'.join(parts[: i + 1])}' in '{key}'")
        node = node[part]
    if not isinstance(node, dict) or parts[-1] not in node:
        allowed = ", ".join(node) if isinstance(node, dict) else "none"
        raise ComshiftInputError(f"unknown key '{key}' (keys here: {allowed})")
    if isinstance(node[parts[-1]], dict) and isinstance(value, dict):
        node[parts[-1]] = deep_merge(node[parts[-1]], value, f"{key}.")  # a partial section
    else:
        node[parts[-1]] = value


def parse_assignment(text: str) -> tuple[str, Any]:
    """Split ``'a.b=value'`` and parse the value as YAML (numbers, lists, strings)."""
    if "=" not in text:
        raise ComshiftInputError(f"override '{text}' must look like key=value")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise ComshiftInputError(f"override '{text}' has an empty key")
    try:
        value = load_yaml_text(raw) if raw.strip() else ""
    except yaml.YAMLError:
        raise ComshiftInputError(f"override '{text}': value is not valid YAML") from None
    return key, value


def format_validation_error(exc: ValidationError, source: str) -> str:
    """One line for a pydantic error: ``source: field = value: rule`` (and how many more)."""
    msgs = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"])
        msg = err["msg"].removeprefix("Value error, ")
        kind = err["type"]
        if kind == "extra_forbidden":
            msgs.append(f"unknown key '{loc}'")
        elif kind == "missing" and str(err["loc"][-1]).isdigit():
            head = ".".join(str(p) for p in err["loc"][:-1])
            msgs.append(f"{head}: needs {int(err['loc'][-1]) + 1} values")
        elif kind == "missing":
            msgs.append(f"missing key '{loc}'")
        elif kind == "value_error":
            msgs.append(msg)  # our validators name their fields in full
        else:
            msgs.append(f"{loc} = {err.get('input')!r}: {msg}")
    more = f" (and {len(msgs) - 1} more: {'; '.join(msgs[1:])})" if len(msgs) > 1 else ""
    return f"{source}: {msgs[0]}{more}"


def validate(model: type[M], data: Mapping[str, Any], source: str) -> M:
    """Validate ``data`` into ``model``; raise a one-line :class:`ComshiftInputError`."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ComshiftInputError(format_validation_error(exc, source)) from None


def load_params(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> PlatformParams:
    """Resolve parameters: default, then the partial file at ``path``, then dotted overrides.

    Args:
        path: YAML file with any subset of the keys of ``default.yaml``; None for the default.
        overrides: ``{"mass.plate_kg": 0.5, ...}`` applied last.

    Returns:
        The validated, frozen :class:`PlatformParams`.

    Raises:
        ComshiftInputError: one line naming the field, the value and the rule.
    """
    data = default_params_dict()
    source = "default parameters"
    if path is not None:
        source = str(path)
        try:
            data = deep_merge(data, read_yaml(path))
        except ComshiftInputError as exc:
            msg = str(exc) if str(exc).startswith(source) else f"{source}: {exc}"
            raise ComshiftInputError(msg) from None
    for key, value in (overrides or {}).items():
        set_dotted(data, key, value)
    if overrides:
        source = f"{source} with overrides {', '.join(overrides)}"
    return validate(PlatformParams, data, source)


def with_overrides(params: PlatformParams, overrides: Mapping[str, Any]) -> PlatformParams:
    """A validated copy of ``params`` with dotted-key ``overrides`` applied."""
    data = params.model_dump(mode="json")
    for key, value in overrides.items():
        set_dotted(data, key, value)
    return validate(PlatformParams, data, "overrides")


def field_table(params: PlatformParams) -> list[tuple[str, Any, str, str]]:
    """Rows (dotted key, value, unit, source) for every leaf field.

    ``source`` is ``paper`` or ``assumed`` for bundled defaults and ``override`` where the value
    differs from the bundled default.
    """
    default = default_params_dict()
    rows: list[tuple[str, Any, str, str]] = []

    def walk(model: BaseModel, prefix: str, dflt: Mapping[str, Any]) -> None:
        for name, info in type(model).model_fields.items():
            value = getattr(model, name)
            key = f"{prefix}{name}"
            if isinstance(value, BaseModel):
                walk(value, f"{key}.", dflt.get(name, {}))
                continue
            extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
            src = str(extra.get("source", "-"))
            d = dflt.get(name)
            plain = list(value) if isinstance(value, tuple) else value
            if d is not None and plain != d:
                src = "override"
            rows.append((key, plain, str(extra.get("unit", "-")), src))

    walk(params, "", default)
    return rows
