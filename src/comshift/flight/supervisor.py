"""The flight supervisor: :mod:`comshift.monitor.supervisor`, re-exported for flight code."""

from comshift.monitor.supervisor import *  # noqa: F403
