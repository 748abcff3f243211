"""Estimators the vehicle could run: the momentum-based external wrench observer."""

from comshift.estimation.observer import add_estimates, estimate_wrench, input_from_log

__all__ = ["add_estimates", "estimate_wrench", "input_from_log"]
