"""Scenario schema and the bundled library of YAML scenarios."""

from comshift.scenarios.load import library_names, load_scenario
from comshift.scenarios.schema import PhaseSpec, Scenario

__all__ = ["PhaseSpec", "Scenario", "library_names", "load_scenario"]
