"""The paper's analytic model: wrench map, CoM and inertia, equations of motion."""

from comshift.model.aero import drag_coefficients, thrust_coefficients
from comshift.model.dynamics import body_accelerations, gravity_torque_B
from comshift.model.inertia import com_offset, inertia_diag
from comshift.model.wrench import (
    BACK,
    FRONT,
    N_ROTORS,
    SPIN_SIGN,
    rotor_axes,
    rotor_positions,
    thrust_wrench_map,
    wrench_map,
)

__all__ = [
    "BACK",
    "FRONT",
    "N_ROTORS",
    "SPIN_SIGN",
    "body_accelerations",
    "com_offset",
    "drag_coefficients",
    "gravity_torque_B",
    "inertia_diag",
    "rotor_axes",
    "rotor_positions",
    "thrust_coefficients",
    "thrust_wrench_map",
    "wrench_map",
]
