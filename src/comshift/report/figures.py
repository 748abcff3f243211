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


def phase_marks(axes: Any, log: pd.DataFrame, phases: list[str] | None) -> None:
    """Phase marks: a dotted line where each phase starts, the names over the top panel.

    A phase starts where ``log.phase_index`` changes; its name (``phases``, by index, else
    "phase k") stands at its midpoint on a secondary x axis over the top panel.
    """
    if "phase_index" not in log or not len(log):
        return
    t = log.t_s.to_numpy(dtype=float)
    k = log.phase_index.to_numpy().astype(int)
    starts = np.r_[0, np.flatnonzero(np.diff(k)) + 1]
    ends = np.r_[starts[1:], len(t) - 1]
    for ax in axes:
        for i in starts[1:]:
            ax.axvline(t[i], color="0.6", lw=0.7, ls=":", zorder=0)
    mids = [0.5 * (t[a] + t[b]) for a, b in zip(starts, ends, strict=True)]
    names = [phases[k[a]] if phases and 0 <= k[a] < len(phases) else f"phase {k[a]}"
             for a in starts]
    top = axes[0].secondary_xaxis("top")
    top.set_xticks(mids, names, fontsize=7, rotation=20, ha="left")
    top.tick_params(length=0)
    top.set_xlabel("phase (dotted: where each starts)", fontsize=8)


def tracking_position(log: pd.DataFrame, path: Path, title: str,
                      phases: list[str] | None = None) -> Path:
    """Figure ``real_tests_lin``: x, y, z of O_B (solid) and their set points (dashed).

    Phases are marked (:func:`phase_marks`; ``phases``: the scenario's phase names).
    """
    fig = _figure(8, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    for ax, a in zip(axes, "xyz", strict=True):
        _line(ax, log.t_s, log[f"p_WD_W_{a}_m"], "--", color="0.3", label=f"{a} set point")
        _line(ax, log.t_s, log[f"p_WB_W_{a}_m"], color="C0", label=f"{a} response")
        ax.set_ylabel(f"{a} of $O_B$ in W [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    phase_marks(axes, log, phases)
    fig.suptitle(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


#: A set point whose steps jump by more than this (median) is drawn raw and thin, its mean over
#: it [deg].
NOISY_SET_POINT_DEG = 0.01


def tracking_attitude(log: pd.DataFrame, path: Path, title: str,
                      phases: list[str] | None = None) -> Path:
    """Figure ``real_tests_att``: roll, pitch, yaw (solid) and their set points [deg].

    Desired roll is the controller's, from eq. `desired_roll`, and carries the sensors' noise;
    so may pitch and yaw where the controller sets them (the take-off). A set point that is
    noisy (median step beyond :data:`NOISY_SET_POINT_DEG`, at any time) is drawn as a thin light
    line with its centred :data:`SET_POINT_MEAN_S` mean dashed over it, so the response stays
    visible; a clean one dashed. Phases are marked (:func:`phase_marks`).
    """
    fig = _figure(8, 7.0)
    axes = fig.subplots(3, 1, sharex=True)
    t = log.t_s.to_numpy(dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n_mean = max(1, round(SET_POINT_MEAN_S / max(dt, 1e-6)))
    for ax, a in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        d = np.degrees(log[f"rpy_WD_{a}_rad"].to_numpy(dtype=float))
        steps = np.abs(np.diff(d))
        noisy = a == "roll" or (steps.size > 0 and _noisy(steps, n_mean))
        if noisy:
            _line(ax, t, d, color="0.55", lw=0.4, alpha=0.6, label=f"{a} set point (raw)")
            _line(ax, t, moving_mean(d, n_mean), "--", color="0.15", lw=1.0,
                  label=f"{a} set point ({SET_POINT_MEAN_S:g} s mean)")
        else:
            _line(ax, t, d, "--", color="0.3", label=f"{a} set point")
        _line(ax, t, np.degrees(log[f"rpy_WB_{a}_rad"].to_numpy(dtype=float)), color="C3",
              lw=1.3, label=f"{a} response", zorder=3)
        ax.set_ylabel(f"{a} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    phase_marks(axes, log, phases)
    fig.suptitle(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def _noisy(steps: Any, n: int) -> bool:
    """Whether any window of ``n`` steps has a median step beyond NOISY_SET_POINT_DEG."""
    if steps.size < n:
        return bool(np.median(steps) > NOISY_SET_POINT_DEG)
    from numpy.lib.stride_tricks import sliding_window_view

    return bool((np.median(sliding_window_view(steps, n)[::max(1, n // 2)], axis=1)
                 > NOISY_SET_POINT_DEG).any())


#: The zoom row of :func:`reaction`: from this long before the first contact to this long after
#: it [s].
IMPACT_ZOOM_S = (-0.25, 1.5)


def reaction(logs: dict[str, pd.DataFrame], path: Path, title: str,
             depth: dict[str, tuple[float, float]] | None = None) -> Path:
    """Counterpart of figure ``reaction``: plate position, set-point depth and push force.

    One column per run ("scenario1", "scenario2"), equally wide, rows shared in y so the two
    compare: the plate, the set-point depth and the push force (true dark, the observer's
    estimate light and thin), in each scenario's own colour, and a fourth row zoomed on the
    first contact (:data:`IMPACT_ZOOM_S`) where the impact peak is marked and named in the
    panel's title (a spike of a few milliseconds is a line on the y axis at a minute's scale).
    Time starts at each run's first contact. ``depth`` maps a run to (x_wall, tip offset
    L + L0) [m] so the plotted set-point depth is the ramped one, dp = x_D + (L + L0) - x_wall
    (wall facing -x_W, yaw 0); else the phase's dp. dp < 0 (the approach) puts the set point
    short of the wall, marked by the dp = 0 line. The legend is the figure's, below the panels,
    so it covers no data.
    """
    names = [n for n in ("scenario1", "scenario2") if n in logs] + \
        [n for n in logs if n not in ("scenario1", "scenario2")]
    fig = _figure(11, 9.4)
    axes = np.atleast_2d(fig.subplots(4, max(len(names), 1), sharey="row", squeeze=False,
                                      height_ratios=[1, 1, 1.2, 1.1]))
    handles: dict[str, Any] = {}
    tops = [0.0]
    for col, name in enumerate(names):
        log = logs[name]
        dark, light = SCENARIO_COLORS.get(name, ("C2", "C8"))
        label = SCENARIO_LABELS.get(name, name)
        contact = log.index[log.in_contact.to_numpy()]
        t0 = log.t_s[contact[0]] if len(contact) else 0.0
        keep = (log.t_s - t0) >= -2.0
        lg = log[keep]
        t = (lg.t_s - t0).to_numpy(dtype=float)
        t_end = max(float(t[-1]) if t.size else 1.0, 1.0)
        ax_l, ax_d, ax_f, ax_z = axes[:, col]
        _line(ax_l, t, lg.plate_l_m, color=dark, lw=1.6, label="plate $l$")
        if depth and name in depth:
            x_wall, x_tip = depth[name]
            dp = lg.p_WD_W_x_m + x_tip - x_wall
        else:
            dp = lg.dp_m
        _line(ax_d, t, dp.where(lg.mode_interaction), color=dark, lw=1.6,
              label="set-point depth dp (interaction)")
        ax_d.axhline(0.0, color="0.4", lw=0.8, ls=":",
                     label="dp = 0: set point with the tip on the wall (below: short of it)")
        f = lg.f_n_N.to_numpy(dtype=float)
        for ax in (ax_f, ax_z):
            if "f_n_est_N" in lg:
                _line(ax, t, lg.f_n_est_N, color=light, lw=0.6,
                      label="push force, observer's estimate")
            _line(ax, t, f, color=dark, lw=1.4, label="push force, true", zorder=3)
        zoom = (t >= IMPACT_ZOOM_S[0]) & (t <= IMPACT_ZOOM_S[1])
        ax_z.set_xlim(*IMPACT_ZOOM_S)
        peaks = impact_peaks(t, f, lg.in_contact.to_numpy(dtype=bool))
        what = "no contact"
        if peaks:
            tp, fp = peaks[0]
            ax_z.plot([tp], [fp], "v", color="k", ms=6, zorder=4, label="first impact peak")
            what = f"first impact: {fp:.1f} N at {tp:.3f} s"
        ax_z.set_title(f"first {IMPACT_ZOOM_S[1]:g} s of contact; {what}", fontsize=9)
        ax_l.set_title(label, color=dark, fontsize=10)
        for ax in (ax_l, ax_d):
            ax.sharex(ax_f)
            ax.tick_params(labelbottom=False)
        ax_f.set_xlim(-2.0, t_end)
        for ax in (ax_l, ax_d, ax_f, ax_z):
            ax.grid(alpha=0.3)
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                key = lab if "push force" not in lab else lab + name
                handles.setdefault(key, (h, lab if "push force" not in lab
                                         else f"{lab} ({label.split(' (')[0]})"))
        ax_f.set_xlabel("time since first contact [s]", fontsize=9)
        ax_z.set_xlabel("time since first contact [s]", fontsize=9)
        tops.append(float(np.nanmax(f[zoom], initial=0.0)) if zoom.any() else 0.0)
    axes[3, 0].set_ylim(bottom=0.0, top=1.15 * max(tops) if max(tops) > 0 else 1.0)
    axes[0, 0].set_ylabel("plate position $l$ [m]")
    axes[1, 0].set_ylabel("set-point depth dp [m]")
    axes[2, 0].set_ylabel("push force $f_n$ [N]")
    axes[3, 0].set_ylabel("push force $f_n$ [N]")
    top = max((float(np.nanmax(logs[n].f_n_N.to_numpy(), initial=0.0)) for n in names),
              default=1.0)
    axes[2, 0].set_ylim(bottom=0.0, top=1.1 * top if top > 0 else 1.0)
    from matplotlib.lines import Line2D

    for key in list(handles):  # rows drawn alike in every column: a neutral colour
        h, lab = handles[key]
        if "push force" not in lab and isinstance(h, Line2D) and h.get_marker() in ("None", ""):
            handles[key] = (Line2D([], [], color="0.3", ls=h.get_linestyle(),
                                   lw=h.get_linewidth()), lab)
    hs = list(handles.values())
    fig.legend([h for h, _ in hs], [lab for _, lab in hs], loc="outside lower center",
               ncols=3, fontsize=8, frameon=False)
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
    top = 1.25 * max([*sim, *paper, 1.0])
    small = max(err, default=0.0) < 0.01 * top  # error bars below a pixel or two
    ax.bar(x - 0.2, sim, 0.4, yerr=err, color="C0",
           label="simulation, mean" + (f" (std at most {max(err, default=0.0):.2g} N: "
                                        "written, too small to draw)" if small
                                        else " and std (error bars)"))
    for xi, m, e in zip(x, sim, err, strict=True):
        ax.text(xi - 0.2, m + e + 0.01 * top, f"{m:.1f}\n\u00b1{e:.2f}", ha="center",
                va="bottom", fontsize=6, color="C0")
    ax.bar(x + 0.2, paper, 0.4, label="paper", color="C7")
    imp = [(i, r["f_impedance_N"]) for i, r in enumerate(rows) if r.get("f_impedance_N")]
    if imp:
        xi, fi = zip(*imp, strict=True)
        ax.plot(np.array(xi) - 0.2, fi, "_", color="k", ms=18, mew=2,
                label="impedance law $K_x$ dp / (1 + $K_x$ / $k$)")
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_xlabel("scenario and phase (set-point depth dp, plate position l over the window)")
    ax.set_ylabel("steady push force [N]")
    ax.set_ylim(0.0, top)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8, loc="upper left")
    return _save(fig, path)
