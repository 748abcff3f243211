"""What a sweep row means: a verdict per run and figures per grid cell.

A run is **stable** when all of these hold:

* its outcome is ``complete`` (no contact loss over 0.5 s, no rotor saturation over 1 s, no flip,
  divergence or physics failure anywhere in the run);
* the tip touched the wall in every control step of the steady phase's statistics window
  (``contact_fraction`` = 1);
* the push force was steady there: its standard deviation is at most
  max(:data:`STD_ABS_N`, :data:`STD_REL` x its mean);
* the tip held on the wall and the attitude did not creep (issue 12): from the end of the steady
  phase's ramp to its end the tip slid along the wall at most :data:`TIP_SLIP_MAX_M` and yaw and
  pitch drifted at most :data:`YAW_DRIFT_MAX_RAD` and :data:`PITCH_DRIFT_MAX_RAD`
  (:func:`comshift.sim.summary.creep_stats`; a row without these metrics, from an older sweep,
  passes this test).

Verdicts, in the order of the outcome map's legend: ``stable``; ``unsteady`` (complete, but the
contact chattered or the force oscillated beyond the bound); ``creeping`` (complete and steady,
but the tip slid or the attitude drifted beyond its limit); ``contact_lost``; ``saturated``;
``flipped``; ``failed`` (diverged, non-finite state or physics warning); ``error`` (the run could
not be set up or raised).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

#: Force standard deviation always accepted as steady [N] (sensor noise gives about 0.1 N).
STD_ABS_N = 0.5
#: Force standard deviation accepted as steady relative to the mean force [-].
STD_REL = 0.05
#: Contact fraction that counts as "always in contact" (1 up to rounding).
CONTACT_FULL = 1.0 - 1e-9
#: Largest tangential slip of the tip along the wall in a steady phase [m]. The stuck foam
#: deflects f_t / k_s (0.3 mm per newton at 3000 N/m): 5 mm is sliding, not shear.
TIP_SLIP_MAX_M = 0.005
#: Largest yaw drift in a steady phase [rad] (1 deg; attitude noise is 0.1 deg).
YAW_DRIFT_MAX_RAD = math.radians(1.0)
#: Largest pitch drift in a steady phase [rad] (1 deg).
PITCH_DRIFT_MAX_RAD = math.radians(1.0)

VERDICTS = ("stable", "unsteady", "creeping", "contact_lost", "saturated", "flipped", "failed",
            "error")
COLORS = {
    "stable": "#2ca02c",
    "unsteady": "#bcbd22",
    "creeping": "#17becf",
    "contact_lost": "#ff7f0e",
    "saturated": "#d62728",
    "flipped": "#9467bd",
    "failed": "#7f7f7f",
    "error": "#111111",
}
_FAILED = {"diverged", "non_finite_state", "physics_warning", "interrupted"}


def _num(v: Any) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def creep_within_limits(phase: dict[str, Any] | pd.Series, prefix: str = "") -> bool:
    """Whether a phase's tip slip and yaw and pitch drift are within their limits.

    The limits are :data:`TIP_SLIP_MAX_M`, :data:`YAW_DRIFT_MAX_RAD` and
    :data:`PITCH_DRIFT_MAX_RAD`; a missing or None metric passes.

    Args:
        phase: a phase of ``summary.json`` (``tip_slip_m``, ...) or a sweep row.
        prefix: the keys' prefix in a sweep row (``"hold."``); "" for a summary's phase.
    """
    for key, limit in (("tip_slip_m", TIP_SLIP_MAX_M), ("yaw_drift_rad", YAW_DRIFT_MAX_RAD),
                       ("pitch_drift_rad", PITCH_DRIFT_MAX_RAD)):
        v = _num(phase.get(prefix + key))
        if math.isfinite(v) and v > limit:
            return False
    return True


def verdict(row: pd.Series | dict[str, Any], phase: str) -> str:
    """The verdict of one row (module docstring) from the statistics of ``phase``."""
    outcome = row.get("outcome")
    if outcome == "complete":
        cf = _num(row.get(f"{phase}.contact_fraction"))
        mean = _num(row.get(f"{phase}.f_contact_mean_N"))
        std = _num(row.get(f"{phase}.f_contact_std_N"))
        if not (math.isfinite(cf) and math.isfinite(mean) and math.isfinite(std)):
            return "unsteady"
        steady = std <= max(STD_ABS_N, STD_REL * abs(mean))
        if not (cf >= CONTACT_FULL and steady):
            return "unsteady"
        return "stable" if creep_within_limits(row, f"{phase}.") else "creeping"
    if outcome in ("contact_lost", "saturated", "flipped", "error"):
        return str(outcome)
    if outcome in _FAILED:
        return "failed"
    return "error"


def add_derived(table: pd.DataFrame, phase: str) -> pd.DataFrame:
    """``table`` with ``f_steady_N`` (mean push force of ``phase``), ``verdict`` and ``stable``."""
    out = table.copy()
    col = f"{phase}.f_contact_mean_N"
    out["f_steady_N"] = pd.to_numeric(out[col], errors="coerce") if col in out else np.nan
    out["verdict"] = [verdict(r, phase) for _, r in out.iterrows()] if len(out) else []
    out["stable"] = out["verdict"] == "stable"
    return out


def modal_verdict(values: Sequence[str]) -> str:
    """The most common verdict; ties go to the one listed last in :data:`VERDICTS` (worst)."""
    counts = {v: list(values).count(v) for v in set(values)}
    return max(counts, key=lambda v: (counts[v], VERDICTS.index(v)))


def cell_table(table: pd.DataFrame, names: Sequence[str]) -> pd.DataFrame:
    """One row per cell: axis values, runs, stable runs, success rate, force and verdicts.

    Args:
        table: rows with :func:`add_derived` columns and ``cell``.
        names: the axis columns (they are constant within a cell).

    Returns:
        Columns: ``cell``, the axes, ``runs``, ``stable_runs``, ``success_rate``,
        ``f_steady_mean_N`` / ``f_steady_std_N`` / ``f_steady_min_N`` (over runs with a value),
        ``f_stable_mean_N`` (over stable runs), ``verdict`` (most common) and one
        ``n_<verdict>`` count per verdict.
    """
    rows = []
    for cell, g in table.groupby("cell", sort=True):
        f = g["f_steady_N"].to_numpy(dtype=float)
        f = f[np.isfinite(f)]
        fs = g.loc[g["stable"], "f_steady_N"].to_numpy(dtype=float)
        rec: dict[str, Any] = {"cell": int(cell)}
        for n in names:
            rec[n] = g[n].iloc[0]
        rec.update(
            runs=len(g),
            stable_runs=int(g["stable"].sum()),
            success_rate=float(g["stable"].mean()),
            f_steady_mean_N=float(f.mean()) if f.size else math.nan,
            f_steady_std_N=float(f.std()) if f.size else math.nan,
            f_steady_min_N=float(f.min()) if f.size else math.nan,
            f_stable_mean_N=float(fs.mean()) if fs.size else math.nan,
            verdict=modal_verdict(list(g["verdict"])),
        )
        for v in VERDICTS:
            rec[f"n_{v}"] = int((g["verdict"] == v).sum())
        rows.append(rec)
    return pd.DataFrame(rows)
