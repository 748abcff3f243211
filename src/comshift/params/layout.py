"""Rigid-body inertia of the airframe from its masses and geometry (``inertia.model: layout``).

The paper gives regression fits of the inertia of its 3.12 kg prototype (eq. `inertia`); they
say nothing about another vehicle. The layout below computes the inertia about O_B, at plate
position l = 0, from the parameter file's masses and geometry (docs/conventions.md, "Inertia
that follows the platform"):

* the plate: a uniform rod of mass m_S and length l_S along x_B, centred on O_B at l = 0
  (its own inertia m_S l_S^2 / 12 about y_B and z_B);
* the rotors: a fraction f_r of the rest m - m_S as four equal point masses at the coaxial
  pairs (+-L, +-W, 0);
* the core (hub, battery, alignment frame, arms): the remaining (1 - f_r)(m - m_S) as a uniform
  box centred on O_B with sides (c_x 2L, c_y 2W, c_z 2W), so it grows with the airframe.

f_r = 0.5 and (c_x, c_y, c_z) are assumed: the box factors are chosen so that the paper's masses
and geometry reproduce the paper's diag(0.0444, 0.0538, 0.0795) kg m^2 (to 1e-5 relative). The
layout is symmetric about O_B, so the CoM sits at O_B at l = 0 as the model assumes. As the
plate moves the inertia about the moving CoM grows by m_S (1 - m_S/m) l^2 (parallel axis,
erratum 7): the layout's slopes.
"""

from __future__ import annotations

from typing import NamedTuple


class LayoutInertia(NamedTuple):
    """Inertia of the rigid-body layout.

    Attributes:
        i0_kgm2: (I_xx, I_yy, I_zz) about O_B at l = 0 [kg m^2].
        slope_kg: coefficient of l^2 in I_yy and I_zz about the moving CoM [kg].
    """

    i0_kgm2: tuple[float, float, float]
    slope_kg: float


def layout_inertia(
    total_kg: float,
    plate_kg: float,
    arm_x_m: float,
    arm_y_m: float,
    plate_length_m: float,
    rotor_mass_fraction: float,
    core_box_per_frame: tuple[float, float, float],
) -> LayoutInertia:
    """The layout's inertia (see the module docstring) from masses [kg] and lengths [m].

    Args:
        total_kg: m, the whole vehicle [kg].
        plate_kg: m_S, the plate [kg].
        arm_x_m: L [m].
        arm_y_m: W [m].
        plate_length_m: l_S [m].
        rotor_mass_fraction: f_r, share of m - m_S at the rotors [-].
        core_box_per_frame: (c_x, c_y, c_z), the core box's sides in units of (2L, 2W, 2W) [-].

    Returns:
        I0 about O_B at l = 0 and the parallel-axis slope m_S (1 - m_S/m).
    """
    m_rest = total_kg - plate_kg
    m_rot = rotor_mass_fraction * m_rest
    m_core = m_rest - m_rot
    L, W = arm_x_m, arm_y_m
    bx, by, bz = (core_box_per_frame[0] * 2 * L, core_box_per_frame[1] * 2 * W,
                  core_box_per_frame[2] * 2 * W)
    rod = plate_kg * plate_length_m**2 / 12.0
    ixx = m_rot * W**2 + m_core * (by**2 + bz**2) / 12.0
    iyy = m_rot * L**2 + m_core * (bx**2 + bz**2) / 12.0 + rod
    izz = m_rot * (L**2 + W**2) + m_core * (bx**2 + by**2) / 12.0 + rod
    return LayoutInertia((ixx, iyy, izz), plate_kg * (1.0 - plate_kg / total_kg))
