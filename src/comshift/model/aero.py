"""Rotor aerodynamics beyond T = k_t Omega^2: coaxial pairs, battery sag, wake and wall effects.

Static factors (the rotor model a parameter copy believes in; both plants, the controller's
allocation and the wrench observer read them through :func:`thrust_coefficients` and
:func:`drag_coefficients`):

- **Coaxial interference.** The lower rotor of pair j (pairs (1,6), (2,7), (3,8), (4,5): the lower
  rotors are 6, 7, 8, 5) has the thrust coefficient k_t eta_j, eta_j = rotor.coaxial_efficiency
  x aero.pair_efficiency[j], and the drag coefficient k_b kappa_j, kappa_j =
  aero.pair_drag_factor[j]. The upper rotors keep k_t and k_b.

State-dependent factors (the plants only; :func:`rotor_factors_into`, one kernel both plants call):

- **Battery sag.** The thrust ceiling falls linearly with time, s(t) = max(1 - r (t - t_0)^+,
  s_min) times the fresh ceiling k_t,i Omega_max^2 (a LiPo's voltage falls about linearly over
  the middle of its discharge and the largest speed with it; ``aero.battery_sag_per_s`` r,
  ``battery_sag_floor`` s_min). Commands below the ceiling are reached as before
  (a speed-controlled ESC).
- **Wake of the tilted back rotors.** The back rotors' output is scaled by 1 - c_w sin^2(a): the
  part of the wake that the tilt turns onto the airframe, the plate and the front rotors' inflow
  is lost as download (airframe download, Leishman, *Principles of Helicopter Aerodynamics*, 2nd
  ed., 2006, sec. 'Rotor-fuselage interactions': a few per cent of the thrust at hover, more for
  wakes deflected onto the structure). The sin^2 law (no loss untilted, even in a) is this
  project's phenomenological choice; c_w = ``aero.wake_loss``. The pitch moment of the loss
  follows from the back rotors' lever arm.
- **Wall proximity of the front rotors.** The classic ground-effect form of Cheeseman and Bennett
  (ARC R&M 3021, 1955), T / T_inf = 1 / (1 - (R / 4 z)^2), applied to the distance d of the rotor
  centre from the wall plane instead of the height z, with a gain g in [0, 1]
  (``aero.wall_effect_gain``; 0 = off, 1 = the full ground-effect form; measured wall effects are
  weaker than ground effect, so g < 1 is the usual choice). R / 4 d is capped at 1/2 (d <= R / 2).

The state-dependent factors scale rotor i's whole output (thrust and its drag torque), as a
change of its effective Omega^2. All are 1 at the defaults, so the defaults keep the ideal model.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import ijit
from comshift.params.schema import PlatformParams
from comshift.rows import Field, row

F64 = NDArray[np.float64]

N_ROTORS = 8
#: 0-based index of the lower rotor of pair j = (1,6), (2,7), (3,8), (4,5).
LOWER_OF_PAIR = np.array([5, 6, 7, 4])
#: 0-based indices of the fixed front rotors 1, 2, 6, 7 and the tilting back rotors 3, 4, 5, 8.
FRONT = np.array([0, 1, 5, 6])
BACK = np.array([2, 3, 4, 7])

#: The state-dependent aerodynamic model of a plant (from :func:`aero_config`).
AERO_CONFIG = row(
    "rotor aerodynamics of a plant",
    Field("sag_rate", 1, "1/s", "", "battery sag r: ceiling s(t) = max(1 - r t, s_min)"),
    Field("sag_floor", 1, "-", "", "s_min, the lowest ceiling fraction"),
    Field("sag_t0", 1, "s", "", "time the sag starts (0; an injected battery-sag fault: later)"),
    Field("wake", 1, "-", "", "c_w: back-rotor output x (1 - c_w sin^2 a)"),
    Field("wall_gain", 1, "-", "", "g: front-rotor output x 1 / (1 - g (R / 4 d)^2)"),
    Field("radius", 1, "m", "", "propeller radius R"),
    Field("has_wall", 1, "0/1", "", "a wall is present"),
    Field("n_W", 3, "-", "W", "unit outward wall normal, toward the vehicle"),
    Field("p_W0", 3, "m", "W", "a point on the wall"),
    Field("p_BR", 3 * N_ROTORS, "m", "B", "rotor centres p_BRi, (8, 3) row-major"),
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


def aero_config(params: PlatformParams, p_BR: ArrayLike, n_W: ArrayLike | None = None,
                p_W0: ArrayLike | None = None) -> F64:
    """The :data:`AERO_CONFIG` row of a plant.

    Args:
        params: the plant's parameters.
        p_BR: (8, 3) rotor centres in B [m].
        n_W: (3,) unit outward wall normal, or None without a wall.
        p_W0: (3,) a point on the wall [m], or None without a wall.
    """
    a = params.aero
    ac = AERO_CONFIG.zeros()
    AERO_CONFIG.pack(ac, sag_rate=a.battery_sag_per_s, sag_floor=a.battery_sag_floor,
                     wake=a.wake_loss, wall_gain=a.wall_effect_gain, radius=a.rotor_radius_m,
                     p_BR=np.asarray(p_BR, dtype=float).ravel())
    if n_W is not None and p_W0 is not None:
        AERO_CONFIG.pack(ac, has_wall=1.0, n_W=n_W, p_W0=p_W0)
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


@ijit
def rotor_factors_into(ac: np.ndarray, k: int, tilt: float, P: np.ndarray, kp: int,
                       R: np.ndarray, kr: int, out: np.ndarray, ko: int) -> None:
    """Output factors f_i (8,) of the wake and wall effects (module docstring) into ``out``.

    Args:
        ac: a row holding :data:`AERO_CONFIG` at offset ``k``.
        k: that offset.
        tilt: back-rotor tilt a [rad].
        P: a row holding p_WB (3,) in W [m] at offset ``kp``.
        kp: that offset.
        R: a row holding R_WB (9,) row-major at offset ``kr``.
        kr: that offset.
        out: written at ``ko..ko+7``: f_i, rotor i's output is f_i k_t,i Omega_i^2.
        ko: that offset.
    """
    sa = math.sin(tilt)
    back = 1.0 - ac[k + _A.wake] * sa * sa
    for i in range(N_ROTORS):
        out[ko + i] = 1.0
    for j in range(4):
        out[ko + BACK[j]] = back
    g = ac[k + _A.wall_gain]
    if g == 0.0 or ac[k + _A.has_wall] == 0.0:
        return
    rad = ac[k + _A.radius]
    for j in range(4):
        i = FRONT[j]
        b = k + _A.p_BR + 3 * i
        d = 0.0
        for r in range(3):
            p = P[kp + r] + (R[kr + 3 * r] * ac[b] + R[kr + 3 * r + 1] * ac[b + 1]
                             + R[kr + 3 * r + 2] * ac[b + 2])
            d += ac[k + _A.n_W + r] * (p - ac[k + _A.p_W0 + r])
        q = 0.5 if d <= 0.5 * rad else rad / (4.0 * d)
        out[ko + i] = 1.0 / (1.0 - g * q * q)
