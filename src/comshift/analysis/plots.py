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
    """Write ``fig`` to ``path`` as PNG and return the path."""
    p = Path(path)
    fig.savefig(p, format="png", dpi=120)
    return p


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
    ax.axvline(0.5, color="0.5", ls="--", lw=1)
    ax.plot([0.5], [f_half], "o", color="C0")
    ax.annotate(f"fixed CoM $r_l$ = 0.5: $f_c$ = {f_half:.2f} N ({f_half / result.t2_n:.2f} $T_2$)",
                (0.5, f_half), textcoords="offset points", xytext=(6, 8), fontsize=8)
    if result.r_l_critical is not None:
        rc = result.r_l_critical
        ax.plot([rc], [0.0], "s", color="C3")
        ax.annotate(f"$f_c$ = 0 from $r_l = T_2/G_0$ = {rc:.3f}", (rc, 0.0),
                    textcoords="offset points", xytext=(6, 10), fontsize=8, color="C3")
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("$r_l = l_1 / (l_1 + l_2)$")
    ax.set_ylabel("force [N]")
    ax.set_title(f"Planar wrench analysis: $G_0$ = {result.g0_n:g} N, $T_2$ = {result.t2_n:g} N")
    s = result.spacing_m
    top = ax.secondary_xaxis("top", functions=(lambda r: r * s, lambda x: x / s))
    top.set_xlabel(f"$l_1$ [m]  ($l_1 + l_2$ = {s:g} m)")
    ax.legend(loc="center left", fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_hf(rows: Sequence[HfRow], path: str | Path) -> Path:
    """Bar chart of h_f per system, with the paper's printed values as markers.

    Args:
        rows: the table rows.
        path: PNG file to write.
    """
    fig, ax = _figure(max(6.4, 1.1 * len(rows)), 4.2)
    x = np.arange(len(rows))
    ax.bar(x, [r.h_f for r in rows], color="C0", label="$h_f = f_p / (9.8\\, m_0 n_t)$")
    paper = [(i, r.h_f_paper) for i, r in enumerate(rows) if r.h_f_paper is not None]
    if paper:
        ax.plot(*zip(*paper, strict=True), "D", color="C3", label="paper (printed)")
    for i, r in enumerate(rows):
        ax.annotate(f"{r.h_f:.3f}", (i, r.h_f), ha="center", textcoords="offset points",
                    xytext=(0, 3), fontsize=8)
    ax.set_xticks(x, [r.system for r in rows], rotation=20, ha="right", fontsize=8)
    ax.set_ylabel("$h_f$ [-]")
    ax.set_title("Force-exertion factor $h_f$")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)


def plot_envelope(env: Envelope, params: PlatformParams, path: str | Path) -> Path:
    """f_max against plate position l, with the paper's planar formula dashed for comparison.

    The planar curve is sqrt(T2^2 - (m g r_l)^2) with T2 the sum of the back rotors' limits
    (4 T_max for ideal coaxial rotors) and r_l = (L - d) / (2 L).

    Args:
        env: from :func:`comshift.analysis.envelope.push_envelope`.
        params: the parameters it was computed for.
        path: PNG file to write.
    """
    fig, ax = _figure()
    l = env.plate_l_m
    label = "octocopter, " + (f"friction $\\mu$ = {params.contact.friction:g}" if env.friction
                              else "no friction")
    ax.plot(l, env.f_max_n, "o-", color="C0", ms=3, label=label)
    if env.back_thrust_max_n is not None:
        t2 = env.back_thrust_max_n
        fine = np.linspace(float(l.min()), float(l.max()), 200)
        ax.plot(fine, planar_envelope(params, fine, t2), "--", color="C1",
                label=f"planar (paper), $T_2$ = {t2:.4g} N")
    ax.set_xlabel("plate position $l$ [m]")
    ax.set_ylabel("largest steady push force $f_{max}$ [N]")
    ax.set_title(f"Push-force envelope: {params.name}")
    finite = [float(f) for f in env.f_max_n if np.isfinite(f)]
    top = max([*finite, env.back_thrust_max_n or 0.0], default=0.0)
    ax.set_ylim(0.0, 1.2 * top if top > 0 else 1.0)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    return _save(fig, path)
