"""Figures of the static analyses, drawn with matplotlib's Agg canvas and saved as PNG.

No pyplot state is touched: each function builds its own :class:`~matplotlib.figure.Figure`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from comshift.analysis.envelope import Envelope, planar_envelope
from comshift.analysis.hf import HfRow
from comshift.analysis.static_wrench import WrenchAnalysis, planar_push_force
from comshift.params.schema import PlatformParams


def _figure(width_in: float = 6.4, height_in: float = 4.2) -> tuple[Figure, Axes]:
    """A figure with one axes on an Agg canvas."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _save(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` as PNG and return the path.

    Atomic (:func:`~comshift.sim.summary.atomic_write`): the old file or the new one, never a
    part of either.
    """
    from comshift.sim.summary import atomic_write

    p = Path(path)
    atomic_write(p, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    return p


def _note(ax: Axes, text: str, x: float, y: float, *, dy: float = 8.0,
          color: str = "black") -> None:
    """A label beside the point (x, y) in data units, on the side with room (inside the frame)."""
    x0, x1 = ax.get_xlim()
    right = (x - x0) / (x1 - x0) > 0.5
    ax.annotate(text, (x, y), textcoords="offset points", xytext=(-6 if right else 6, dy),
                ha="right" if right else "left", fontsize=8, color=color,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})


def plot_wrench(result: WrenchAnalysis, path: str | Path) -> Path:
    """Paper figure `force_com`: f_c and f_g against r_l, fixed-CoM and critical points marked.

    Args:
        result: from :func:`comshift.analysis.static_wrench.wrench_analysis`.
        path: PNG file to write.
    """
    fig, ax = _figure()
    ax.plot(result.r_l, result.f_c_n, label="$f_c$ (push force)", color="C0", lw=2)
    ax.plot(result.r_l, result.f_g_n, label="$f_g = G_0 r_l$", color="C1", lw=2)
    ax.plot(result.r_l, result.t1_n, label="$T_1 = G_0 (1 - r_l)$", color="C2", lw=1, ls=":")
    f_half = float(planar_push_force(result.t2_n, 0.5 * result.g0_n))
    ax.set_xlim(0.0, 1.0)
    ax.axvline(0.5, color="0.5", ls="--", lw=1)
    ax.plot([0.5], [f_half], "o", color="C0")
    _note(ax, f"fixed CoM $r_l$ = 0.5: $f_c$ = {f_half:.2f} N ({f_half / result.t2_n:.2f} $T_2$)",
          0.5, f_half, dy=8)
    if result.r_l_critical is not None:
        rc = result.r_l_critical
        ax.plot([rc], [0.0], "s", color="C3")
        _note(ax, f"$f_c$ = 0 from $r_l = T_2/G_0$ = {rc:.3f}", rc, 0.0, dy=10, color="C3")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("$r_l = l_1 / (l_1 + l_2)$ [-]")
    ax.set_ylabel("force [N]")
    ax.set_title(f"Planar wrench analysis: $G_0$ = {result.g0_n:g} N, $T_2$ = {result.t2_n:g} N")
    s = result.spacing_m
    top = ax.secondary_xaxis("top", functions=(lambda r: r * s, lambda x: x / s))
    top.set_xlabel(f"$l_1$ [m]  ($l_1 + l_2$ = {s:g} m)")
    ax.legend(loc="center left", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_hf(rows: Sequence[HfRow], path: str | Path) -> Path:
    """Bar chart of h_f per system: the paper's rows and the others (simulated, user) told apart.

    The paper's rows are solid bars with its printed values as markers; rows that are not the
    paper's (no printed value) are hatched, in another colour, right of a separator.

    Args:
        rows: the table rows.
        path: PNG file to write.
    """
    fig, ax = _figure(max(6.4, 1.1 * len(rows)), 4.2)
    x = np.arange(len(rows))
    ours = np.array([r.h_f_paper is None for r in rows])
    h = np.array([r.h_f for r in rows])
    if (~ours).any():
        ax.bar(x[~ours], h[~ours], color="C0",
               label="paper's rows: $h_f = f_p / (9.8\\, m_0 n_t)$ from its columns")
    if ours.any():
        ax.bar(x[ours], h[ours], color="C2", hatch="//", edgecolor="white",
               label="not in the paper (simulated or user rows)")
        first = int(np.flatnonzero(ours)[0])
        if first > 0:
            ax.axvline(first - 0.5, color="0.4", lw=1, ls="--")
    paper = [(i, r.h_f_paper) for i, r in enumerate(rows) if r.h_f_paper is not None]
    if paper:
        ax.plot(*zip(*paper, strict=True), "D", color="C3", label="paper (printed)")
    for i, r in enumerate(rows):
        ax.annotate(f"{r.h_f:.3f}", (i, r.h_f), ha="center", textcoords="offset points",
                    xytext=(0, 3), fontsize=8)
    ax.set_xticks(x, [r.system for r in rows], rotation=20, ha="right", fontsize=8)
    ax.set_xlabel("system")
    ax.set_ylabel("$h_f$ [-]")
    ax.set_ylim(0.0, 1.5 * max(float(h.max(initial=0.0)), 0.1))
    ax.set_title("Force-exertion factor $h_f$")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


#: Short names of the envelope's binding limits (:func:`comshift.analysis.envelope.binding_limits`).
LIMIT_NAMES = {
    "back_thrust_max": "back rotors at their limit",
    "front_thrust_max": "front rotors at their limit",
    "thrust_min": "a rotor at zero thrust",
    "friction_cone": "friction at its cone",
    "tilt_max": "tilt at its maximum",
    "tilt_min": "tilt at its minimum",
    "back_thrust_total": "fixed back-thrust sum",
}


def binding_label(binding: Sequence[str]) -> str:
    """A readable name of a set of binding limits ("no limit binds" for none)."""
    return " + ".join(LIMIT_NAMES.get(b, b) for b in binding) or "no limit binds"


def plot_envelope(env: Envelope, params: PlatformParams, path: str | Path) -> Path:
    """f_max against plate position l, marked by the limit that binds; the tilt below.

    Top: the envelope, each point's marker naming the set of limits every optimum touches
    (:func:`comshift.analysis.envelope.binding_limits`), with the paper's planar formula
    sqrt(T2^2 - (m g r_l)^2) for comparison (T2 the sum of the back rotors' limits,
    r_l = (L - d) / (2 L)), dashed thin over the thick envelope with its largest gap in the
    legend, so either shows where they coincide. Bottom: the optimal back-rotor tilt a [deg]
    with the servo range.

    Args:
        env: from :func:`comshift.analysis.envelope.push_envelope`.
        params: the parameters it was computed for.
        path: PNG file to write.
    """
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax, ax_t = fig.subplots(2, 1, sharex=True, height_ratios=(2.2, 1.0))
    l = env.plate_l_m
    label = "octocopter, " + (f"friction $\\mu$ = {params.contact.friction:g}" if env.friction
                              else "no friction")
    ax.plot(l, env.f_max_n, "-", color="C0", lw=2.4, label=label, zorder=3)
    markers = "osD^v<>ph*"
    groups: dict[tuple[str, ...], list[int]] = {}
    for i, pt in enumerate(env.points):
        if pt.feasible:
            groups.setdefault(pt.binding, []).append(i)
    for k, (binding, idx) in enumerate(groups.items()):
        ax.plot(l[idx], env.f_max_n[idx], markers[k % len(markers)], color=f"C{k + 2}", ms=6,
                ls="none", label=f"binding: {binding_label(binding)}")
        ax_t.plot(l[idx], np.degrees([env.points[i].tilt_rad for i in idx]),
                  markers[k % len(markers)], color=f"C{k + 2}", ms=5, ls="none")
    bad = [i for i, pt in enumerate(env.points) if not pt.feasible]
    if bad:
        ax.plot(l[bad], np.zeros(len(bad)), "x", color="C3", ms=8, ls="none",
                label="no equilibrium (infeasible)")
    if env.back_thrust_max_n is not None:
        t2 = env.back_thrust_max_n
        fine = np.linspace(float(l.min()), float(l.max()), 200)
        gap = np.abs(np.asarray(env.f_max_n, float) - planar_envelope(params, l, t2))
        gap = gap[np.isfinite(gap)]
        near = f"; within {gap.max():.2g} N of the octocopter's" if gap.size else ""
        # thin and on top of the thick octocopter curve: where they agree both stay visible
        ax.plot(fine, planar_envelope(params, fine, t2), "--", color="C1", lw=1.0, zorder=4,
                dashes=(4, 3), label=f"planar (paper), $T_2$ = {t2:.4g} N{near}")
    ax.set_ylabel("largest steady push force $f_{max}$ [N]")
    ax.set_title(f"Push-force envelope: {params.name}, {params.thrust_max_n:.3g} N per rotor")
    finite = [float(f) for f in env.f_max_n if np.isfinite(f)]
    top = max([*finite, env.back_thrust_max_n or 0.0], default=0.0)
    ax.set_ylim(0.0, 1.45 * top if top > 0 else 1.0)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    tilt = np.degrees([pt.tilt_rad for pt in env.points])
    ax_t.plot(l, tilt, "-", color="0.4", lw=1)
    lo, hi = params.tilt.min_deg, params.tilt.max_deg
    ax_t.axhline(hi, color="C3", lw=0.8, ls=":")
    ax_t.annotate(f"servo limit {hi:g} deg", (float(l.max()), hi), textcoords="offset points",
                  xytext=(0, 6), fontsize=7, va="bottom", ha="right", color="C3")
    ok = tilt[np.isfinite(tilt)]
    span = (min(0.0, float(ok.min(initial=0.0))) - 5.0, max(float(ok.max(initial=0.0)), hi) + 18.0)
    ax_t.set_ylim(max(span[0], lo - 5.0), span[1])
    ax_t.set_ylabel("optimal tilt $a$ [deg]")
    ax_t.set_xlabel("plate position $l$ [m]")
    ax_t.grid(alpha=0.3)
    return _save(fig, path)
