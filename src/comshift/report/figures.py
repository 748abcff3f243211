"""Figures of the reproduction report (Matplotlib, Agg canvas, saved as PNG).

Each function builds its own :class:`~matplotlib.figure.Figure` (no pyplot state); long logs are
drawn through :func:`comshift.report.run_figures.thin_minmax` (the min and max of each pixel-wide
bin, so peaks stay).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from comshift.report.run_figures import impact_peaks, moving_mean, thin_minmax
from comshift.sim.summary import atomic_write

#: Centred moving-mean window drawn over the controller's (noisy) desired roll [s].
SET_POINT_MEAN_S = 0.25
#: Colours per scenario: (true force and lines, observer estimate).
SCENARIO_COLORS = {"scenario1": ("#1f77b4", "#74c7f0"), "scenario2": ("#d62728", "#f7a072")}
SCENARIO_LABELS = {"scenario1": "Scenario 1 (CoM displaced)", "scenario2": "Scenario 2 (CoM fixed)"}


def _figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path: Path) -> Path:
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110))
    return Path(path)


def _line(ax: Any, t: Any, y: Any, *args: Any, **kw: Any) -> None:
    ax.plot(*thin_minmax(np.asarray(t, dtype=float), np.asarray(y, dtype=float)), *args, **kw)


def tracking_position(log: pd.DataFrame, path: Path, title: str) -> Path:
    """Figure ``real_tests_lin``: x, y, z of O_B (solid) and their set points (dashed)."""
    fig = _figure(8, 6.5)
    axes = fig.subplots(3, 1, sharex=True)
    for ax, a in zip(axes, "xyz", strict=True):
        _line(ax, log.t_s, log[f"p_WD_W_{a}_m"], "--", color="0.3", label=f"{a} set point")
        _line(ax, log.t_s, log[f"p_WB_W_{a}_m"], color="C0", label=f"{a} response")
        ax.set_ylabel(f"{a} of $O_B$ in W [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def tracking_attitude(log: pd.DataFrame, path: Path, title: str) -> Path:
    """Figure ``real_tests_att``: roll, pitch, yaw (solid) and their set points [deg].

    Desired roll is the controller's, from eq. `desired_roll`, and carries the sensors' noise: it
    is drawn as a thin light line with its centred :data:`SET_POINT_MEAN_S` mean dashed over it,
    so the response stays visible. Pitch and yaw set points are the scenario's.
    """
    fig = _figure(8, 6.5)
    axes = fig.subplots(3, 1, sharex=True)
    t = log.t_s.to_numpy(dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n_mean = max(1, round(SET_POINT_MEAN_S / max(dt, 1e-6)))
    for ax, a in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        d = np.degrees(log[f"rpy_WD_{a}_rad"].to_numpy(dtype=float))
        if a == "roll":
            _line(ax, t, d, color="0.55", lw=0.4, alpha=0.6, label="roll set point (raw)")
            _line(ax, t, moving_mean(d, n_mean), "--", color="0.15", lw=1.0,
                  label=f"roll set point ({SET_POINT_MEAN_S:g} s mean)")
        else:
            _line(ax, t, d, "--", color="0.3", label=f"{a} set point")
        _line(ax, t, np.degrees(log[f"rpy_WB_{a}_rad"].to_numpy(dtype=float)), color="C3",
              lw=1.3, label=f"{a} response", zorder=3)
        ax.set_ylabel(f"{a} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def reaction(logs: dict[str, pd.DataFrame], path: Path, title: str,
             depth: dict[str, tuple[float, float]] | None = None) -> Path:
    """Counterpart of figure ``reaction``: plate position, set-point depth and push force.

    One column per run ("scenario1", "scenario2"), rows shared in y so the two compare: the
    plate, the set-point depth and the push force (true dark, the observer's estimate light
    and thin), in each scenario's own colour. Time starts at each run's first contact.
    ``depth`` maps a run to (x_wall, tip offset L + L0) [m] so the plotted set-point depth is the
    ramped one, dp = x_D + (L + L0) - x_wall (wall facing -x_W, yaw 0); else the phase's dp.
    """
    names = [n for n in ("scenario1", "scenario2") if n in logs] + \
        [n for n in logs if n not in ("scenario1", "scenario2")]
    spans = []
    for name in names:
        log = logs[name]
        contact = log.index[log.in_contact.to_numpy()]
        t0 = log.t_s[contact[0]] if len(contact) else 0.0
        spans.append(max(float(log.t_s.iloc[-1] - t0) + 2.0, 1.0) if len(log) else 1.0)
    fig = _figure(11, 7.4)
    axes = np.atleast_2d(fig.subplots(3, max(len(names), 1), sharex="col", sharey="row",
                                      squeeze=False,
                                      width_ratios=spans or None))
    for col, name in enumerate(names):
        log = logs[name]
        dark, light = SCENARIO_COLORS.get(name, ("C2", "C8"))
        label = SCENARIO_LABELS.get(name, name)
        contact = log.index[log.in_contact.to_numpy()]
        t0 = log.t_s[contact[0]] if len(contact) else 0.0
        keep = (log.t_s - t0) >= -2.0
        lg = log[keep]
        t = (lg.t_s - t0).to_numpy(dtype=float)
        ax_l, ax_d, ax_f = axes[:, col]
        _line(ax_l, t, lg.plate_l_m, color=dark, lw=1.6, label="plate $l$")
        if depth and name in depth:
            x_wall, x_tip = depth[name]
            dp = lg.p_WD_W_x_m + x_tip - x_wall
        else:
            dp = lg.dp_m
        _line(ax_d, t, dp.where(lg.mode_interaction), color=dark, lw=1.6,
              label="set-point depth dp")
        if "f_n_est_N" in lg:
            _line(ax_f, t, lg.f_n_est_N, color=light, lw=0.6, label="estimated (observer)")
        _line(ax_f, t, lg.f_n_N, color=dark, lw=1.4, label="true", zorder=3)
        peaks = impact_peaks(t, lg.f_n_N.to_numpy(dtype=float),
                             lg.in_contact.to_numpy(dtype=bool))
        if peaks:
            tp, fp = peaks[0]
            ax_f.plot([tp], [fp], "v", color=dark, ms=5)
            ax_f.annotate(f"first impact {fp:.1f} N", (tp, fp), textcoords="offset points",
                          xytext=(8, -2), va="top", fontsize=7, color=dark)
        ax_l.set_title(label, color=dark, fontsize=10)
        for ax in (ax_l, ax_d, ax_f):
            ax.grid(alpha=0.3)
            ax.set_xlim(-2.0, -2.0 + spans[col])
        ax_f.legend(fontsize=7, loc="upper right")
        ax_f.set_xlabel("time since first contact [s]")
    axes[0, 0].set_ylabel("plate position $l$ [m]")
    axes[1, 0].set_ylabel("set-point depth dp [m]")
    axes[2, 0].set_ylabel("push force $f_n$ [N]")
    top = max((float(np.nanmax(logs[n].f_n_N.to_numpy(), initial=0.0)) for n in names),
              default=1.0)
    axes[2, 0].set_ylim(top=1.15 * top if top > 0 else 1.0)
    fig.suptitle(title)
    return _save(fig, path)


def force_comparison(rows: list[dict], path: Path, title: str) -> Path:
    """Bars: simulated steady push force (mean, std) beside the paper's value per phase.

    One group per (scenario, phase), labelled with the phase's name, set-point depth and plate
    position, so no two ticks read alike; the impedance law's K_x dp / (1 + K_x / k) is marked
    where the rows carry it (``f_impedance_N``).
    """
    labels = []
    for r in rows:
        plate = r.get("plate_l_m")
        where = f"dp {r['dp_m']:.1f} m" + (f"\nl {plate:.2f} m" if plate is not None else "")
        labels.append(f"S{r['scenario'][-1]} {r['phase']}\n{where}")
    sim = [r["f_sim_mean_N"] or 0.0 for r in rows]
    err = [r["f_sim_std_N"] or 0.0 for r in rows]
    paper = [r["f_paper_N"] for r in rows]
    x = np.arange(len(rows))
    fig = _figure(max(8.0, 1.15 * len(rows)), 4.4)
    ax = fig.add_subplot()
    ax.bar(x - 0.2, sim, 0.4, yerr=err, label="simulation (mean, std)", color="C0")
    ax.bar(x + 0.2, paper, 0.4, label="paper", color="C7")
    imp = [(i, r["f_impedance_N"]) for i, r in enumerate(rows) if r.get("f_impedance_N")]
    if imp:
        xi, fi = zip(*imp, strict=True)
        ax.plot(np.array(xi) - 0.2, fi, "_", color="k", ms=18, mew=2,
                label="impedance law $K_x$ dp / (1 + $K_x$ / $k$)")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_xlabel("scenario and phase (set-point depth dp, plate position l over the window)")
    ax.set_ylabel("steady push force [N]")
    ax.set_ylim(0.0, 1.25 * max([*sim, *paper, 1.0]))
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)
