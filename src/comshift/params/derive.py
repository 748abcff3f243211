"""Values that follow what the user gave: derived parameters and where each value came from.

Some bundled values are tied to others by a rule of the bundled (the paper's) platform; a
parameter file that changes the inputs of a rule but not its target used to keep the bundled
target (a 12 000 N/m foam with a 3000 N/m shear stiffness, a 0.18 m plate range on a longer
frame, the paper's gains on a heavier vehicle). Each :class:`Rule` here names its target, its
inputs and its formula; a target the user did not give follows its inputs:

* ``foam.shear_stiffness_n_m`` = (3000 / 3000) ``contact.stiffness_n_m``: the bundled ratio of
  shear to normal stiffness;
* ``foam.shear_damping_ns_m`` = 30 sqrt(k_s / 3000): the bundled damping ratio of the tip's
  tangential mode (c / 2 sqrt(k m) with the same tip mass) kept;
* ``plate.operational_max_m`` = 0.375 (m / m_S) L, at most the plate's travel L + L0 - l_S / 2:
  the paper's largest CoM shift, d = (m_S / m) 0.18 m = 0.375 L, as the same share of L;
* ``control.K_p``, ``D``, ``K_R``, ``K_w``, ``K_I`` and the navigation gains with
  ``control.gains: scaled``: the paper's gains scaled to the vehicle's mass and inertia
  (:mod:`comshift.params.gains`).

Where every input of a rule holds its bundled value the target is the bundled value exactly
(no rounding), so the bundled platform is unchanged. A rule's target that the user gives is kept
as given (``params show`` says ``given``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

#: Everything a rule reads from the data dict (nested, the parameter file's layout).
Data = Mapping[str, Any]


def get_dotted(data: Data, key: str) -> Any:
    """``data`` at a dotted ``key`` (``contact.stiffness_n_m``); KeyError when absent."""
    node: Any = data
    for part in key.split("."):
        node = node[part]
    return node


def put_dotted(data: dict[str, Any], key: str, value: Any) -> None:
    """Set ``data`` at a dotted ``key`` whose sections exist, in place."""
    *head, last = key.split(".")
    node: Any = data
    for part in head:
        node = node[part]
    node[last] = value


def _num(data: Data, key: str) -> float:
    v = get_dotted(data, key)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise TypeError(key)
    return float(v)


@dataclass(frozen=True)
class Rule:
    """One derived value.

    Attributes:
        key: the dotted target (``foam.shear_stiffness_n_m``).
        inputs: dotted keys the formula reads.
        text: the formula, for ``params show`` (``derived: <text>``).
        fn: ``fn(data, default) -> value`` on the nested data dict (any input may be invalid:
            a rule that raises leaves the target to the validation).
        stage: ``pre`` (before validation: the target takes part in a check) or ``post``
            (after the inertia is filled in).
        when: ``when(data) -> bool``: whether the rule applies (None: always).
    """

    key: str
    inputs: tuple[str, ...]
    text: str
    fn: Callable[[Data, Data], Any]
    stage: str = "pre"
    when: Callable[[Data], bool] | None = None


def _shear_k(data: Data, default: Data) -> float:
    ratio = _num(default, "foam.shear_stiffness_n_m") / _num(default, "contact.stiffness_n_m")
    return _num(data, "contact.stiffness_n_m") * ratio


def _shear_c(data: Data, default: Data) -> float:
    k0 = _num(default, "foam.shear_stiffness_n_m")
    return _num(default, "foam.shear_damping_ns_m") * math.sqrt(
        _num(data, "foam.shear_stiffness_n_m") / k0)


#: The share of L of the paper's largest CoM shift: (m_S / m) 0.18 m / L = 0.375.
def _com_share(default: Data) -> float:
    return (_num(default, "mass.plate_kg") / _num(default, "mass.total_kg")
            * _num(default, "plate.operational_max_m") / _num(default, "geometry.arm_x_m"))


def _plate_max(data: Data, default: Data) -> float:
    m, m_s = _num(data, "mass.total_kg"), _num(data, "mass.plate_kg")
    arm, frame = _num(data, "geometry.arm_x_m"), _num(data, "geometry.frame_length_m")
    l_s = _num(data, "geometry.plate_length_m")
    travel = arm + frame - 0.5 * l_s
    return min(_com_share(default) * m / m_s * arm, travel)


def _gain(name: str) -> Callable[[Data, Data], list[float]]:
    def fn(data: Data, default: Data) -> list[float]:
        from comshift.params.gains import scaled_gain

        return scaled_gain(name, data, default)
    return fn


def _scaled(data: Data) -> bool:
    return get_dotted(data, "control.gains") == "scaled"


_GAIN_INPUTS = ("control.gains", "mass.total_kg", "inertia.ixx_kgm2", "inertia.iyy0_kgm2",
                "inertia.izz0_kgm2")

#: The rules, in the order they are applied (a later one may read an earlier one's target).
RULES: tuple[Rule, ...] = (
    Rule("foam.shear_stiffness_n_m", ("contact.stiffness_n_m",),
         "contact.stiffness_n_m x 1.0 (the bundled shear / normal ratio)", _shear_k),
    Rule("foam.shear_damping_ns_m", ("foam.shear_stiffness_n_m",),
         "30 N s/m x sqrt(k_s / 3000 N/m) (the bundled damping ratio)", _shear_c),
    Rule("plate.operational_max_m", ("mass.total_kg", "mass.plate_kg", "geometry.arm_x_m",
                                     "geometry.frame_length_m", "geometry.plate_length_m"),
         "0.375 (m / m_S) L, at most L + L0 - l_S/2 (the paper's CoM shift 0.375 L)",
         _plate_max),
    *(Rule(f"control.{g}", _GAIN_INPUTS,
           f"the paper's {g} scaled to m and I(0) (control.gains: scaled)", _gain(g),
           stage="post", when=_scaled)
      for g in ("K_p", "D", "K_R", "K_w", "K_I", "nav_K_p", "nav_K_d", "nav_K_i")),
)


def named(key: str, given: Iterable[str]) -> bool:
    """Whether dotted ``key`` is among the ``given`` keys (itself, an element or its section)."""
    return any(g == key or g.startswith(f"{key}.") or key.startswith(f"{g}.") for g in given)


def _value(rule: Rule, data: Data, default: Data) -> Any:
    """The rule's value for ``data``: the bundled value exactly when its inputs are bundled."""
    try:
        if all(get_dotted(data, k) == get_dotted(default, k) for k in rule.inputs):
            return get_dotted(default, rule.key)
        return rule.fn(data, default)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return None


def apply_rules(data: dict[str, Any], default: Data, stage: str, follows: Callable[[Rule], bool]
                ) -> list[Rule]:
    """Write each following rule's value into ``data`` in place; returns the rules applied.

    Args:
        data: the nested parameter data (merged layers).
        default: the bundled parameter data.
        stage: ``pre`` or ``post`` (:attr:`Rule.stage`).
        follows: whether a rule's target follows (not given by the user).
    """
    done = []
    for rule in RULES:
        if rule.stage != stage or not follows(rule):
            continue
        try:
            if rule.when is not None and not rule.when(data):
                continue
        except (KeyError, TypeError):
            continue
        value = _value(rule, data, default)
        if value is not None:
            put_dotted(data, rule.key, value)
            done.append(rule)
    return done


def following_in(data: Data, default: Data) -> set[str]:
    """Targets that hold their rule's value in ``data`` (they follow a later change)."""
    out = set()
    for rule in RULES:
        try:
            active = rule.when is None or rule.when(data)
        except (KeyError, TypeError):
            active = False
        if not active:  # gains: paper: the paper's values follow once scaled is chosen
            try:
                if _same(get_dotted(data, rule.key), get_dotted(default, rule.key)):
                    out.add(rule.key)
            except KeyError:
                pass
            continue
        v = _value(rule, data, default)
        if v is not None and _same(get_dotted(data, rule.key), v):
            out.add(rule.key)
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return list(a) == list(b)
    return bool(a == b)
