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
  passes this test);
* the push did not ride on the rotors' limit (issue 26): in the steady window the allocation
  left the rotor box in at most :data:`LIMITS` ``saturated_fraction_max`` of the control steps
  (1 %: bursts shorter than the ``saturated`` outcome's 1 s count) and the most loaded rotor
  kept at least ``thrust_margin_min`` (1 %) of its thrust limit (``thrust_margin``);
* the first impact was not violent: it is violent when its peak force (``impact.peak_force_N``)
  passes both max(``impact_peak_rel`` f, f + ``impact_peak_abs_n``) = max(1.5 f, f + 5 N), f the
  larger of the steady force and the mean force of the phase the tip touched in
  (``impact.phase``), and ``impact_g_max`` (1.2) times the vehicle's weight (``impact.peak_g``
  = peak / (m g), the deceleration the wall gives the whole vehicle), or when it bounced more
  than ``bounces_max`` (10) times (``impact.bounces``). Measured on the bundled ``push_map``
  (the paper's 3.12 kg platform, 3000 N/m foam): a 29.8 N peak (0.97 g, 3.4 times the 8.8 N of
  the phase it touched in) and 8 bounces, most of them one-step (4 ms) losses: not violent;
  issue 26's 5 kg vehicle on a 12,000 N/m foam (as reported there): 64 N (1.3 g) at a 30 N
  push and 13 bounces: violent. The approach's impact scales as v sqrt(k m), independent of the
  swept push depth, so a limit on the ratio to the steady force alone would flag every shallow
  cell of a map.

Verdicts, in the order of the outcome map's legend: ``stable``; ``unsteady`` (complete, but the
contact chattered or the force oscillated beyond the bound); ``creeping`` (complete and steady,
but the tip slid or the attitude drifted beyond its limit); ``violent_impact`` (complete and
steady, but the first contact hit or bounced beyond its limits); ``saturating`` (complete and
steady, but the rotors were at their limit in the steady window); ``contact_lost``;
``saturated``; ``flipped``; ``failed`` (diverged, non-finite state or physics warning);
``error`` (the run could not be set up or raised). A run failing several tests takes the first
of unsteady, saturating, violent_impact, creeping. Every limit is in :data:`LIMITS` and can be
changed per sweep (``comshift sweep --limit NAME=VALUE``, stored in ``sweep.json``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # imported where a table is built: the verdicts of one row need no pandas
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

#: The verdict's limits (module docstring), by name; a sweep may override any of them.
LIMITS: dict[str, float] = {
    "std_abs_n": STD_ABS_N,
    "std_rel": STD_REL,
    "tip_slip_max_m": TIP_SLIP_MAX_M,
    "yaw_drift_max_rad": YAW_DRIFT_MAX_RAD,
    "pitch_drift_max_rad": PITCH_DRIFT_MAX_RAD,
    "saturated_fraction_max": 0.01,
    "thrust_margin_min": 0.01,
    "impact_peak_rel": 1.5,
    "impact_peak_abs_n": 5.0,
    "impact_g_max": 1.2,
    "bounces_max": 10.0,
}

#: What each limit of :data:`LIMITS` bounds (``comshift sweep --help``).
LIMIT_HELP: dict[str, str] = {
    "std_abs_n": "force std in the steady window [N], absolute floor",
    "std_rel": "force std / mean [-]",
    "tip_slip_max_m": "tip slip along the wall [m] (creeping)",
    "yaw_drift_max_rad": "yaw drift [rad] (creeping)",
    "pitch_drift_max_rad": "pitch drift [rad] (creeping)",
    "saturated_fraction_max": "share of steady steps saturated [-] (saturating)",
    "thrust_margin_min": "least thrust share left on the busiest rotor [-] (saturating)",
    "impact_peak_rel": "first impact peak / steady force [-] (violent_impact)",
    "impact_peak_abs_n": "first impact peak - steady force [N] (violent_impact)",
    "impact_g_max": "first impact peak / vehicle weight m g [-] (violent_impact)",
    "bounces_max": "bounces of the first contact (violent_impact)",
}

VERDICTS = ("stable", "unsteady", "creeping", "violent_impact", "saturating", "contact_lost",
            "saturated", "flipped", "failed", "error")
COLORS = {
    "stable": "#2ca02c",
    "unsteady": "#bcbd22",
    "creeping": "#17becf",
    "violent_impact": "#e377c2",
    "saturating": "#8c564b",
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


def check_limits(limits: Any, where: str = "--limit") -> dict[str, float]:
    """:data:`LIMITS` with ``limits`` (a mapping of names to non-negative numbers) over it.

    Raises:
        ComshiftInputError: an unknown name or a value that is not a finite number >= 0.
    """
    from comshift.errors import ComshiftInputError

    out = dict(LIMITS)
    for name, value in dict(limits or {}).items():
        if name not in LIMITS:
            raise ComshiftInputError(f"{where} {name}: unknown verdict limit (limits: "
                                     f"{', '.join(LIMITS)})")
        ok = isinstance(value, int | float) and not isinstance(value, bool) \
            and math.isfinite(value) and value >= 0
        if not ok:
            raise ComshiftInputError(f"{where} {name}={value!r}: must be a finite number >= 0")
        out[name] = float(value)
    return out


def creep_within_limits(phase: dict[str, Any] | pd.Series, prefix: str = "",
                        limits: dict[str, float] | None = None) -> bool:
    """Whether a phase's tip slip and yaw and pitch drift are within their limits.

    The limits are :data:`LIMITS` ``tip_slip_max_m``, ``yaw_drift_max_rad`` and
    ``pitch_drift_max_rad`` (or ``limits``); a missing or None metric passes.

    Args:
        phase: a phase of ``summary.json`` (``tip_slip_m``, ...) or a sweep row.
        prefix: the keys' prefix in a sweep row (``"hold."``); "" for a summary's phase.
        limits: the limits (:func:`check_limits`), or None: :data:`LIMITS`.
    """
    lim = LIMITS if limits is None else limits
    for key, limit in (("tip_slip_m", lim["tip_slip_max_m"]),
                       ("yaw_drift_rad", lim["yaw_drift_max_rad"]),
                       ("pitch_drift_rad", lim["pitch_drift_max_rad"])):
        v = _num(phase.get(prefix + key))
        if math.isfinite(v) and v > limit:
            return False
    return True


def saturating(row: pd.Series | dict[str, Any], phase: str, lim: dict[str, float]) -> bool:
    """Whether the steady window rode on the rotors' limit (a missing metric passes)."""
    sat = _num(row.get(f"{phase}.saturated_fraction"))
    margin = _num(row.get(f"{phase}.thrust_margin"))
    return (math.isfinite(sat) and sat > lim["saturated_fraction_max"]) or \
        (math.isfinite(margin) and margin < lim["thrust_margin_min"])


def violent_impact(row: pd.Series | dict[str, Any], f_steady_n: float,
                   lim: dict[str, float]) -> bool:
    """Whether the first impact passes its limits (module docstring; a missing metric passes).

    Args:
        row: a sweep row (``impact.peak_force_N``, ``impact.peak_g``, ``impact.bounces``).
        f_steady_n: the force f the peak is compared with [N].
        lim: the limits.
    """
    peak = _num(row.get("impact.peak_force_N"))
    peak_g = _num(row.get("impact.peak_g"))
    bounces = _num(row.get("impact.bounces"))
    f = abs(f_steady_n) if math.isfinite(f_steady_n) else 0.0
    top = max(lim["impact_peak_rel"] * f, f + lim["impact_peak_abs_n"])
    hard = math.isfinite(peak) and peak > top and \
        (not math.isfinite(peak_g) or peak_g > lim["impact_g_max"])
    return hard or (math.isfinite(bounces) and bounces > lim["bounces_max"])


def verdict(row: pd.Series | dict[str, Any], phase: str,
            limits: dict[str, float] | None = None) -> str:
    """The verdict of one row (module docstring) from the statistics of ``phase``.

    Args:
        row: a sweep row (``<phase>.<field>``, ``impact.<field>``, ``outcome``).
        phase: the steady phase.
        limits: the limits (:func:`check_limits`), or None: :data:`LIMITS`.
    """
    lim = LIMITS if limits is None else limits
    outcome = row.get("outcome")
    if outcome == "complete":
        cf = _num(row.get(f"{phase}.contact_fraction"))
        mean = _num(row.get(f"{phase}.f_contact_mean_N"))
        std = _num(row.get(f"{phase}.f_contact_std_N"))
        if not (math.isfinite(cf) and math.isfinite(mean) and math.isfinite(std)):
            return "unsteady"
        steady = std <= max(lim["std_abs_n"], lim["std_rel"] * abs(mean))
        if not (cf >= CONTACT_FULL and steady):
            return "unsteady"
        if saturating(row, phase, lim):
            return "saturating"
        f_touch = _num(row.get(f"{row.get('impact.phase')}.f_contact_mean_N"))
        if violent_impact(row, max(mean, f_touch) if math.isfinite(f_touch) else mean, lim):
            return "violent_impact"
        return "stable" if creep_within_limits(row, f"{phase}.", lim) else "creeping"
    if outcome in ("contact_lost", "saturated", "flipped", "error"):
        return str(outcome)
    if outcome in _FAILED:
        return "failed"
    return "error"


#: Fields of the steady phase a sweep table repeats as columns of their own (issue 26).
STEADY_COLUMNS = ("thrust_margin", "saturated_fraction", "tip_slip_m", "yaw_drift_rad",
                  "pitch_drift_rad")
#: The derived columns of :func:`add_derived` beside ``f_steady_N``, in table order.
STEADY_NAMES = ("impact_peak_N", "impact_bounces", *STEADY_COLUMNS)


def add_derived(table: pd.DataFrame, phase: str,
                limits: dict[str, float] | None = None) -> pd.DataFrame:
    """``table`` with ``f_steady_N`` (mean push force of ``phase``), ``verdict`` and ``stable``.

    Also ``impact_peak_N`` and ``impact_bounces`` (the first contact) and the steady phase's
    ``thrust_margin``, ``tip_slip_m``, ``yaw_drift_rad``, ``pitch_drift_rad`` and
    ``saturated_fraction`` under those names (NaN where a row lacks them).
    """
    import pandas as pd

    out = table.copy()
    col = f"{phase}.f_contact_mean_N"
    out["f_steady_N"] = pd.to_numeric(out[col], errors="coerce") if col in out else np.nan
    for name, src in (("impact_peak_N", "impact.peak_force_N"),
                      ("impact_bounces", "impact.bounces"),
                      *((k, f"{phase}.{k}") for k in STEADY_COLUMNS)):
        out[name] = pd.to_numeric(out[src], errors="coerce") if src in out else np.nan
    out["verdict"] = [verdict(r, phase, limits) for _, r in out.iterrows()] if len(out) else []
    out["stable"] = out["verdict"] == "stable"
    return out


def _extreme(g: pd.DataFrame, col: str, fn: Any) -> float:
    """``fn`` of the finite values of ``g[col]`` (NaN without any)."""
    import pandas as pd

    if col not in g:
        return math.nan
    v = pd.to_numeric(g[col], errors="coerce").to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    return float(fn(v)) if v.size else math.nan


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
        ``f_stable_mean_N`` (over stable runs), ``thrust_margin_min`` (the smallest rotor
        thrust margin of the cell's steady windows), ``impact_peak_max_N`` (the largest first
        impact), ``verdict`` (most common) and one ``n_<verdict>`` count per verdict.
    """
    import pandas as pd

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
            thrust_margin_min=_extreme(g, "thrust_margin", np.min),
            impact_peak_max_N=_extreme(g, "impact_peak_N", np.max),
            verdict=modal_verdict(list(g["verdict"])),
        )
        for v in VERDICTS:
            rec[f"n_{v}"] = int((g["verdict"] == v).sum())
        rows.append(rec)
    return pd.DataFrame(rows)
