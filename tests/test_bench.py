"""The benchmark harness runs and reports its keys (no timing assertions)."""

from __future__ import annotations

import json

from comshift import bench
from comshift.cli import build_parser, main
from comshift.sim.setup import resolve


def test_control_step_bench_keys():
    out = bench.bench_control_step(300)
    assert set(out) == {"samples", "median_us", "p99_us", "rows_median_us", "rows_p99_us"}
    assert 0 < out["median_us"] <= out["p99_us"]
    assert 0 < out["rows_median_us"] <= out["rows_p99_us"]


def test_mujoco_closed_and_raw_replays_the_same_run():
    out = bench.mujoco_closed_and_raw(resolve(bench.batch_scenario(0.4), engine="mujoco"))
    assert out["outcome"] == "complete"
    assert out["sim_time_s"] == 0.4
    assert out["ratio"] > 0 and out["raw_steps_per_s"] > 0
    assert out["contact_fraction"] > 0.5  # the batch scenario pushes from the first step


def test_batch_bench_and_targets():
    rows = bench.bench_batch("reference", (1, 4), {1: 0.2, 4: 0.1})
    assert [r["n"] for r in rows] == [1, 4]
    assert all(r["complete_fraction"] == 1.0 and r["vehicle_steps_per_s"] > 0 for r in rows)
    out = {"control_step": {"median_us": 9.0}, "mujoco": {"ratio": 0.7,
           "contact_real_time_factor": 90.0}, "reference": {"real_time_factor": 600.0},
           "batch": {"reference": rows, "mujoco": []}}
    t = bench.targets(out)
    assert set(t) == set(bench.TARGETS)
    assert t["control_step_median_us"]["met"] is True
    assert t["mujoco_contact_real_time_factor"]["met"] is False
    assert t["batch_mujoco_n1000_vehicle_steps_per_s"]["met"] is None
    json.dumps(t)


def test_bench_command_is_registered(capsys):
    args = build_parser().parse_args(["bench", "--json", "--quick"])
    assert args.json and args.quick
    try:
        main(["bench", "--help"])
    except SystemExit as exc:
        assert exc.code == 0
    assert "--quick" in capsys.readouterr().out


def test_gym_bench_rows():
    import pytest

    pytest.importorskip("gymnasium")
    for engine in ("reference", "mujoco"):
        rows = bench.bench_gym(engine, (1, 3), {1: 0.2, 3: 0.1})
        assert [r["n"] for r in rows] == [1, 3]
        assert [r["steps"] for r in rows] == [2, 1]  # 0.1 s per environment step
        for r in rows:
            assert r["complete_fraction"] == 1.0
            # 25 control periods of 4 physics steps per environment step
            assert r["vehicle_steps_per_s"] == pytest.approx(100 * r["env_steps_per_s"])


def test_quick_push_is_a_valid_shortened_push():
    """--quick's push resolves (its plate phases are long enough for their travel) and is the
    push with 4 s plate phases: 48 s instead of 124 s."""
    full = bench._push_setup("reference", False).scenario
    quick = bench._push_setup("reference", True).scenario
    assert sum(p.duration_s for p in full.phases) == 124.0
    assert sum(p.duration_s for p in quick.phases) == 48.0
    moved = [p for p in quick.phases if p.plate_speed_m_s]
    assert moved and all(0.18 / p.plate_speed_m_s <= p.settle_s for p in moved)
