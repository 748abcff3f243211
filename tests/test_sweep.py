"""Sweeps: grid and draws, rows against single runs, resume, errors, local and Ray backends."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from comshift.cli import main
from comshift.sim import pool as batch
from comshift.sim.pool import PHASE_FIELDS
from comshift.sweep import SweepDir, make_sweep, run_sweep, verdict
from comshift.sweep.driver import TIMING_COLUMNS

SCN = "push_map_fast"  # push_map's phases, shortened: about 1.3 s of wall time per MuJoCo run
GRID = ["plate=0,0.18", "dp=0.2,1.2"]


def one_line_error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


# -------------------------------------------------------------------------------------------
# Definitions (nothing runs)
# -------------------------------------------------------------------------------------------
def test_vary_ranges_are_clean_decimals_and_aliases_resolve():
    d = make_sweep("push_map", ["plate=0:0.18:7", "dp=0.2,0.6"], sets=["thrust_max=7"])
    plate, dp = d.axes
    assert plate.values == (0.0, 0.03, 0.06, 0.09, 0.12, 0.15, 0.18)
    assert (plate.key, dp.key) == ("phases.3.plate_target_m", "phases.4.dp_m")
    assert d.sets["params.rotor.omega_max_rad_s"] == pytest.approx(math.sqrt(7 / 1.2e-5))
    assert d.steady_phase == "hold" and d.n_runs == 14
    runs = d.runs()
    assert [r.spec.index for r in runs] == list(range(14))
    assert runs[3].spec.overrides["phases.3.plate_target_m"] == 0.03  # first axis slowest
    assert runs[3].spec.overrides["phases.4.dp_m"] == 0.6
    assert runs[3].labels == {"plate": 0.03, "dp": 0.6}
    # a phase may be named instead of numbered
    assert make_sweep("push_map", ["phases.hold.dp_m=0.2,0.4"]).axes[0].key == "phases.4.dp_m"


def test_draws_are_seeded_bounded_and_common_to_all_cells():
    kw = {"draws": ["friction=uniform:0.2:0.8", "latency=loguniform:0.005:0.04"], "seeds": 3}
    a = make_sweep(SCN, ["dp=0.2,0.6"], **kw).runs()
    b = make_sweep(SCN, ["dp=0.2,0.6"], **kw).runs()
    c = make_sweep(SCN, ["dp=0.2,0.6"], draw_seed=1, **kw).runs()
    assert [r.spec.overrides for r in a] == [r.spec.overrides for r in b]  # reproducible
    assert [r.key for r in a] == [r.key for r in b]
    fr = np.array([r.spec.overrides["wall.friction"] for r in a]).reshape(2, 3)
    assert np.all(fr[0] == fr[1])  # replicate r draws the same values in every cell
    assert len(set(fr[0])) == 3 and np.all((fr >= 0.2) & (fr <= 0.8))
    assert [r.spec.overrides["wall.friction"] for r in c] != [r.spec.overrides["wall.friction"]
                                                             for r in a]
    assert [r.spec.seed for r in a[:3]] == [0, 1, 2]


BAD_VARY = [
    ("plate", "expected KEY=START:STOP:N"),
    ("plate=0:1", "expected KEY=START:STOP:N"),
    ("plate=0:x:3", "STOP 'x' is not a number"),
    ("plate=0:0.1:0", "N = 0 must be at least 1"),
    ("plate=0:0.1:2.5", "must be a whole number"),
    ("plate=", "expected KEY=START:STOP:N"),
    ("plat=0:0.1:2", "unknown key 'plat'"),
    ("phases.9.dp_m=0.2,0.4", "index out of range"),
    ("phases.nosuch.dp_m=0.2,0.4", "no phase 'nosuch'"),
    ("wall.frction=0.1,0.2", "unknown key 'wall.frction'"),
    ("params.rotor.nope=1,2", "unknown key 'rotor.nope'"),
    ("friction=-1:0:2", "wall.friction = -1.0"),
]


@pytest.mark.parametrize(("text", "needle"), BAD_VARY)
def test_bad_vary_gives_one_line_and_exit_2(tmp_path, capsys, text, needle):
    out = tmp_path / "s"
    assert main(["sweep", SCN, "--vary", text, "--out", str(out), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert needle in err and "--vary" in err
    assert not out.exists()  # checked before anything is written or run


@pytest.mark.parametrize(("args", "needle"), [
    (["--vary", "dp=0.2,0.4", "--vary", "dp=1,2"], "varied twice"),
    (["--vary", "dp=0.2,0.4", "--set", "phases.4.dp_m=0.3"], "both set phases.4.dp_m"),
    (["--vary", "dp=0.2,0.4", "--draw", "friction=gauss:0:1"], "expected KEY=uniform"),
    (["--vary", "dp=0.2,0.4", "--draw", "friction=uniform:0.8:0.2"], "LO must be below HI"),
    (["--vary", "dp=0.2,0.4", "--x", "plate"], "--x plate: not a varied key"),
    (["--vary", "dp=0.2,0.4", "--phase", "nope"], "no such phase"),
    ([], "at least one --vary"),
])
def test_bad_sweep_options_give_one_line(tmp_path, capsys, args, needle):
    assert main(["sweep", SCN, *args, "--out", str(tmp_path / "s"), "--quiet"]) == 2
    assert needle in one_line_error(capsys)


def test_ray_backend_without_ray_says_how_to_install(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    rc = main(["sweep", SCN, "--vary", "dp=0.2,0.4", "--backend", "ray", "--out",
               str(tmp_path / "s"), "--quiet"])
    assert rc == 2 and "pip install 'comshift[cluster]'" in one_line_error(capsys)


def test_verdicts():
    ok = {"outcome": "complete", "p.contact_fraction": 1.0, "p.f_contact_mean_N": 20.0,
          "p.f_contact_std_N": 0.2}
    assert verdict(ok, "p") == "stable"
    assert verdict({**ok, "p.f_contact_std_N": 1.5}, "p") == "unsteady"  # > 5 % of 20 N
    assert verdict({**ok, "p.contact_fraction": 0.98}, "p") == "unsteady"
    assert verdict({**ok, "outcome": "saturated"}, "p") == "saturated"
    assert verdict({**ok, "outcome": "diverged"}, "p") == "failed"
    assert verdict({"outcome": "error"}, "p") == "error"


# -------------------------------------------------------------------------------------------
# Runs
# -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    assert main(["sweep", SCN, "--vary", GRID[0], "--vary", GRID[1], "--workers", "2",
                 "--out", str(out), "--quiet"]) == 0
    return out


def test_sweep_writes_table_cells_and_plots(local_sweep):
    t = pd.read_parquet(local_sweep / "table.parquet")
    assert list(t.run) == [0, 1, 2, 3] and len(pd.read_csv(local_sweep / "table.csv")) == 4
    assert {"plate", "dp", "verdict", "stable", "f_steady_N", "hold.f_contact_mean_N",
            "plate.contact_fraction"} <= set(t.columns)
    cells = pd.read_csv(local_sweep / "cells.csv")
    assert len(cells) == 4 and set(cells.success_rate) <= {0.0, 1.0}
    for f in ("map.png", "lines.png", "sweep.json", "rows.jsonl"):
        assert (local_sweep / f).stat().st_size > 0


def test_sweep_rows_equal_individual_simulate_runs(local_sweep, tmp_path, capsys):
    t = pd.read_parquet(local_sweep / "table.parquet")
    for _, row in t.iloc[[0, 3]].iterrows():
        out = tmp_path / f"run{row.run}"
        main(["simulate", SCN, "--seed", str(row.seed), "--quiet", "--out", str(out),
              "--set", f"phases.3.plate_target_m={row['phases.3.plate_target_m']}",
              "--set", f"phases.4.dp_m={row['phases.4.dp_m']}"])
        s = json.loads((out / "summary.json").read_text())
        assert row.outcome == s["outcome"]
        assert row.sim_time_s == s["sim_time_s"]
        for ph in s["phases"]:
            for f in PHASE_FIELDS:
                assert row[f"{ph['name']}.{f}"] == ph[f], (ph["name"], f)
    capsys.readouterr()


def test_interrupt_keeps_rows_and_resume_runs_only_the_rest(tmp_path, monkeypatch, capsys):
    defn = make_sweep(SCN, ["dp=0.2,0.6,1.2"])
    store = SweepDir(tmp_path / "s")
    store.create(defn)

    def stop_after_first(row):
        raise KeyboardInterrupt

    first = run_sweep(store, defn, workers=1, on_row=stop_after_first, plots=False)
    assert first.interrupted and first.n_done == 1
    assert len(pd.read_csv(tmp_path / "s" / "table.csv")) == 1  # written on interrupt

    calls = []
    real = batch.run_one
    monkeypatch.setattr(batch, "run_one", lambda spec: calls.append(spec.index) or real(spec))
    assert main(["sweep", "--resume", str(tmp_path / "s"), "--workers", "1", "--quiet",
                 "--no-plots"]) == 0
    assert calls == [1, 2]  # run 0 was not rerun
    t = pd.read_parquet(tmp_path / "s" / "table.parquet")
    assert list(t.run) == [0, 1, 2]
    assert t.wall_time_s[0] == first.table.wall_time_s[0]  # the kept row, untouched
    assert main(["sweep", "--resume", str(tmp_path / "s"), "--workers", "1", "--quiet"]) == 0
    assert calls == [1, 2]  # nothing left to run
    assert len((tmp_path / "s" / "rows.jsonl").read_text().splitlines()) == 3
    capsys.readouterr()


def test_resume_and_out_refuse_to_mix_sweeps(tmp_path, capsys):
    defn = make_sweep(SCN, ["dp=0.2,0.6"])
    SweepDir(tmp_path / "s").create(defn)
    assert main(["sweep", "--resume", str(tmp_path / "s"), "--vary", "dp=1,2"]) == 2
    assert "leave out --vary" in one_line_error(capsys)
    assert main(["sweep", SCN, "--vary", "dp=1,2", "--out", str(tmp_path / "s")]) == 2
    assert "holds a sweep already" in one_line_error(capsys)
    assert main(["sweep", "--resume", str(tmp_path / "nothing")]) == 2
    assert "no sweep.json" in one_line_error(capsys)


def test_ctrl_c_on_the_command_line_then_resume(tmp_path):
    """Ctrl-C while runs are under way (held at a gate, tests/data/gated.py): exit 130 with the
    rows so far; --resume runs each of the others once."""
    import os

    import gated

    out, gate = tmp_path / "s", tmp_path / "gate"
    env = {**os.environ, **gated.closed_gate(gate, free=1)}
    cmd = [sys.executable, "-m", "comshift", "sweep", SCN, "--vary", "dp=0.2:1.2:8",
           "--workers", "2", "--out", str(out), "--quiet", "--no-plots",
           "--controller", gated.SPEC]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env)
    rows = out / "rows.jsonl"
    deadline = time.monotonic() + 300
    while (proc.poll() is None and time.monotonic() < deadline
           and not (rows.exists() and rows.read_text().strip())):
        time.sleep(0.05)
    assert gated.blocked(gate, 1, proc=proc)
    proc.send_signal(signal.SIGINT)
    gated.release(gate)
    _, err = proc.communicate(timeout=300)
    kept = [json.loads(x)["run"] for x in rows.read_text().splitlines()]
    assert proc.returncode == 130, err
    assert "--resume" in err and 1 <= len(kept) < 8
    assert len(pd.read_csv(out / "table.csv")) == len(kept)
    done = subprocess.run([sys.executable, "-m", "comshift", "sweep", "--resume", str(out),
                           "--workers", "2", "--quiet", "--no-plots", "--controller",
                           gated.SPEC], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    runs = [json.loads(x)["run"] for x in rows.read_text().splitlines()]
    assert sorted(runs) == list(range(8)) and runs[: len(kept)] == kept  # each run once


# -------------------------------------------------------------------------------------------
# Ray
# -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def comparable(t):
    return t.drop(columns=list(TIMING_COLUMNS)).reset_index(drop=True)


def test_ray_backend_returns_the_local_table(ray_session, local_sweep, tmp_path, capsys):
    out = tmp_path / "ray"
    assert main(["sweep", SCN, "--vary", GRID[0], "--vary", GRID[1], "--backend", "ray",
                 "--out", str(out), "--quiet", "--no-plots"]) == 0
    local = pd.read_parquet(local_sweep / "table.parquet")
    remote = pd.read_parquet(out / "table.parquet")
    assert list(remote.columns) == list(local.columns)
    pd.testing.assert_frame_equal(comparable(remote), comparable(local), check_exact=True)
    capsys.readouterr()


def test_ray_failed_task_is_retried_and_reported(ray_session, tmp_path):
    from comshift.sweep.backends import ray_chunk

    marker = tmp_path / "failed_once"

    def flaky(specs, files):
        if not marker.exists():
            marker.write_text("x")
            raise RuntimeError("injected failure")
        return ray_chunk(specs, files)

    def broken(specs, files):
        raise RuntimeError("always fails")

    defn = make_sweep(SCN, ["dp=0.6"])
    store = SweepDir(tmp_path / "a")
    store.create(defn)
    events = []
    res = run_sweep(store, defn, backend="ray", retries=1, on_event=events.append, task=flaky,
                    plots=False)
    assert res.complete and res.table.outcome[0] == "complete"
    assert len(res.report.retried) == 1 and "injected failure" in events[0]
    assert "retry 1 of 1" in events[0]

    store = SweepDir(tmp_path / "b")
    store.create(defn)
    events.clear()
    res = run_sweep(store, defn, backend="ray", retries=1, on_event=events.append, task=broken,
                    plots=False)
    assert not res.complete and res.report.unfinished == [0]
    assert len(events) == 2 and "failed 2 times" in events[1] and "--resume" in events[1]
    assert Path(tmp_path / "b" / "rows.jsonl").read_text() == ""


# -------------------------------------------------------------------------------------------
# Issue 14: vector keys, plug-ins, provenance, progress
# -------------------------------------------------------------------------------------------
def test_vector_elements_and_whole_vectors_can_be_swept():
    from comshift.sweep.spec import parse_vary

    assert parse_vary("controller.control.K_p.0=22:40:5")[1] == [22.0, 26.5, 31.0, 35.5, 40.0]
    for text in ("k=[22,22,80];[40,40,80]", "k=[22,22,80],[40,40,80]"):
        assert parse_vary(text)[1] == [[22, 22, 80], [40, 40, 80]]
    d = make_sweep(SCN, ["controller.control.K_p.0=22,40",
                         "params.control.D=[10,10,45];[20,20,45]"], engine="reference")
    runs = d.runs()
    assert d.n_runs == 4
    assert runs[1].spec.overrides == {"controller.control.K_p.0": 22,
                                      "params.control.D": [20, 20, 45]}
    assert runs[1].labels["params.control.D"] == "[20, 20, 45]"
    from comshift.scenarios import load_scenario
    from comshift.sim.setup import resolve

    s = resolve(load_scenario(SCN), sets=runs[1].spec.overrides, engine="reference")
    assert s.controller_params.control.K_p == (22.0, 22.0, 80.0)
    assert s.plant_params.control.D == s.controller_params.control.D == (20.0, 20.0, 45.0)


def test_a_vector_and_its_element_in_one_sweep_is_an_error(capsys):
    from comshift.errors import ComshiftInputError

    with pytest.raises(ComshiftInputError, match=r"both set controller\.control\.K_p"):
        make_sweep(SCN, ["controller.control.K_p.0=22,40",
                         "controller.control.K_p=[22,22,80];[40,40,80]"])
    with pytest.raises(ComshiftInputError, match="index 3 is out of range"):
        make_sweep(SCN, ["controller.control.K_p.3=22,40"])


def test_bare_parameter_keys_and_thrust_in_newton_sweep_both_copies():
    d = make_sweep(SCN, ["rotor.thrust_max_n=8,10"], engine="reference")
    assert d.axes[0].key == "params.rotor.thrust_max_n"
    from comshift.scenarios import load_scenario
    from comshift.sim.setup import resolve

    s = resolve(load_scenario(SCN), sets=d.runs()[0].spec.overrides, engine="reference")
    assert s.plant_params.thrust_max_n == pytest.approx(8.0)
    assert s.controller_params.rotor.omega_max_rad_s == pytest.approx((8 / 1.2e-5) ** 0.5)


def test_progress_counts_saturated_and_contact_lost_apart_from_failures():
    import io

    from comshift.sweep.driver import Progress

    p = Progress(5, 0, 0, "t", enabled=False, stream=io.StringIO())
    for outcome in ("complete", "saturated", "contact_lost", "diverged", "error"):
        p.update({"outcome": outcome})
    assert p.failed == 2 and p.events == 2
    assert "2 failed, 2 saturated or lost contact" in p.line()


def test_plugin_spec_goes_to_every_run_and_sweep_json(tmp_path):
    from comshift.sweep.spec import SweepDef

    ex = Path(__file__).parents[1] / "examples" / "prioritised_allocator.py"
    d = make_sweep(SCN, ["dp=0.6"], allocator=f"{ex}:PrioritisedAllocator", engine="reference")
    assert d.runs()[0].spec.allocator == f"{ex.resolve()}:PrioritisedAllocator"
    back = SweepDef.from_json(json.loads(json.dumps(d.to_json())))
    assert back.allocator == d.allocator and back.command == d.command
    from comshift.errors import ComshiftInputError

    with pytest.raises(ComshiftInputError, match="cannot import"):
        make_sweep(SCN, ["dp=0.6"], controller="no_such_mod:X")


@pytest.mark.parametrize(("kw", "needle"), [
    ({"vary": ["frction=0.2,0.4"]}, "--vary 'frction=0.2,0.4': unknown key 'frction'"),
    ({"draws": ["frction=uniform:0.1:0.2"]},
     "--draw 'frction=uniform:0.1:0.2': unknown key 'frction'"),
    ({"sets": ["frction=0.3"]}, "--set 'frction=0.3': unknown key 'frction'"),
    ({"sets": ["phases.nosuch.dp_m=0.3"]}, "--set 'phases.nosuch.dp_m=0.3':"),
    ({"draws": ["friction=uniform:0.1:0.2"], "sets": ["wall.friction=0.3"]},
     "'friction=uniform:0.1:0.2' and 'wall.friction=0.3' both set wall.friction"),
])
def test_every_sweep_option_names_itself_in_key_errors(kw, needle):
    from comshift.errors import ComshiftInputError

    vary = kw.pop("vary", ["dp=0.2,0.4"])
    with pytest.raises(ComshiftInputError) as exc:
        make_sweep(SCN, vary, engine="reference", **kw)
    assert needle in str(exc.value)
