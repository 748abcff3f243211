"""The unknowns ``comshift analyze identify`` searches (:mod:`comshift.analysis.identify`).

A module of its own, without the simulation's imports: the command line names them and their
grids in its ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Unknown:
    """One unknown of the search: its parameter key, copy, unit and grid."""

    name: str
    key: str
    copy: str  # "params" (both copies) or "plant"
    unit: str
    text: str
    grid: tuple[float, ...]
    fast_grid: tuple[float, ...]


UNKNOWNS: tuple[Unknown, ...] = (
    Unknown("thrust_max_n", "rotor.thrust_max_n", "params", "N", "per-rotor thrust limit T_max",
            (5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 9.0, 10.0, 12.0), (6.0, 7.0, 8.0, 12.0)),
    Unknown("coaxial_efficiency", "rotor.coaxial_efficiency", "plant", "-",
            "lower coaxial rotors' thrust factor eta (the controller assumes 1)",
            (0.7, 0.85, 1.0), (0.8, 1.0)),
    Unknown("com_y_m", "mass.com_y_m", "plant", "m",
            "lateral CoM offset y_c (the controller assumes 0; K_I,x = 0)",
            (0.0, 0.005, 0.01, 0.02), (0.0, 0.01)),
    Unknown("friction", "contact.friction", "params", "-", "tip-wall friction mu",
            (0.1, 0.4, 1.0), (0.4,)),
)
