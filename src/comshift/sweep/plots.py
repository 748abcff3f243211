"""Figures of a sweep: heat maps over two axes and line plots over one.

``map.png``: the steady push force (mean over the runs of a cell that reached the steady phase)
and the outcome (the verdict; where a cell holds several runs, the most common verdict of those
that were not stable, with their count) over two axes, plus the success rate (stable runs / runs)
when cells hold several runs. Other axes are pooled. When the axes
are the ``plate`` and ``dp`` aliases and the platform is the same in every run, the static
envelope (:func:`comshift.analysis.envelope.push_envelope`, frictionless) is drawn as the depth
dp* = f_max(l) / K_x at which the impedance law's steady force K_x dp reaches it.

``lines.png``: the force and the success rate against one axis, a curve per value of the other
heat-map axis. No pyplot state is touched: each figure has its own Agg canvas.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from comshift.errors import ComshiftInputError
from comshift.sweep.spec import SweepDef
from comshift.sweep.verdict import COLORS, VERDICTS, modal_verdict

F64 = np.ndarray


def pick_keys(defn: SweepDef, x: str | None, y: str | None,
              line: str | None) -> tuple[str | None, str | None, str | None]:
    """The axes of the heat map and of the line plot (defaults: first two axes, the study's).

    Raises:
        ComshiftInputError: a name that is not an axis of the sweep.
    """
    names = defn.names
    for opt, v in (("--x", x), ("--y", y), ("--line", line)):
        if v is not None and v not in names:
            raise ComshiftInputError(
                f"{opt} {v}: not a varied key of this sweep ({', '.join(names) or 'none'})"
            )
    x = x or defn.plot.get("x") or (names[0] if names else None)
    y = y or defn.plot.get("y") or next((n for n in names if n != x), None)
    line = line or defn.plot.get("line") or x
    if x == y:
        y = None
    return x, y, line


def grid(table: pd.DataFrame, x: str, y: str) -> dict[str, Any]:
    """Per (x, y) cell: mean force, success rate, modal verdict, runs (other axes pooled).

    ``failure`` is the most common verdict among the cell's runs that were not stable
    (``stable`` where all were).
    """
    xs = sorted(table[x].dropna().unique())
    ys = sorted(table[y].dropna().unique())
    shape = (len(ys), len(xs))
    force, success = np.full(shape, np.nan), np.full(shape, np.nan)
    n, n_ok = np.zeros(shape, int), np.zeros(shape, int)
    verdict = np.full(shape, "", dtype=object)
    failure = np.full(shape, "", dtype=object)
    for (vx, vy), g in table.groupby([x, y]):
        i, j = ys.index(vy), xs.index(vx)
        f = g["f_steady_N"].to_numpy(dtype=float)
        f = f[np.isfinite(f)]
        force[i, j] = f.mean() if f.size else np.nan
        n[i, j], n_ok[i, j] = len(g), int(g["stable"].sum())
        success[i, j] = n_ok[i, j] / n[i, j]
        verdict[i, j] = modal_verdict(list(g["verdict"]))
        bad = [v for v in g["verdict"] if v != "stable"]
        failure[i, j] = modal_verdict(bad) if bad else "stable"
    return {"xs": xs, "ys": ys, "force": force, "success": success, "n": n, "n_ok": n_ok,
            "verdict": verdict, "failure": failure}


def envelope_depths(defn: SweepDef, plate_l_m: Sequence[float]) -> tuple[F64, F64] | None:
    """(f_max [N], dp* = f_max / K_x [m]) of the static envelope at the plate positions.

    None when an axis or draw changes the platform (then no single envelope applies).
    """
    from comshift.analysis.envelope import push_envelope
    from comshift.scenarios.keys import is_param_key
    from comshift.scenarios.load import load_scenario
    from comshift.sim.setup import resolve

    varied = [a.key for a in defn.axes if a.name not in ("plate", "dp")]
    varied += [d.key for d in defn.draws]
    if any(is_param_key(k) for k in varied):
        return None
    setup = resolve(load_scenario(defn.scenario), params_file=defn.params_file, sets=defn.sets,
                    engine=defn.engine)
    env = push_envelope(setup.plant_params, plate_l_m=list(plate_l_m))
    f = np.array([p.f_max_n for p in env.points], dtype=float)
    return f, f / setup.controller_params.control.K_p[0]


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _ticks(ax: Any, xs: Sequence[Any], ys: Sequence[Any], x: str, y: str) -> None:
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)


def _value_to_index(values: Sequence[float], v: F64) -> F64:
    """Axis values to fractional cell indices (linear between cells)."""
    return np.interp(v, np.asarray(values, dtype=float), np.arange(len(values)),
                     left=np.nan, right=np.nan)


def _overlay(ax: Any, g: dict[str, Any], env: tuple[F64, F64] | None) -> str | None:
    """Draw dp* over the map; returns a note when it lies outside the dp range."""
    if env is None:
        return None
    ys = np.asarray(g["ys"], dtype=float)
    dp_star = env[1]
    jy = np.interp(dp_star, ys, np.arange(len(ys)))
    inside = (dp_star >= ys.min()) & (dp_star <= ys.max())
    if inside.any():
        ax.plot(np.arange(len(g["xs"]))[inside], jy[inside], "w--", lw=2,
                label="static envelope: $f_{max}(l)/K_x$")
        return None
    return f"static envelope f_max/K_x = {dp_star.min():.2f}..{dp_star.max():.2f} m: off the map"


def plot_map(table: pd.DataFrame, defn: SweepDef, x: str, y: str, path: Path) -> Path:
    """The force and outcome heat maps over ``x`` and ``y`` (module docstring)."""
    g = grid(table, x, y)
    xs, ys = g["xs"], g["ys"]
    multi = bool((g["n"] > 1).any())
    env = None
    if {x, y} == {"plate", "dp"} and x == "plate":
        try:
            env = envelope_depths(defn, [float(v) for v in xs])
        except Exception:  # the figure does not depend on it
            env = None
    ncols = 3 if multi else 2
    fig = Figure(figsize=(5.6 * ncols, 0.3 * len(ys) + 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols)
    # force
    ax = axes[0]
    im = ax.imshow(np.ma.masked_invalid(g["force"]), origin="lower", cmap="viridis",
                   aspect="auto")
    ax.set_facecolor("#cccccc")
    fig.colorbar(im, ax=ax, label="steady push force [N]")
    fmax = np.nanmax(g["force"]) if np.isfinite(g["force"]).any() else 1.0
    for (i, j), v in np.ndenumerate(g["force"]):
        if math.isfinite(v):
            ax.text(j, i, f"{v:.1f}", ha="center", va="center", fontsize=7,
                    color="white" if v < 0.6 * fmax else "black")
    _ticks(ax, xs, ys, x, y)
    note = _overlay(ax, g, env)
    title = f"steady push force ('{defn.steady_phase}' phase)"
    if env is not None and note is None:
        title += "\ndashed: static envelope $f_{max}(l)/K_x$ (no friction)"
    ax.set_title(title, fontsize=10)
    # outcome: the verdict of single runs; the most common failure where cells hold several
    ax = axes[1]
    shown = g["failure"] if multi else g["verdict"]
    codes = np.vectorize(lambda v: VERDICTS.index(v) if v in VERDICTS else np.nan,
                         otypes=[float])(shown)
    ax.imshow(np.ma.masked_invalid(codes), origin="lower", aspect="auto",
              cmap=ListedColormap([COLORS[v] for v in VERDICTS]), vmin=-0.5,
              vmax=len(VERDICTS) - 0.5)
    if multi:
        for (i, j), k in np.ndenumerate(g["n"]):
            if k:
                ax.text(j, i, f"{k - g['n_ok'][i, j]}/{k}", ha="center", va="center",
                        fontsize=7, color="white")
    present = [v for v in VERDICTS if (shown == v).any()]
    ax.legend(handles=[Patch(color=COLORS[v], label=v) for v in present], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    _ticks(ax, xs, ys, x, y)
    ax.set_title("most common failure (not stable / runs)" if multi else "outcome (verdict)",
                 fontsize=10)
    _overlay(ax, g, env)
    if multi:
        ax = axes[2]
        im = ax.imshow(g["success"], origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        fig.colorbar(im, ax=ax, label="success rate (stable runs / runs)")
        for (i, j), v in np.ndenumerate(g["success"]):
            if math.isfinite(v):
                ax.text(j, i, f"{100 * v:.0f}%", ha="center", va="center", fontsize=7)
        _ticks(ax, xs, ys, x, y)
        ax.set_title("success rate per cell", fontsize=10)
    pooled = [n for n in defn.names if n not in (x, y)]
    sub = defn.title or f"sweep of {Path(defn.scenario).stem} on {defn.engine}"
    extra = [f"pooled over {', '.join(pooled)}"] if pooled else []
    if defn.draws:
        extra.append("drawn per run: " + ", ".join(d.text for d in defn.draws))
    if note:
        extra.append(note)
    fig.suptitle(sub + ("\n" + "; ".join(extra) if extra else ""), fontsize=10)
    fig.savefig(path, dpi=120)
    return path


def plot_lines(table: pd.DataFrame, defn: SweepDef, key: str, hue: str | None,
               path: Path) -> Path:
    """Force and success rate against ``key``, one curve per value of ``hue``.

    Against ``dp`` with a fixed platform, the impedance law's steady force K_x dp is drawn, and
    with ``plate`` as ``hue`` the static envelope f_max(l) of each plate position (where it lies
    near the forces shown).
    """
    fig = Figure(figsize=(7.0, 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(2, 1, sharex=True)
    groups = [(None, table)] if hue is None else list(table.groupby(hue, sort=True))
    cmap = colormaps["viridis"]
    refs = None
    if key == "dp":
        plates = [float(v) for v, _ in groups] if hue == "plate" else [0.0]
        try:
            refs = envelope_depths(defn, plates)
        except Exception:  # the figure does not depend on it
            refs = None
    f_top = float(np.nanmax(table["f_steady_N"])) if table["f_steady_N"].notna().any() else 1.0
    for k, (hv, g) in enumerate(groups):
        color = cmap(k / max(len(groups) - 1, 1))
        xs, mean, std, succ, verd = [], [], [], [], []
        for xv, gg in g.groupby(key, sort=True):
            f = gg["f_steady_N"].to_numpy(dtype=float)
            f = f[np.isfinite(f)]
            xs.append(float(xv))
            mean.append(f.mean() if f.size else np.nan)
            std.append(f.std() if f.size > 1 else 0.0)
            succ.append(float(gg["stable"].mean()))
            verd.append(modal_verdict(list(gg["verdict"])))
        label = None if hue is None else f"{hue} = {_fmt(hv)}"
        a1.errorbar(xs, mean, yerr=std, color=color, label=label, capsize=2, lw=1.2)
        a1.scatter(xs, mean, c=[COLORS.get(v, "#000") for v in verd], edgecolors=[color],
                   s=36, zorder=3)
        a2.plot(xs, succ, "o-", color=color, label=label, ms=4)
        if refs is not None and hue == "plate" and refs[0][k] < 1.3 * f_top:
            a1.axhline(refs[0][k], color=color, ls=":", lw=1)
    if refs is not None:
        k_x = float(refs[0][0] / refs[1][0])
        dps = np.array(sorted(table[key].dropna().unique()), dtype=float)
        a1.plot(dps, k_x * dps, "k--", lw=0.8, label=f"$K_x$ dp ($K_x$ = {k_x:g} N/m)")
        if hue == "plate" and (refs[0] < 1.3 * f_top).any():
            a1.plot([], [], "k:", lw=1, label="static envelope $f_{max}(l)$")
    a1.set_ylabel("steady push force [N]")
    a1.set_title(f"'{defn.steady_phase}' phase; marker colour: most common verdict")
    a2.set_ylabel("success rate")
    a2.set_ylim(-0.05, 1.05)
    a2.set_xlabel(key)
    if hue is not None or refs is not None:
        a1.legend(fontsize=7, ncols=2)
    present = [v for v in VERDICTS if (table["verdict"] == v).any()]
    a2.legend(handles=[Patch(color=COLORS[v], label=v) for v in present], fontsize=7,
              loc="lower left")
    fig.suptitle(defn.title or f"sweep of {Path(defn.scenario).stem} on {defn.engine}",
                 fontsize=10)
    fig.savefig(path, dpi=120)
    return path


def make_plots(table: pd.DataFrame, cells: pd.DataFrame, defn: SweepDef, out: Path,
               x: str | None = None, y: str | None = None,
               line: str | None = None) -> list[Path]:
    """Write ``map.png`` (two or more axes) and ``lines.png`` into ``out``; returns the paths."""
    del cells  # the plots aggregate the table themselves (other axes pooled)
    x, y, line = pick_keys(defn, x, y, line)
    files = []
    if x is not None and y is not None:
        files.append(plot_map(table, defn, x, y, Path(out) / "map.png"))
    if line is not None:
        hue = y if line == x else x if line == y else None
        files.append(plot_lines(table, defn, line, hue, Path(out) / "lines.png"))
    return files
