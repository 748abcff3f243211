"""Compatibility names for the old compiled sensor suite.

The kernels live in :mod:`comshift.sim.sensors` (rows :data:`~comshift.sim.sensors.SENSOR_CONFIG`,
:data:`~comshift.sim.sensors.SENSOR_STATE`).

This module goes when :mod:`comshift.vec.loop`, :mod:`comshift.vec.run`, :mod:`comshift.vec.batch`
and :mod:`comshift.vec.mj` use the rows by name. Two differences to the real API remain here:

* the vehicle rows of :mod:`comshift.vec.loop` hold a sensor state of the fixed length
  :data:`SS_SIZE` (that of 16-sample delay lines on every channel, as before), so
  :func:`pack_config` still raises ValueError for latencies whose delay lines do not fit in it
  (the sized rows of :func:`comshift.sim.sensors.sensor_state` have no such limit);
* :func:`sensors_estimate` fills the first 20 slots of the old controller-input row (the slots
  that ``ESTIMATE`` shares with it) and leaves the ``tilt`` slot alone, which there is p_WD.
"""

from __future__ import annotations

import numpy as np

from comshift.jit import jit
from comshift.model.rotations import R_to_rpy_into as r_to_rpy
from comshift.params.schema import PlatformParams
from comshift.sim.sensors import (
    CH_DIMS,
    CHANNEL,
    NOISE_PER_STEP,
    SENSOR_CONFIG,
    SENSOR_STATE,
    estimate_into,
    readings,
    sensor_config,
    sensors_prime,
    sensors_sample,
)

__all__ = [
    "CAP", "NOISE_PER_STEP", "SC_IDEAL", "SC_SIZE", "SS_CURSOR", "SS_SIZE", "SS_WK",
    "pack_config", "r_to_rpy", "readings", "sensors_estimate", "sensors_prime", "sensors_sample",
]

#: Samples per delay line the fixed-length state row :data:`SS_SIZE` is sized for.
CAP = 16
SC_IDEAL, SC_SIZE = SENSOR_CONFIG.ix.ideal, SENSOR_CONFIG.size
SS_CURSOR, SS_WK = SENSOR_STATE.ix.cursor, SENSOR_STATE.ix.wk
#: Length of the sensor state in :mod:`comshift.vec.loop`'s vehicle rows.
SS_SIZE = SENSOR_STATE.size + sum(CHANNEL.size + n + CAP * (1 + n) for n in CH_DIMS)


def pack_config(params: PlatformParams, ideal: bool) -> np.ndarray:
    """:func:`comshift.sim.sensors.sensor_config`, for a state row of :data:`SS_SIZE` slots.

    Raises:
        ValueError: the delay lines of these latencies need more than :data:`SS_SIZE` slots.
    """
    sc = sensor_config(params, ideal)
    need = int(sc[SENSOR_CONFIG.ix.state_size])
    if need > SS_SIZE:
        raise ValueError(f"the sensor latencies need a state of {need} slots, more than the "
                         f"{SS_SIZE} of the vehicle rows")
    return sc


@jit
def sensors_estimate(sc: np.ndarray, ss: np.ndarray, tr: np.ndarray, ci: np.ndarray) -> None:
    """The estimate into the first 20 slots of the old controller-input row ``ci``."""
    estimate_into(sc, ss, tr, ci, False)
