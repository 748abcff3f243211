"""Controller of the aerial manipulator: attitude, impedance, allocation, navigation, plate.

The law is written once, in :mod:`comshift.control.law` (hot code over packed rows, compiled or
interpreted, see :mod:`comshift.jit`); :class:`Controller` and :class:`Allocator` are thin
wrappers for Python callers. Never imports MuJoCo. :class:`Controller` takes its own parameter
copy at construction and reads no parameter field per step.
"""

from comshift.control.allocation import ALLOCATORS, AllocationResult, Allocator, bounded_lambda
from comshift.control.controller import Controller
from comshift.control.law import (
    plate_limit_m,
    plate_step,
    roll_and_body_force,
    thrust_direction_attitude,
    tilt_command,
)
from comshift.control.types import (
    ESTIMATE,
    OUTPUT,
    REFERENCE,
    Command,
    Diagnostics,
    Estimate,
    Mode,
    Reference,
)

__all__ = [
    "ALLOCATORS",
    "ESTIMATE",
    "OUTPUT",
    "REFERENCE",
    "AllocationResult",
    "Allocator",
    "Command",
    "Controller",
    "Diagnostics",
    "Estimate",
    "Mode",
    "Reference",
    "bounded_lambda",
    "plate_limit_m",
    "plate_step",
    "roll_and_body_force",
    "thrust_direction_attitude",
    "tilt_command",
]
