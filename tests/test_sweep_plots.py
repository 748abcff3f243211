"""Sweep figures on a synthetic table: verdict-aware colours, readable numbers, units, steps."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import comshift.sweep.plots as sp
from comshift.sweep import make_sweep
from conftest import axis_label_problems, capture_figures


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


def test_success_rate_drawn_as_steps_not_diagonals(captured, tmp_path):
    t, defn = table(3)
    sp.plot_lines(t, defn, "dp", "plate", tmp_path / "lines.png")
    fig = captured[0]
    assert axis_label_problems(fig) == []
    a2 = fig.axes[1]
    joined = [ln for ln in a2.get_lines() if ln.get_linestyle() not in ("None", "")]
    assert joined and all(ln.get_drawstyle().startswith("steps") for ln in joined)
    assert a2.get_xlabel() == "push depth dp [m]"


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
