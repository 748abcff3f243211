"""Helpers shared by the tests: small scenarios built in code."""

from __future__ import annotations

import sys
from pathlib import Path

from comshift.scenarios import Scenario

#: Where the tests keep their data (golden logs and the script that makes them).
DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))


def push_scenario(*, plate=None, dp=0.6, hold=6.0, friction=None, sensors="realistic", seed=0,
                  plate_speed=0.02) -> Scenario:
    """Approach (4 s), hand-over (1 s), a push at ``dp`` held ``hold`` s, then the plate to
    ``plate`` at ``plate_speed`` while pushing (when given); the wall at x = 1 m."""
    phases = [
        {"name": "approach", "duration_s": 4.0, "mode": "navigation", "dp_m": -0.1,
         "position_m": [0.3, 0.0, 1.0], "ramp_s": 2.0},
        {"name": "handover", "duration_s": 1.0, "mode": "interaction"},
        {"name": "push", "duration_s": hold, "mode": "interaction", "dp_m": dp, "ramp_s": 1.5},
    ]
    if plate is not None:
        phases.append({"name": "plate", "duration_s": plate / plate_speed + 5.0,
                       "mode": "interaction", "plate_target_m": plate,
                       "plate_speed_m_s": plate_speed, "settle_s": plate / plate_speed + 2.0})
    wall = {"enabled": True, "x_m": 1.0}
    if friction is not None:
        wall["friction"] = friction
    return Scenario.model_validate({"name": "test_push", "seed": seed, "wall": wall,
                                    "initial": {"p_WB_m": [0.3, 0.0, 1.0]}, "phases": phases,
                                    "sensors": sensors})


def phase(summary: dict, name: str) -> dict:
    """The summary of the phase called ``name``."""
    return next(p for p in summary["phases"] if p["name"] == name)
