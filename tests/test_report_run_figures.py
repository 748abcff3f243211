"""figures.png of a run: per-rotor thrust, impact peaks, set-point depth, and the figure itself."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from comshift.model.wrench import hover_speeds
from comshift.params import load_params
from comshift.report.run_figures import (
    Wall,
    draw_run_figure,
    impact_peaks,
    rotor_thrust_limits_n,
    rotor_thrusts_n,
    run_figure,
    set_point_depth_m,
)
from conftest import SUMMARY, axis_label_problems, synthetic_log


def test_hover_thrusts_from_logged_speeds_carry_the_weight():
    p = load_params(overrides={"rotor.coaxial_efficiency": 0.8})
    T = rotor_thrusts_n(hover_speeds(p)[None, :], p)[0]
    assert T.sum() == pytest.approx(p.mass.total_kg * p.gravity_m_s2, rel=1e-9)
    lim = rotor_thrust_limits_n(p)
    assert lim[:4] == pytest.approx([p.rotor.k_t * p.rotor.omega_max_rad_s**2] * 4)
    assert lim[4:] == pytest.approx(0.8 * lim[:4])  # lower rotors of the coaxial pairs
    full = rotor_thrusts_n(np.full((1, 8), p.rotor.omega_max_rad_s), p)[0]
    np.testing.assert_allclose(full, lim, rtol=1e-12)


def test_impact_peaks_one_per_contact_onset():
    t = np.arange(0.0, 5.0, 0.01)
    c = ((t > 1.0) & (t < 1.5)) | (t > 3.0)
    f = np.where(c, 5.0, 0.0)
    f[np.argmin(abs(t - 1.2))] = 40.0
    f[np.argmin(abs(t - 3.5))] = 22.0
    f[np.argmin(abs(t - 4.5))] = 90.0  # beyond the 1 s window of the second contact
    peaks = impact_peaks(t, f, c)
    assert [round(tp, 2) for tp, _ in peaks] == [1.2, 3.5]
    assert [fp for _, fp in peaks] == [40.0, 22.0]
    assert impact_peaks(t, f, np.zeros_like(c)) == []
    assert len(impact_peaks(t, f, np.ones_like(c))) == 1  # in contact from the start


def test_set_point_depth_at_a_yawed_wall():
    p = load_params()
    yaw = math.radians(30.0)
    n_W = np.array([-math.cos(yaw), -math.sin(yaw), 0.0])
    p0 = np.array([1.0, 0.5, 0.0])
    b1 = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    dps = np.array([-0.1, 0.0, 0.6])
    # the phase planner's set point for depth dp: p0 - dp n - (L + L0) b1, plus a tangential move
    tangent = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    pts = [p0 - dp * n_W - p.tip_x_m * b1 + 0.3 * tangent + [0, 0, 1.0] for dp in dps]
    log = pd.DataFrame({f"p_WD_W_{a}_m": [q[i] for q in pts] for i, a in enumerate("xyz")})
    log["rpy_WD_yaw_rad"] = yaw
    got = set_point_depth_m(log, Wall(tuple(p0), tuple(n_W)), p.tip_x_m)
    np.testing.assert_allclose(got, dps, atol=1e-12)


def test_run_figure_has_every_panel_with_units(tmp_path):
    log = synthetic_log()
    p = load_params()
    fig = draw_run_figure(log, SUMMARY, p, wall=None)
    assert axis_label_problems(fig) == []
    labels = " ".join(ax.get_ylabel() for ax in fig.axes)
    for what in ("position", "attitude", "push force", "plate", "tilt", "thrust"):
        assert what in labels
    thrust_ax = next(ax for ax in fig.axes if "thrust" in ax.get_ylabel())
    limit_lines = [ln for ln in thrust_ax.get_lines()
                   if np.ptp(ln.get_ydata()) == 0 and len(ln.get_xdata()) == 2]
    assert [ln.get_ydata()[0] for ln in limit_lines] == pytest.approx([p.thrust_max_n])
    force_ax = next(ax for ax in fig.axes if "push force" in ax.get_ylabel())
    legend = [t.get_text() for t in force_ax.get_legend().get_texts()]
    assert any("2 contacts" in s and "33.0 N" in s for s in legend), legend
    assert any("K_x" in s for s in legend) and any("observer" in s for s in legend)
    out = run_figure(log, SUMMARY, p, tmp_path / "figures.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_force_panel_draws_the_static_push_with_the_foam():
    """The dashed line is K_x dp / (1 + K_x / k) of the phase's dp (0.6 m), the foam included.

    A soft foam (k = 30 N/m against K_x = 22 N/m) makes the foam term a factor 1.73: a line
    drawn as K_x dp fails here.
    """
    p = load_params(overrides={"contact.stiffness_n_m": 30.0})
    fig = draw_run_figure(synthetic_log(), SUMMARY, p, wall=None, k_x_n_m=22.0)
    force_ax = next(ax for ax in fig.axes if "push force" in ax.get_ylabel())
    line = next(ln for ln in force_ax.get_lines() if "1 + K_x/k" in ln.get_label())
    y = np.asarray(line.get_ydata(), float)
    assert np.isfinite(y).sum() > 100
    np.testing.assert_allclose(y[np.isfinite(y)], 22.0 * 0.6 / (1.0 + 22.0 / 30.0), rtol=1e-12)


def test_lower_rotor_limit_drawn_apart_when_the_efficiency_differs():
    p = load_params(overrides={"rotor.coaxial_efficiency": 0.8})
    fig = draw_run_figure(synthetic_log(500), SUMMARY, p)
    ax = next(ax for ax in fig.axes if "thrust" in ax.get_ylabel())
    flat = sorted(ln.get_ydata()[0] for ln in ax.get_lines()
                  if len(ln.get_xdata()) == 2 and np.ptp(ln.get_ydata()) == 0)
    assert flat == pytest.approx(sorted([p.thrust_max_n, 0.8 * p.thrust_max_n]))


def test_thrust_limit_follows_the_battery_sag():
    p = load_params(overrides={"aero.battery_sag_per_s": 0.01, "aero.battery_sag_floor": 0.7})
    lim = rotor_thrust_limits_n(p, np.array([0.0, 10.0, 100.0]))
    fresh = rotor_thrust_limits_n(p)
    np.testing.assert_allclose(lim, np.outer([1.0, 0.9, 0.7], fresh), rtol=1e-12)
    fig = draw_run_figure(synthetic_log(500), SUMMARY, p)
    ax = next(ax for ax in fig.axes if "thrust" in ax.get_ylabel())
    assert any("battery sag" in t.get_text() for t in ax.texts)


def test_figures_png_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """A failing save (a full disk) keeps the previous figures.png whole and leaves no part."""
    from comshift.report.run_figures import run_figure
    from conftest import assert_kept_whole, break_savefig

    params = load_params()
    path = tmp_path / "figures.png"
    run_figure(synthetic_log(), SUMMARY, params, path)
    old = path.read_bytes()
    assert old.startswith(b"\x89PNG")
    with monkeypatch.context() as m:
        asked = break_savefig(m)
        with pytest.raises(OSError, match="No space left"):
            run_figure(synthetic_log(), SUMMARY, params, path)
    assert_kept_whole(path, old, asked)


def test_rotor_groups_join_only_coinciding_traces_of_one_side_and_level():
    from comshift.report.run_figures import rotor_groups

    n = 200
    th = np.tile(np.linspace(3.0, 5.0, n)[:, None], (1, 8))
    th[:, 2] += 1.0  # rotor 3 (back, upper) apart from rotor 4
    th[:, 5] += 0.1  # rotor 6 (front, lower): within 2 % of 12 N of rotor 7? 0.1 < 0.24
    groups = dict(rotor_groups(th, np.full(8, 12.0)))
    assert groups == {"1 = 2": [0, 1], "6 = 7": [5, 6], "3": [2], "4": [3], "8 = 5": [7, 4]}
    # front never joins back, upper never joins lower, though the traces are equal
    same = np.full((n, 8), 4.0)
    labels = [g for g, _ in rotor_groups(same, np.full(8, 12.0))]
    assert labels == ["1 = 2", "6 = 7", "3 = 4", "8 = 5"]


def test_one_impact_marker_per_contact_and_set_points_inside_the_wall_cut(tmp_path):
    log = synthetic_log()
    inter = log.mode_interaction.to_numpy(bool)
    log.loc[inter, "p_WD_W_x_m"] = 1.94  # a push set point inside the wall
    summary = {**SUMMARY, "contacts": [{"t_touch_s": 10.0, "t_peak_s": 10.0,
                                        "peak_force_N": 33.0, "bounces": 13}]}
    fig = draw_run_figure(log, summary, load_params(), wall=None)
    force_ax = next(ax for ax in fig.axes if "push force" in ax.get_ylabel())
    marks = [ln for ln in force_ax.get_lines() if ln.get_marker() == "v"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 1
    legend = [t.get_text() for t in force_ax.get_legend().get_texts()]
    assert any("1 contact, 13 bounces" in s and "33.0 N" in s for s in legend), legend
    pos = next(ax for ax in fig.axes if "position" in ax.get_ylabel())
    x_sp = next(ln for ln in pos.get_lines() if ln.get_label() == "x set point")
    y = np.asarray(x_sp.get_ydata(), float)
    assert np.nanmax(y) < 1.94 and np.isnan(y).any()
    assert "1.94 m" in pos.get_legend().get_title().get_text()
    assert pos.get_ylim()[1] < 1.94
    # the legends of position and attitude stand above their data
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in (pos, next(a for a in fig.axes if "attitude" in a.get_ylabel())):
        box = ax.get_legend().get_window_extent(r)
        for ln in ax.get_lines():
            xy = np.column_stack([ln.get_xdata(), ln.get_ydata()]).astype(float)
            xy = xy[np.isfinite(xy).all(axis=1)]
            if len(xy) > 2:
                pts = ax.transData.transform(xy)
                assert not ((pts[:, 1] > box.y0) & (pts[:, 0] > box.x0)
                            & (pts[:, 0] < box.x1)).any(), ln.get_label()
