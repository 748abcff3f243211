import pytest

from comshift.scenarios import load_scenario
from comshift.sim.pool import make_specs, run_batch, run_one
from comshift.sim.run import run
from comshift.sim.setup import resolve

SHORT = {"phases.0.duration_s": 1.0, "phases.1.duration_s": 1.0}


def test_batch_rows_equal_individual_runs():
    variations = [{**SHORT, "params.mass.total_kg": m} for m in (3.0, 3.3)]
    specs = make_specs("hover", variations, seeds=(0, 1), engine="reference")
    assert len(specs) == 4
    table = run_batch(specs, workers=2)
    assert list(table.run) == [0, 1, 2, 3]
    for _, row in table.iterrows():
        scn = load_scenario("hover", SHORT)
        ref = run(resolve(scn, sets={"params.mass.total_kg": row["params.mass.total_kg"]},
                          engine="reference", seed=int(row.seed))).summary
        for ph in ref["phases"]:
            assert row[f"{ph['name']}.pos_rmse_m"] == pytest.approx(ph["pos_rmse_m"], rel=1e-12)
        assert row.outcome == ref["outcome"]


def test_bad_variation_is_an_error_row():
    row = run_one(make_specs("hover", [{"params.mass.nope": 1.0}], engine="reference")[0])
    assert row["outcome"] == "error" and "nope" in row["error"]
