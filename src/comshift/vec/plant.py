"""Compatibility names for the old compiled reference plant.

The kernels live in :mod:`comshift.sim.reference` (rows
:data:`~comshift.sim.reference.PLANT_CONFIG`, :data:`~comshift.sim.reference.PLANT_STATE`,
:data:`~comshift.sim.reference.PLANT_WORK`) and
:mod:`comshift.sim.state` (:data:`~comshift.sim.state.TRUTH`).

Offsets ``PC_*``, ``PS_*``, ``TS_*`` and sizes are taken from those row declarations. This module
goes when :mod:`comshift.vec.loop`, :mod:`comshift.vec.run`, :mod:`comshift.vec.batch` and
:mod:`comshift.vec.mj` use the rows by name.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from comshift.model.rotations import quat_to_R_into as quat_to_R
from comshift.sim.reference import (
    PLANT_CONFIG,
    PLANT_STATE,
    PLANT_WORK,
    TRUTH,
    plant_step,
    plant_truth,
    tip_force,
)
from comshift.sim.reference import reference_step as _reference_step

if TYPE_CHECKING:
    from comshift.sim.reference import ReferencePlant

__all__ = [
    "PC_C", "PC_HAS_CONTACT", "PC_K", "PC_MU", "PC_SIZE", "PS_OMEGA", "PS_PLATE", "PS_SIZE",
    "PS_T", "PS_TILT", "PS_X", "TS_CONTACT", "TS_FC", "TS_FN", "TS_OMEGA", "TS_P", "TS_PLATE",
    "TS_R", "TS_SIZE", "TS_T", "TS_TILT", "TS_V", "TS_W", "WK_SIZE", "pack_config", "pack_state",
    "plant_step", "plant_step_entry", "plant_truth", "quat_to_R", "tip_force",
]

_C, _S, _T = PLANT_CONFIG.ix, PLANT_STATE.ix, TRUTH.ix
PC_HAS_CONTACT, PC_K, PC_C, PC_MU, PC_SIZE = _C.has_wall, _C.k, _C.c, _C.mu, _C.SIZE
PS_X, PS_OMEGA, PS_TILT, PS_PLATE, PS_T, PS_SIZE = (
    _S.x, _S.omega, _S.tilt, _S.plate_l, _S.t, _S.SIZE)
(TS_T, TS_P, TS_R, TS_V, TS_W, TS_OMEGA, TS_TILT, TS_PLATE, TS_FC, TS_FN, TS_CONTACT,
 TS_SIZE) = (_T.t, _T.p_WB, _T.R_WB, _T.v_WB_W, _T.w_WB_B, _T.omega, _T.tilt, _T.plate_l,
             _T.f_C_W, _T.f_n, _T.in_contact, _T.SIZE)
WK_SIZE = PLANT_WORK.size


def pack_config(plant: ReferencePlant) -> np.ndarray:
    """A copy of the plant's configuration row (``plant.pc``)."""
    return plant.pc.copy()


def pack_state(plant: ReferencePlant) -> np.ndarray:
    """A copy of the plant's state row (``plant.ps``)."""
    return plant.ps.copy()


def plant_step_entry(pc: np.ndarray, ps: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
                     plate_cmd: float, has_speed: bool, speed: float, tr: np.ndarray) -> None:
    """:func:`comshift.sim.reference.reference_step` with its own scratch row."""
    _reference_step(pc, ps, omega_cmd, tilt_cmd, plate_cmd, has_speed, speed, tr,
                    PLANT_WORK.zeros())
