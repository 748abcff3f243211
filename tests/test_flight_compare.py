"""``comshift compare``: a run beside another, or beside its own simulation, per phase."""

from __future__ import annotations

import json
import math

import pytest

from comshift.flight.compare import compare_phases, format_table
from conftest import push_scenario


def _summary(forces: dict[str, float], dp: dict[str, float | None]) -> dict:
    return {"scenario": "s", "phases": [
        {"name": n, "mode": "interaction" if dp[n] is not None else "navigation",
         "dp_m": dp[n], "f_contact_mean_N": f, "plate_l_m": 0.0, "pos_rmse_m": 0.01,
         "contact_fraction": 1.0, "t_start_s": 0.0, "t_end_s": 1.0, "stats_from_s": 0.5}
        for n, f in forces.items()]}


def test_phases_are_matched_by_name_and_pushing_ones_named():
    dp = {"approach": None, "push": 0.6, "extra": 0.4}
    a = _summary({"approach": 0.1, "push": 13.5, "extra": 9.0}, dp)
    b = _summary({"approach": 0.0, "push": 13.0}, dp)
    rows = compare_phases(a, b)
    assert [r["phase"] for r in rows] == ["approach", "push"]  # "extra": not in b
    push = rows[1]
    assert push["pushing"] and not rows[0]["pushing"]
    assert push["f_diff_pct"] == pytest.approx(100 * 0.5 / 13.0)
    assert math.isnan(rows[0]["f_diff_pct"])  # against 0 N: no percentage
    table = format_table(rows, ("flown", "simulated"))
    assert "| push (push) | interaction | 13.50 | 13.00 | +3.85 |" in table
    assert "| approach | navigation | 0.10 | 0.00 | - |" in table


def test_compare_simulates_the_recorded_plan_and_writes_table_and_figure(tmp_path, capsys):
    """One command: the run's own plan simulated beside it (here a simulate folder stands in
    for a flown one: the same record); identical runs differ by 0 %."""
    import yaml

    from comshift.cli import main

    plan = tmp_path / "plan.yaml"
    plan.write_text(yaml.safe_dump(push_scenario(dp=0.6, hold=3.0).model_dump(mode="json")))
    run = tmp_path / "run"
    assert main(["simulate", str(plan), "--engine", "reference", "--out", str(run),
                 "--no-figures", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["compare", str(run), "--engine", "reference"]) == 0
    out = capsys.readouterr().out
    assert "| push (push) | interaction |" in out and "+0.00 % (push)" in out
    for name in ("compare.md", "compare.json", "compare.png"):
        assert (run / name).is_file()
    assert (run / "simulated" / "summary.json").is_file()
    rows = json.loads((run / "compare.json").read_text())["phases"]
    push = next(r for r in rows if r["phase"] == "push")
    assert push["f_a_N"] == pytest.approx(push["f_b_N"]) and push["f_b_N"] > 10.0
    # two folders given: nothing simulated
    assert main(["compare", str(run), str(run / "simulated"), "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "compare.png").is_file()
    capsys.readouterr()
    assert main(["compare", str(run), str(run / "simulated"), "--truth", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"comshift: error: --truth {tmp_path}")


def test_compare_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    from comshift.cli import main

    assert main(["compare", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a folder" in err


def test_the_sitl_truth_is_matched_on_the_common_time_stamps():
    import numpy as np
    import pandas as pd

    from comshift.flight.compare import with_truth

    t0 = 1_700_000_000_000_000  # epoch us, as PX4's stamps
    truth = pd.DataFrame({"timestamp_us": t0 + np.arange(0, 2_000_001, 4000),
                          "f_n_N": np.linspace(0.0, 20.0, 501)})
    log = pd.DataFrame({"t_s": np.arange(0.0, 1.0, 0.004),
                        "time_us": t0 + 500_000 + np.arange(250) * 4000})
    out = with_truth(log, truth)
    np.testing.assert_allclose(out.f_n_true_N, 5.0 + 20.0 * np.arange(250) * 0.004 / 2.0)
    late = with_truth(log.assign(time_us=log.time_us + 10_000_000), truth)
    assert late.f_n_true_N.isna().all()  # outside the truth's span: no value
    dp = {"push": 0.6}
    a = _summary({"push": 13.5}, dp)
    rows = compare_phases(a, _summary({"push": 13.0}, dp), None, out)
    assert rows[0]["f_a_true_N"] == pytest.approx(out.f_n_true_N[out.t_s >= 0.5].mean())
    with pytest.raises(ValueError, match="the flight log has no time_us column"):
        with_truth(log.drop(columns="time_us"), truth)

