"""Sweep figures on a synthetic table: verdict-aware colours, readable numbers, units, steps."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import comshift.sweep.plots as sp
from comshift.sweep import make_sweep
from conftest import axis_label_problems, capture_figures, texts_outside


def contrast(a, b) -> float:
    """WCAG 2 contrast ratio of two colours."""
    la, lb = sp.relative_luminance(a), sp.relative_luminance(b)
    return (max(la, lb) + 0.05) / (min(la, lb) + 0.05)


@pytest.fixture
def captured(monkeypatch):
    """plot_map / plot_lines with their Figure kept (and no envelope or platform look-ups)."""
    figs = capture_figures(monkeypatch, sp)
    monkeypatch.setattr(sp, "envelope_depths", lambda *a, **k: None)
    monkeypatch.setattr(sp, "platform_name", lambda defn: "test-rig")
    return figs


def table(seeds: int = 1) -> tuple[pd.DataFrame, object]:
    defn = make_sweep("push_map_fast", ["plate=0,0.09,0.18", "dp=0.6,1.0,1.4"], seeds=seeds)
    rows = []
    for plate in (0.0, 0.09, 0.18):
        for dp in (0.6, 1.0, 1.4):
            for s in range(seeds):
                bad = dp == 1.4 and plate < 0.1 and s < max(1, seeds - 1)
                f = 60.0 if bad else 22.0 * dp  # the failed cells push hardest
                rows.append({"plate": plate, "dp": dp, "seed": s, "f_steady_N": f,
                             "verdict": "saturated" if bad else "stable", "stable": not bad})
    return pd.DataFrame(rows), defn


@pytest.mark.parametrize("seeds", [1, 3])
def test_failed_cells_are_not_on_the_force_scale(captured, tmp_path, seeds):
    t, defn = table(seeds)
    sp.plot_map(t, defn, "plate", "dp", tmp_path / "map.png")
    fig = captured[0]
    assert axis_label_problems(fig) == []
    ax = fig.axes[0]
    im = ax.get_images()[0]
    data = im.get_array()
    iy = [0.6, 1.0, 1.4].index(1.4)
    assert data.mask[iy, 0] and data.mask[iy, 1] and not data.mask[iy, 2]
    stable_max = t.loc[t.stable, "f_steady_N"].max()
    assert im.norm.vmax == pytest.approx(stable_max)  # the 60 N failures do not set the scale
    hatched = [p for p in ax.patches if p.get_hatch()]
    assert len(hatched) == 2
    # every number on a coloured cell reads: contrast >= 4.5 (WCAG AA)
    for txt in ax.texts:
        j, i = (round(c) for c in txt.get_position())
        if not data.mask[i, j]:
            cell = im.cmap(im.norm(data[i, j]))
            assert contrast((txt.get_color() == "white" and (1, 1, 1)) or (0, 0, 0), cell) >= 4.5
    assert "test-rig" in fig._suptitle.get_text()
    assert "plate position l [m]" == ax.get_xlabel() and "[m]" in ax.get_ylabel()


def test_text_colour_keeps_contrast_on_any_background():
    for g in np.linspace(0.0, 1.0, 101):
        for rgb in ((g, g, g), (g, 0.0, 0.0), (0.0, g, 0.0), (0.0, 0.0, g)):
            c = (1, 1, 1) if sp.text_color(rgb) == "white" else (0, 0, 0)
            assert contrast(c, rgb) >= 4.5, rgb


@pytest.mark.parametrize("seeds", [1, 3])
def test_success_rate_drawn_only_at_sampled_values_within_0_1(captured, tmp_path, seeds):
    t, defn = table(seeds)
    sp.plot_lines(t, defn, "dp", "plate", tmp_path / "lines.png")
    fig = captured[0]
    assert axis_label_problems(fig) == [] and texts_outside(fig) == []
    a1, a2 = fig.axes[:2]
    joined = [ln for ln in a2.get_lines() if ln.get_linestyle() not in ("None", "")]
    assert joined and all(ln.get_drawstyle() == "steps-post" for ln in joined)
    sampled = {0.6, 1.0, 1.4}
    for ln in a2.get_lines():  # every point and every step edge at a value that was run
        assert set(np.round(np.asarray(ln.get_xdata(), float), 9)) <= sampled
        y = np.asarray(ln.get_ydata(), float)
        assert ((y >= 0.0) & (y <= 1.0)).all()  # no offset above 1 or below 0
    assert a2.get_xlabel() == "push depth dp [m]"
    # the legends stand off the panels
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in (a1, a2):
        box = ax.get_legend().get_window_extent(r)
        assert not any(box.overlaps(b.get_window_extent(r)) for b in (a1, a2))


def test_a_cell_with_some_failures_is_not_coloured_stable(captured, tmp_path):
    t, defn = table(1)
    rows = [{"plate": 0.0, "dp": 1.4, "seed": s, "f_steady_N": 24.0,
             "verdict": "saturating" if s < 3 else "stable", "stable": s >= 3}
            for s in range(10)]
    t = pd.concat([t[~((t.plate == 0.0) & (t.dp == 1.4))], pd.DataFrame(rows)])
    sp.plot_lines(t, defn, "dp", "plate", tmp_path / "lines.png")
    a1 = captured[0].axes[0]
    first = a1.collections[[c.get_offsets().shape[0] for c in a1.collections].index(3)]
    from matplotlib.colors import to_hex

    colors = [to_hex(c) for c in first.get_facecolors()]
    assert colors[2] == sp.COLORS["saturating"] and colors[0] == sp.COLORS["stable"]
    assert any(a.get_text() == "3/10" for a in a1.texts)


def test_the_outcome_map_names_every_cell_and_the_envelope_stays_inside(captured, tmp_path,
                                                                       monkeypatch):
    t, defn = table(1)
    dp_star = np.array([0.9, 1.2, 1.7])  # the last one off the map (dp up to 1.4)
    monkeypatch.setattr(sp, "envelope_depths",
                        lambda *a, **k: (dp_star * 20.0, dp_star, "static envelope (test)"))
    sp.plot_map(t, defn, "plate", "dp", tmp_path / "map.png")
    fig = captured[0]
    assert texts_outside(fig) == []
    force, outcome = fig.axes[0], fig.axes[2] if len(fig.axes) > 2 and \
        fig.axes[1].get_label() == "<colorbar>" else fig.axes[1]
    assert sorted(t_.get_text() for t_ in outcome.texts).count("ok") == 7
    assert sorted(t_.get_text() for t_ in outcome.texts).count("SAT") == 2
    for ax in (force, outcome):
        assert ax.get_xlim() == pytest.approx((-0.5, 2.5)) and ax.get_ylim() == \
            pytest.approx((-0.5, 2.5))
        env = next(ln for ln in ax.get_lines() if "envelope" in ln.get_label())
        y = np.asarray(env.get_ydata(), float)
        assert np.isnan(y[2]) and np.isfinite(y[:2]).all()  # a gap, not a line to the edge
    # one verdict everywhere: the title says so
    t2 = t.assign(verdict="stable", stable=True)
    sp.plot_map(t2, defn, "plate", "dp", tmp_path / "map2.png")
    titles = [ax.get_title() for ax in captured[1].axes]
    assert any("every cell stable" in x for x in titles)


def test_envelope_uses_the_runs_friction_or_says_it_is_a_lower_bound():
    fixed = make_sweep("push_map_fast", ["plate=0,0.18", "dp=0.6,1.0"],
                       sets=["thrust_max=7", "friction=0.4"])
    none = make_sweep("push_map_fast", ["plate=0,0.18", "dp=0.6,1.0"],
                      sets=["thrust_max=7", "friction=0"])
    drawn = make_sweep("push_map_fast", ["plate=0,0.18", "dp=0.6,1.0"], sets=["thrust_max=7"],
                       draws=["friction=uniform:0.2:0.8"], seeds=2)
    f_mu, _, lab_mu = sp.envelope_depths(fixed, [0.0, 0.18])
    f_0, dp_0, lab_0 = sp.envelope_depths(none, [0.0, 0.18])
    f_d, _, lab_d = sp.envelope_depths(drawn, [0.0, 0.18])
    assert "mu = 0.4" in lab_mu and "no friction" in lab_0 and "lower bound" in lab_d
    assert (f_mu >= f_0 - 1e-9).all() and (f_mu > f_0 + 1e-6).any()
    assert np.allclose(f_d, f_0)
    from comshift.params import load_params

    p = load_params(None, {"rotor.omega_max_rad_s": float(np.sqrt(7 / 1.2e-5))})
    k_x = p.control.K_p[0]
    assert np.allclose(dp_0, f_0 * (1 / k_x + 1 / p.contact.stiffness_n_m))


def test_axis_labels_name_units():
    assert sp.axis_label("plate") == "plate position l [m]"
    assert sp.axis_label("controller.control.K_p.0", "controller.control.K_p.0").endswith("[N/m]")
    assert sp.axis_label("wall.x_m", "wall.x_m") == "wall.x_m [m]"
    assert sp.axis_label("thrust_max").endswith("[N]")
    assert sp.axis_label("seed") == "seed [-]"


def test_luminance_of_black_white_and_primaries():
    assert sp.relative_luminance((0, 0, 0)) == 0.0
    assert sp.relative_luminance((1, 1, 1)) == pytest.approx(1.0)
    assert sp.relative_luminance((0, 1, 0)) == pytest.approx(0.7152)


def test_a_failed_save_leaves_the_previous_plot_whole(tmp_path, monkeypatch):
    from conftest import assert_kept_whole, break_savefig

    monkeypatch.setattr(sp, "envelope_depths", lambda *a, **k: None)
    monkeypatch.setattr(sp, "platform_name", lambda defn: "test-rig")
    t, defn = table()
    for name, draw in (("map.png", lambda p: sp.plot_map(t, defn, "plate", "dp", p)),
                       ("lines.png", lambda p: sp.plot_lines(t, defn, "dp", "plate", p))):
        out = tmp_path / name.split(".")[0]
        out.mkdir()
        draw(out / name)  # a good plot first
        old = (out / name).read_bytes()
        assert old.startswith(b"\x89PNG")
        with monkeypatch.context() as m:
            asked = break_savefig(m)
            with pytest.raises(OSError, match="No space left"):
                draw(out / name)
        assert_kept_whole(out / name, old, asked)


def test_the_static_push_line_includes_the_foam(monkeypatch, tmp_path):
    """The dashed reference against dp is K_x dp / (1 + K_x / k), the wall's foam k included.

    A soft wall (k = 40 N/m against K_x = 22 N/m) makes the foam term a factor 1.55: a line
    drawn as K_x dp, or with the plant's 3000 N/m instead of the wall's k, fails here.
    """
    figs = capture_figures(monkeypatch, sp)
    monkeypatch.setattr(sp, "platform_name", lambda defn: "test-rig")
    t, _ = table(1)
    defn = make_sweep("push_map_fast", ["plate=0,0.09,0.18", "dp=0.6,1.0,1.4"],
                      sets=["stiffness=40"])
    sp.plot_lines(t, defn, "dp", "plate", tmp_path / "lines.png")
    line = next(ln for ln in figs[0].axes[0].get_lines() if "1 + $K_x$/k" in ln.get_label())
    dp = np.asarray(line.get_xdata(), float)
    np.testing.assert_allclose(dp, [0.6, 1.0, 1.4])
    np.testing.assert_allclose(line.get_ydata(), 22.0 * dp / (1.0 + 22.0 / 40.0), rtol=1e-12)
