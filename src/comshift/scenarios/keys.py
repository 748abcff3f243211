"""The one key language of comshift: scenario keys, parameter keys and aliases.

``comshift simulate --set``, ``comshift sweep`` (``--vary``, ``--draw``, ``--set``), study files and
:func:`comshift.sim.setup.resolve` all read keys through this module, so the command line and the
library accept the same keys:

* **scenario keys**: dotted paths into the scenario (``phases.4.dp_m``, ``wall.friction``); a
  phase may be named instead of numbered (``phases.hold.dp_m``), its name may hold dots
  (``phases.plate_to_0.18.duration_s``: the longest known phase name is matched first);
* **parameter keys**: ``params.X`` (both parameter copies), ``plant.X`` or ``controller.X`` (one
  copy: model error), X a dotted path of the parameter file (``rotor.omega_max_rad_s``); a
  bare X (``rotor.thrust_max_n``) means ``params.X``; a vector element is named by its index
  (``controller.control.K_p.0``), a whole vector by a YAML list (``[22, 22, 80]``);
* **aliases** (:data:`ALIASES`): short names for the keys a study usually varies, some with a
  unit conversion (``thrust_max`` in N per rotor sets ``params.rotor.omega_max_rad_s``).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.errors import ComshiftInputError
from comshift.scenarios.load import name_or_index, set_path
from comshift.scenarios.schema import Scenario

#: Heads of parameter keys: both copies, the plant's, the controller's.
PARAM_HEADS = ("params", "plant", "controller")


@dataclass(frozen=True, slots=True)
class Alias:
    """A short name for one or more concrete keys.

    Attributes:
        name: the alias (``plate``).
        target: a concrete key, or ``phase:<field>`` for the field of the phase that
            :func:`alias_phase` picks.
        help: one line for ``--help``.
        transform: ``identity``, ``omega_from_thrust`` (a per-rotor thrust [N] to
            ``Omega_max = sqrt(T / k_t)``) or ``dp_from_force`` (a steady push force [N] to the
            set-point depth dp = f (1 / K_x + 1 / k) [m]; converted when the run is resolved,
            with that run's controller K_x and wall stiffness k: :data:`DEFERRED`).
    """

    name: str
    target: str
    help: str
    transform: str = "identity"


#: Friendly names for the keys a map usually varies (``comshift sweep --help`` lists them).
ALIASES: dict[str, Alias] = {a.name: a for a in (
    Alias("plate", "phase:plate_target_m",
          "plate position l [m]: plate_target_m of the last phase with a positive one "
          "(push_map: phases.3)"),
    Alias("dp", "phase:dp_m",
          "push depth dp [m]: dp_m of the last interaction phase with a positive one "
          "(push_map: phases.4, 'hold')"),
    Alias("target_force", "phase:dp_m",
          "steady push force you ask for [N]: sets the 'dp' alias's dp_m to f (1 / K_x + 1 / k), "
          "the controller's K_x and the wall's foam k in series (comshift.model.push)",
          "dp_from_force"),
    Alias("plate_speed", "phase:plate_speed_m_s",
          "plate speed [m/s] of the 'plate' alias's phase"),
    Alias("friction", "wall.friction", "wall friction coefficient [-]"),
    Alias("stiffness", "wall.stiffness_n_m", "wall contact stiffness [N/m]"),
    Alias("thrust_max", "params.rotor.omega_max_rad_s",
          "per-rotor thrust limit [N] (both copies): sets params.rotor.omega_max_rad_s = "
          "sqrt(T / k_t)", "omega_from_thrust"),
    Alias("omega_max", "params.rotor.omega_max_rad_s", "rotor speed limit [rad/s] (both copies)"),
    Alias("latency", "params.sensors.mocap.latency_s", "motion-capture latency [s]"),
    Alias("eta", "plant.rotor.coaxial_efficiency",
          "lower-rotor efficiency of the plant only [-] (the controller keeps its own)"),
    Alias("ctrl_mass", "controller.mass.total_kg",
          "model error: the controller's total mass [kg] (the plant keeps its own)"),
    Alias("ctrl_plate_mass", "controller.mass.plate_kg",
          "model error: the controller's plate mass [kg]"),
)}


#: Transforms that need a run's resolved parameters: a sweep passes the alias itself to each
#: run (:func:`comshift.sim.setup.resolve` converts it there).
DEFERRED = ("dp_from_force",)
#: Largest target force [N] (the bound of a contact force of a multirotor's push).
TARGET_FORCE_N = 1e4


def alias_help() -> str:
    """The alias table as text for ``--help``."""
    width = max(len(n) for n in ALIASES)
    pad = " " * (width + 4)
    return "\n".join(textwrap.fill(a.help, 96, initial_indent=f"  {a.name.ljust(width)}  ",
                                   subsequent_indent=pad) for a in ALIASES.values())


# -------------------------------------------------------------------------------------------
# Key resolution
# -------------------------------------------------------------------------------------------
def alias_phase(scn: Scenario, name: str) -> int:
    """Index of the phase an alias targets in ``scn`` (see :data:`ALIASES`).

    Raises:
        ComshiftInputError: the scenario has no such phase.
    """
    if name in ("plate", "plate_speed"):
        hits = [i for i, p in enumerate(scn.phases)
                if p.plate_target_m is not None and p.plate_target_m > 0]
        what = "a positive plate_target_m"
    elif name in ("dp", "target_force"):
        hits = [i for i, p in enumerate(scn.phases)
                if p.mode == "interaction" and p.dp_m is not None and p.dp_m > 0]
        what = "an interaction phase with a positive dp_m"
    else:  # pragma: no cover - only phase aliases get here
        raise KeyError(name)
    if not hits:
        raise ComshiftInputError(
            f"alias '{name}': scenario '{scn.name}' has no phase with {what}; name the key "
            f"(phases.N.{ALIASES[name].target.split(':', 1)[1]})"
        )
    return hits[-1]


def _param_sections() -> tuple[str, ...]:
    """Top-level parameter keys that are not scenario keys (``rotor``, ``mass``, ...)."""
    from comshift.params.schema import PlatformParams

    return tuple(k for k in PlatformParams.model_fields if k not in Scenario.model_fields)


def concrete_key(key: str, scn: Scenario) -> str:
    """``key`` with a phase name replaced by its index (``phases.hold.dp_m`` -> ``phases.4.dp_m``).

    Phase names may hold dots: ``phases.plate_to_0.18.duration_s`` -> ``phases.3.duration_s``
    (the longest known phase name is matched first, :func:`~comshift.scenarios.load.name_or_index`).

    A bare parameter key (``rotor.thrust_max_n``, ``control.K_p.0``: its first part a section of
    the parameter file that no scenario field shares) means both copies: ``params.`` is put in
    front.

    Raises:
        ComshiftInputError: an unknown phase name, or a dotless key that is neither an alias nor
            a scenario field (with the closest known key as a hint).
    """
    parts = key.split(".")
    if parts[0] in _param_sections():
        return f"params.{key}"
    if len(parts) == 1 and key not in Scenario.model_fields:
        from comshift.params.load import did_you_mean

        known = [*ALIASES, *Scenario.model_fields, *_param_sections()]
        raise ComshiftInputError(
            f"unknown key '{key}': not an alias ({', '.join(ALIASES)}) nor a scenario field "
            f"({', '.join(Scenario.model_fields)}); parameter keys start with params., plant. or "
            f"controller.{did_you_mean(key, known)}"
        )
    if parts[0] == "phases" and len(parts) > 1:
        names = [p.name for p in scn.phases]
        index, used = name_or_index(parts[1:], names)
        if index is None:
            raise ComshiftInputError(
                f"'{key}': scenario '{scn.name}' has no phase '{parts[1]}' "
                f"(phases: {', '.join(names)})"
            )
        parts[1 : 1 + used] = [str(index)]
    return ".".join(parts)


def target_key(name: str, scn: Scenario) -> tuple[str, str]:
    """(concrete key, transform) of a user key or alias."""
    alias = ALIASES.get(name)
    if alias is None:
        return concrete_key(name, scn), "identity"
    if alias.target.startswith("phase:"):
        field_name = alias.target.split(":", 1)[1]
        return f"phases.{alias_phase(scn, name)}.{field_name}", alias.transform
    return alias.target, alias.transform


def clean(value: Any, digits: int = 12) -> Any:
    """A float rounded to ``digits`` significant digits (as typed in ``--set``); others as given."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    return float(f"{float(value):.{digits}g}")


def apply_transform(transform: str, value: Any, k_t: float) -> Any:
    """The concrete value of an alias value (``omega_from_thrust``: sqrt(T / k_t) [rad/s])."""
    if transform == "identity":
        return value
    if transform == "omega_from_thrust":
        if not isinstance(value, int | float) or isinstance(value, bool) or value <= 0:
            raise ComshiftInputError(f"thrust_max = {value!r}: must be a positive number [N]")
        return clean(math.sqrt(float(value) / k_t))
    if transform in DEFERRED:  # pragma: no cover - resolve converts these (needs K_x and k)
        raise ValueError(f"{transform}: converted by comshift.sim.setup.resolve")
    raise ValueError(f"unknown transform {transform}")  # pragma: no cover



def is_param_key(key: str) -> bool:
    """Whether ``key`` is a parameter key (``params.``, ``plant.`` or ``controller.``)."""
    return key.split(".", 1)[0] in PARAM_HEADS


def split_overrides(overrides: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(scenario sets, parameter sets) of concrete keys."""
    scn, par = {}, {}
    for key, value in overrides.items():
        (par if is_param_key(key) else scn)[key] = value
    return scn, par


@dataclass(frozen=True, slots=True)
class Sets:
    """User keys resolved against a scenario (see :func:`concrete_sets`).

    Attributes:
        scenario: concrete scenario keys and values.
        params: concrete parameter keys and values (in their own units).
        converted: (concrete parameter key, transform, value) of aliases whose value needs the
            plant's parameters to convert (``thrust_max``).
    """

    scenario: dict[str, Any]
    params: dict[str, Any]
    converted: tuple[tuple[str, str, Any], ...] = ()


def concrete_sets(scn: Scenario, sets: Mapping[str, Any]) -> Sets:
    """Resolve user keys (scenario keys, parameter keys, aliases) against ``scn``.

    Raises:
        ComshiftInputError: an unknown key, alias target or phase name (one line).
    """
    scenario: dict[str, Any] = {}
    params: dict[str, Any] = {}
    converted = []
    for name, value in sets.items():
        key, transform = (name, "identity") if is_param_key(name) else target_key(name, scn)
        if transform != "identity":
            converted.append((key, transform, value))
        else:
            (params if is_param_key(key) else scenario)[key] = value
    return Sets(scenario, params, tuple(converted))


def with_sets(scn: Scenario, sets: Mapping[str, Any]) -> Scenario:
    """A copy of ``scn`` with concrete scenario keys applied (validated again).

    Raises:
        ComshiftInputError: a bad key or a value the schema rejects (one line).
    """
    if not sets:
        return scn
    from comshift.params.load import validate

    data = scn.model_dump(mode="json")
    for key, value in sets.items():
        set_path(data, key, value)
    return validate(Scenario, data, f"scenario '{scn.name}'")
