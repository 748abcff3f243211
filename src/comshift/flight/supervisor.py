"""The flight supervisor: :mod:`comshift.monitor.supervisor`, re-exported for flight code."""

from comshift.monitor.supervisor import (
    CHECKS,
    CLEARABLE,
    COMMAND_OF,
    FAILSAFE,
    FINAL,
    NOMINAL,
    OFFBOARD,
    RULES,
    SEVERITY,
    Cause,
    Command,
    Decision,
    Event,
    Operator,
    PlanState,
    PlateFault,
    Rule,
    Supervisor,
    SupervisorConfig,
    SupervisorInput,
    SupervisorState,
)

__all__ = ["CHECKS", "CLEARABLE", "COMMAND_OF", "FAILSAFE", "FINAL", "NOMINAL", "OFFBOARD", "RULES",
           "SEVERITY", "Cause", "Command", "Decision", "Event", "Operator", "PlanState",
           "PlateFault", "Rule", "Supervisor", "SupervisorConfig", "SupervisorInput",
           "SupervisorState"]
