"""Regenerate the golden logs of tests/test_sim_loop.py (run only on purpose).

    python tests/data/make_golden_logs.py

Each golden log is a short closed-loop run on one engine (:func:`golden_scenario`: approach in
navigation mode, the switch to interaction mode, contact and a push at dp = 0.6 m, the plate
moving while pushing; realistic sensors), every :data:`EVERY`-th control step stored as
float64 with its column names. A change that
moves them is a change of the physics, the controller or the sensors: look at why before you
regenerate.

``golden_push_reference_regularised.npz`` is not written here: it is the reference plant's golden
log from before stick-slip friction (issue 12), which the option
``foam.friction_model: regularised`` must keep reproducing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from comshift.scenarios import Scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve

HERE = Path(__file__).parent
#: Every how many control steps a row is kept.
EVERY = 5
#: The golden runs: (file stem, engine).
GOLDEN = (("golden_push_reference", "reference"), ("golden_push_mujoco", "mujoco"))


def golden_scenario() -> Scenario:
    """4.5 s: approach, switch, contact, push at dp = 0.6 m, plate to 0.02 m while pushing."""
    return Scenario.model_validate({
        "name": "golden_push", "seed": 4, "wall": {"enabled": True, "x_m": 1.0},
        "initial": {"p_WB_m": [0.40, 0.02, 1.0]},
        "phases": [
            {"name": "approach", "duration_s": 1.0, "mode": "navigation", "dp_m": -0.02,
             "position_m": [0.42, 0.0, 1.0], "ramp_s": 0.5},
            {"name": "handover", "duration_s": 0.5, "mode": "interaction"},
            {"name": "push", "duration_s": 1.5, "mode": "interaction", "dp_m": 0.6,
             "ramp_s": 0.5},
            {"name": "plate", "duration_s": 1.5, "mode": "interaction",
             "plate_target_m": 0.02, "plate_speed_m_s": 0.02}]})


def golden_run(engine: str) -> tuple[np.ndarray, list[str]]:
    """The log of a golden run: (rows, columns)."""
    log = run(resolve(golden_scenario(), engine=engine), observer=False).log
    return log.to_numpy(dtype=float)[::EVERY], list(log.columns)


def main() -> None:
    for stem, engine in GOLDEN:
        rows, cols = golden_run(engine)
        np.savez_compressed(HERE / f"{stem}.npz", rows=rows, columns=np.array(cols))
        print(f"wrote {stem}.npz: {rows.shape}")


if __name__ == "__main__":
    main()
