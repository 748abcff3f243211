"""A flown run beside its simulation: per-phase table and figure (``comshift compare``).

Both runs are folders with ``log.parquet`` and ``summary.json`` (``comshift fly``,
``comshift simulate``, ``comshift rerun``); their summaries' ``phases`` (the same
:func:`comshift.sim.summary.phase_stats`, over each phase's settled window) are matched by
name. For each phase: the mean push force of both and their difference in percent of the
simulated one, the mean plate position, the tangential position error (RMSE) and the contact
fraction. A *pushing* phase is an interaction phase with a set-point depth ``dp_m`` > 0.

The flown force is what ``fly`` logged: the wrench observer's estimate, run online; the
simulated one is the plant's contact force (the observer's too, where the simulated log has
``f_n_est_N``: the table gives both).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

#: Columns of :func:`compare_phases`' rows, in the table's order.
ROW_KEYS = ("phase", "mode", "pushing", "f_a_N", "f_b_N", "f_diff_pct", "f_b_est_N", "f_a_true_N",
            "plate_a_m", "plate_b_m", "pos_rmse_a_m", "pos_rmse_b_m", "contact_a", "contact_b")


def _num(x: Any) -> float:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else math.nan


def _window_mean(log: pd.DataFrame, phase: dict[str, Any], column: str) -> float:
    if column not in log or not isinstance(phase.get("stats_from_s"), int | float):
        return math.nan
    t = log.t_s.to_numpy()
    win = (t >= phase["stats_from_s"] - 1e-9) & (t < phase["t_end_s"] - 1e-9)
    v = log[column].to_numpy(dtype=float)[win]
    v = v[~np.isnan(v)]
    return float(v.mean()) if v.size else math.nan


def with_truth(log: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """``log`` with ``f_n_true_N``: the SITL truth's force at each row's ``time_us``.

    The node's log and the SITL's truth share one clock (the log's ``time_us``, the truth's
    ``timestamp_us``: the epoch stamps of PX4's messages); linear interpolation, NaN outside
    the truth's span.

    Raises:
        ValueError: a column missing (a log or truth written before the common time base).
    """
    for frame, col, what in ((log, "time_us", "the flight log"),
                             (truth, "timestamp_us", "the SITL truth")):
        if col not in frame:
            raise ValueError(f"{what} has no {col} column (written by an older comshift)")
    ts = truth.timestamp_us.to_numpy(dtype=float)
    t = log.time_us.to_numpy(dtype=float)
    out = log.copy()
    out["f_n_true_N"] = np.interp(t, ts, truth.f_n_N.to_numpy(dtype=float), left=np.nan,
                                  right=np.nan)
    return out


def compare_phases(sum_a: dict[str, Any], sum_b: dict[str, Any],
                   log_b: pd.DataFrame | None = None,
                   log_a: pd.DataFrame | None = None) -> list[dict[str, Any]]:
    """One row per phase of ``sum_a`` that ``sum_b`` has too (matched by name).

    ``a`` is the flown run, ``b`` the simulated one; ``f_diff_pct`` = 100 (f_a - f_b) / f_b
    (NaN where a force is missing or f_b is 0); ``f_b_est_N``: the simulated log's observer
    estimate over the same window (``log_b`` with ``f_n_est_N``), else NaN; ``f_a_true_N``:
    the SITL's true force over the flown phase's window (``log_a`` from :func:`with_truth`),
    else NaN.
    """
    by_name = {p.get("name"): p for p in sum_b.get("phases", []) if isinstance(p, dict)}
    rows = []
    for pa in sum_a.get("phases", []):
        pb = by_name.get(pa.get("name"))
        if pb is None:
            continue
        fa, fb = _num(pa.get("f_contact_mean_N")), _num(pb.get("f_contact_mean_N"))
        dp = _num(pa.get("dp_m"))
        rows.append({
            "phase": pa["name"], "mode": pa.get("mode"),
            "pushing": bool(pa.get("mode") == "interaction" and dp > 0),
            "f_a_N": fa, "f_b_N": fb,
            "f_diff_pct": 100.0 * (fa - fb) / fb if fb and math.isfinite(fa + fb) else math.nan,
            "f_b_est_N": _window_mean(log_b, pb, "f_n_est_N") if log_b is not None else math.nan,
            "f_a_true_N": _window_mean(log_a, pa, "f_n_true_N") if log_a is not None
            else math.nan,
            "plate_a_m": _num(pa.get("plate_l_m")), "plate_b_m": _num(pb.get("plate_l_m")),
            "pos_rmse_a_m": _num(pa.get("pos_rmse_m")), "pos_rmse_b_m": _num(pb.get("pos_rmse_m")),
            "contact_a": _num(pa.get("contact_fraction")),
            "contact_b": _num(pb.get("contact_fraction")),
        })
    return rows


def format_table(rows: Sequence[dict[str, Any]], labels: tuple[str, str]) -> str:
    """The rows as a Markdown table (forces in N, positions in m, differences in %)."""
    a, b = labels

    def f(x: float, spec: str) -> str:
        return "-" if not math.isfinite(x) else format(x, spec)

    head = (f"| phase | mode | f {a} [N] | f {b} [N] | diff [%] | f {b} observer [N] | "
            f"f {a} true (SITL) [N] | plate {a} [m] | plate {b} [m] | pos RMSE {a} [m] | "
            f"pos RMSE {b} [m] | contact {a} | contact {b} |")
    lines = [head, "|" + "---|" * 13]
    for r in rows:
        lines.append(
            f"| {r['phase']}{' (push)' if r['pushing'] else ''} | {r['mode']} | "
            f"{f(r['f_a_N'], '.2f')} | {f(r['f_b_N'], '.2f')} | {f(r['f_diff_pct'], '+.2f')} | "
            f"{f(r['f_b_est_N'], '.2f')} | {f(r['f_a_true_N'], '.2f')} | "
            f"{f(r['plate_a_m'], '.4f')} | "
            f"{f(r['plate_b_m'], '.4f')} | {f(r['pos_rmse_a_m'], '.4f')} | "
            f"{f(r['pos_rmse_b_m'], '.4f')} | {f(r['contact_a'], '.2f')} | "
            f"{f(r['contact_b'], '.2f')} |")
    return "\n".join(lines) + "\n"


def in_plan(log: pd.DataFrame, summary: dict[str, Any]) -> pd.DataFrame:
    """The rows of a flown log inside the plan (not the end retreat, logged at its last time)."""
    phases = summary.get("phases") or []
    t_end = max((p.get("t_end_s", 0.0) for p in phases), default=math.inf)
    return log[log.t_s < t_end - 1e-9]


def figure(log_a: pd.DataFrame, log_b: pd.DataFrame, sum_a: dict[str, Any],
           labels: tuple[str, str], path: Path) -> Path:
    """Push force, position and plate against plan time, both runs; the phases marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from comshift.sim.summary import atomic_write

    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    for log, label, style in ((log_a, labels[0], "-"), (log_b, labels[1], "--")):
        t = log.t_s.to_numpy()
        axes[0].plot(t, log.f_n_N.to_numpy(dtype=float), style, lw=1.0, label=f"f_n {label}")
        for ax_name, color in (("x", "C0"), ("z", "C2")):
            axes[1].plot(t, log[f"p_WB_W_{ax_name}_m"].to_numpy(dtype=float), style, lw=1.0,
                         color=color, label=f"{ax_name} {label}")
        axes[2].plot(t, log.plate_l_m.to_numpy(dtype=float), style, lw=1.0,
                     label=f"plate l {label}")
    axes[0].set_ylabel("push force f_n [N]")
    axes[1].set_ylabel("position of O_B in W [m]")
    axes[2].set_ylabel("plate position l [m]")
    axes[2].set_xlabel("plan time [s]")
    for ax in axes:
        for p in sum_a.get("phases", []):
            ax.axvline(p.get("t_start_s", 0.0), color="0.8", lw=0.8, zorder=0)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(f"{sum_a.get('scenario', 'run')}: {labels[0]} beside {labels[1]}")
    fig.tight_layout()
    atomic_write(path, lambda p: fig.savefig(p, format="png", dpi=110))
    plt.close(fig)
    return path
