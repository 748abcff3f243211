"""The fault matrix (comshift.sweep.faults, ``comshift faults``) on a small study."""

from __future__ import annotations

import json

import pytest
import yaml

from comshift.cli import main
from comshift.errors import ComshiftInputError
from comshift.sweep.faults import load_fault_study
from conftest import push_scenario

STUDY = {
    "title": "test matrix",
    "engine": "reference",
    "moments": {"push": {"phase": "push", "after_s": 3.0}, "touch": {"after_contact_s": 0.5}},
    "faults": [{"kind": "wall", "action": "remove"},
               {"kind": "mocap_dropout", "duration_s": 0.6},
               {"kind": "gyro_bias", "bias_rad_s": [0.0, 0.0, 0.02]}],
}


@pytest.fixture()
def study(tmp_path):
    scn = push_scenario(dp=0.4, hold=7.0)
    (tmp_path / "scn.yaml").write_text(yaml.safe_dump(scn.model_dump(mode="json")))
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump({**STUDY, "scenario": "scn.yaml"}))
    return path


def test_matrix_rows_outcomes_and_the_supervisor_replay(study, tmp_path):
    out = tmp_path / "m"
    assert main(["faults", str(study), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    data = json.loads((out / "matrix.json").read_text())
    rows = {r["label"]: r for r in data["rows"] if r["moment"] in ("push", "-")}
    assert rows["none"]["outcome"] == "complete"
    # moments after touch: 0.5 s after the fault-free run's first contact (issue 24)
    t_c = rows["none"]["t_contact_s"]
    assert t_c is not None and t_c > 0
    touch = [r for r in data["rows"] if r["moment"] == "touch"]
    assert len(touch) == 3 and all(r["t_fault_s"] == pytest.approx(t_c + 0.5) for r in touch)
    assert all(r["f_before_N"] is not None for r in touch)
    gone = rows["wall removed"]
    assert gone["outcome"] == "contact_lost"
    assert gone["f_lost_N"] >= 0.95 * gone["f_before_N"]  # all of the push
    assert gone["f_kept_N"] < 0.1 * gone["f_before_N"] and gone["push_lost_s"] < 1.0
    assert gone["vehicle_lost_s"] is None  # contact lost, the vehicle is not
    assert gone["supervisor_caught"] and gone["supervisor_failsafe"] == "retreat"
    assert gone["supervisor_cause"] == "contact_lost"
    drop = rows["mocap dropout"]
    assert drop["supervisor_caught"] and drop["supervisor_failsafe"] == "hold"
    assert 0.0 < drop["supervisor_caught_s"] < 0.6  # stale odometry, within the dropout
    small = rows["gyro bias"]
    assert small["outcome"] == "complete" and small["recover_s"] is not None
    assert not small["supervisor_caught"]
    for name in ("matrix.csv", "matrix.md", "matrix.png"):
        assert (out / name).stat().st_size > 0
    assert "wall removed" in (out / "matrix.md").read_text()
    # results are not overwritten without --force
    assert main(["faults", str(study), "--out", str(out), "--workers", "1", "--quiet"]) == 2


@pytest.mark.parametrize("change, words", [
    ({"moments": {"x": {"phase": "nosuch"}}}, "no phase 'nosuch'"),
    ({"moments": {"x": {"phase": "push", "after_contact_s": 0.5}}}, "exactly one of"),
    ({"faults": [{"kind": "rotor", "rotor": 1, "at_s": 3.0}]}, "sets the start"),
    ({"faults": [{"kind": "rotor"}]}, "needs rotor"),
    ({"faults": []}, "faults"),
])
def test_bad_studies_are_refused_in_one_line(study, change, words):
    data = {**yaml.safe_load(study.read_text()), **change}
    study.write_text(yaml.safe_dump(data))
    with pytest.raises(ComshiftInputError, match=words):
        load_fault_study(study)


def test_the_bundled_study_loads():
    s = load_fault_study("studies/faults.yaml")
    assert len(s.faults) >= 10 and set(s.moments) == {"contact", "plate_moving", "full_push"}


def test_the_matrix_figure_leaves_the_callers_matplotlib_backend_alone(tmp_path):
    """``figure`` draws on a figure of its own: a notebook's or a GUI's backend is not switched."""
    import os
    import subprocess
    import sys

    code = (
        "import matplotlib, sys\n"
        "from pathlib import Path\n"
        "from comshift.sweep.faults import figure\n"
        "rows = [{'fault': -1, 'moment': 'hold', 'label': '', 'outcome': 'complete'},\n"
        "        {'fault': 0, 'moment': 'hold', 'label': 'rotor 1 out', 'outcome': 'flipped',\n"
        "         'f_lost_N': 3.0, 'fail_s': 1.2},\n"
        "        {'fault': 1, 'moment': 'hold', 'label': 'mocap frozen', 'outcome': 'complete',\n"
        "         'f_lost_N': 0.4, 'recover_s': 0.8, 'supervisor_caught': True}]\n"
        "figure(rows, ['hold'], 'test', Path(sys.argv[1]))\n"
        "print(matplotlib.get_backend())\n")
    out = tmp_path / "m.png"
    env = {**os.environ, "MPLBACKEND": "svg"}
    r = subprocess.run([sys.executable, "-c", code, str(out)], env=env, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "svg"
    assert out.read_bytes().startswith(b"\x89PNG") and out.stat().st_size > 5000
