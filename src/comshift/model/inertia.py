"""CoM offset and inertia as functions of the plate position (paper eqs. `shift_com`, `inertia`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.jit import ijit
from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]


def com_offset(l: ArrayLike, params: PlatformParams) -> F64:
    """d(l) = (m_S / m) l: CoM offset along +x_B from O_B [m] for plate position l [m]."""
    return params.com_ratio * np.asarray(l, dtype=float)


def com_B(l: ArrayLike, params: PlatformParams) -> F64:
    """p_B,CoM: (..., 3) the CoM in B [m]: (d(l), y_c, z_c), ``mass.com_y_m``, ``vertical.com_z_m``.

    The plate moves along x_B, so only d depends on l (eq. `shift_com`); y_c and z_c are the
    vehicle's lateral offset and height at l = 0 (the plate's own height ``vertical.plate_z_m``
    is inside z_c; the plate slides on the x_B axis, so y_c does not change with l).
    """
    d = com_offset(l, params)
    return np.stack(np.broadcast_arrays(d, 0.0 * d + params.mass.com_y_m,
                                        0.0 * d + params.vertical.com_z_m), axis=-1)


def inertia_slopes(params: PlatformParams) -> tuple[float, float]:
    """(s_y, s_z) [kg]: coefficients of l^2 in I_yy and I_zz for the configured model."""
    if params.inertia.model == "rigid_body":
        s = params.mass.plate_kg * (1.0 - params.com_ratio)
        return s, s
    return params.inertia.iyy_slope_kg, params.inertia.izz_slope_kg


@ijit
def inertia_at(i0: float, i2: float, l: float) -> float:
    """One principal inertia at plate position l: I(l) = I0 + I2 l^2 [kg m^2] (eq. `inertia`).

    Args:
        i0: the inertia at l = 0 [kg m^2].
        i2: its coefficient of l^2 [kg] (0 for I_xx).
        l: plate position [m] (a float, or an array in Python).
    """
    return i0 + (l * l) * i2


def inertia_diag(l: ArrayLike, params: PlatformParams) -> F64:
    """Diag I(l): (..., 3) [kg m^2] for plate position l [m] of shape (...)."""
    la = np.asarray(l, dtype=float)
    s_y, s_z = inertia_slopes(params)
    i = params.inertia
    return np.stack(np.broadcast_arrays(inertia_at(i.ixx_kgm2, 0.0, la),
                                        inertia_at(i.iyy0_kgm2, s_y, la),
                                        inertia_at(i.izz0_kgm2, s_z, la)), axis=-1)
