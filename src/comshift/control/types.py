"""Data passed into and out of the controller: mode, estimate, reference, command, diagnostics.

All arrays are float64 NumPy arrays in SI units and radians. Frame letters follow
``docs/develop.md``: W world (z up), B body (FLU, origin O_B at the centre of geometry), D desired.
Arrays the controller returns are freshly allocated every step and owned by the caller (safe to
store in a log without copying).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields

import numpy as np

from comshift.rows import Field, row

#: Component suffixes used by :meth:`Diagnostics.flat`, by array length.
_SUFFIXES = {
    3: ("x", "y", "z"),
    6: ("fx", "fy", "fz", "tx", "ty", "tz"),
    8: tuple(str(i) for i in range(1, 9)),
}


#: What the vehicle knows about its state at one control step, packed (the hot code's form of
#: :class:`Estimate`): written by the sensors (:mod:`comshift.sim.sensors`) or a flight
#: node, read by the control law (:mod:`comshift.control.law`).
ESTIMATE = row(
    "estimate",
    Field("p_WB", 3, "m", "W", "position of O_B"),
    Field("v_WB_W", 3, "m/s", "W", "velocity of O_B"),
    Field("R_WB", 9, "-", "W<-B", "attitude, (3, 3) row-major"),
    Field("w_WB_B", 3, "rad/s", "B", "angular velocity of B relative to W"),
    Field("plate_l", 1, "m", "B", "measured plate position along +x_B"),
    Field("in_contact", 1, "0/1", "", "tip contact switch"),
    Field("tilt", 1, "rad", "B", "measured back-rotor tilt"),
)


class Mode(enum.Enum):
    """Flight mode of the controller."""

    #: Free flight: geometric position controller (the paper flew PX4 here); tilt held at 0.
    NAVIGATION = "navigation"
    #: The paper's cascade: selective impedance, geometric attitude, tilt + pseudo-inverse.
    INTERACTION = "interaction"


@dataclass(slots=True)
class Estimate:
    """What the vehicle knows about its state at one control step.

    Attributes:
        p_WB: (3,) position of O_B in W [m].
        v_WB_W: (3,) velocity of O_B in W [m/s].
        R_WB: (3, 3) attitude, maps B vectors to W.
        w_WB_B: (3,) angular velocity of B relative to W, expressed in B [rad/s].
        tilt_rad: measured back-rotor tilt a [rad].
        plate_l_m: measured plate position l along +x_B [m].
        in_contact: True while the alignment-frame tip touches the work surface.
    """

    p_WB: np.ndarray
    v_WB_W: np.ndarray
    R_WB: np.ndarray
    w_WB_B: np.ndarray
    tilt_rad: float
    plate_l_m: float
    in_contact: bool = False


@dataclass(slots=True)
class Reference:
    """Set point for one control step.

    Attributes:
        mode: which control law runs.
        p_WD: (3,) desired position of O_B in W [m].
        yaw_rad: desired yaw psi* [rad] (both modes).
        pitch_rad: desired pitch theta* [rad]; INTERACTION mode only (NAVIGATION derives roll
            and pitch from the thrust direction).
        v_WD: (3,) feed-forward velocity in W [m/s]; None means zero.
        a_WD: (3,) feed-forward acceleration in W [m/s^2]; None means zero.
        plate_target_m: plate position to move to [m]; clamped to the plate limits.
        plate_speed_m_s: plate rate limit [m/s]; None means ``params.plate.speed_m_s``.
    """

    mode: Mode
    p_WD: np.ndarray
    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    v_WD: np.ndarray | None = None
    a_WD: np.ndarray | None = None
    plate_target_m: float = 0.0
    plate_speed_m_s: float | None = None


@dataclass(slots=True)
class Command:
    """Actuator commands of one control step.

    Attributes:
        omega_rad_s: (8,) rotor speed commands Omega_1..Omega_8 [rad/s], in [0, omega_max].
        tilt_rad: back-rotor tilt command a* [rad], clamped to the servo range.
        plate_target_m: plate position command [m], rate-limited and within the plate limits.
    """

    omega_rad_s: np.ndarray
    tilt_rad: float
    plate_target_m: float


@dataclass(slots=True)
class Diagnostics:
    """Internal signals of one control step, for logging.

    Attributes:
        t: time passed to :meth:`Controller.step` [s].
        mode: the mode that ran.
        e_p_W: (3,) position error p_WB - p_WD in W [m].
        e_v_W: (3,) velocity error v_WB_W - v_WD in W [m/s].
        e_R: (3,) attitude error 0.5 vee(R_D^T R - R^T R_D) [-].
        e_w: (3,) angular-velocity error w - R^T R_D w_D in B [rad/s].
        e_I: (3,) attitude integral error used this step [rad].
        e_pI_W: (3,) navigation position integral used this step [m s] (zero in INTERACTION).
        F_law_W: (3,) force demanded by the mode's law in W, before any switch blending [N].
        F_des_W: (3,) commanded actuation force in W, R_D F_des_B [N].
        F_des_B: (3,) commanded actuation force in B, (F1*, 0, F3*) [N].
        Gamma_des_B: (3,) commanded actuation torque about O_B in B [N m].
        roll_des_rad, pitch_des_rad, yaw_des_rad: desired attitude, R_D = Rz Ry Rx [rad].
        tilt_des_rad: tilt from the allocation formula before guarding and clamping [rad].
        tilt_cmd_rad: tilt sent to the servo and used to build H [rad].
        lambda_des: (8,) unconstrained pseudo-inverse solution Omega^2 [(rad/s)^2]; may be
            negative or above omega_max^2.
        lambda_cmd: (8,) allocated Omega^2 within [0, omega_max^2] [(rad/s)^2].
        wrench_des_B: (6,) demanded [F*; Gamma*] in B [N, N m].
        wrench_residual_B: (6,) demanded minus achieved, wrench_des_B - H(a_cmd) lambda_cmd.
        rotor_saturated: the pseudo-inverse solution left [0, omega_max^2].
        tilt_saturated: the tilt formula left the servo range or had a non-positive denominator.
        plate_blocked: the plate command wants to move but may not (mode or no contact).
        roll_limited: INTERACTION: the roll limit acted, F_des_W differs from F_law_W.
        integrators_frozen: the integrators did not integrate this step (saturation).
        blend: weight of the mode-switch offsets still applied, 1 at a switch, decaying to 0 [-].
        d_m: CoM offset d = (m_S/m) l used by the model this step [m].
        I_diag: (3,) inertia diag I(l) used this step [kg m^2].
    """

    t: float
    mode: Mode
    e_p_W: np.ndarray
    e_v_W: np.ndarray
    e_R: np.ndarray
    e_w: np.ndarray
    e_I: np.ndarray
    e_pI_W: np.ndarray
    F_law_W: np.ndarray
    F_des_W: np.ndarray
    F_des_B: np.ndarray
    Gamma_des_B: np.ndarray
    roll_des_rad: float
    pitch_des_rad: float
    yaw_des_rad: float
    tilt_des_rad: float
    tilt_cmd_rad: float
    lambda_des: np.ndarray
    lambda_cmd: np.ndarray
    wrench_des_B: np.ndarray
    wrench_residual_B: np.ndarray
    rotor_saturated: bool
    tilt_saturated: bool
    plate_blocked: bool
    roll_limited: bool
    integrators_frozen: bool
    blend: float
    d_m: float
    I_diag: np.ndarray

    def flat(self) -> dict[str, float | bool | str]:
        """One scalar per key, for tabular logs.

        Arrays are split into components: 3-vectors get ``_x/_y/_z``, 6-vector wrenches
        ``_fx .. _tz`` and 8-vectors the rotor numbers ``_1 .. _8``; ``mode`` becomes its value.

        Returns:
            Mapping of column name to value.
        """
        out: dict[str, float | bool | str] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                for suffix, x in zip(_SUFFIXES[v.shape[0]], v.tolist(), strict=True):
                    out[f"{f.name}_{suffix}"] = x
            elif isinstance(v, Mode):
                out[f.name] = v.value
            else:
                out[f.name] = v
        return out
