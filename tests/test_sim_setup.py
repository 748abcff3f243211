"""Run setup (:mod:`comshift.sim.setup`): parameter copies and the checks made before a run."""

import pytest

from comshift.errors import ComshiftInputError
from comshift.scenarios import load_scenario
from comshift.sim.setup import resolve


def test_phase_too_short_for_its_plate_travel_is_an_error():
    # 0.18 m at 0.01 m/s needs 18 s; 22 s is enough, 17.9 s is not
    resolve(load_scenario("scenario1-fast-v1"))
    with pytest.raises(ComshiftInputError, match=r"plate_to_0.18' is too short.*needs 18 s"):
        resolve(load_scenario("scenario1-fast-v1"), sets={"phases.3.duration_s": 17.9,
                                                                "phases.3.settle_s": None})
    # raising the phase's plate speed makes the same phase long enough
    resolve(load_scenario("scenario1-fast-v1"),
            sets={"phases.3.duration_s": 9.0, "phases.3.settle_s": None,
                  "phases.3.plate_speed_m_s": 0.02})
    # the controller's own plate speed applies where the phase sets none
    with pytest.raises(ComshiftInputError, match=r"at 0.001 m/s needs 180 s"):
        resolve(load_scenario("scenario1-fast-v1"), sets={"phases.3.plate_speed_m_s": None})


def test_plate_move_in_a_navigation_phase_is_an_error():
    with pytest.raises(ComshiftInputError, match="the plate moves only in interaction"):
        resolve(load_scenario("scenario1-fast-v1"), sets={"phases.0.plate_target_m": 0.1})


def test_resolve_takes_a_bundled_scenario_name():
    by_name = resolve("push", sets={"wall.friction": 0.4})
    by_object = resolve(load_scenario("push"), sets={"wall.friction": 0.4})
    assert by_name.scenario == by_object.scenario
    assert by_name.scenario.wall.friction == 0.4
    assert by_name.plant_params == by_object.plant_params
    assert by_name.controller_params == by_object.controller_params


def test_resolve_unknown_scenario_name_is_one_line_with_a_hint():
    hint = r"unknown scenario 'pusj'.*did you mean 'push'\?"
    with pytest.raises(ComshiftInputError, match=hint) as exc:
        resolve("pusj")
    assert "\n" not in str(exc.value)
    with pytest.raises(ComshiftInputError, match=r"scenario must be a Scenario.*not a int"):
        resolve(42)  # type: ignore[arg-type]
