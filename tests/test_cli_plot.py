"""``comshift plot RUN_DIR`` and the figures.png that ``simulate`` writes."""

from __future__ import annotations

import json

from comshift.cli import main
from conftest import SUMMARY, synthetic_log


def test_simulate_writes_figures_unless_told_not_to(tmp_path, capsys):
    short = ["--engine", "reference", "--quiet", "--set", "phases.0.duration_s=0.5",
             "--set", "phases.1.duration_s=0.5"]
    assert main(["simulate", "hover", "--out", str(tmp_path / "a"), *short]) == 0
    png = tmp_path / "a" / "figures.png"
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["simulate", "hover", "--out", str(tmp_path / "b"), "--no-figures", *short]) == 0
    assert not (tmp_path / "b" / "figures.png").exists()
    # and the plot command redraws it from the folder
    png.unlink()
    assert main(["plot", str(tmp_path / "a")]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_plot_a_run_folder_with_its_scenario(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    synthetic_log(600).to_parquet(run / "log.parquet")
    (run / "summary.json").write_text(json.dumps({**SUMMARY, "scenario": "push"}))
    assert main(["plot", str(run), "--out", str(tmp_path / "f.png"),
                 "--set", "params.rotor.coaxial_efficiency=0.9"]) == 0
    assert (tmp_path / "f.png").stat().st_size > 10_000
    assert "wrote" in capsys.readouterr().out


def test_plot_refuses_bad_folders_with_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["plot", str(tmp_path)]) == 2
    assert "no log.parquet" in capsys.readouterr().err
    (tmp_path / "log.parquet").write_text("not parquet")
    (tmp_path / "summary.json").write_text("{}")
    assert main(["plot", str(tmp_path)]) == 2
    assert "not a readable parquet" in capsys.readouterr().err
    synthetic_log(50).to_parquet(tmp_path / "log.parquet")
    assert main(["plot", str(tmp_path)]) == 2
    assert "names no scenario" in capsys.readouterr().err
    (tmp_path / "summary.json").write_text(json.dumps({"scenario": "no-such-scenario"}))
    assert main(["plot", str(tmp_path)]) == 2
    assert "--scenario" in capsys.readouterr().err
    assert main(["plot", str(tmp_path), "--scenario", "hover", "--out", "x.pdf"]) == 2


def test_plot_takes_the_platform_the_run_recorded(tmp_path, capsys):
    import argparse

    import pytest

    import comshift.sim.setup as setup_mod
    from comshift.cli.plot import read_run, run_setup

    if not hasattr(setup_mod, "setup_from_provenance"):
        pytest.skip("summary.json records no provenance in this version")
    run = tmp_path / "run"
    assert main(["simulate", "hover", "--engine", "reference", "--quiet", "--no-figures",
                 "--out", str(run), "--set", "phases.0.duration_s=0.5",
                 "--set", "phases.1.duration_s=0.5", "--set", "thrust_max=7"]) == 0
    _, summary = read_run(run)
    plain = argparse.Namespace(scenario=None, params=None, sets=[])
    assert run_setup(summary, plain, run).plant_params.thrust_max_n == pytest.approx(7.0)
    again = argparse.Namespace(scenario="hover", params=None, sets=[])
    assert run_setup(summary, again, run).plant_params.thrust_max_n == pytest.approx(12.0)
    assert main(["plot", str(run)]) == 0


def test_a_failing_figure_does_not_fail_the_run(tmp_path, monkeypatch, capsys):
    import comshift.report.run_figures as rfig

    def boom(*a, **k):
        raise RuntimeError("no fonts")

    monkeypatch.setattr(rfig, "run_figure", boom)
    out = tmp_path / "r"
    assert main(["simulate", "hover", "--engine", "reference", "--quiet", "--out", str(out),
                 "--set", "phases.0.duration_s=0.3", "--set", "phases.1.duration_s=0.3"]) == 0
    assert "figures.png not written (RuntimeError: no fonts)" in capsys.readouterr().out
    assert (out / "summary.json").exists() and not (out / "figures.png").exists()
