"""CoM offset and inertia as functions of the plate position (paper eqs. `shift_com`, `inertia`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]


def com_offset(l: ArrayLike, params: PlatformParams) -> F64:
    """d(l) = (m_S / m) l: CoM offset along +x_B from O_B [m] for plate position l [m]."""
    return params.com_ratio * np.asarray(l, dtype=float)


def inertia_slopes(params: PlatformParams) -> tuple[float, float]:
    """(s_y, s_z) [kg]: coefficients of l^2 in I_yy and I_zz for the configured model."""
    if params.inertia.model == "rigid_body":
        s = params.mass.plate_kg * (1.0 - params.com_ratio)
        return s, s
    return params.inertia.iyy_slope_kg, params.inertia.izz_slope_kg


def inertia_diag(l: ArrayLike, params: PlatformParams) -> F64:
    """Diag I(l): (..., 3) [kg m^2] for plate position l [m] of shape (...)."""
    l2 = np.asarray(l, dtype=float) ** 2
    s_y, s_z = inertia_slopes(params)
    i = params.inertia
    return np.stack(
        np.broadcast_arrays(i.ixx_kgm2 + 0.0 * l2, i.iyy0_kgm2 + s_y * l2, i.izz0_kgm2 + s_z * l2),
        axis=-1,
    )
