"""``figures.png`` of one run: everything a person checks first, from its log and summary.

Six panels over time, the scenario's phases marked: position of O_B and attitude against their set
points, the push force (true, the offline observer's estimate, and the static push
K_x dp / (1 + K_x / k) of the set point's depth) with each contact's impact peak marked, the plate
(true, command, goal and the operational limit), the back-rotor tilt (true and command) and the
per-rotor thrust in N against its limit.

Per-rotor thrust is T_i = k_t,i Omega_i^2 with the thrust coefficients of
:func:`comshift.model.aero.thrust_coefficients` (the lower rotors' coaxial efficiency and pair
factors) and the true speeds of the log; the limit of rotor i is k_t,i
Omega_max^2. Matplotlib is imported only when a figure is drawn (Agg canvas, no pyplot); the labels
are plain text, not mathtext, whose parser costs a few tenths of a second to start.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from comshift.model.aero import aero_config, thrust_ceiling
from comshift.model.push import static_push_force_n
from comshift.model.wrench import IS_LOWER, N_ROTORS, thrust_coefficients
from comshift.params.schema import PlatformParams
from comshift.sim.summary import atomic_write

F64 = NDArray[np.float64]

#: Window after a contact onset in which its impact peak is searched [s].
IMPACT_WINDOW_S = 1.0
#: Width and height of ``figures.png`` [in] (at :data:`DPI`: 1200 x 1000 px).
SIZE_IN = (12.0, 10.0)
DPI = 100
#: Window of the centred moving mean drawn for the (noisy) attitude set points [s].
SET_POINT_MEAN_S = 0.25
#: Samples drawn per line at most (min/max per bin keeps every peak).
MAX_POINTS = 1200
_AXES = "xyz"
_RPY = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class Wall:
    """The wall plane for the set-point depth: a point and the outward normal, in W.

    Attributes:
        p_W0: (3,) a point of the wall's surface in W [m].
        n_W: (3,) outward unit normal in W (-x_W at yaw 0).
    """

    p_W0: tuple[float, float, float]
    n_W: tuple[float, float, float]


def rotor_thrusts_n(omega_rad_s: F64, params: PlatformParams) -> F64:
    """Per-rotor thrusts T_i = k_t,i Omega_i^2 (paper eq. `f_a`'s thrust model).

    Args:
        omega_rad_s: (n_steps, 8) rotor speeds [rad/s], rotors 1..8.
        params: the plant's parameters (k_t and the coaxial efficiency).

    Returns:
        (n_steps, 8) thrusts [N].
    """
    w = np.asarray(omega_rad_s, dtype=float)
    return thrust_coefficients(params) * w * w


def rotor_thrust_limits_n(params: PlatformParams, t_s: F64 | None = None) -> F64:
    """Per-rotor thrust limits s(t) k_t,i Omega_max^2 [N] (lower rotors scaled by their eta).

    s(t) is the battery sag's ceiling (:func:`comshift.model.aero.thrust_ceiling`, 1 without
    sag).

    Args:
        params: the plant's parameters.
        t_s: (n,) times [s], or None for the fresh battery.

    Returns:
        (8,) limits, or (n, 8) at the times ``t_s``.
    """
    fresh = thrust_coefficients(params) * params.rotor.omega_max_rad_s**2
    if t_s is None:
        return fresh
    ac = aero_config(params)
    s = np.array([thrust_ceiling(ac, 0, float(t)) for t in np.asarray(t_s, dtype=float)])
    return s[:, None] * fresh


def set_point_depth_m(log: pd.DataFrame, wall: Wall, tip_x_m: float) -> F64:
    """(n_steps,) depth of the set point's tip inside the wall [m] (dp > 0 inside).

    The tip of the set point is p_WD + (L + L0) b1(yaw_D), b1 = (cos yaw, sin yaw, 0); its depth
    is -(p_tip - p_W0) . n_W (``docs/develop.md``, "Frames": dp = 0 on the surface).

    Args:
        log: the run's log (``p_WD_W_*_m``, ``rpy_WD_yaw_rad``).
        wall: the wall plane.
        tip_x_m: x_B of the tip, L + L0 [m].
    """
    p = log[[f"p_WD_W_{a}_m" for a in _AXES]].to_numpy(dtype=float)
    yaw = log["rpy_WD_yaw_rad"].to_numpy(dtype=float)
    tip = p + tip_x_m * np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    return -(tip - np.asarray(wall.p_W0)) @ np.asarray(wall.n_W)


def impact_peaks(t_s: F64, f_n: F64, in_contact: NDArray[np.bool_],
                 window_s: float = IMPACT_WINDOW_S) -> list[tuple[float, float]]:
    """(time [s], force [N]) of the largest normal force within ``window_s`` of each contact onset.

    A contact onset is a step where ``in_contact`` turns true (or the first step, if it starts
    true).

    Args:
        t_s: (n,) time [s].
        f_n: (n,) normal force [N].
        in_contact: (n,) contact flag.
        window_s: search window after each onset [s].
    """
    c = np.asarray(in_contact, dtype=bool)
    if c.size == 0:
        return []
    onsets = np.flatnonzero(c & ~np.concatenate([[False], c[:-1]]))
    out = []
    for k in onsets:
        seg = slice(k, int(np.searchsorted(t_s, t_s[k] + window_s, side="right")))
        j = k + int(np.nanargmax(f_n[seg]))
        out.append((float(t_s[j]), float(f_n[j])))
    return out


def thin_minmax(t: F64, y: F64, n: int = MAX_POINTS) -> tuple[F64, F64]:
    """At most about n samples of a line: the min and the max of each bin (peaks kept).

    Args:
        t: (m,) abscissa.
        y: (m,) ordinate (NaN allowed).
        n: samples kept at most (about).

    Returns:
        The kept samples of t and y, in order.
    """
    y = np.asarray(y, dtype=float)
    if t.size <= n:
        return t, y
    m = -(-t.size // (n // 2))  # samples per bin
    pad = np.full(m * -(-t.size // m), np.nan)
    pad[: t.size] = y
    b = pad.reshape(-1, m)
    finite = np.isfinite(b)
    lo = np.argmin(np.where(finite, b, np.inf), axis=1)
    hi = np.argmax(np.where(finite, b, -np.inf), axis=1)
    base = np.arange(b.shape[0]) * m
    keep = np.unique(np.minimum(np.concatenate([base + lo, base + hi]), t.size - 1))
    return t[keep], y[keep]


#: Front rotors (x = +L) and back rotors (x = -L), indices 0..7 (docs/conventions.md).
FRONT_ROTORS = (0, 1, 5, 6)
BACK_ROTORS = (2, 3, 4, 7)
#: Two rotors' thrust traces coincide within this share of the limit [-].
SAME_TRACE = 0.02


def rotor_groups(thrust: F64, limit: F64, n_mean: int = 1) -> list[tuple[str, list[int]]]:
    """Rotors whose thrust traces coincide (within :data:`SAME_TRACE` of the limit), grouped.

    Traces are compared after a centred mean over ``n_mean`` samples (the sensor noise that the
    allocation passes on is not a difference one sees).

    Returns:
        (label, rotor indices) per group: ``"1 = 2"`` for two coinciding rotors, ``"3"`` alone;
        front rotors first, then back ones; upper before lower in each pair.
    """
    order = [0, 5, 1, 6, 2, 7, 3, 4]  # the pairs (1,6), (2,7), (3,8), (4,5), upper first
    smooth = np.column_stack([moving_mean(thrust[:, i], n_mean) for i in range(thrust.shape[1])]) \
        if thrust.size else thrust
    left, out = list(order), []
    while left:
        i = left.pop(0)
        same = [j for j in left if (i in FRONT_ROTORS) == (j in FRONT_ROTORS)
                and IS_LOWER[i] == IS_LOWER[j] and thrust.size
                and np.nanmax(np.abs(smooth[:, i] - smooth[:, j]))
                <= SAME_TRACE * max(float(limit[i]), 1e-9)]
        for j in same:
            left.remove(j)
        out.append((" = ".join(str(k + 1) for k in (i, *same)), [i, *same]))
    return out


def _line(ax: Any, t: F64, y: F64, *args: Any, **kw: Any) -> None:
    ax.plot(*thin_minmax(t, y), *args, **kw)


def moving_mean(y: F64, n: int) -> F64:
    """Centred moving mean of y (m,) over n samples (fewer at the ends); NaN samples skipped."""
    if n <= 1 or y.size == 0:
        return y
    ok = np.isfinite(y)
    k = np.ones(n)
    num = np.convolve(np.where(ok, y, 0.0), k, mode="same")
    den = np.convolve(ok.astype(float), k, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1.0), np.nan)


def _phases(fig: Any, axes: Sequence[Any], phases: Sequence[Mapping[str, Any]]) -> None:
    """Phase boundaries as faint vertical lines, numbered above the top panels, named below."""
    starts = [ph["t_start_s"] for ph in phases[1:]]
    for ax in axes:
        if starts:  # one collection per panel (cheaper than a line each)
            ax.vlines(starts, 0, 1, transform=ax.get_xaxis_transform(), colors="0.75", lw=0.6,
                      zorder=0)
    for ax in axes[:2]:
        for k, ph in enumerate(phases):
            mid = 0.5 * (ph["t_start_s"] + ph["t_end_s"])
            ax.text(mid, 1.005, str(k + 1), transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=7, color="0.35", clip_on=False)
    if phases:
        names = "   ".join(f"{k + 1} {ph['name']}" for k, ph in enumerate(phases))
        fig.text(0.5, 0.008, "phases: " + names, ha="center", va="bottom", fontsize=7,
                 color="0.35", wrap=True)


def run_figure(log: pd.DataFrame, summary: Mapping[str, Any], params: PlatformParams,
               path: str | Path, *, wall: Wall | None = None, k_x_n_m: float | None = None,
               title: str | None = None) -> Path:
    """Write the run's ``figures.png`` (:func:`draw_run_figure`) and return its path."""
    fig = draw_run_figure(log, summary, params, wall=wall, k_x_n_m=k_x_n_m, title=title)
    p = Path(path)
    atomic_write(p, lambda tmp: fig.savefig(tmp, format="png", dpi=DPI,
                                            pil_kwargs={"compress_level": 1}))
    return p


def draw_run_figure(log: pd.DataFrame, summary: Mapping[str, Any], params: PlatformParams, *,
                    wall: Wall | None = None, k_x_n_m: float | None = None,
                    title: str | None = None) -> Any:
    """The run's figure (module docstring) as a Matplotlib ``Figure`` on an Agg canvas.

    Args:
        log: the run's ``log.parquet`` table (:data:`comshift.sim.log.COLUMNS`; the observer's
            ``f_n_est_N`` is drawn where present).
        summary: the run's ``summary.json`` (scenario, engine, outcome, phases).
        params: the plant's parameters (thrust coefficients and limits, plate limit, tip, the
            foam's stiffness k: :func:`comshift.sim.setup.contact_params`).
        wall: the wall plane, for the ramped set-point depth dp; None uses the phase's
            final depth dp (a step at each phase start).
        k_x_n_m: the controller's impedance stiffness K_x [N/m]; None takes ``params``'.
        title: the figure's title; default: scenario, engine, outcome.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = log["t_s"].to_numpy(dtype=float)
    fig = Figure(figsize=SIZE_IN)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex=True)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=0.075, top=0.925, wspace=0.16,
                        hspace=0.12)
    ax_p, ax_a, ax_f, ax_l, ax_t, ax_r = axes.ravel()

    # the y range of the motion and the navigation set points; a push's set point lies inside
    # the wall (dp beyond the tip) and would flatten the motion: cut where it leaves the range,
    # and said in the legend
    inter = log["mode_interaction"].to_numpy(dtype=bool)
    resp = log[[f"p_WB_W_{a}_m" for a in _AXES]].to_numpy(dtype=float)
    sp = log[[f"p_WD_W_{a}_m" for a in _AXES]].to_numpy(dtype=float)
    lo, hi = _range(np.concatenate([resp.ravel(), sp[~inter].ravel()]))
    off = inter[:, None] & ((sp > hi + 0.05 * (hi - lo)) | (sp < lo - 0.05 * (hi - lo)))
    note = None
    if off.any():
        note = (f"push set points inside the wall (to {sp[off].max():.2f} m) cut off: "
                "they lie beyond the motion")
    for i, a in enumerate(_AXES):
        _line(ax_p, t, np.where(off[:, i], np.nan, sp[:, i]), "--", color=f"C{i}", lw=1.0,
              label=f"{a} set point")
        _line(ax_p, t, resp[:, i], color=f"C{i}", lw=1.4, label=f"{a}")
    ax_p.set_ylabel("position of O_B in W [m]")
    _headroom(ax_p, lo, hi)
    ax_p.legend(fontsize=7, ncols=3, loc="upper center", title=note, title_fontsize=7)

    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    n_mean = max(1, round(SET_POINT_MEAN_S / max(dt, 1e-6)))
    drawn = []
    for i, a in enumerate(_RPY):
        # the controller's desired roll and pitch (eq. `desired_roll`, navigation) carry the
        # sensors' noise: their centred mean keeps the response visible
        y_d = moving_mean(np.degrees(log[f"rpy_WD_{a}_rad"].to_numpy(dtype=float)), n_mean)
        y_b = np.degrees(log[f"rpy_WB_{a}_rad"].to_numpy(dtype=float))
        _line(ax_a, t, y_d, "--", color=f"C{i}", lw=0.9, label=f"{a} set point")
        _line(ax_a, t, y_b, color=f"C{i}", lw=1.4, label=a)
        drawn += [y_d, y_b]
    ax_a.set_ylabel("attitude (ZYX) [deg]")
    _headroom(ax_a, *_range(np.concatenate(drawn)))
    ax_a.legend(fontsize=7, ncols=3, loc="upper center",
                title=f"set points: centred {SET_POINT_MEAN_S:g} s mean", title_fontsize=7)

    k_x = params.control.K_p[0] if k_x_n_m is None else k_x_n_m
    _force_panel(ax_f, log, t, params, wall, k_x, summary.get("contacts"),
                 "flown f_n (wrench observer)" if "force_source" in summary else "true f_n")

    _line(ax_l, t, log["plate_l_m"].to_numpy(), color="C2", lw=1.6, label="plate l")
    _line(ax_l, t, log["plate_cmd_m"].to_numpy(), "--", color="k", lw=0.8,
          label="command (rate-limited)")
    _line(ax_l, t, log["plate_goal_m"].to_numpy(), ":", color="C3", lw=1.0, label="phase goal")
    l_max = params.plate.operational_max_m
    ax_l.axhline(l_max, color="C3", lw=0.8, alpha=0.5)
    ax_l.text(t[0] if t.size else 0.0, l_max, f" operational limit {l_max:g} m", fontsize=7,
              va="bottom", color="C3")
    l_top = max(l_max, float(np.nanmax(log["plate_l_m"].to_numpy(), initial=0.0)))
    ax_l.set_ylim(-0.05 * l_max, 1.2 * l_top)
    ax_l.set_ylabel("plate position l [m]")
    ax_l.legend(fontsize=7, loc="center left")

    _line(ax_t, t, np.degrees(log["tilt_cmd_rad"].to_numpy()), color="0.6", lw=0.6,
          label="command")
    _line(ax_t, t, np.degrees(log["tilt_rad"].to_numpy()), color="C4", lw=1.4, label="tilt a")
    ax_t.set_ylabel("back-rotor tilt a [deg]")
    ax_t.legend(fontsize=7, loc="best")

    _thrust_panel(ax_r, log, t, params)

    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    _phases(fig, axes.ravel(), summary.get("phases", []))
    if title is None:
        title = (f"{summary.get('scenario', 'run')} on {summary.get('engine', '?')}: "
                 f"{summary.get('outcome', '?')}")
        if summary.get("outcome_time_s") is not None:
            title += f" at t = {summary['outcome_time_s']:.2f} s"
    fig.suptitle(title, fontsize=11)
    return fig


def _range(y: F64) -> tuple[float, float]:
    """The finite range of ``y`` (0..1 without one)."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    return (float(y.min()), float(y.max())) if y.size else (0.0, 1.0)


#: Share of a panel's height left free above its data for the legend [-].
LEGEND_ROOM = 0.4


def _headroom(ax: Any, lo: float, hi: float) -> None:
    """Set y limits that leave the top :data:`LEGEND_ROOM` of the panel free for the legend.

    The data (with 5 % margins) fill the rest, so an ``upper center`` legend covers none.
    """
    span = hi - lo if hi > lo else max(abs(hi), 1.0) * 0.1
    bottom = lo - 0.05 * span
    ax.set_ylim(bottom, bottom + 1.1 * span / (1.0 - LEGEND_ROOM))


def _force_panel(ax: Any, log: pd.DataFrame, t: F64, params: PlatformParams,
                 wall: Wall | None, k_x: float,
                 contacts: Sequence[Mapping[str, Any]] | None = None,
                 label: str = "true f_n") -> None:
    f = log["f_n_N"].to_numpy(dtype=float)
    _line(ax, t, f, color="C0", lw=1.4, label=label, zorder=3)
    if "f_n_est_N" in log and log["f_n_est_N"].notna().any():
        _line(ax, t, log["f_n_est_N"].to_numpy(dtype=float), color="C1", lw=0.8, alpha=0.8,
              label="estimated (observer)", zorder=2)
    inter = log["mode_interaction"].to_numpy(dtype=bool)
    if wall is not None:
        dp = set_point_depth_m(log, wall, params.tip_x_m)
    else:
        dp = log["dp_m"].to_numpy(dtype=float)
    k_foam = params.contact.stiffness_n_m
    kdp = np.where(inter & (dp > 0), static_push_force_n(dp, k_x, k_foam), np.nan)
    if np.isfinite(kdp).any():
        ax.plot(t, kdp, "--", color="k", lw=1.0, zorder=5,
                label=f"K_x dp / (1 + K_x/k) (K_x = {k_x:g}, k = {k_foam:g} N/m)")
    episodes = [c for c in (contacts or []) if c.get("peak_force_N") is not None]
    if episodes:  # one marker per contact episode; its bounces are counted, not drawn
        tp = [float(c["t_peak_s"]) for c in episodes]
        fp = [float(c["peak_force_N"]) for c in episodes]
        k = int(np.argmax(fp))
        nb = sum(int(c.get("bounces") or 0) for c in episodes)
        ax.plot(tp, fp, "v", color="C3", ms=7, zorder=6,
                label=f"impact peak per contact ({len(episodes)} contact"
                f"{'s' if len(episodes) > 1 else ''}, {nb} bounces): largest {fp[k]:.1f} N "
                f"at {tp[k]:.2f} s")
        ax.set_ylim(top=1.1 * max(float(np.nanmax(f)), fp[k]))
    elif peaks := impact_peaks(t, f, log["in_contact"].to_numpy(dtype=bool)):
        tp, fp = zip(*peaks, strict=True)
        k = int(np.argmax(fp))
        ax.plot(tp, fp, "v", color="C3", ms=6, zorder=6,
                label=f"impact peaks ({len(peaks)} contacts): largest {fp[k]:.1f} N "
                f"at {tp[k]:.2f} s")
        ax.set_ylim(top=1.1 * max(float(np.nanmax(f)), fp[k]))
    if not log["in_contact"].any():
        ax.text(0.5, 0.7, "no contact" if wall is not None else "no contact (no wall given)",
                transform=ax.transAxes, ha="center", color="0.4")
    ax.set_ylabel("push force f_n [N]")
    ax.legend(fontsize=7, loc="best", framealpha=0.7)


def _thrust_panel(ax: Any, log: pd.DataFrame, t: F64, params: PlatformParams) -> None:
    cols = [f"omega_{i + 1}_rad_s" for i in range(N_ROTORS)]
    thrust = rotor_thrusts_n(log[cols].to_numpy(dtype=float), params)
    limit = rotor_thrust_limits_n(params)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    for group, members in rotor_groups(thrust, limit, max(1, round(SET_POINT_MEAN_S / dt))):
        i = members[0]
        front = i in FRONT_ROTORS
        shade = ("#08519c", "#6baed6") if front else ("#a50f15", "#fb6a4a")
        color = shade[len([m for m in FRONT_ROTORS if m < i]) % 2] if front else \
            shade[len([m for m in BACK_ROTORS if m < i]) % 2]
        _line(ax, t, thrust[:, i], color=color, lw=0.9 if IS_LOWER[i] else 1.5,
              ls=(0, (3, 2)) if IS_LOWER[i] else "-",
              label=f"{'front' if front else 'back'} {group}", zorder=3 if IS_LOWER[i] else 2)
    lims: dict[float, str] = {}
    for i in range(N_ROTORS):  # one line per distinct limit, naming its rotors
        key = next((v for v in lims if np.isclose(v, limit[i])), float(limit[i]))
        lims[key] = f"{lims[key]}, {i + 1}" if key in lims else f"{i + 1}"
    sag = params.aero.battery_sag_per_s > 0 and t.size > 1
    t_lim = np.linspace(t[0], t[-1], 200) if sag else None
    scale = rotor_thrust_limits_n(params, t_lim)[:, 0] / limit[0] if sag else None
    for lim, rotors in lims.items():
        name = "limit, every rotor" if len(lims) == 1 else f"limit, rotors {rotors}"
        if sag:
            ax.plot(t_lim, lim * scale, color="C3", lw=1.0)
            name += " (battery sag)"
        else:
            ax.axhline(lim, color="C3", lw=1.0)
        ax.text(t[-1] if t.size else 1.0, lim, f"{name}: {lim:.3g} N ", fontsize=7,
                ha="right", va="bottom", color="C3")
    sat = log["rotor_saturated"].to_numpy(dtype=bool)
    if sat.any():
        ax.fill_between(t, 0, 1, where=sat, transform=ax.get_xaxis_transform(), color="C3",
                        alpha=0.15, lw=0, label="allocation saturated")
    ax.set_ylim(0.0, 1.15 * float(max(limit.max(), np.nanmax(thrust, initial=0.0))))
    ax.set_ylabel("rotor thrust k_t,i \u03a9_i\u00b2 [N]")
    ax.legend(fontsize=6, ncols=3, loc="lower left",
              title="rotors (blue: front, red: back; dashed: lower; '=' traces that coincide)",
              title_fontsize=6)
