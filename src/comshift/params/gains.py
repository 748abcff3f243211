r"""Gains that follow the vehicle: the paper's gains scaled to another mass and inertia.

The paper tuned its gains for its 3.12 kg prototype. Its position loop is the impedance law
(eq. ``close_loop``), per world axis j

    m e_j'' + D_j e_j' + K_j e_j = f_j,

with natural frequency w_j = sqrt(K_j / m) and damping ratio z_j = D_j / (2 sqrt(K_j m)). Its
attitude loop (eq. ``torque``), linearised about hover, is per body axis i

    I_i e_i'' + K_w,i e_i' + K_R,i e_i + K_I,i (e_i + c_2 \int e_i) = tau_i,

whose characteristic polynomial divided by I_i depends only on K_R,i / I_i, K_w,i / I_i,
K_I,i / I_i and c_2. So

    K' = K m' / m,  D' = D m' / m  (and the navigation gains nav_K_p, nav_K_d, nav_K_i alike),
    K_R,i' = K_R,i I_i' / I_i,  K_w,i' = K_w,i I_i' / I_i,  K_I,i' = K_I,i I_i' / I_i,  c_2' = c_2

keep every pole of these loops where the paper put it: the same bandwidths and damping ratios.
I_i is the inertia at l = 0 (``inertia.ixx_kgm2``, ``iyy0_kgm2``, ``izz0_kgm2``), so the
plate's share of I_yy(l) and I_zz(l) scales as it does on the paper's vehicle. The geometry
enters through the inertia (``inertia.model: auto`` computes it from the masses and the frame)
and through the allocation, which maps the wrench-space gains to rotor commands with the
vehicle's own lever arms; the gains themselves are forces and torques and need no other factor.
What the scaling does not keep: the actuators' time constants and the sensors' delays are the
vehicle's own, so a much larger or slower vehicle may not reach the paper's bandwidths (check
it with ``comshift analyze stability --params FILE``).

For the paper's vehicle the ratios are exactly 1 and the scaled gains are the paper's, bit for
bit. Selected by ``control.gains: scaled`` in a parameter file (:mod:`comshift.params.derive`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: Gains scaled by the mass ratio m / m_paper (position and navigation loops, in W).
MASS_GAINS = ("K_p", "D", "nav_K_p", "nav_K_d", "nav_K_i")
#: Gains scaled per body axis by I_i(0) / I_i,paper(0) (attitude loop, in B).
INERTIA_GAINS = ("K_R", "K_w", "K_I")
#: The inertia keys at l = 0, by body axis x, y, z.
INERTIA_KEYS = ("ixx_kgm2", "iyy0_kgm2", "izz0_kgm2")


def gain_ratios(data: Mapping[str, Any], paper: Mapping[str, Any]
                ) -> tuple[float, tuple[float, ...]]:
    """(m / m_paper, (I_i(0) / I_i,paper(0) for i = x, y, z)) of a vehicle.

    Args:
        data: the vehicle's parameters as a nested dict (``PlatformParams.model_dump()``).
        paper: the paper's (the bundled) parameters, the same layout.
    """
    mass = float(data["mass"]["total_kg"]) / float(paper["mass"]["total_kg"])
    inertia = tuple(float(data["inertia"][k]) / float(paper["inertia"][k]) for k in INERTIA_KEYS)
    return mass, inertia


def scaled_gain(name: str, data: Mapping[str, Any], paper: Mapping[str, Any]) -> list[float]:
    """The paper's gain ``control.<name>`` scaled to the vehicle of ``data``, (3,).

    Args:
        name: a gain of :data:`MASS_GAINS` or :data:`INERTIA_GAINS`.
        data: the vehicle's parameters (nested dict).
        paper: the paper's parameters (nested dict): the gains and the vehicle they were tuned for.

    Returns:
        The three diagonal entries, in the unit of the gain.
    """
    mass, inertia = gain_ratios(data, paper)
    ref = [float(x) for x in paper["control"][name]]
    if name in MASS_GAINS:
        return [k * mass for k in ref]
    if name in INERTIA_GAINS:
        return [k * r for k, r in zip(ref, inertia, strict=True)]
    raise KeyError(name)


def scaled_gains(params: Any, paper: Mapping[str, Any]) -> dict[str, tuple[float, ...]]:
    """Every scaled gain of a :class:`~comshift.params.PlatformParams`, by name.

    Args:
        params: the vehicle.
        paper: the reference vehicle and its gains as a nested dict
            (:func:`comshift.params.load.default_params_dict`: the paper's).
    """
    data = params.model_dump(mode="json")
    return {n: tuple(scaled_gain(n, data, paper)) for n in (*MASS_GAINS, *INERTIA_GAINS)}
