"""The report's figures on small synthetic data: distinct ticks, units, colours, no overlaps."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb

import comshift.report.figures as rf
from comshift.report.reproduce import force_rows
from conftest import axis_label_problems, capture_figures, synthetic_log, texts_outside


@pytest.fixture
def figs(monkeypatch):
    return capture_figures(monkeypatch, rf)


def test_force_comparison_ticks_are_distinct_and_axes_labelled(figs, tmp_path):
    rows = force_rows({})  # the paper's phases; scenario 1 has dp = 0.6 m twice
    for r in rows:
        r["f_sim_mean_N"], r["f_sim_std_N"], r["f_impedance_N"] = 10.0, 0.1, 9.9
    rf.force_comparison(rows, tmp_path / "forces.png", "forces")
    ax = figs[0].axes[0]
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert len(ticks) == len(rows) and len(set(ticks)) == len(ticks), ticks
    assert ax.get_xlabel() and axis_label_problems(figs[0]) == []
    assert (tmp_path / "forces.png").stat().st_size > 0
    # a std too small to see is written on each bar and said in the legend
    assert sum("\u00b10.10" in t.get_text() for t in ax.texts) == len(rows)
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "std at most 0.1 N: written, too small to draw" in legend
    assert texts_outside(figs[0]) == []


def two_runs():
    a = synthetic_log(3000)
    b = synthetic_log(2000)
    b["f_n_N"] *= 0.5
    return {"scenario1": a, "scenario2": b}


def test_reaction_keeps_the_scenarios_apart_and_the_spike_clear(figs, tmp_path):
    logs = two_runs()
    rf.reaction(logs, tmp_path / "reaction.png", "reaction", {k: (1.0, 0.53) for k in logs})
    fig = figs[0]
    assert axis_label_problems(fig) == [] and texts_outside(fig) == []
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    assert len(fig.axes) == 8
    grid = np.array(fig.axes).reshape(4, 2)  # rows: plate, dp, force, the zoom on the impact
    # equal columns: a short run is not squeezed into a sliver
    w = [ax.get_window_extent(r).width for ax in grid[0]]
    assert w[0] == pytest.approx(w[1], rel=0.02)
    # the legend is the figure's and covers no panel
    (leg,) = fig.legends
    box = leg.get_window_extent(r)
    assert not any(box.overlaps(ax.get_window_extent(r)) for ax in fig.axes)
    force_axes = list(grid[2])
    colors = []
    for ax in force_axes:
        colors += [to_rgb(ln.get_color()) for ln in ax.get_lines() if len(ln.get_xdata()) > 2]
    assert len(colors) == 4
    # every pair of traces (true, estimated, per scenario) differs clearly in colour
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.abs(np.subtract(colors[i], colors[j])).sum() > 0.3, (i, j)
    # the zoom row: the first impact marked inside its limits and named in the title (33 N:
    # 13 + 20 N at the synthetic log's touch), not drawn over the trace
    for ax, k in zip(grid[3], (1.0, 0.5), strict=True):
        marker = next(ln for ln in ax.get_lines() if ln.get_marker() == "v")
        x0, x1 = ax.get_xlim()
        assert x0 <= marker.get_xdata()[0] <= x1
        assert marker.get_ydata()[0] < ax.get_ylim()[1]
        assert f"first impact: {33.0 * k:.1f} N" in ax.get_title()
        assert not ax.texts
    # the dp = 0 line explains a negative set-point depth
    assert any(ln.get_ydata()[0] == 0.0 and "tip on the wall" in ln.get_label()
               for ln in grid[1][0].get_lines())


def test_attitude_roll_set_point_is_thin_and_the_response_on_top(figs, tmp_path):
    log = synthetic_log(3000)
    log["rpy_WB_roll_rad"] = 0.003 * np.sin(log.t_s)
    rf.tracking_attitude(log, tmp_path / "att.png", "attitude")
    fig = figs[0]
    assert axis_label_problems(fig) == []
    roll = fig.axes[0]
    raw = next(ln for ln in roll.get_lines() if "raw" in ln.get_label())
    mean = next(ln for ln in roll.get_lines() if "mean" in ln.get_label())
    resp = next(ln for ln in roll.get_lines() if "response" in ln.get_label())
    assert raw.get_linewidth() <= 0.5 and resp.get_zorder() > raw.get_zorder()
    # the drawn mean is far less noisy than the raw set point
    assert np.std(np.diff(mean.get_ydata())) < 0.2 * np.std(np.diff(raw.get_ydata()))


def test_position_figure_has_units(figs, tmp_path):
    rf.tracking_position(synthetic_log(500), tmp_path / "lin.png", "position")
    assert axis_label_problems(figs[0]) == []


def test_tracking_figures_mark_the_phases_and_thin_any_noisy_set_point(figs, tmp_path):
    log = synthetic_log(3000)
    log["phase_index"] = (log.t_s >= 10.0).astype(int) + (log.t_s >= 20.0).astype(int)
    rng = np.random.default_rng(1)
    log["rpy_WD_pitch_rad"] = np.where(log.t_s < 3.0, 0.01 * rng.standard_normal(len(log)),
                                       np.radians(10.0) * (log.t_s > 12.0))
    rf.tracking_attitude(log, tmp_path / "att.png", "attitude", ["hover", "push", "back"])
    rf.tracking_position(log, tmp_path / "lin.png", "position", ["hover", "push", "back"])
    for fig in figs:
        assert axis_label_problems(fig) == [] and texts_outside(fig) == []
        fig.canvas.draw()
        sec = [c for c in fig.axes[0].get_children() if type(c).__name__ == "SecondaryAxis"]
        assert [t.get_text() for t in sec[0].get_xticklabels()] == ["hover", "push", "back"]
        starts = sorted({round(ln.get_xdata()[0], 6) for ax in fig.axes[:3]
                         for ln in ax.get_lines() if ln.get_linestyle() == ":"})
        assert starts == [10.0, 20.0]
    pitch, yaw = figs[0].axes[1], figs[0].axes[2]
    assert any("raw" in ln.get_label() and ln.get_linewidth() <= 0.5 for ln in pitch.get_lines())
    assert not any("raw" in ln.get_label() for ln in yaw.get_lines())  # a clean set point
