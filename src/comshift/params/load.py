"""Load, override and validate platform parameters.

Resolution order: bundled ``default.yaml``, then a user file (partial: only the keys it names),
then dotted ``key=value`` overrides. Every failure raises :class:`ComshiftInputError` with one line
that names the field, the value and the rule.
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import re
import reprlib
import warnings
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from comshift.errors import ComshiftInputError, ComshiftWarning
from comshift.params.derive import apply_rules, following_in, named
from comshift.params.layout import layout_inertia
from comshift.params.schema import PlatformParams
from comshift.text import printable

M = TypeVar("M", bound=BaseModel)


#: Limits of every YAML input (parameters, scenarios, studies, flight configs, override values).
MAX_YAML_BYTES = 1 << 20
#: Deepest nesting of sequences and mappings.
MAX_YAML_DEPTH = 64
#: Alias references (``*name``) in one document.
MAX_YAML_ALIASES = 1000
#: Nodes of the document with every alias expanded (what a consumer walking it would visit).
MAX_YAML_NODES = 100_000
#: Characters of a value quoted in an error message.
MAX_REPR = 120


def short_repr(value: Any, limit: int = MAX_REPR) -> str:
    """``repr(value)`` bounded in size and time: nested containers are elided, long text cut.

    Args:
        value: any value read from a file or the command line.
        limit: the most characters returned.
    """
    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxdict, r.maxtuple, r.maxset = 3, 6, 6, 6, 6
    r.maxstring = r.maxother = r.maxlong = limit
    text = r.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Loader(yaml.SafeLoader):
    """Safe YAML loader: YAML 1.2 floats (``1e-5``, not only ``1.0e-5``), duplicate keys refused.

    A key given twice in one mapping is an error (PyYAML would silently keep the last). Nesting
    deeper than :data:`MAX_YAML_DEPTH`, more than :data:`MAX_YAML_ALIASES` alias references or a
    document that expands (aliases followed) to more than :data:`MAX_YAML_NODES` nodes is refused
    while it is composed, before any value is built: deep files used to end in a RecursionError,
    alias bombs in gigabytes of memory.
    """

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0
        self._size: dict[int, int] = {}  # id(node) -> nodes under it, aliases expanded

    def _limit(self, what: str) -> yaml.composer.ComposerError:
        return yaml.composer.ComposerError(None, None, what, self.peek_event().start_mark)

    def compose_node(self, parent: Any, index: Any) -> Any:
        """Compose one node, counting depth, alias references and expanded nodes."""
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise self._limit(f"more than {MAX_YAML_ALIASES} alias references")
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > MAX_YAML_DEPTH:
            raise self._limit(f"nested deeper than {MAX_YAML_DEPTH} levels")
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if isinstance(node, yaml.SequenceNode):
            kids = node.value
        elif isinstance(node, yaml.MappingNode):
            kids = [n for pair in node.value for n in pair]
        else:
            kids = []
        size = 1 + sum(self._size.get(id(k), 1) for k in kids)
        if size > MAX_YAML_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"expands to more than {MAX_YAML_NODES} values (aliases followed)",
                node.start_mark)
        self._size[id(node)] = size
        return node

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
                    None, None, f"duplicate key {short_repr(key)}", key_node.start_mark)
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
    """Parse YAML text with :class:`_Loader` (safe, YAML 1.2 floats, the limits above).

    Raises:
        yaml.YAMLError: malformed text, a duplicate key or a limit passed (see
            :func:`yaml_problem` for a one-line description).
    """
    if len(text) > MAX_YAML_BYTES:
        raise yaml.YAMLError(f"longer than {MAX_YAML_BYTES} characters")
    loader = _Loader(text)
    try:
        return loader.get_single_data()
    except RecursionError:  # a limit above should come first; never a traceback
        raise yaml.YAMLError(f"nested deeper than {MAX_YAML_DEPTH} levels") from None
    finally:
        loader.dispose()


def yaml_problem(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: ``at line L, column C: problem`` (or the problem alone)."""
    mark = getattr(exc, "problem_mark", None)
    where = f"at line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    problem = getattr(exc, "problem", None) or (str(exc) if type(exc) is yaml.YAMLError
                                                 else "not valid YAML")
    return f"{where}{problem}"


def read_text_file(path: str | Path, limit: int = MAX_YAML_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``limit`` bytes.

    Raises:
        ComshiftInputError: missing, not a regular file, too large, unreadable or not UTF-8.
    """
    p = Path(path)
    try:
        if not p.exists():
            raise ComshiftInputError(f"{p}: no such file")
        if not p.is_file():
            raise ComshiftInputError(f"{p}: not a regular file")
        with p.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ComshiftInputError(f"{p}: cannot read ({exc.strerror})") from None
    if len(data) > limit:
        raise ComshiftInputError(f"{p}: larger than the limit of {limit} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ComshiftInputError(f"{p}: not a UTF-8 text file ({exc.reason} at byte "
                                 f"{exc.start})") from None


def read_yaml_any(path: str | Path) -> Any:
    """Any YAML document from ``path`` (see :func:`read_yaml`), one-line errors."""
    p = Path(path)
    text = read_text_file(p)
    try:
        return load_yaml_text(text)
    except yaml.YAMLError as exc:
        raise ComshiftInputError(f"{p}: YAML error {yaml_problem(exc)}") from None


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; one-line errors for missing or malformed files.

    The one reader of every YAML input file: size, depth and alias limits, duplicate keys
    refused (:class:`_Loader`).
    """
    p = Path(path)
    data = read_yaml_any(p)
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
                keys = ", ".join(out[key])
                raise ComshiftInputError(
                    f"{path} = {short_repr(val)}: must be a mapping with keys {keys}")
            out[key] = deep_merge(out[key], val, f"{path}.")
        else:
            out[key] = copy.deepcopy(val)
    return out


def _set_element(data: dict[str, Any], key: str, parts: list[str], value: Any) -> bool:
    """Set one element of a vector (``control.K_p.0``) in place; False if ``key`` is not one."""
    node: Any = data
    for part in parts[:-2]:
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    if not isinstance(node, dict) or not isinstance(node.get(parts[-2]), list):
        return False
    vec, idx = node[parts[-2]], int(parts[-1])
    if idx >= len(vec):
        raise ComshiftInputError(f"'{key}': index {idx} is out of range ({'.'.join(parts[:-1])} "
                                 f"has {len(vec)} values, indices 0..{len(vec) - 1})")
    vec = list(vec)
    vec[idx] = value
    node[parts[-2]] = vec
    return True


def set_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data['a']['b'] = value`` for ``key = 'a.b'``, in place; unknown paths are errors.

    A last part that is a whole number indexes a vector: ``control.K_p.0`` sets K_p[0].
    """
    parts = key.split(".")
    if len(parts) > 1 and parts[-1].isdigit() and _set_element(data, key, parts, value):
        return
    node: Any = data
    for i, part in enumerate(parts[:-1]):
        if not isinstance(node, dict) or part not in node:
            raise ComshiftInputError(f"unknown key '{'.'.join(parts[: i + 1])}' in '{key}'"
                                     f"{did_you_mean(key, dotted_keys(data))}")
        node = node[part]
    if not isinstance(node, dict) or parts[-1] not in node:
        if removed_reason(key) is not None:
            raise ComshiftInputError(f"unknown key '{key}'{did_you_mean(key, [])}")
        allowed = ", ".join(node) if isinstance(node, dict) else "none"
        raise ComshiftInputError(f"unknown key '{key}' (keys here: {allowed})"
                                 f"{did_you_mean(key, dotted_keys(data))}")
    if isinstance(node[parts[-1]], dict) and isinstance(value, dict):
        node[parts[-1]] = deep_merge(node[parts[-1]], value, f"{key}.")  # a partial section
    else:
        node[parts[-1]] = value


def dotted_keys(data: Mapping[str, Any], prefix: str = "") -> list[str]:
    """Every dotted path of a nested mapping (sections and leaves), plus the input-only keys."""
    out: list[str] = []
    for k, v in data.items():
        key = f"{prefix}{k}"
        out.append(key)
        if isinstance(v, Mapping):
            out += dotted_keys(v, f"{key}.")
    if not prefix and "rotor" in data:
        out.append(THRUST_KEY)
    return out


def model_keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted field path of a pydantic model (nested models followed, lists not)."""
    out: list[str] = []
    for name, info in model.model_fields.items():
        key = f"{prefix}{name}"
        out.append(key)
        ann = info.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out += model_keys(ann, f"{key}.")
    if model is PlatformParams:
        out.append(THRUST_KEY)
    return out


#: Parameter keys that were removed, and why: a file or ``--set`` that still names one is told
#: so in its one line (:func:`did_you_mean`; exit 2 on the command line).
REMOVED_KEYS: dict[str, str] = {
    "aero.wake_loss": (
        "removed (issue 24): its loss 1 - c sin^2(a) was even in the tilt, while for a > 0 the "
        "back rotors' wake is thrown rearward, away from the airframe; delete the key"),
    "aero.wall_effect_gain": (
        "removed (issue 24): it applied ground-effect geometry (a wall across the rotor axis) to "
        "a wall parallel to the axis, whose mirror source changes the inflow across the axis, "
        "not along it; delete the key"),
    "aero.rotor_radius_m": (
        "removed (issue 24) with aero.wall_effect_gain, its only user; delete the key"),
}


def removed_reason(key: str) -> str | None:
    """Why a removed key was removed (:data:`REMOVED_KEYS`), or None for a key that never was.

    ``key`` may carry a prefix: ``plant.aero.wake_loss`` is ``aero.wake_loss``.
    """
    for old, why in REMOVED_KEYS.items():
        if key == old or key.endswith(f".{old}"):
            return why
    return None


def did_you_mean(key: str, candidates: list[str]) -> str:
    """``"; did you mean 'x'?"`` for the candidate closest to ``key``, or "" when none is close.

    The whole dotted key is compared first, then its last part against the candidates' last
    parts (``thrust_max`` finds ``rotor.thrust_max_n``). A removed key (:data:`REMOVED_KEYS`)
    gets ``": removed (issue 24): why"`` instead.
    """
    why = removed_reason(key)
    if why is not None:
        return f": {why}"
    cands = [c for c in candidates if c != key]
    hit = difflib.get_close_matches(key, cands, n=1, cutoff=0.75)
    if not hit:
        leaf = key.rsplit(".", 1)[-1]
        by_leaf: dict[str, str] = {}
        for c in cands:
            by_leaf.setdefault(c.rsplit(".", 1)[-1], c)
        near = difflib.get_close_matches(leaf, list(by_leaf), n=1, cutoff=0.75)
        hit = [by_leaf[near[0]]] if near else []
    return f"; did you mean '{hit[0]}'?" if hit else ""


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
    except yaml.YAMLError as exc:
        raise ComshiftInputError(
            f"override '{key}': value is not valid YAML ({yaml_problem(exc)})") from None
    return key, value


#: pydantic error types of a number outside its bounds (the field's reason is added).
_BOUND_ERRORS = frozenset({"greater_than", "greater_than_equal", "less_than", "less_than_equal",
                           "finite_number"})


def bounds_reason(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> str:
    """The ``bounds`` text (why the bounds are what they are) of the field at ``loc``.

    A field without one gives its description (what it is); an unknown location "".

    ``loc`` is a pydantic error location; nested models are followed, list and tuple indices
    skipped.
    """
    node: Any = model
    extra: Any = None
    info: Any = None
    for part in loc:
        if isinstance(part, int) or (isinstance(part, str) and part.isdigit()):
            continue
        if not (isinstance(node, type) and issubclass(node, BaseModel)):
            return ""
        info = node.model_fields.get(str(part))
        if info is None:
            return ""
        extra = info.json_schema_extra
        ann = info.annotation
        node = ann
        for arg in getattr(ann, "__args__", ()) or ():  # X | None, list[X]
            if isinstance(arg, type) and issubclass(arg, BaseModel):
                node = arg
    if isinstance(extra, dict) and extra.get("bounds"):
        return str(extra["bounds"])
    return str(info.description or "") if info is not None else ""


def format_validation_error(exc: ValidationError, source: str,
                            model: type[BaseModel] | None = None) -> str:
    """One line for a pydantic error: ``source: field = value: rule`` (and how many more).

    With ``model``, an unknown key gets the closest known key as a hint and a number outside
    its bounds the reason for them (the field's ``bounds``). Keys are echoed through
    :func:`comshift.text.printable` (control characters escaped).
    """
    msgs = []
    for err in exc.errors():
        loc = printable(".".join(str(p) for p in err["loc"]))
        msg = err["msg"].removeprefix("Value error, ")
        kind = err["type"]
        if kind in _BOUND_ERRORS:
            ctx = err.get("ctx") or {}
            ops = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
            rule = " and ".join(f"{ops[k]} {float(v):g}" for k, v in ctx.items() if k in ops)
            msg = f"must be {rule}" if rule else "must be a finite number"
            why = bounds_reason(model, tuple(err["loc"]))
            msg = f"{msg} ({why})" if why else msg
        if kind == "extra_forbidden":
            hint = did_you_mean(loc, model_keys(model)) if model is not None else ""
            msgs.append(f"unknown key '{loc}'{hint}")
        elif kind == "missing" and str(err["loc"][-1]).isdigit():
            head = ".".join(str(p) for p in err["loc"][:-1])
            msgs.append(f"{head}: needs {int(err['loc'][-1]) + 1} values")
        elif kind == "missing":
            msgs.append(f"missing key '{loc}'")
        elif kind == "value_error":
            msgs.append(msg)  # our validators name their fields in full
        elif not loc:  # the whole document (a scalar or a list where a mapping belongs)
            msgs.append(f"{short_repr(err.get('input'))}: {msg}")
        else:
            msgs.append(f"{loc} = {short_repr(err.get('input'))}: {msg}")
    listed = msgs[1:MAX_LISTED]
    others = len(msgs) - 1 - len(listed)
    tail = f"; and {others} others" if others else ""
    more = f" (and {len(msgs) - 1} more: {'; '.join(listed)}{tail})" if len(msgs) > 1 else ""
    return f"{source}: {msgs[0]}{more}"


#: What a file of each model is, for "not a ... file" (:func:`check_known_keys`).
_KINDS = {"PlatformParams": "parameter file", "Scenario": "scenario file",
          "FlightConfig": "flight configuration", "Study": "study file",
          "FaultStudy": "fault study file"}
#: A key that can be echoed as it is: a name (letters, digits, ``_ . -``).
NAME_LIKE = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]{0,99}")


def check_known_keys(model: type[BaseModel], data: Any, source: str,
                     known: Sequence[str] = ()) -> None:
    """Refuse a mapping none of whose top-level keys ``model`` knows, without echoing them.

    Such a file is not a file of this kind (``--params /etc/shadow`` parses as a mapping of
    its lines): the message names the file, how many keys it has and a few keys it should
    have, never the file's own text. One unknown key that looks like a name is left to the
    usual message (``unknown key 'x'; did you mean ...``).

    Args:
        model: the schema.
        data: the parsed file.
        source: the file (for the message).
        known: keys accepted besides the model's fields (input-only keys).

    Raises:
        ComshiftInputError: ``source: not a parameter file: none of its N top-level keys ...``.
    """
    if not isinstance(data, Mapping) or not data:
        return
    fields = set(model.model_fields) | set(known) | {k.split(".", 1)[0] for k in known}
    keys = list(data)
    if any(isinstance(k, str) and k in fields for k in keys):
        return
    if len(keys) == 1 and isinstance(keys[0], str) and NAME_LIKE.fullmatch(keys[0]):
        return
    kind = _KINDS.get(model.__name__, f"{model.__name__} file")
    expected = ", ".join(list(model.model_fields)[:6])
    raise ComshiftInputError(
        f"{source}: not a {kind}: none of its {len(keys)} top-level keys is a key of one "
        f"(expected keys such as {expected}; the file's content is not shown)")


#: Unknown keys listed in one message (the others are counted).
MAX_LISTED = 4


def validate(model: type[M], data: Mapping[str, Any], source: str) -> M:
    """Validate ``data`` into ``model``; raise a one-line :class:`ComshiftInputError`.

    A mapping none of whose keys is the model's is refused without echoing it
    (:func:`check_known_keys`).
    """
    check_known_keys(model, data, source)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ComshiftInputError(format_validation_error(exc, source, model)) from None


#: Input-only key: a per-rotor thrust limit [N] given instead of ``rotor.omega_max_rad_s``;
#: loading converts it to Omega_max = sqrt(T / k_t) (with the final k_t).
THRUST_KEY = "rotor.thrust_max_n"
OMEGA_KEY = "rotor.omega_max_rad_s"


def _take_thrust(layer: Mapping[str, Any], dotted: bool,
                 source: str) -> tuple[dict[str, Any], Any, bool]:
    """(``layer`` without the thrust key, the thrust given or None, the speed limit named).

    Raises:
        ComshiftInputError: the layer names both the thrust and the speed limit.
    """
    out = dict(layer)
    thrust, omega = None, False
    rotor = out.get("rotor")
    if isinstance(rotor, Mapping):
        rotor = dict(rotor)
        if "thrust_max_n" in rotor:
            thrust = rotor.pop("thrust_max_n")
            if thrust is None:
                raise ComshiftInputError(f"{source}: {THRUST_KEY} has no value (a number [N])")
        omega = "omega_max_rad_s" in rotor
        out["rotor"] = rotor
    if dotted:
        if THRUST_KEY in out:
            thrust = out.pop(THRUST_KEY)
        omega = omega or OMEGA_KEY in out
    if thrust is not None and omega:
        raise ComshiftInputError(
            f"{source}: {THRUST_KEY} and {OMEGA_KEY} both given; give exactly one (the other "
            "is derived: T_max = k_t Omega_max^2)")
    return out, thrust, omega


def _thrust_to_speed(data: dict[str, Any], thrust: Any, source: str) -> None:
    """Write Omega_max = sqrt(T / k_t) into ``data`` for a thrust limit ``thrust`` [N]."""
    if isinstance(thrust, bool) or not isinstance(thrust, int | float) \
            or not math.isfinite(thrust) or thrust <= 0:
        raise ComshiftInputError(
            f"{source}: {THRUST_KEY} = {short_repr(thrust)}: must be a positive finite number [N]")
    k_t = data.get("rotor", {}).get("k_t")
    if isinstance(k_t, int | float) and not isinstance(k_t, bool) and k_t > 0:
        data["rotor"]["omega_max_rad_s"] = math.sqrt(float(thrust) / float(k_t))
    # else: validation names the bad k_t


def _names_inertia(layer: Mapping[str, Any], dotted: bool) -> bool:
    """Whether a layer gives inertia values of its own (not only the model)."""
    sec = layer.get("inertia")
    if isinstance(sec, Mapping) and any(k != "model" for k in sec):
        return True
    return dotted and any(k.startswith("inertia.") and k != "inertia.model" for k in layer)


_VEHICLE = ("mass", "geometry")
_PAPER_INERTIA = ("ixx_kgm2", "iyy0_kgm2", "izz0_kgm2", "iyy_slope_kg", "izz_slope_kg")


def _same_vehicle(params: PlatformParams, default: Mapping[str, Any]) -> bool:
    """Whether ``params`` has the bundled (paper's) masses and geometry."""
    dump = params.model_dump(mode="json")
    return all(dump[s] == default[s] for s in _VEHICLE)


def resolve_inertia(params: PlatformParams, source: str, own_values: bool = False
                    ) -> PlatformParams:
    """Fill in the inertia of ``inertia.model`` auto or layout; warn on paper values kept.

    ``auto`` with inertia values of the user's own (``own_values``) becomes ``fit`` (those
    values are kept from then on). Otherwise ``auto`` stays ``auto`` and holds the paper's fits
    (the bundled values) for the paper's masses and geometry, and the layout's values for any
    other vehicle, so a later change of mass or geometry (:func:`with_overrides`) is followed
    again. ``layout`` always holds the layout's values (:func:`comshift.params.layout.
    layout_inertia`). A ``fit`` or ``rigid_body`` set that keeps the bundled (the paper's
    prototype's) values for other masses or geometry issues a
    :class:`~comshift.errors.ComshiftWarning`.

    Args:
        params: validated parameters.
        source: where they came from (for the warning).
        own_values: the user's layers gave inertia values.

    Returns:
        Parameters whose inertia values are those their model says.
    """
    inertia = params.inertia
    model = inertia.model
    default = default_params_dict()
    same = _same_vehicle(params, default)
    if model == "auto" and own_values:
        model = "fit"
    if model == "auto" and same:
        paper = {k: default["inertia"][k] for k in _PAPER_INERTIA}
        new = inertia.model_copy(update=paper)
        return params if new == inertia else params.model_copy(update={"inertia": new})
    if model in ("auto", "layout"):
        lay = layout_inertia(params.mass.total_kg, params.mass.plate_kg, params.geometry.arm_x_m,
                             params.geometry.arm_y_m, params.geometry.plate_length_m,
                             inertia.rotor_mass_fraction, inertia.core_box_per_frame)
        new = inertia.model_copy(update={
            "ixx_kgm2": lay.i0_kgm2[0], "iyy0_kgm2": lay.i0_kgm2[1],
            "izz0_kgm2": lay.i0_kgm2[2], "iyy_slope_kg": lay.slope_kg,
            "izz_slope_kg": lay.slope_kg})
        return params.model_copy(update={"inertia": new})
    if not same:
        kept = [k for k in _PAPER_INERTIA[:3 if model == "rigid_body" else 5]
                if getattr(inertia, k) == default["inertia"][k]]
        if kept:
            m = params.mass.total_kg
            warnings.warn(
                f"{source}: inertia.{', inertia.'.join(kept)} keep the paper's values for its "
                f"{default['mass']['total_kg']:g} kg prototype on this {m:g} kg vehicle "
                f"(inertia.model: {model}); set inertia.model: auto or layout to compute them "
                "from the masses and geometry, or give your own", ComshiftWarning, stacklevel=3)
    if model != inertia.model:
        params = params.model_copy(update={"inertia": inertia.model_copy(update={"model": model})})
    return params


def check_keyed(value: Any, what: str) -> dict[str, Any]:
    """``value`` as a dict of text keys, or a one-line error (an API argument's type).

    Args:
        value: a mapping of dotted keys (``{"mass.total_kg": 3.3}``) or None (empty).
        what: the argument, for the message (``load_params overrides``).

    Raises:
        ComshiftInputError: not a mapping, or a key that is not text.
    """
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ComshiftInputError(f"{what}: must be a mapping of dotted keys to values "
                                 f"({{'mass.total_kg': 3.3}}), not a {type(value).__name__}")
    for key in value:
        if not isinstance(key, str):
            raise ComshiftInputError(f"{what}: key {printable(repr(key))} must be text "
                                     f"(a dotted key), not a {type(key).__name__}")
    return dict(value)


def check_path_arg(value: Any, what: str) -> None:
    """Refuse an argument that is neither None, text nor a path (one line).

    Raises:
        ComshiftInputError: ``what: must be a file path ..., not a <type>``.
    """
    if value is not None and not isinstance(value, str | Path):
        raise ComshiftInputError(f"{what}: must be a file path (str or pathlib.Path) or None, "
                                 f"not a {type(value).__name__}")


def load_params(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None, *,
    source: str | None = None, sources: dict[str, str] | None = None,
) -> PlatformParams:
    """Resolve parameters: default, then the partial file at ``path``, then dotted overrides.

    Input-only keys: ``rotor.thrust_max_n`` (a per-rotor thrust limit [N]) may replace
    ``rotor.omega_max_rad_s`` in a file or an override (never both in one; the later layer
    wins); it is converted to Omega_max = sqrt(T / k_t). The inertia of ``inertia.model`` auto or
    layout is filled in (:func:`resolve_inertia`). Values the user does not give follow the
    ones they do by the rules of :mod:`comshift.params.derive` (foam shear from the normal
    stiffness, the plate range from the frame, scaled gains with ``control.gains: scaled``).

    Args:
        path: YAML file with any subset of the keys of ``default.yaml``; None for the default.
        overrides: ``{"mass.plate_kg": 0.5, ...}`` applied last.
        source: where the overrides come from, for messages (a scenario file's section);
            None: "... with overrides KEYS".
        sources: a dict filled in with the origin of each value the defaults do not give:
            ``given (FILE)``, ``override`` or ``derived: <rule>`` (:mod:`comshift.params.derive`).

    Returns:
        The validated, frozen :class:`PlatformParams`.

    Raises:
        ComshiftInputError: one line naming the field, the value and the rule.
    """
    check_path_arg(path, "load_params path")
    overrides = check_keyed(overrides, "load_params overrides")
    data = default_params_dict()
    source_file = "default parameters"
    thrust: Any = None
    own_inertia = False
    if path is not None:
        source_file = str(path)
        try:
            raw = read_yaml(path)
            check_known_keys(PlatformParams, raw, source_file, (THRUST_KEY,))
            user, thrust, _ = _take_thrust(raw, False, source_file)
            own_inertia = _names_inertia(user, False)
            data = deep_merge(data, user)
        except ComshiftInputError as exc:
            msg = str(exc) if str(exc).startswith(source_file) else f"{source_file}: {exc}"
            raise ComshiftInputError(msg) from None
    label = source
    if label is None:
        label = (f"{source_file} with overrides {printable(', '.join(overrides), 400)}"
                 if overrides else source_file)
    try:
        over, t_over, omega_over = _take_thrust(overrides or {}, True, "overrides")
        if t_over is not None or omega_over:
            thrust = t_over
        own_inertia = own_inertia or _names_inertia(over, True)
        for key, value in over.items():
            set_dotted(data, key, value)
        if thrust is not None:
            _thrust_to_speed(data, thrust, label)
    except ComshiftInputError as exc:
        msg = str(exc)
        raise ComshiftInputError(f"{label}: {msg}" if source and not msg.startswith(label)
                                 else msg) from None
    given = _leaf_keys(user) if path is not None else set()
    named_over = set(over) | ({THRUST_KEY} if t_over is not None else set())
    default = default_params_dict()
    follows = _follows(given | named_over | ({THRUST_KEY} if thrust is not None else set()))
    pre = apply_rules(data, default, "pre", follows)
    params = resolve_inertia(validate(PlatformParams, data, label), label, own_inertia)
    params, post = _post_rules(params, default, follows, label)
    _warn_paper_gains(params, default, given | named_over, label)
    if sources is not None:
        sources.update({k: f"given ({source_file})" for k in given})
        sources.update({k: "override" for k in named_over})
        if thrust is not None:
            sources[THRUST_KEY] = sources.get(THRUST_KEY) or (
                "override" if t_over is not None else f"given ({source_file})")
            sources[OMEGA_KEY] = "derived: sqrt(T_max / k_t) from rotor.thrust_max_n"
        for rule in (*pre, *post):
            sources[rule.key] = f"derived: {rule.text}"
    return params


def _leaf_keys(data: Mapping[str, Any], prefix: str = "") -> set[str]:
    """Dotted keys of the leaves of a nested mapping (a user's file)."""
    out: set[str] = set()
    for k, v in data.items():
        key = f"{prefix}{k}"
        out |= _leaf_keys(v, f"{key}.") if isinstance(v, Mapping) else {key}
    return out


def _follows(given: set[str]) -> Any:
    """A rule's target follows its inputs unless the user named it."""
    return lambda rule: not named(rule.key, given)


def _post_rules(params: PlatformParams, default: Mapping[str, Any], follows: Any, label: str
                ) -> tuple[PlatformParams, list[Any]]:
    """``params`` with the rules that read the filled-in inertia applied (scaled gains)."""
    data = params.model_dump(mode="json")
    done = apply_rules(data, default, "post", follows)
    return (validate(PlatformParams, data, label) if done else params), done


#: The paper's gains on a vehicle whose mass or an inertia I_i(0) differs from the paper's by
#: more than this share are warned about (a model-error study's few percent are not).
GAIN_WARN_SHARE = 0.1


def _warn_paper_gains(params: PlatformParams, default: Mapping[str, Any], given: set[str],
                      label: str) -> None:
    """Warn when ``control.gains: paper`` keeps the paper's gains on another vehicle.

    Another vehicle: its mass or an inertia at l = 0 more than :data:`GAIN_WARN_SHARE` away
    from the paper's; only gains the user did not give are named.
    """
    from comshift.params.gains import INERTIA_GAINS, INERTIA_KEYS, MASS_GAINS

    if params.control.gains != "paper":
        return
    m0, m = default["mass"]["total_kg"], params.mass.total_kg
    inertia = params.inertia.model_dump()
    pairs = [(m, m0), *((inertia[k], default["inertia"][k]) for k in INERTIA_KEYS)]
    same = all(abs(a / b - 1.0) <= GAIN_WARN_SHARE for a, b in pairs)
    kept = [g for g in (*MASS_GAINS[:2], *INERTIA_GAINS) if not named(f"control.{g}", given)
            and list(getattr(params.control, g)) == default["control"][g]]
    if same or not kept:
        return
    i_now = ", ".join(f"{inertia[k]:.3g}" for k in INERTIA_KEYS)
    i_paper = ", ".join(f"{default['inertia'][k]:.3g}" for k in INERTIA_KEYS)
    warnings.warn(
        f"{label}: control.{', control.'.join(kept)} keep the paper's gains, tuned for its "
        f"{m0:g} kg prototype (I(0) = {i_paper} kg m^2), on this {m:g} kg vehicle (I(0) = "
        f"{i_now} kg m^2) (control.gains: paper); set "
        "control.gains: scaled for the paper's bandwidths and damping on this vehicle "
        "(comshift.params.gains), or give gains of your own", ComshiftWarning, stacklevel=3)


def with_overrides(params: PlatformParams, overrides: Mapping[str, Any]) -> PlatformParams:
    """A validated copy of ``params`` with dotted-key ``overrides`` applied.

    ``rotor.thrust_max_n`` is accepted as in :func:`load_params`; the inertia of an
    ``inertia.model`` auto or layout set follows the new masses and geometry.
    """
    if not isinstance(params, PlatformParams):
        raise ComshiftInputError(f"with_overrides: params must be PlatformParams "
                                 f"(comshift.load_params), not a {type(params).__name__}")
    overrides = check_keyed(overrides, "with_overrides overrides")
    data = params.model_dump(mode="json")
    default = default_params_dict()
    following = following_in(data, default)  # derived values that follow their inputs now
    over, thrust, _ = _take_thrust(overrides, True, "overrides")
    for key, value in over.items():
        set_dotted(data, key, value)
    if thrust is not None:
        _thrust_to_speed(data, thrust, "overrides")
    names = set(over) | ({THRUST_KEY} if thrust is not None else set())

    def follows(rule: Any) -> bool:
        return rule.key in following and not named(rule.key, names)

    apply_rules(data, default, "pre", follows)
    new = resolve_inertia(validate(PlatformParams, data, "overrides"), "overrides",
                          _names_inertia(over, True))
    return _post_rules(new, default, follows, "overrides")[0]


#: Unit of each sensor channel's ``noise`` (1 sigma), by channel.
NOISE_UNITS = {"gyro": "rad/s", "rotor_speed": "rad/s", "tilt_encoder": "deg",
               "plate_encoder": "m"}


def field_table(params: PlatformParams, sources: Mapping[str, str] | None = None
                ) -> list[tuple[str, Any, str, str]]:
    """Rows (dotted key, value, unit, source) for every leaf field.

    ``source`` is ``paper`` or ``assumed`` for bundled defaults and ``override`` where the value
    differs from the bundled default; ``layout`` for inertia values computed by the layout,
    ``derived: k_t Omega_max^2`` for ``rotor.thrust_max_n``. ``sources`` (what
    :func:`load_params` fills in) names the values the user gave (``given (FILE)``,
    ``override``) and those derived from them (``derived: <rule>``); then a given
    ``rotor.thrust_max_n`` reads ``given`` and the speed limit computed from it ``derived``.
    """
    sources = dict(sources or {})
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
            if key.startswith("inertia.") and name in _PAPER_INERTIA and src == "override" \
                    and params.inertia.model in ("auto", "layout"):
                src = "layout: from the masses and geometry (inertia.model)"
            given = next((v for k, v in sources.items() if named(key, [k])), None)
            if given is not None and not (key == OMEGA_KEY and THRUST_KEY in sources
                                          and not given.startswith("derived")):
                src = given
            unit = str(extra.get("unit", "-"))
            if name == "noise" and prefix.startswith("sensors."):
                unit = NOISE_UNITS.get(prefix.split(".")[1], unit)
            rows.append((key, plain, unit, src))
            if key == OMEGA_KEY:
                rows.append((THRUST_KEY, params.thrust_max_n, "N",
                             sources.get(THRUST_KEY, "derived: k_t Omega_max^2")))

    walk(params, "", default)
    return rows
