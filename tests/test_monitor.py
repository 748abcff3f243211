"""The persisting-condition timer; the limits simulate's outcomes and the supervisor share."""

from __future__ import annotations

from comshift.monitor import CONTACT_LOST_S, CONTACT_SETTLE_S, SATURATED_S, Persisting
from comshift.monitor.supervisor import CHECKS, RULES, SupervisorConfig
from comshift.sim.outcomes import Outcome, advice


def test_a_condition_counts_from_its_first_step_and_resets_when_it_stops():
    p = Persisting()
    assert p.held(0.0, False) is None
    assert p.held(1.0, True) == 0.0
    assert p.held(1.5, True) == 0.5
    assert p.held(2.0, False) is None
    assert p.held(3.0, True) == 0.0


def test_the_supervisor_defaults_are_the_outcome_limits():
    c = SupervisorConfig()
    assert (c.contact_lost_s, c.saturated_s, c.contact_settle_s) == (
        CONTACT_LOST_S, SATURATED_S, CONTACT_SETTLE_S)
    assert f"{CONTACT_LOST_S} s" in advice(Outcome.CONTACT_LOST)
    assert f"{SATURATED_S} s" in advice(Outcome.SATURATED)


def test_every_rule_that_can_be_switched_off_is_in_the_table():
    assert {r.switch for r in CHECKS} - {None} == set(RULES)
    assert all(r.persist is None or hasattr(SupervisorConfig(), r.persist) for r in CHECKS)
