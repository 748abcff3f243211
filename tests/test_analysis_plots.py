"""Figures of the static analyses: labels inside, units, binding limits, rows told apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

import comshift.analysis.plots as ap
from comshift.analysis.envelope import push_envelope
from comshift.analysis.hf import HfRow, hf_table
from comshift.analysis.static_wrench import wrench_analysis
from comshift.params import load_params
from conftest import axis_label_problems, capture_figures, texts_outside


@pytest.fixture
def figs(monkeypatch):
    return capture_figures(monkeypatch, ap)


@pytest.mark.parametrize("t2", [20.0, 27.0, 29.5])
def test_wrench_labels_stay_inside_the_frame(figs, tmp_path, t2):
    ap.plot_wrench(wrench_analysis(30.0, t2, 0.27, 41), tmp_path / "w.png")
    assert texts_outside(figs[0]) == []
    assert axis_label_problems(figs[0]) == []


def test_hf_rows_not_in_the_paper_are_drawn_apart(figs, tmp_path):
    rows = hf_table([HfRow("s1 (scenario1, simulated)", 3.12, 5, 1, 26.2)])
    ap.plot_hf(rows, tmp_path / "hf.png")
    ax = figs[0].axes[0]
    bars = [p for p in ax.patches if p.get_width() > 0]
    ours = [b for b in bars if b.get_hatch()]
    assert len(bars) == len(rows) and len(ours) == 1
    assert ours[0].get_facecolor() != bars[0].get_facecolor()
    assert ours[0].get_x() + ours[0].get_width() / 2 == pytest.approx(len(rows) - 1)
    legend = " ".join(t.get_text() for t in ax.get_legend().get_texts())
    assert "not in the paper" in legend
    assert axis_label_problems(figs[0]) == [] and texts_outside(figs[0]) == []


def test_envelope_names_the_binding_limit_and_draws_the_tilt(figs, tmp_path):
    p = load_params(overrides={"rotor.omega_max_rad_s": 600.0})
    env = push_envelope(p, points=3)
    ap.plot_envelope(env, p, tmp_path / "env.png")
    fig = figs[0]
    top, bottom = fig.axes
    legend = " ".join(t.get_text() for t in top.get_legend().get_texts())
    assert any(pt.feasible for pt in env.points) and not all(pt.feasible for pt in env.points)
    for pt in env.points:
        if pt.feasible:
            assert ap.binding_label(pt.binding) in legend
    assert "back rotors at their limit" in legend and "infeasible" in legend
    assert "tilt" in bottom.get_ylabel() and "[deg]" in bottom.get_ylabel()
    drawn = sorted(y for ln in bottom.get_lines() if ln.get_marker() not in ("None", "")
                   for y in ln.get_ydata())
    assert drawn == pytest.approx(sorted(math.degrees(pt.tilt_rad) for pt in env.points
                                         if pt.feasible))
    assert p.name in top.get_title()
    assert axis_label_problems(fig) == [] and texts_outside(fig) == []


def test_envelope_main_curve_stays_visible_under_the_planar_formula(figs, tmp_path):
    from comshift.analysis.envelope import planar_envelope

    p = load_params()
    env = push_envelope(p, points=5)
    ap.plot_envelope(env, p, tmp_path / "env.png")
    top = figs[0].axes[0]
    main = next(ln for ln in top.get_lines() if ln.get_label().startswith("octocopter"))
    planar = next(ln for ln in top.get_lines() if ln.get_label().startswith("planar"))
    assert main.get_linewidth() >= 2 * planar.get_linewidth()  # the thick line shows beside
    assert planar.get_linestyle() == "--"
    gap = np.abs(env.f_max_n - planar_envelope(p, env.plate_l_m, env.back_thrust_max_n)).max()
    assert f"within {gap:.2g} N" in planar.get_label()


def test_a_failed_save_leaves_the_previous_figure_whole(tmp_path, monkeypatch):
    from conftest import assert_kept_whole, break_savefig

    path = tmp_path / "w.png"
    ap.plot_wrench(wrench_analysis(30.0, 27.0, 0.27, 41), path)
    old = path.read_bytes()
    asked = break_savefig(monkeypatch)
    with pytest.raises(OSError, match="No space left"):
        ap.plot_wrench(wrench_analysis(30.0, 20.0, 0.27, 41), path)
    assert_kept_whole(path, old, asked)
