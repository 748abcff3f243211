"""Rotor aerodynamics beyond T = k_t Omega^2: coaxial pairs and battery sag.

Static factors (the rotor model a parameter copy believes in; both plants, the controller's
allocation and the wrench observer read them through :func:`thrust_coefficients` and
:func:`drag_coefficients`):

- **Coaxial interference.** The lower rotor of pair j (pairs (1,6), (2,7), (3,8), (4,5): the lower
  rotors are 6, 7, 8, 5) has the thrust coefficient k_t eta_j, eta_j = rotor.coaxial_efficiency
  x aero.pair_efficiency[j], and the drag coefficient k_b kappa_j, kappa_j =
  aero.pair_drag_factor[j]. The upper rotors keep k_t and k_b.

State-dependent (the plants only; :func:`thrust_ceiling`, one kernel both plants call):

- **Battery sag.** The thrust ceiling falls linearly with time, s(t) = max(1 - r (t - t_0)^+,
  s_min) times the fresh ceiling k_t,i Omega_max^2 (a LiPo's voltage falls about linearly over
  the middle of its discharge and the largest speed with it; ``aero.battery_sag_per_s`` r,
  ``battery_sag_floor`` s_min). Commands below the ceiling are reached as before
  (a speed-controlled ESC).

Removed (issue 24 item 5): a tilted-wake loss 1 - c_w sin^2(a) of the back rotors (even in the
tilt, while for a > 0 their wake is thrown rearward, away from the airframe) and a wall effect
that applied the ground-effect form T / T_inf = 1 / (1 - (R / 4 d)^2) to a wall parallel to the
rotor axis (a mirror source beside the rotor changes the inflow across the axis, not along it).
``aero.wake_loss``, ``aero.wall_effect_gain`` and ``aero.rotor_radius_m`` are refused with that
reason (:data:`comshift.params.load.REMOVED_KEYS`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from comshift.jit import ijit
from comshift.params.schema import PlatformParams
from comshift.rows import Field, row

F64 = NDArray[np.float64]

N_ROTORS = 8
#: 0-based index of the lower rotor of pair j = (1,6), (2,7), (3,8), (4,5).
LOWER_OF_PAIR = np.array([5, 6, 7, 4])

#: The state-dependent aerodynamic model of a plant (from :func:`aero_config`).
AERO_CONFIG = row(
    "rotor aerodynamics of a plant",
    Field("sag_rate", 1, "1/s", "", "battery sag r: ceiling s(t) = max(1 - r t, s_min)"),
    Field("sag_floor", 1, "-", "", "s_min, the lowest ceiling fraction"),
    Field("sag_t0", 1, "s", "", "time the sag starts (0; an injected battery-sag fault: later)"),
)
_A = AERO_CONFIG.ix


def pair_factors(params: PlatformParams) -> tuple[F64, F64]:
    """(thrust, drag) factors (8,) of each rotor from the coaxial model (1 for upper rotors).

    Returns:
        eta_i: k_t,i / k_t; the lower rotor of pair j gets coaxial_efficiency x
        pair_efficiency[j]. kappa_i: k_b,i / k_b; the lower rotor of pair j gets
        pair_drag_factor[j].
    """
    eta = np.ones(N_ROTORS)
    kappa = np.ones(N_ROTORS)
    eta[LOWER_OF_PAIR] = params.rotor.coaxial_efficiency * np.asarray(params.aero.pair_efficiency)
    kappa[LOWER_OF_PAIR] = np.asarray(params.aero.pair_drag_factor)
    return eta, kappa


def thrust_coefficients(params: PlatformParams, coaxial_efficiency: float | None = None) -> F64:
    """k_t,i: (8,) the per-rotor thrust coefficients a model believes in [N/(rad/s)^2].

    T_i = k_t,i Omega_i^2. The plant's copy gives the plant's rotors, the controller's copy the
    controller's (and the wrench observer's) model of them (module docstring).

    Args:
        params: a parameter copy.
        coaxial_efficiency: replaces ``rotor.coaxial_efficiency`` (the pair factors still apply).
    """
    eta, _ = pair_factors(params)
    if coaxial_efficiency is not None:
        eta[LOWER_OF_PAIR] *= coaxial_efficiency / params.rotor.coaxial_efficiency
    return params.rotor.k_t * eta


def drag_coefficients(params: PlatformParams) -> F64:
    """k_b,i: (8,) per-rotor drag coefficients [N m/(rad/s)^2]; tau_i = (-1)^i k_b,i Omega_i^2."""
    _, kappa = pair_factors(params)
    return params.rotor.k_b * kappa


def aero_config(params: PlatformParams) -> F64:
    """The :data:`AERO_CONFIG` row of a plant (its ``sag_t0`` 0; a battery-sag fault sets it)."""
    a = params.aero
    ac = AERO_CONFIG.zeros()
    AERO_CONFIG.pack(ac, sag_rate=a.battery_sag_per_s, sag_floor=a.battery_sag_floor)
    return ac


@ijit
def thrust_ceiling(ac: np.ndarray, k: int, t: float) -> float:
    """Battery sag: the thrust ceiling s(t) = max(1 - r (t - t_0)^+, s_min) over the fresh one.

    t_0 is ``sag_t0``: 0 for the parameters' sag, later for an injected battery-sag fault.

    Args:
        ac: a row holding :data:`AERO_CONFIG` at offset ``k``.
        k: that offset.
        t: time since the start of the run [s].
    """
    dt = t - ac[k + _A.sag_t0]
    s = 1.0 - ac[k + _A.sag_rate] * (dt if dt > 0.0 else 0.0)
    lo = ac[k + _A.sag_floor]
    return lo if lo > s else s
