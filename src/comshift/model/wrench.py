"""Rotor layout and the actuation wrench map H(a) (paper eqs. `f_a`, `t_a`; docs/conventions.md).

Rotor i (1-based) sits at p_BRi in B: front rotors at x = +L, back rotors at x = -L; coaxial pairs
(1,6) at (+L, -W), (2,7) at (+L, +W), (3,8) at (-L, +W), (4,5) at (-L, -W), all at z = 0.
Front thrust axes are z_B; the back rotors 3, 4, 5, 8 tilt together about y_B to the axis
(sin a, 0, cos a). The drag torque of rotor i is (-1)^i k_b Omega_i^2 along its thrust axis.
Torques are taken about O_B (the centre of geometry). Arrays index rotors 0..7 for rotors 1..8.
The per-rotor coefficients k_t,i and k_b,i (coaxial pairs) come from :mod:`comshift.model.aero`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import ijit
from comshift.model.aero import drag_coefficients, thrust_coefficients
from comshift.model.dynamics import gravity_torque_B
from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]

N_ROTORS = 8
#: 0-based indices of the fixed front rotors 1, 2, 6, 7 and the tilting back rotors 3, 4, 5, 8.
FRONT = np.array([0, 1, 5, 6])
BACK = np.array([2, 3, 4, 7])
#: True for the back (tilting) rotors, indexed 0..7.
IS_BACK = np.isin(np.arange(N_ROTORS), BACK)
#: (-1)^i for rotor i = 1..8: the sign of the drag torque along the thrust axis.
SPIN_SIGN = np.array([(-1.0) ** i for i in range(1, N_ROTORS + 1)])
#: True for the lower rotor of each coaxial pair (rotors 5..8).
IS_LOWER = np.arange(N_ROTORS) >= 4


def rotor_positions(L: float, W: float, z_front: float = 0.0, z_back: float = 0.0) -> F64:
    """p_BRi_B: (8, 3) rotor centres in B [m] for half-length L and half-width W [m].

    ``z_front``, ``z_back``: heights of the front rotor centres and of the back rotors' hinge
    along z_B [m] (``params.vertical``; 0 = the paper's planar layout).
    """
    x = np.where(IS_BACK, -L, L)
    y_of_pair = {0: -W, 1: W, 2: W, 3: -W, 4: -W, 5: -W, 6: W, 7: W}
    y = np.array([y_of_pair[i] for i in range(N_ROTORS)])
    return np.column_stack([x, y, np.where(IS_BACK, z_back, z_front)])


def params_rotor_positions(params: PlatformParams) -> F64:
    """p_BRi_B: (8, 3) rotor centres of a parameter copy, with its vertical offsets [m]."""
    g, v = params.geometry, params.vertical
    return rotor_positions(g.arm_x_m, g.arm_y_m, v.rotor_front_z_m, v.rotor_back_z_m)


def rotor_axes(alpha: ArrayLike) -> F64:
    """Thrust axes in B: (..., 8, 3) for tilt ``alpha`` [rad] of shape (...)."""
    a = np.asarray(alpha, dtype=float)
    axes = np.zeros((*a.shape, N_ROTORS, 3))
    axes[..., ~IS_BACK, 2] = 1.0
    axes[..., IS_BACK, 0] = np.sin(a)[..., None]
    axes[..., IS_BACK, 2] = np.cos(a)[..., None]
    return axes


def thrust_wrench_map(alpha: ArrayLike, L: float, W: float, drag_ratio: float,
                      z_front: float = 0.0, z_back: float = 0.0) -> F64:
    """A(a): (..., 6, 8) with [F_a; Gamma_a] = A(a) T for rotor thrusts T [N].

    Args:
        alpha: tilt of the back rotors [rad], scalar or (...).
        L: rotor offset along x_B [m].
        W: rotor offset along y_B [m].
        drag_ratio: k_b / k_t [m]; drag torque of rotor i is (-1)^i drag_ratio T_i.
        z_front: height of the front rotors along z_B [m] (no moment: their thrust is along z_B).
        z_back: height of the back rotors' hinge [m]: their F_x acts z_back above O_B.

    Returns:
        Rows F_x, F_y, F_z [N] and Gamma_x, Gamma_y, Gamma_z about O_B [N m], in B.
    """
    u = rotor_axes(alpha)  # (..., 8, 3)
    r = rotor_positions(L, W, z_front, z_back)  # (8, 3)
    torque = np.cross(r, u) + (drag_ratio * SPIN_SIGN)[:, None] * u
    return np.concatenate([np.swapaxes(u, -1, -2), np.swapaxes(torque, -1, -2)], axis=-2)


def wrench_map(alpha: ArrayLike, params: PlatformParams, *, vertical: bool = False) -> F64:
    """H(a): (..., 6, 8) with [F_a; Gamma_a] = H(a) lambda, lambda = Omega^2 [(rad/s)^2].

    Paper eqs. `f_a`, `t_a` (erratum 4: 6 x 8, F_y row zero). Column i is k_t,i times rotor i's
    thrust axis and moment arm plus (-1)^i k_b,i times its axis (drag torque), with the
    per-rotor coefficients of :func:`comshift.model.aero.thrust_coefficients` and
    :func:`comshift.model.aero.drag_coefficients` (coaxial pairs).

    Args:
        alpha: tilt [rad], scalar or (...).
        params: a parameter copy.
        vertical: use the rotor heights of ``params.vertical`` (the plants' map); False keeps
            the paper's planar layout, which the controller's allocation and tilt formula assume.
    """
    g, v = params.geometry, params.vertical
    k_t = thrust_coefficients(params)
    zf, zb = (v.rotor_front_z_m, v.rotor_back_z_m) if vertical else (0.0, 0.0)
    A = thrust_wrench_map(alpha, g.arm_x_m, g.arm_y_m, 0.0, zf, zb)
    # Thrust part scales with k_t,i; drag part with k_b,i.
    H = A * k_t
    u = rotor_axes(alpha)
    k_b = drag_coefficients(params)
    H[..., 3:, :] += np.swapaxes((k_b * SPIN_SIGN)[:, None] * u, -1, -2)
    return H


class WrenchMap:
    """H(a) split by its dependence on the tilt: H(a) = H_0 + sin(a) H_s + cos(a) H_c.

    Only the back-rotor columns depend on a, and linearly in (sin a, cos a). Precomputing the
    three (6, 8) parts makes H(a) and H(a) lambda cheap in hot loops; :func:`wrench_map` is the
    reference it is tested against. ``vertical`` as in :func:`wrench_map` (the plants: True).
    """

    def __init__(self, params: PlatformParams, *, vertical: bool = False) -> None:
        H0 = wrench_map(0.0, params, vertical=vertical)
        H90 = wrench_map(0.5 * np.pi, params, vertical=vertical)
        self.H_0 = np.where(IS_BACK, 0.0, H0)
        self.H_c = np.where(IS_BACK, H0, 0.0)
        self.H_s = np.where(IS_BACK, H90, 0.0)
        self._H = np.empty((6, 8))

    def matrix(self, alpha: float) -> F64:
        """H(a) (6, 8); the returned array is reused by the next call."""
        np.multiply(self.H_s, np.sin(alpha), out=self._H)
        self._H += self.H_0
        self._H += np.cos(alpha) * self.H_c
        return self._H

    def packed(self) -> F64:
        """(144,) H_0, H_s, H_c one after the other, each (6, 8) row-major.

        The layout :func:`wrench_apply_into` reads.
        """
        return np.concatenate([self.H_0.ravel(), self.H_s.ravel(), self.H_c.ravel()])

    def apply(self, alpha: float, lam: F64) -> F64:
        """[F_a; Gamma_a] (6,) in B = H(a) lambda for lambda (8,) [(rad/s)^2]."""
        u = np.empty(6)
        wrench_apply_into(self.packed(), 0, float(alpha), np.asarray(lam, dtype=float), u)
        return u


@ijit
def wrench_apply_into(H: np.ndarray, k: int, alpha: float, lam: np.ndarray,
                      u: np.ndarray) -> None:
    """Actuation wrench u = H(a) lambda (eqs. `f_a`, `t_a`), split H_0 + sin(a) H_s + cos(a) H_c.

    Args:
        H: a row holding :meth:`WrenchMap.packed` (144,) at offset ``k``.
        k: offset of H_0 in ``H``; H_s follows at k + 48, H_c at k + 96.
        alpha: tilt of the back rotors [rad].
        lam: (8,) Omega^2 [(rad/s)^2].
        u: (6,) [F_a; Gamma_a] in B [N, N m], torque about O_B, written.
    """
    sa, ca = math.sin(alpha), math.cos(alpha)
    for r in range(6):
        h0 = hs = hc = 0.0
        for j in range(8):
            h0 += H[k + 8 * r + j] * lam[j]
            hs += H[k + 48 + 8 * r + j] * lam[j]
            hc += H[k + 96 + 8 * r + j] * lam[j]
        u[r] = h0 + sa * hs + ca * hc


def hover_speeds(params: PlatformParams, plate_l_m: float = 0.0) -> F64:
    """Omega (8,) [rad/s] that hold level hover at plate position l with the back rotors at a = 0.

    Solves H(0) lambda = [0, 0, m g; -tau_g] by pseudo-inverse, tau_g = (-m g y_c, m g d, 0) the
    level gravity torque of the CoM at (d, y_c, 0) (y_c the lateral offset ``mass.com_y_m``).
    """
    m, g = params.mass.total_kg, params.gravity_m_s2
    tau_g = gravity_torque_B(np.eye(3), params.com_ratio * plate_l_m, m, g,
                             y_c=params.mass.com_y_m)
    w = np.concatenate([[0.0, 0.0, m * g], -tau_g])
    lam = np.linalg.pinv(wrench_map(0.0, params)) @ w
    return np.sqrt(np.clip(lam, 0.0, None))
