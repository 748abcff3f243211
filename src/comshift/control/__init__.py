"""Controller of the aerial manipulator: attitude, impedance, allocation, navigation, plate.

Never imports MuJoCo. :class:`Controller` takes its own parameter copy at construction and reads
no parameter field per step.
"""

from comshift.control.allocation import (
    AllocationResult,
    Allocator,
    tilt_command,
    tilt_from_wrench,
)
from comshift.control.attitude import attitude_errors, attitude_torque, integrate_error
from comshift.control.controller import Controller
from comshift.control.impedance import force_to_roll_and_body_force, impedance_force_W
from comshift.control.navigation import (
    collective_thrust,
    navigation_force_W,
    thrust_direction_attitude,
)
from comshift.control.plate import plate_limit_m, plate_step
from comshift.control.types import Command, Diagnostics, Estimate, Mode, Reference

__all__ = [
    "AllocationResult",
    "Allocator",
    "Command",
    "Controller",
    "Diagnostics",
    "Estimate",
    "Mode",
    "Reference",
    "attitude_errors",
    "attitude_torque",
    "collective_thrust",
    "force_to_roll_and_body_force",
    "impedance_force_W",
    "integrate_error",
    "navigation_force_W",
    "plate_limit_m",
    "plate_step",
    "thrust_direction_attitude",
    "tilt_command",
    "tilt_from_wrench",
]
