"""Estimators the vehicle could run: the momentum-based external wrench observer."""

from comshift.estimation.observer import (
    DEFAULT_GAIN,
    ObserverInput,
    add_estimates,
    estimate_wrench,
    input_from_log,
    push_force_estimate,
)

__all__ = ["DEFAULT_GAIN", "ObserverInput", "add_estimates", "estimate_wrench",
           "input_from_log", "push_force_estimate"]
