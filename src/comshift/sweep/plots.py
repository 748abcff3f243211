"""Figures of a sweep: heat maps over two axes and line plots over one.

``map.png``: the steady push force (mean over the runs of a cell that reached the steady phase;
only cells whose most common verdict is ``stable`` are coloured by the force's colour map, the
others are grey and hatched, so a failure never looks like a strong push) and the outcome (the
verdict; where a cell holds several runs, the most common verdict of those that were not stable,
with their count) over two axes, plus the success rate (stable runs / runs) when cells hold several
runs. Other axes are pooled. When the axes are the ``plate`` and ``dp`` aliases and the platform is
the same in every run, the static envelope (:func:`comshift.analysis.envelope.push_envelope`,
with the runs' friction where it is fixed, frictionless where it varies) is drawn as the depth
dp* = f_max(l) (1 / K_x + 1 / k) at which the impedance law's steady force
K_x dp / (1 + K_x / k) (:mod:`comshift.model.push`) reaches it.

``lines.png``: the force and the success rate against one axis, a curve per value of the other
heat-map axis; the success rate is drawn as markers joined by steps that change only at measured
values (no diagonals, no edge at a value that was never run), never offset off its value. Axis
labels carry units (:func:`axis_label`), titles
name the platform. Cell numbers are black or white by the cell colour's luminance. No pyplot state
is touched: each figure has its own Agg canvas. Both files are written atomically
(:func:`comshift.sim.summary.atomic_write`): a failure while saving leaves the old file whole.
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
from matplotlib.patches import Patch, Rectangle

from comshift.errors import ComshiftInputError
from comshift.model.push import push_stiffnesses, set_point_depth_m
from comshift.sim.summary import atomic_write
from comshift.sweep.spec import SweepDef
from comshift.sweep.verdict import COLORS, VERDICTS, modal_verdict

F64 = np.ndarray
#: Verdicts written in the outcome map's cells.
SHORT = {"stable": "ok", "unsteady": "unst", "creeping": "creep", "violent_impact": "hit",
         "saturating": "sat.", "contact_lost": "lost", "saturated": "SAT", "flipped": "flip",
         "failed": "fail", "error": "err"}

#: Face colour of cells that are not coloured by the force (their verdict is not stable).
NOT_ON_SCALE = "#d9d9d9"
#: Relative luminance above which a cell's number is black, else white: where the two contrast
#: ratios (L + 0.05) / 0.05 and 1.05 / (L + 0.05) are equal (WCAG 2), so either is at least 4.58.
LUMINANCE_BLACK_TEXT = 0.179
_SUFFIX_UNITS = (("_n_m", "N/m"), ("_ns_m", "N s/m"), ("_rad_s", "rad/s"), ("_m_s", "m/s"),
                 ("_deg", "deg"), ("_rad", "rad"), ("_kg", "kg"), ("_s", "s"), ("_m", "m"),
                 ("_n", "N"), ("_hz", "Hz"))


def relative_luminance(rgba: Sequence[float]) -> float:
    """WCAG relative luminance [-] of an sRGB colour with components in [0, 1]."""
    lin = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in rgba[:3]]
    return 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2]


def text_color(rgba: Sequence[float]) -> str:
    """Black or white, whichever reads better on a cell of colour ``rgba``."""
    return "black" if relative_luminance(rgba) > LUMINANCE_BLACK_TEXT else "white"


def _param_unit(key: str) -> str | None:
    """Unit of a parameter key (``params.rotor.omega_max_rad_s``, ``controller.control.K_p.0``)."""
    from comshift.params.schema import PlatformParams

    head, _, rest = key.partition(".")
    if head not in ("params", "plant", "controller"):
        return None
    model: Any = PlatformParams
    for part in rest.split("."):
        info = getattr(model, "model_fields", {}).get(part)
        if info is None:
            return None
        if not hasattr(info.annotation, "model_fields"):  # a leaf (a vector's index may follow)
            extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
            return str(extra["unit"]) if "unit" in extra else None
        model = info.annotation
    return None


def axis_label(name: str, key: str | None = None) -> str:
    """A label with the unit in brackets for a sweep axis called ``name`` (key ``key``).

    Aliases take the text of their help (``plate position l [m]``); parameter keys the unit of
    the parameter schema; other keys the unit their name ends in (``_m``, ``_s``, ``_n_m``, ...);
    else ``[-]``.
    """
    from comshift.scenarios.keys import ALIASES

    alias = ALIASES.get(name)
    if alias is not None and "[" in alias.help:
        return alias.help[: alias.help.index("]") + 1]
    for k in (key, name):
        if k:
            unit = _param_unit(k)
            if unit:
                return f"{name} [{unit}]"
    low = (key or name).lower()
    for suffix, unit in _SUFFIX_UNITS:
        if low.endswith(suffix):
            return f"{name} [{unit}]"
    return f"{name} [-]"


def _unit(label: str) -> str:
    """The unit in a label's brackets ("" for [-])."""
    u = label[label.rindex("[") + 1:-1] if label.endswith("]") and "[" in label else ""
    return "" if u == "-" else u


def platform_name(defn: SweepDef) -> str | None:
    """The plant's parameter-set name of the sweep's runs (None if it cannot be resolved)."""
    from comshift.scenarios.load import load_scenario
    from comshift.sim.setup import resolve

    try:
        setup = resolve(load_scenario(defn.scenario), params_file=defn.params_file,
                        sets=defn.sets, engine=defn.engine)
    except Exception:  # the figure does not depend on it
        return None
    return setup.plant_params.name


def _title(defn: SweepDef) -> str:
    """The sweep's title, naming the platform and the fixed settings."""
    head = defn.title or f"sweep of {Path(defn.scenario).stem} on {defn.engine}"
    name = platform_name(defn)
    bits = [f"platform {name}" if name else "platform: see sweep.json"]
    if defn.params_file:
        bits[0] += f" ({Path(defn.params_file).name})"
    if defn.set_texts:
        bits.append("set " + ", ".join(defn.set_texts))
    bits.append(f"engine {defn.engine}")
    return f"{head}\n" + "; ".join(bits)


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

    ``force`` is the mean over the cell's runs that reached the steady phase, ``force_stable``
    over its stable runs only. ``failure`` is the most common verdict among the cell's runs that
    were not stable (``stable`` where all were).
    """
    xs = sorted(table[x].dropna().unique())
    ys = sorted(table[y].dropna().unique())
    shape = (len(ys), len(xs))
    force, success = np.full(shape, np.nan), np.full(shape, np.nan)
    force_stable = np.full(shape, np.nan)
    n, n_ok = np.zeros(shape, int), np.zeros(shape, int)
    verdict = np.full(shape, "", dtype=object)
    failure = np.full(shape, "", dtype=object)
    for (vx, vy), g in table.groupby([x, y]):
        i, j = ys.index(vy), xs.index(vx)
        f = g["f_steady_N"].to_numpy(dtype=float)
        f = f[np.isfinite(f)]
        force[i, j] = f.mean() if f.size else np.nan
        fs = g.loc[g["stable"].astype(bool), "f_steady_N"].to_numpy(dtype=float)
        fs = fs[np.isfinite(fs)]
        force_stable[i, j] = fs.mean() if fs.size else np.nan
        n[i, j], n_ok[i, j] = len(g), int(g["stable"].sum())
        success[i, j] = n_ok[i, j] / n[i, j]
        verdict[i, j] = modal_verdict(list(g["verdict"]))
        bad = [v for v in g["verdict"] if v != "stable"]
        failure[i, j] = modal_verdict(bad) if bad else "stable"
    return {"xs": xs, "ys": ys, "force": force, "force_stable": force_stable,
            "success": success, "n": n, "n_ok": n_ok,
            "verdict": verdict, "failure": failure}


def envelope_depths(defn: SweepDef, plate_l_m: Sequence[float]) -> tuple[F64, F64, str] | None:
    """(f_max [N], dp* [m], label) of the static envelope at the plate positions.

    dp* = f_max (1 / K_x + 1 / k) is the set-point depth whose steady force reaches f_max, the
    impedance spring K_x and the foam k in series (:func:`comshift.model.push.set_point_depth_m`;
    k the run's wall, ``wall.stiffness_n_m`` or the plant's ``contact.stiffness_n_m``). With the
    runs' friction mu > 0 (``wall.friction`` or ``contact.friction``, fixed) the envelope holds
    |f_t| <= mu f_n; where the friction is varied or drawn it is the frictionless one, a lower
    bound of every run's (friction only adds a tangential reaction), and the label says so.

    None when an axis or draw changes the platform or the wall's stiffness (then no single
    envelope applies).
    """
    from comshift.analysis.envelope import push_envelope
    from comshift.scenarios.keys import is_param_key
    from comshift.scenarios.load import load_scenario
    from comshift.sim.setup import resolve

    varied = [a.key for a in defn.axes if a.name not in ("plate", "dp")]
    varied += [d.key for d in defn.draws]
    friction_varies = any(k == "wall.friction" or k.endswith("contact.friction") for k in varied)
    if any((is_param_key(k) and not k.endswith("contact.friction"))
           or k == "wall.stiffness_n_m" for k in varied):
        return None
    setup = resolve(load_scenario(defn.scenario), params_file=defn.params_file, sets=defn.sets,
                    engine=defn.engine)
    pp = setup.plant_params
    mu = setup.scenario.wall.friction
    mu = pp.contact.friction if mu is None else mu
    if friction_varies or mu <= 0:
        env = push_envelope(pp, plate_l_m=list(plate_l_m))
        label = ("static envelope, no friction (a lower bound: the runs' friction varies)"
                 if friction_varies else "static envelope (no friction, as the runs)")
    else:
        pp_mu = pp.model_copy(update={"contact": pp.contact.model_copy(update={"friction": mu})})
        env = push_envelope(pp_mu, friction=True, plate_l_m=list(plate_l_m))
        label = f"static envelope with the runs' friction mu = {mu:g}"
    f = np.array([p.f_max_n for p in env.points], dtype=float)
    k_x, k_foam = push_stiffnesses(setup.controller_params, pp,
                                   setup.scenario.wall.stiffness_n_m)
    return f, set_point_depth_m(f, k_x, k_foam), label


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _ticks(ax: Any, xs: Sequence[Any], ys: Sequence[Any], x: str, y: str) -> None:
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)


def _keys(defn: SweepDef) -> dict[str, str]:
    return {a.name: a.key for a in defn.axes}


def _value_to_index(values: Sequence[float], v: F64) -> F64:
    """Axis values to fractional cell indices (linear between cells)."""
    return np.interp(v, np.asarray(values, dtype=float), np.arange(len(values)),
                     left=np.nan, right=np.nan)


def _overlay(ax: Any, g: dict[str, Any], env: tuple[F64, F64, str] | None) -> str | None:
    """Draw dp* over the map, only within its cells; returns a note when it lies off the map."""
    if env is None:
        return None
    ys = np.asarray(g["ys"], dtype=float)
    dp_star = env[1]
    jy = np.interp(dp_star, ys, np.arange(len(ys)))
    inside = (dp_star >= ys.min()) & (dp_star <= ys.max())
    if inside.any():
        lims = ax.get_xlim(), ax.get_ylim()
        jx = np.arange(len(g["xs"]), dtype=float)
        line = np.where(inside, jy, np.nan)  # a gap where it leaves the map, never an edge
        ax.plot(jx, line, "w--", lw=2, label=f"{env[2]}: $f_{{max}}(l)(1/K_x + 1/k)$")
        ax.set_xlim(*lims[0])
        ax.set_ylim(*lims[1])
        return None
    lo, hi = f"{dp_star.min():.2f}", f"{dp_star.max():.2f}"
    return f"{env[2]}: dp* = {lo if lo == hi else lo + '..' + hi} m, off the map"


def _cell_texts(ax: Any, im: Any, values: F64, fmt: Any, fontsize: float = 7) -> None:
    """Write fmt(v) on each finite cell, black or white by the cell's rendered colour."""
    for (i, j), v in np.ndenumerate(values):
        if math.isfinite(v):
            ax.text(j, i, fmt(v), ha="center", va="center", fontsize=fontsize,
                    color=text_color(im.cmap(im.norm(v))))


def plot_map(table: pd.DataFrame, defn: SweepDef, x: str, y: str, path: Path) -> Path:
    """The force and outcome heat maps over ``x`` and ``y`` (module docstring)."""
    g = grid(table, x, y)
    xs, ys = g["xs"], g["ys"]
    keys = _keys(defn)
    xl, yl = axis_label(x, keys.get(x)), axis_label(y, keys.get(y))
    multi = bool((g["n"] > 1).any())
    env = None
    if {x, y} == {"plate", "dp"} and x == "plate":
        try:
            env = envelope_depths(defn, [float(v) for v in xs])
        except Exception:  # the figure does not depend on it
            env = None
    ncols = 3 if multi else 2
    fig = Figure(figsize=(5.6 * ncols, 0.3 * len(ys) + 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, ncols)
    # force: only cells whose most common verdict is stable are on the colour scale
    ax = axes[0]
    on_scale = (g["verdict"] == "stable") & np.isfinite(g["force_stable"])
    shown_f = np.where(on_scale, g["force_stable"], np.nan)
    vals = shown_f[np.isfinite(shown_f)]
    vmin, vmax = (float(vals.min()), float(vals.max())) if vals.size else (0.0, 1.0)
    ax.set_facecolor(NOT_ON_SCALE)
    im = ax.imshow(np.ma.masked_invalid(shown_f), origin="lower", cmap="viridis",
                   aspect="auto", vmin=vmin, vmax=vmax if vmax > vmin else vmin + 1.0)
    off = ~on_scale & (g["n"] > 0)
    for i, j in zip(*np.nonzero(off), strict=True):
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor=NOT_ON_SCALE,
                               edgecolor="#8c8c8c", hatch="///", lw=0))
        v, verdict = g["force"][i, j], g["verdict"][i, j]
        txt = verdict if not math.isfinite(v) else f"{v:.1f}\n{verdict}"
        ax.text(j, i, txt, ha="center", va="center", fontsize=6, color="black",
                bbox={"boxstyle": "round,pad=0.1", "fc": NOT_ON_SCALE, "ec": "none"})
    fig.colorbar(im, ax=ax, label="steady push force of the stable runs [N]")
    _cell_texts(ax, im, shown_f, lambda v: f"{v:.1f}")
    partly = on_scale & (g["n_ok"] < g["n"])
    for i, j in zip(*np.nonzero(partly), strict=True):  # stable mostly, not always
        ax.text(j, i - 0.32, f"{g['n_ok'][i, j]}/{g['n'][i, j]} stable", ha="center",
                va="center", fontsize=5.5, color=text_color(im.cmap(im.norm(shown_f[i, j]))))
    _ticks(ax, xs, ys, xl, yl)
    note = _overlay(ax, g, env)
    title = f"steady push force ('{defn.steady_phase}' phase)"
    if off.any():
        title += "\ngrey, hatched: not stable (force and verdict written)"
    if env is not None and note is None:
        title += f"\ndashed: {env[2]}"
    ax.set_title(title, fontsize=10)
    # outcome: the verdict of single runs; the most common failure where cells hold several
    ax = axes[1]
    shown = g["failure"] if multi else g["verdict"]
    codes = np.vectorize(lambda v: VERDICTS.index(v) if v in VERDICTS else np.nan,
                         otypes=[float])(shown)
    im_v = ax.imshow(np.ma.masked_invalid(codes), origin="lower", aspect="auto",
                     cmap=ListedColormap([COLORS[v] for v in VERDICTS]), vmin=-0.5,
                     vmax=len(VERDICTS) - 0.5)
    for (i, j), k in np.ndenumerate(g["n"]):
        if k and math.isfinite(codes[i, j]):
            txt = f"{k - g['n_ok'][i, j]}/{k}" if multi else SHORT.get(shown[i, j], shown[i, j])
            ax.text(j, i, txt, ha="center", va="center", fontsize=7,
                    color=text_color(im_v.cmap(im_v.norm(codes[i, j]))))
    present = [v for v in VERDICTS if (shown == v).any()]
    ax.legend(handles=[Patch(color=COLORS[v], label=v) for v in present], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    _ticks(ax, xs, ys, xl, yl)
    same = f": every cell {present[0]}" if len(present) == 1 else ""
    ax.set_title(("most common failure (not stable / runs)" if multi else "outcome (verdict)")
                 + same, fontsize=10)
    _overlay(ax, g, env)
    if multi:
        ax = axes[2]
        im = ax.imshow(g["success"], origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        fig.colorbar(im, ax=ax, label="success rate, stable runs / runs [-]")
        _cell_texts(ax, im, g["success"], lambda v: f"{100 * v:.0f}%")
        _ticks(ax, xs, ys, xl, yl)
        ax.set_title("success rate per cell", fontsize=10)
    pooled = [n for n in defn.names if n not in (x, y)]
    extra = [f"pooled over {', '.join(pooled)}"] if pooled else []
    if defn.draws:
        extra.append("drawn per run: " + ", ".join(d.text for d in defn.draws))
    if note:
        extra.append(note)
    fig.suptitle(_title(defn) + ("\n" + "; ".join(extra) if extra else ""), fontsize=10)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    return path


def _steps(ax: Any, xs: Sequence[float], ys: Sequence[float], **kw: Any) -> None:
    """Markers at the measured points, joined by steps that change only at measured points.

    Each value holds up to the next measured value (``where="post"``), so no edge is drawn at
    a value that was never run; no point is moved off its value.
    """
    ax.step(xs, ys, where="post", lw=1.0, alpha=0.8, color=kw.get("color"))
    ax.plot(xs, ys, ls="none", **kw)


#: Marker shapes of the success-rate curves (several curves at one rate stay apart).
MARKERS = ("o", "s", "D", "^", "v", "P", "X", "*")


def plot_lines(table: pd.DataFrame, defn: SweepDef, key: str, hue: str | None,
               path: Path) -> Path:
    """Force and success rate against ``key``, one curve per value of ``hue``.

    Against ``dp`` with a fixed platform, the static push force K_x dp / (1 + K_x / k) is drawn,
    and with ``plate`` as ``hue`` the static envelope f_max(l) of each plate position (where it
    lies near the forces shown). A force marker's colour is the cell's verdict: ``stable`` only
    where every run of it was, else its most common failure, with the count of runs that were
    not stable beside it. The success rate is drawn at its measured values only: markers (one
    shape and size per curve, so equal rates stay visible as nested rings) joined by steps
    that change at measured points. Both legends stand right of the panels, off the data.
    """
    keys = _keys(defn)
    fig = Figure(figsize=(9.0, 6.6), layout="constrained")
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(2, 1, sharex=True, height_ratios=(1.6, 1.0))
    groups = [(None, table)] if hue is None else list(table.groupby(hue, sort=True))
    cmap = colormaps["viridis"]
    hue_unit = _unit(axis_label(hue, keys.get(hue))) if hue is not None else ""
    refs = None
    if key == "dp":
        plates = [float(v) for v, _ in groups] if hue == "plate" else [0.0]
        try:
            refs = envelope_depths(defn, plates)
        except Exception:  # the figure does not depend on it
            refs = None
    f_top = float(np.nanmax(table["f_steady_N"])) if table["f_steady_N"].notna().any() else 1.0
    single = bool((table.groupby([c for c in (hue, key) if c is not None]).size() == 1).all())
    for k, (hv, g) in enumerate(groups):
        color = cmap(k / max(len(groups) - 1, 1))
        xs, mean, std, succ, verd, bad = [], [], [], [], [], []
        for xv, gg in g.groupby(key, sort=True):
            f = gg["f_steady_N"].to_numpy(dtype=float)
            f = f[np.isfinite(f)]
            xs.append(float(xv))
            mean.append(f.mean() if f.size else np.nan)
            std.append(f.std() if f.size > 1 else 0.0)
            succ.append(float(gg["stable"].mean()))
            failed = [v for v in gg["verdict"] if v != "stable"]
            verd.append(modal_verdict(failed) if failed else "stable")
            bad.append((len(failed), len(gg)))
        label = None if hue is None else f"{hue} = {_fmt(hv)} {hue_unit}".rstrip()
        a1.errorbar(xs, mean, yerr=std, color=color, label=label, capsize=2, lw=1.2)
        a1.scatter(xs, mean, c=[COLORS.get(v, "#000") for v in verd], edgecolors=[color],
                   s=36, zorder=3)
        for xv, fv, (nb, n) in zip(xs, mean, bad, strict=True):
            if nb and n > 1 and math.isfinite(fv):
                a1.annotate(f"{nb}/{n}", (xv, fv), textcoords="offset points", xytext=(5, 4),
                            fontsize=6, color="0.25")
        _steps(a2, xs, succ, color=color, marker=MARKERS[k % len(MARKERS)],
               ms=max(3.0, 9.0 - 1.5 * k), mfc="none", mew=1.3, label=label)
        if refs is not None and hue == "plate" and refs[0][k] < 1.3 * f_top:
            a1.axhline(refs[0][k], color=color, ls=":", lw=1)
    if refs is not None:
        k_s = float(refs[0][0] / refs[1][0])  # K_x and the foam in series
        dps = np.array(sorted(table[key].dropna().unique()), dtype=float)
        a1.plot(dps, k_s * dps, "k--", lw=0.8,
                label=f"$K_x$ dp / (1 + $K_x$/k) (= {k_s:.4g} N/m x dp)")
        if hue == "plate" and (refs[0] < 1.3 * f_top).any():
            a1.plot([], [], "k:", lw=1, label=f"$f_{{max}}(l)$, {refs[2]}")
    a1.set_ylabel("steady push force [N]")
    a1.set_title(f"'{defn.steady_phase}' phase; marker colour: the cell's verdict (its most "
                 "common failure, n/N not stable)", fontsize=9)
    a2.set_ylabel("success rate, stable / runs [-]")
    a2.set_ylim(-0.06, 1.06)
    a2.set_yticks([0.0, 0.25, 0.5, 0.75, 1.0])
    a2.set_xlabel(axis_label(key, keys.get(key)))
    if single:
        a2.set_title("one run per point: 0 (not stable) or 1 (stable)", loc="right",
                     fontsize=7, color="0.4")
    if a1.get_legend_handles_labels()[0]:
        a1.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    present = [v for v in VERDICTS if (table["verdict"] == v).any()]
    a2.legend(handles=[Patch(color=COLORS[v], label=v) for v in present], fontsize=7,
              loc="upper left", bbox_to_anchor=(1.01, 1.0), title="marker colour (force panel)",
              title_fontsize=7, frameon=False)
    fig.suptitle(_title(defn), fontsize=10)
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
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
