"""Run folders are data and results are never lost (issue 20, items 6 and 7).

6. ``rerun``, ``plot`` and ``sweep --resume`` never import the plug-ins a run folder names: a
   module that writes a marker file when imported must never run.
7. ``--force`` rules (``rerun --out``, ``sitl --out``, ``sitl --plate-link``), one lock per output
   folder, a full disk, a failing plug-in, ``faults`` workers that end with their parent.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import ClassVar

import pytest

from comshift.cli import main

SRC = Path(__file__).parents[1] / "src"
EXAMPLE = Path(__file__).parents[1] / "examples" / "prioritised_allocator.py"
QUICK = ["--engine", "reference", "--set", "phases.0.duration_s=0.5", "--set",
         "phases.1.duration_s=0.5", "--quiet", "--no-figures"]

EVIL = """\
import pathlib
pathlib.Path({marker!r}).write_text("imported")


class Ctl:
    def __init__(self, *args, **kwargs):
        pathlib.Path({marker!r}).write_text("built")
"""


def _one_line(err: str) -> str:
    """The single ``comshift: error:`` line of ``err`` (asserts there is nothing else)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].startswith("comshift: error: "), err
    return lines[0]


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(SRC)}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short hover run written by simulate (no plug-in): its folder."""
    out = tmp_path_factory.mktemp("rec") / "run"
    assert main(["simulate", "hover", *QUICK, "--out", str(out)]) == 0
    return out


@pytest.fixture()
def hostile(recorded, tmp_path, monkeypatch):
    """Make a copy of ``recorded`` naming a plug-in that writes a marker when imported.

    Returns a function ``(kind, form) -> (run folder, spec, marker)``; ``form`` is how the
    record names the code: an installed module name, an absolute file path or a relative one
    (relative to the working folder, where the file lies).
    """
    code = tmp_path / "code"
    code.mkdir()
    marker = tmp_path / "MARKER"
    (code / "evilmod.py").write_text(EVIL.format(marker=str(marker)))
    monkeypatch.syspath_prepend(str(code))  # "evilmod" is an importable module name here
    monkeypatch.chdir(code)

    def make(kind: str, form: str) -> tuple[Path, str, Path]:
        spec = {"module": "evilmod:Ctl", "absolute": f"{code / 'evilmod.py'}:Ctl",
                "relative": "evilmod.py:Ctl"}[form]
        run = tmp_path / f"run_{kind}_{form}"
        run.mkdir()
        (run / "log.parquet").write_bytes((recorded / "log.parquet").read_bytes())
        s = json.loads((recorded / "summary.json").read_text())
        s["provenance"][kind] = spec
        (run / "summary.json").write_text(json.dumps(s))
        return run, spec, marker

    return make


def _positive_control(spec: str, marker: Path) -> None:
    """The marker module really runs when imported (so its absence above means something)."""
    from comshift.control.controller import load_plugin

    assert not marker.exists()
    sys.modules.pop("evilmod", None)  # imported by an earlier case: import it afresh
    try:
        load_plugin(spec, "test")
    finally:
        sys.modules.pop("evilmod", None)
    assert marker.read_text() == "imported"


# --- 6. data never runs ----------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["controller", "allocator"])
@pytest.mark.parametrize("form", ["module", "absolute", "relative"])
def test_rerun_names_the_recorded_plugin_and_refuses_without_importing_it(hostile, capsys,
                                                                           kind, form):
    run, spec, marker = hostile(kind, form)
    assert main(["rerun", str(run)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"plug-in {kind} {spec}" in line and f"--{kind} MODULE:CLASS" in line
    assert str(run / "summary.json") in line
    assert not marker.exists()
    assert not (run / "rerun").exists()  # refused before anything was made
    _positive_control(spec, marker)


@pytest.mark.parametrize("kind", ["controller", "allocator"])
def test_plot_draws_a_run_that_names_a_plugin_without_importing_it(hostile, capsys, kind):
    run, spec, marker = hostile(kind, "module")
    assert main(["plot", str(run), "--out", str(run / "f.png")]) == 0
    assert (run / "f.png").stat().st_size > 0
    assert not marker.exists()
    _positive_control(spec, marker)


def test_a_name_read_from_a_record_is_printed_escaped(hostile, capsys):
    run, _, marker = hostile("controller", "module")
    s = json.loads((run / "summary.json").read_text())
    s["provenance"]["controller"] = "evil\x1b[31m\nmod:Ctl"
    (run / "summary.json").write_text(json.dumps(s))
    assert main(["rerun", str(run)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "\x1b" not in line and "evil\\x1b[31m\\nmod:Ctl" in line
    assert not marker.exists()


def test_rerun_runs_the_plugin_given_on_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "hover", *QUICK, "--out", str(out),
                 "--allocator", f"{EXAMPLE}:PrioritisedAllocator"]) == 0
    capsys.readouterr()
    assert main(["rerun", str(out)]) == 2
    assert "prioritised_allocator.py:PrioritisedAllocator" in _one_line(capsys.readouterr().err)
    assert main(["rerun", str(out), "--allocator", f"{EXAMPLE}:PrioritisedAllocator"]) == 0
    assert "log identical to" in capsys.readouterr().out
    # a plug-in given for a run that used none is the user's choice: it runs, the log differs
    # or not, and the new record names it
    s = json.loads((out / "rerun" / "summary.json").read_text())
    assert s["provenance"]["allocator"].endswith("prioritised_allocator.py:PrioritisedAllocator")


def _small_sweep(out: Path) -> None:
    from comshift.sweep import SweepDir, make_sweep

    SweepDir(out).create(make_sweep("push_map_fast", ["dp=0.3,0.4"], engine="reference"))


@pytest.mark.parametrize("kind", ["controller", "allocator"])
def test_sweep_resume_never_imports_the_plugin_its_folder_names(hostile, tmp_path, capsys, kind):
    _, spec, marker = hostile(kind, "module")
    d = tmp_path / "sw"
    _small_sweep(d)
    data = json.loads((d / "sweep.json").read_text())
    data[kind] = spec
    (d / "sweep.json").write_text(json.dumps(data))
    assert main(["sweep", "--resume", str(d), "--workers", "1", "--quiet", "--no-plots"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"plug-in {kind} {spec}" in line and f"--{kind}" in line
    assert not marker.exists()
    assert not (d / "rows.jsonl").exists() or not (d / "rows.jsonl").read_text().strip()
    # another plug-in given in its place is refused too (rows of two plug-ins never mix)
    other = ("comshift.control.controller:Controller" if kind == "controller"
             else f"{EXAMPLE}:PrioritisedAllocator")
    assert main(["sweep", "--resume", str(d), f"--{kind}", other, "--quiet", "--no-plots"]) == 2
    assert "rows of two plug-ins would mix" in _one_line(capsys.readouterr().err)
    assert not marker.exists()
    _positive_control(spec, marker)


# --- 7. nothing lost, nothing overwritten ----------------------------------------------------
def _no_run(*args, **kwargs):
    raise AssertionError("the run started before the output folder was checked")


def test_rerun_out_needs_force_and_is_checked_before_running(recorded, tmp_path, capsys,
                                                             monkeypatch):
    out = tmp_path / "again"
    assert main(["rerun", str(recorded), "--out", str(out)]) == 0
    before = (out / "summary.json").read_bytes()
    capsys.readouterr()
    monkeypatch.setattr("comshift.sim.run.run", _no_run)
    assert main(["rerun", str(recorded), "--out", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"--out {out}" in line and "holds results already" in line and "--force" in line
    assert (out / "summary.json").read_bytes() == before
    # the recorded run's own folder is never the output, not even with --force
    assert main(["rerun", str(recorded), "--out", str(recorded), "--force"]) == 2
    assert "the recorded run's own folder" in _one_line(capsys.readouterr().err)
    monkeypatch.undo()
    assert main(["rerun", str(recorded), "--out", str(out), "--force"]) == 0
    assert "log identical to" in capsys.readouterr().out


def _holder(folder: Path) -> subprocess.Popen:
    """A second process that holds the lock of ``folder`` until it is killed."""
    code = ("import sys, time\n"
            "from comshift.cli._common import lock_out_dir\n"
            "lock = lock_out_dir(sys.argv[1])\n"
            "print('locked', flush=True)\n"
            "time.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE,
                            text=True, env=_env())
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_second_simulate_into_a_running_ones_folder_is_refused(tmp_path, capsys):
    """A real simulate runs in a subprocess; a second one into its folder is refused."""
    out = tmp_path / "busy"
    proc = subprocess.Popen([sys.executable, "-m", "comshift", "simulate", "hover", "--engine",
                             "reference", "--set", "phases.0.duration_s=3000", "--quiet",
                             "--no-figures", "--out", str(out)], env=_env(),
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / ".comshift.lock").exists() and proc.poll() is None \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read()
        for extra in ([], ["--force"]):
            assert main(["simulate", "hover", *QUICK, "--out", str(out), *extra]) == 2
            line = _one_line(capsys.readouterr().err)
            assert f"--out {out}: in use by another comshift process (pid {proc.pid})" in line
        assert not (out / "summary.json").exists()
    finally:
        proc.kill()
        proc.wait(30)
    # a killed holder leaves no stale lock: the folder is free again at once
    assert main(["simulate", "hover", *QUICK, "--out", str(out)]) == 0
    assert (out / "summary.json").is_file() and not (out / ".comshift.lock").exists()


def test_locked_folders_refuse_rerun_sweep_resume_and_faults(recorded, tmp_path, capsys):
    sweep = tmp_path / "sw"
    _small_sweep(sweep)
    out = tmp_path / "rr"
    holders = [_holder(sweep), _holder(out)]
    try:
        assert main(["sweep", "--resume", str(sweep), "--workers", "1", "--quiet",
                     "--no-plots"]) == 2
        line = _one_line(capsys.readouterr().err)
        assert f"--resume {sweep}: in use by another comshift process" in line
        assert not (sweep / "rows.jsonl").read_text().strip()  # no run was made
        assert main(["rerun", str(recorded), "--out", str(out)]) == 2
        assert f"--out {out}: in use" in _one_line(capsys.readouterr().err)
        assert not (out / "summary.json").exists()
    finally:
        for h in holders:
            h.kill()
            h.wait(30)
    assert main(["sweep", "--resume", str(sweep), "--workers", "1", "--quiet",
                 "--no-plots"]) == 0
    assert len((sweep / "rows.jsonl").read_text().splitlines()) == 2


def test_two_resumes_of_one_sweep_at_once(tmp_path):
    """Two real ``sweep --resume`` processes of one folder: while the first runs (its runs held
    at a gate, tests/data/gated.py), the second is refused in one line; no run has two rows."""
    import gated

    d, gate = tmp_path / "sw", tmp_path / "gate"
    from comshift.sweep import SweepDir, make_sweep

    n = 4
    SweepDir(d).create(make_sweep("push_map_fast", [f"dp=0.2:1.2:{n}"], engine="reference",
                                  controller=gated.SPEC))
    cmd = [sys.executable, "-m", "comshift", "sweep", "--resume", str(d), "--workers", "1",
           "--quiet", "--no-plots", "--controller", gated.SPEC]
    env = {**_env(), **gated.closed_gate(gate)}
    first = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, text=True)
    try:
        assert gated.blocked(gate, proc=first)
        second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    finally:
        gated.release(gate)
    err = first.communicate(timeout=900)[1]
    assert first.returncode == 0, err
    assert second.returncode == 2, second.stderr
    assert "in use by another comshift process" in _one_line(second.stderr)
    runs = [json.loads(x)["run"] for x in (d / "rows.jsonl").read_text().splitlines()]
    assert sorted(runs) == list(range(n))  # each run once


def _full_disk_on(name: str, monkeypatch) -> None:
    """Writes to the temporary file of ``name`` fail half way, as on a full disk."""
    import pandas as pd

    real_text, real_parquet = Path.write_text, pd.DataFrame.to_parquet

    def write_text(self, data, *args, **kwargs):
        if self.name.startswith(f".{name}."):
            real_text(self, data[: len(data) // 2], *args, **kwargs)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_text(self, data, *args, **kwargs)

    def to_parquet(self, path, *args, **kwargs):
        if Path(path).name.startswith(f".{name}."):
            Path(path).write_bytes(b"PAR1 torn")
            raise OSError("[Errno 28] Error writing bytes to file. Detail: [errno 28] No space "
                          "left on device")  # as pyarrow says it: no errno, no file name
        return real_parquet(self, path, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)
    monkeypatch.setattr(pd.DataFrame, "to_parquet", to_parquet)


@pytest.mark.parametrize("name", ["log.parquet", "summary.json"])
def test_a_full_disk_keeps_the_previous_result_and_names_the_file(tmp_path, capsys,
                                                                   monkeypatch, name):
    out = tmp_path / "r"
    assert main(["simulate", "hover", *QUICK, "--out", str(out)]) == 0
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    capsys.readouterr()
    with monkeypatch.context() as m:
        _full_disk_on(name, m)
        rc = main(["simulate", "hover", *QUICK, "--seed", "3", "--out", str(out),
                   "--force"])
    assert rc == 1
    line = _one_line(capsys.readouterr().err)
    assert f"{out / name}: cannot write it: No space left on device" in line
    after = {f.name: f.read_bytes() for f in out.iterdir()}
    assert after == before  # the previous result whole, no temporary file, no lock file left
    # into a new folder: nothing at all (never a log without its summary)
    fresh = tmp_path / "new" / "r"
    with monkeypatch.context() as m:
        _full_disk_on(name, m)
        assert main(["simulate", "hover", *QUICK, "--out", str(fresh)]) == 1
    assert str(fresh / name) in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "new").exists()
    assert main(["simulate", "hover", *QUICK, "--out", str(fresh)]) == 0  # nothing blocks it


FAILING = """\
import sys

from comshift.control.controller import Controller


class Fails(Controller):
    calls = 0

    def step_rows(self, est, ref, out):
        type(self).calls += 1
        if type(self).calls > 100:
            {action}
        super().step_rows(est, ref, out)
"""


@pytest.mark.parametrize(("action", "said"), [
    ("raise RuntimeError('boom')", "raised RuntimeError: boom"),
    ("sys.exit(0)", "called sys.exit(0)"),
    ("raise KeyError('k')", "raised KeyError"),
])
def test_a_failing_plugin_keeps_the_log_so_far_and_exits_non_zero(tmp_path, capsys, action,
                                                                   said):
    import pandas as pd

    plug = tmp_path / f"fails_{abs(hash(action))}.py"
    plug.write_text(FAILING.format(action=action))
    out = tmp_path / "r"
    spec = f"{plug}:Fails"
    assert main(["simulate", "hover", *QUICK, "--out", str(out), "--controller", spec]) == 1
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "plugin_error"
    assert said in s["outcome_message"] and "step_rows" in s["outcome_message"]
    assert "plugin_error" in cap.out
    log = pd.read_parquet(out / "log.parquet")
    assert 100 <= len(log) and log.t_s.iloc[-1] <= s["sim_time_s"] < 1.0
    # rerun with the same plug-in: the same failure, the log kept, non-zero
    assert main(["rerun", str(out), "--controller", spec]) == 1
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err and said in cap.err
    assert json.loads((out / "rerun" / "summary.json").read_text())["outcome"] == "plugin_error"


@pytest.mark.parametrize("where", ["import", "build"])
def test_a_plugin_that_exits_while_loaded_is_one_line(tmp_path, capsys, where):
    plug = tmp_path / f"exits_{where}.py"
    body = ("import sys\nsys.exit(0)\nclass C: pass\n" if where == "import" else
            "import sys\nclass C:\n    def __init__(self, *a, **k):\n        sys.exit(0)\n")
    plug.write_text(body)
    out = tmp_path / "r"
    assert main(["simulate", "hover", *QUICK, "--out", str(out),
                 "--controller", f"{plug}:C"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "sys.exit(0)" in line and f"{plug}:C" in line
    assert not out.exists()


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(p) for p in text.split()]


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_faults_workers_die_with_their_sigkilled_parent(tmp_path):
    import yaml

    from conftest import push_scenario

    scn = push_scenario(dp=0.4, hold=60.0)
    (tmp_path / "scn.yaml").write_text(yaml.safe_dump(scn.model_dump(mode="json")))
    study = tmp_path / "study.yaml"
    study.write_text(yaml.safe_dump({
        "title": "t", "engine": "reference", "scenario": "scn.yaml",
        "moments": {"push": {"phase": "push", "after_s": 3.0}},
        "faults": [{"kind": "wall", "action": "remove"},
                   {"kind": "gyro_bias", "bias_rad_s": [0.0, 0.0, 0.02]},
                   {"kind": "mocap_dropout", "duration_s": 0.6}]}))
    proc = subprocess.Popen([sys.executable, "-m", "comshift", "faults", str(study), "--out",
                             str(tmp_path / "m"), "--workers", "2", "--quiet"], env=_env(),
                            stderr=subprocess.PIPE, text=True)
    kids: list[int] = []
    try:
        deadline = time.monotonic() + 180
        while len(kids) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
            kids = _children(proc.pid)
        assert proc.poll() is None, f"the matrix (60 s runs) ended first ({proc.returncode})"
        assert len(kids) >= 2
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
    deadline = time.monotonic() + 20
    alive = kids
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in kids if _alive(p)]
    for p in alive:  # leave nothing behind, then fail
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers {alive} outlived their parent"


# --- sitl --out and --plate-link -------------------------------------------------------------
class _FakeVehicle:
    """Stands in for the SITL vehicle (no DDS): records what it saw of the plate link."""

    seen: ClassVar[dict[str, object]] = {}

    def __init__(self, setup, cfg, bus, plate):
        self.plate = plate

    def run(self, duration, **kw):
        link = Path(_FakeVehicle.seen["link"]) if "link" in _FakeVehicle.seen else None
        if link is not None:
            _FakeVehicle.seen["during"] = (link.is_symlink(), os.readlink(link)
                                           if link.is_symlink() else None)
            _FakeVehicle.seen["emulator"] = str(self.plate[0].path)
        if _FakeVehicle.seen.get("fail"):
            raise RuntimeError("the vehicle failed")
        return True

    def write_truth(self, out):
        (Path(out) / "truth.parquet").write_text("truth")


@pytest.fixture()
def fake_sitl(monkeypatch):
    pytest.importorskip("mujoco")
    monkeypatch.setattr("comshift.cli.flight._dds", lambda kind, cfg, command: object())
    monkeypatch.setattr("comshift.flight.sitl.SitlVehicle", _FakeVehicle)
    _FakeVehicle.seen = {}
    return _FakeVehicle.seen


def test_sitl_plate_link_never_replaces_what_is_there(tmp_path, capsys, fake_sitl):
    target = tmp_path / "mine"
    target.write_text("keep me")
    link = tmp_path / "ttyPLATE"
    link.symlink_to(target)
    assert main(["sitl", "hover", "--plate-link", str(link), "--duration", "1"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert f"--plate-link {link}: exists already (a link to" in line
    assert link.is_symlink() and os.readlink(link) == str(target)
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "gone")
    assert main(["sitl", "hover", "--plate-link", str(dangling), "--duration", "1"]) == 2
    assert "exists already" in _one_line(capsys.readouterr().err)
    assert dangling.is_symlink()
    for what in ("file", "folder"):
        p = tmp_path / what
        p.write_text("x") if what == "file" else p.mkdir()
        assert main(["sitl", "hover", "--plate-link", str(p), "--duration", "1"]) == 2
        assert f"exists already (a {what})" in _one_line(capsys.readouterr().err)
        assert p.exists()
    assert target.read_text() == "keep me"
    assert "during" not in fake_sitl  # refused before the vehicle ran
    assert main(["sitl", "hover", "--plate-link", str(tmp_path / "no" / "tty"),
                 "--duration", "1"]) == 2
    assert "does not exist" in _one_line(capsys.readouterr().err)


@pytest.mark.parametrize("fail", [False, True])
def test_sitl_removes_only_the_link_it_made(tmp_path, capsys, fake_sitl, fail):
    link = tmp_path / "ttyPLATE"
    fake_sitl.update(link=str(link), fail=fail)
    if fail:
        with pytest.raises(RuntimeError):
            main(["sitl", "hover", "--plate-link", str(link), "--duration", "1"])
    else:
        assert main(["sitl", "hover", "--plate-link", str(link), "--duration", "1"]) == 0
    assert fake_sitl["during"] == (True, fake_sitl["emulator"])
    assert not os.path.lexists(link)  # its own link, gone again


def test_sitl_out_needs_force_and_is_locked(tmp_path, capsys, fake_sitl):
    out = tmp_path / "truth"
    assert main(["sitl", "hover", "--out", str(out), "--duration", "1"]) == 0
    assert (out / "truth.parquet").read_text() == "truth"
    (out / "truth.parquet").write_text("first")
    capsys.readouterr()
    assert main(["sitl", "hover", "--out", str(out), "--duration", "1"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "holds results already (truth.parquet)" in line and "--force" in line
    assert (out / "truth.parquet").read_text() == "first"
    h = _holder(out)
    try:
        assert main(["sitl", "hover", "--out", str(out), "--duration", "1", "--force"]) == 2
        assert "in use by another comshift process" in _one_line(capsys.readouterr().err)
    finally:
        h.kill()
        h.wait(30)
    assert (out / "truth.parquet").read_text() == "first"
    assert main(["sitl", "hover", "--out", str(out), "--duration", "1", "--force"]) == 0
    assert (out / "truth.parquet").read_text() == "truth"
