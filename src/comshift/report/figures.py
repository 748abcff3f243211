"""Figures of the reproduction report (Matplotlib, Agg backend, saved as PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def tracking_position(log: pd.DataFrame, path: Path, title: str) -> Path:
    """Figure ``real_tests_lin``: x, y, z of O_B (solid) and their set points (dashed)."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, a in zip(axes, "xyz", strict=True):
        ax.plot(log.t_s, log[f"p_WD_W_{a}_m"], "--", color="0.3", label=f"{a} set point")
        ax.plot(log.t_s, log[f"p_WB_W_{a}_m"], color="C0", label=f"{a} response")
        ax.set_ylabel(f"{a} [m]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def tracking_attitude(log: pd.DataFrame, path: Path, title: str) -> Path:
    """Figure ``real_tests_att``: roll, pitch, yaw (solid) and desired (dashed) [deg].

    Desired roll is the controller's, from eq. `desired_roll`; pitch and yaw are the scenario's.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, a in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        ax.plot(log.t_s, np.degrees(log[f"rpy_WD_{a}_rad"]), "--", color="0.3",
                label=f"{a} set point")
        ax.plot(log.t_s, np.degrees(log[f"rpy_WB_{a}_rad"]), color="C3", label=f"{a} response")
        ax.set_ylabel(f"{a} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def reaction(logs: dict[str, pd.DataFrame], path: Path, title: str,
             depth: dict[str, tuple[float, float]] | None = None) -> Path:
    """Counterpart of figure ``reaction``: plate position, set-point depth and push force.

    ``logs`` maps "scenario1" (solid) and "scenario2" (dashed) to logs with observer columns;
    true force dark (on top), estimated force light. Time starts at first contact of each run.
    ``depth`` maps a run to (x_wall, tip offset L + L0) [m] so the plotted set-point depth is the
    ramped one, dp = x_D + (L + L0) - x_wall (wall facing -x_W, yaw 0); else the phase's dp.
    """
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    styles = {"scenario1": "-", "scenario2": "--"}
    for name, log in logs.items():
        ls = styles.get(name, ":")
        contact = log.index[log.in_contact.to_numpy()]
        t0 = log.t_s[contact[0]] if len(contact) else 0.0
        t = log.t_s - t0
        keep = t >= -2.0
        t = t[keep]
        lg = log[keep]
        label = "Scenario 1 (CoM displaced)" if name == "scenario1" else "Scenario 2 (CoM fixed)"
        axes[0].plot(t, lg.plate_l_m, ls, color="C2", label=label)
        if depth and name in depth:
            x_wall, x_tip = depth[name]
            dp = lg.p_WD_W_x_m + x_tip - x_wall
        else:
            dp = lg.dp_m
        axes[1].plot(t, dp.where(lg.mode_interaction), ls, color="C1", label=label)
        if "f_n_est_N" in lg:
            axes[2].plot(t, lg.f_n_est_N, ls, color="C9", alpha=0.45, lw=0.6,
                         label=f"{label}: estimated (observer)")
        axes[2].plot(t, lg.f_n_N, ls, color="C0", lw=1.4, label=f"{label}: true")
    axes[0].set_ylabel("plate l [m]")
    axes[1].set_ylabel("set point dp [m]")
    axes[2].set_ylabel("push force [N]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time since first contact [s]")
    return _save(fig, path)


def force_comparison(rows: list[dict], path: Path, title: str) -> Path:
    """Bar chart: simulated steady push force (mean, std) beside the paper's value per depth."""
    labels = [f"S{r['scenario'][-1]} dp={r['dp_m']:.1f}" for r in rows]
    sim = [r["f_sim_mean_N"] or 0.0 for r in rows]
    err = [r["f_sim_std_N"] or 0.0 for r in rows]
    paper = [r["f_paper_N"] for r in rows]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(8, 3.8))
    ax.bar(x - 0.2, sim, 0.4, yerr=err, label="simulation (mean, std)", color="C0")
    ax.bar(x + 0.2, paper, 0.4, label="paper", color="C7")
    ax.set_xticks(x, labels, rotation=20)
    ax.set_ylabel("push force [N]")
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    return _save(fig, path)
