"""Reference plant: the paper's rigid-body model (eq. `dyn_model`, errata 1-3) integrated with RK4.

Rigid-body state x = [p_WB (3), q_WB (4, scalar first), v_WB_B (3), w_WB_B (3)], integrated at a
fixed step (1 kHz by default) with the actuation held over the step. Actuators (motors, tilt servo,
plate) advance first, each with its exact discretisation (see :mod:`comshift.sim.actuators`); the
wall contact at the alignment-frame tip is evaluated inside every RK4 stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from comshift.model.dynamics import body_accelerations
from comshift.model.inertia import com_offset, inertia_diag
from comshift.model.rotations import quat_derivative, quat_to_R
from comshift.model.wrench import WrenchMap
from comshift.params.schema import PlatformParams
from comshift.sim.actuators import MotorBank, PlateDrive, TiltServo
from comshift.sim.contact import WallContact

F64 = NDArray[np.float64]


@dataclass(slots=True)
class TrueState:
    """The plant's true state, updated in place after every physics step (frames in names)."""

    t: float = 0.0
    p_WB: F64 = field(default_factory=lambda: np.zeros(3))  # [m]
    R_WB: F64 = field(default_factory=lambda: np.eye(3))
    v_WB_W: F64 = field(default_factory=lambda: np.zeros(3))  # [m/s]
    w_WB_B: F64 = field(default_factory=lambda: np.zeros(3))  # [rad/s]
    omega: F64 = field(default_factory=lambda: np.zeros(8))  # rotor speeds [rad/s]
    tilt_rad: float = 0.0
    plate_l_m: float = 0.0
    f_C_W: F64 = field(default_factory=lambda: np.zeros(3))  # contact force on the vehicle [N]
    f_n_N: float = 0.0  # normal contact force (push force) [N]
    in_contact: bool = False


@dataclass(frozen=True, slots=True)
class InitialState:
    """Initial pose, velocity, actuator positions and rotor speeds of a run."""

    p_WB: tuple[float, float, float] = (0.0, 0.0, 1.0)  # [m]
    q_WB: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # (w, x, y, z)
    v_WB_W: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m/s]
    w_WB_B: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [rad/s]
    tilt_rad: float = 0.0
    plate_l_m: float = 0.0
    omega: tuple[float, ...] | None = None  # (8,) [rad/s]; None = zero


class ReferencePlant:
    """The paper's rigid-body model with motor lag, tilt servo, plate drive and wall contact.

    Args:
        params: the plant's own parameter copy (not the controller's).
        dt: physics step [s].
        init: initial state.
        contact: wall contact model, or None for free flight.
    """

    engine = "reference"

    def __init__(
        self,
        params: PlatformParams,
        dt: float,
        init: InitialState,
        contact: WallContact | None = None,
    ) -> None:
        self.params = params
        self.dt = dt
        self.contact = contact
        self.m = params.mass.total_kg
        self.g = params.gravity_m_s2
        self.x_T = params.tip_x_m
        self.H = WrenchMap(params)
        omega0 = np.zeros(8) if init.omega is None else np.asarray(init.omega, dtype=float)
        self.motors = MotorBank(params, dt, omega0)
        self.servo = TiltServo(params, dt, init.tilt_rad)
        self.plate = PlateDrive(params, dt, init.plate_l_m)
        q = np.asarray(init.q_WB, dtype=float)
        q = q / np.linalg.norm(q)
        R = quat_to_R(q)
        v_B = R.T @ np.asarray(init.v_WB_W, dtype=float)
        self.x = np.concatenate([init.p_WB, q, v_B, init.w_WB_B]).astype(float)
        self.state = TrueState()
        self._update_state(0.0)

    # ----------------------------------------------------------------------------------------
    def _tip_force(self, R: F64, p: F64, v_B: F64, w_B: F64) -> tuple[F64, float]:
        """Contact force on the vehicle in W [N] and the normal force [N]."""
        if self.contact is None:
            return np.zeros(3), 0.0
        xT = self.x_T
        p_WT = p + xT * R[:, 0]
        # v_T_B = v_B + w x (xT, 0, 0) = v_B + (0, w_z xT, -w_y xT)
        v_T_B = np.array([v_B[0], v_B[1] + w_B[2] * xT, v_B[2] - w_B[1] * xT])
        return self.contact.force_W(p_WT, R @ v_T_B)

    def _deriv(self, x: F64, u_B: F64, I_diag: F64, d: float) -> F64:
        """dx/dt (13,) for actuation wrench ``u_B`` (6,) about O_B in B."""
        p, q, v, w = x[0:3], x[3:7], x[7:10], x[10:13]
        R = quat_to_R(q)
        f_C_W, _ = self._tip_force(R, p, v, w)
        f_C_B = R.T @ f_C_W
        xT = self.x_T
        wrench = u_B + np.array(
            [f_C_B[0], f_C_B[1], f_C_B[2], 0.0, -xT * f_C_B[2], xT * f_C_B[1]]
        )
        v_dot, w_dot = body_accelerations(R, v, w, wrench, m=self.m, I_diag=I_diag, d=d, g=self.g)
        return np.concatenate([R @ v, quat_derivative(q, w), v_dot, w_dot])

    def step(
        self,
        omega_cmd: F64,
        tilt_cmd: float,
        plate_cmd: float,
        plate_speed_m_s: float | None = None,
    ) -> TrueState:
        """Advance one physics step under the given actuator commands; returns the true state.

        Args:
            omega_cmd: (8,) rotor speed commands [rad/s].
            tilt_cmd: tilt command [rad].
            plate_cmd: plate position command [m].
            plate_speed_m_s: lead-screw speed for this step [m/s]; None = the parameter value.
        """
        dt = self.dt
        omega = self.motors.step(omega_cmd)
        tilt = self.servo.step(tilt_cmd)
        l = self.plate.step(plate_cmd, plate_speed_m_s, dt)
        u_B = self.H.apply(tilt, omega * omega)
        I_diag = inertia_diag(l, self.params)
        d = float(com_offset(l, self.params))
        x = self.x
        k1 = self._deriv(x, u_B, I_diag, d)
        k2 = self._deriv(x + 0.5 * dt * k1, u_B, I_diag, d)
        k3 = self._deriv(x + 0.5 * dt * k2, u_B, I_diag, d)
        k4 = self._deriv(x + dt * k3, u_B, I_diag, d)
        x += (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        x[3:7] /= np.linalg.norm(x[3:7])
        self._update_state(self.state.t + dt)
        return self.state

    def _update_state(self, t: float) -> None:
        s, x = self.state, self.x
        R = quat_to_R(x[3:7])
        s.t = t
        s.p_WB[:] = x[0:3]
        s.R_WB[:] = R
        s.v_WB_W[:] = R @ x[7:10]
        s.w_WB_B[:] = x[10:13]
        s.omega[:] = self.motors.omega
        s.tilt_rad = self.servo.angle
        s.plate_l_m = self.plate.position
        f, f_n = self._tip_force(R, x[0:3], x[7:10], x[10:13])
        s.f_C_W[:] = f
        s.f_n_N = f_n
        s.in_contact = f_n > 0.0
