"""Data passed into and out of the controller: mode, estimate, reference, command, diagnostics.

All arrays are float64 NumPy arrays in SI units and radians. Frame letters follow
``docs/develop.md``: W world (z up), B body (FLU, origin O_B at the centre of geometry), D desired.
Arrays the controller returns are freshly allocated every step and owned by the caller (safe to
store in a log without copying).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any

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
        w_WD_D: (3,) desired angular velocity in D [rad/s]; None means zero.
        dw_WD_D: (3,) desired angular acceleration in D [rad/s^2]; None means zero.
        plate_goal_m: plate position to move to [m]; clamped to the plate limits.
        plate_speed_m_s: plate rate limit [m/s]; None means ``params.plate.speed_m_s``.
        dwrench_B: (6,) wrench residual [F_x, F_y, F_z, Gamma_x, Gamma_y, Gamma_z] in B [N,
            N m] added to the law's commanded wrench before the tilt and the allocation; None
            means zero (the paper's law). F_y is not actuated (the rotors thrust in the x-z
            plane of B): a nonzero one is only the allocation's residual.
    """

    mode: Mode
    p_WD: np.ndarray
    yaw_rad: float = 0.0
    pitch_rad: float = 0.0
    v_WD: np.ndarray | None = None
    a_WD: np.ndarray | None = None
    w_WD_D: np.ndarray | None = None
    dw_WD_D: np.ndarray | None = None
    plate_goal_m: float = 0.0
    plate_speed_m_s: float | None = None
    dwrench_B: np.ndarray | None = None



#: The controller's set point, packed (the hot code's form of :class:`Reference`).
REFERENCE = row(
    "reference",
    Field("mode", 1, "0/1", "", "0 NAVIGATION, 1 INTERACTION; a change is a mode switch"),
    Field("p_WD", 3, "m", "W", "desired position of O_B"),
    Field("v_WD", 3, "m/s", "W", "feed-forward velocity"),
    Field("a_WD", 3, "m/s^2", "W", "feed-forward acceleration"),
    Field("yaw", 1, "rad", "", "desired yaw psi* (both modes)"),
    Field("pitch", 1, "rad", "", "desired pitch theta* (INTERACTION)"),
    Field("w_WD_D", 3, "rad/s", "D", "desired angular velocity"),
    Field("dw_WD_D", 3, "rad/s^2", "D", "desired angular acceleration"),
    Field("plate_goal", 1, "m", "B", "plate position to move to (clamped to the limits)"),
    Field("has_plate_speed", 1, "0/1", "", "plate_speed is given (else the platform's)"),
    Field("plate_speed", 1, "m/s", "", "plate rate limit of this step"),
    Field("dwrench_B", 6, "N, N m", "B", "wrench residual [F; Gamma] added to the law's before "
          "allocation (0: the paper's law)"),
)

#: The controller's command and every diagnostic of one step, packed (read as
#: :class:`Command` and :class:`Diagnostics`).
OUTPUT = row(
    "controller output",
    Field("omega", 8, "rad/s", "", "rotor speed commands Omega_1..8, in [0, omega_max]"),
    Field("tilt_cmd", 1, "rad", "B", "tilt command a* sent to the servo and used in H"),
    Field("plate_cmd", 1, "m", "B", "plate position command (rate-limited, clamped)"),
    Field("e_p_W", 3, "m", "W", "position error p_WB - p_WD"),
    Field("e_v_W", 3, "m/s", "W", "velocity error v_WB_W - v_WD"),
    Field("e_R", 3, "-", "B", "attitude error 0.5 vee(R_D^T R - R^T R_D)"),
    Field("e_w", 3, "rad/s", "B", "rate error w - R^T R_D w_D"),
    Field("e_I", 3, "rad", "B", "attitude integral used this step"),
    Field("e_pI_W", 3, "m s", "W", "navigation integral used this step (0 in INTERACTION)"),
    Field("F_law_W", 3, "N", "W", "force of the mode's law, before blending"),
    Field("F_des_W", 3, "N", "W", "commanded actuation force R_D F_des_B"),
    Field("F_des_B", 3, "N", "B", "commanded actuation force (F1*, 0, F3*) + the set point's "
          "dwrench_B force"),
    Field("Gamma_des_B", 3, "N m", "B", "commanded torque about O_B"),
    Field("rpy_des", 3, "rad", "", "desired roll, pitch, yaw: R_D = Rz Ry Rx"),
    Field("tilt_des", 1, "rad", "B", "tilt formula before guard and clamp"),
    Field("lambda_des", 8, "(rad/s)^2", "", "pseudo-inverse solution Omega^2 (unbounded)"),
    Field("lambda_cmd", 8, "(rad/s)^2", "", "allocated Omega^2 in [0, omega_max^2]"),
    Field("wrench_des_B", 6, "N, N m", "B", "demanded [F*; Gamma*] (with the set point's "
          "dwrench_B)"),
    Field("wrench_residual_B", 6, "N, N m", "B", "demanded minus achieved wrench"),
    Field("rotor_saturated", 1, "0/1", "", "the pseudo-inverse solution left the box"),
    Field("tilt_saturated", 1, "0/1", "", "tilt guard or clamp acted"),
    Field("plate_blocked", 1, "0/1", "", "the plate wants to move but may not"),
    Field("roll_limited", 1, "0/1", "", "the roll limit acted (INTERACTION)"),
    Field("integrators_frozen", 1, "0/1", "", "integrators held this step"),
    Field("blend", 1, "-", "", "weight of the switch offsets applied this step"),
    Field("d", 1, "m", "B", "CoM offset d = (m_S/m) l used this step"),
    Field("I_diag", 3, "kg m^2", "B", "inertia diag I(l) used this step"),
    Field("needs_bounded", 1, "0/1", "", "the bounded allocator must replace lambda_cmd"),
)



_E, _R = ESTIMATE.ix, REFERENCE.ix
_S_P, _S_V, _S_RWB, _S_W = (slice(_E.p_WB, _E.p_WB + 3), slice(_E.v_WB_W, _E.v_WB_W + 3),
                            slice(_E.R_WB, _E.R_WB + 9), slice(_E.w_WB_B, _E.w_WB_B + 3))
_S_PD = slice(_R.p_WD, _R.p_WD + 3)
_S_FF = tuple((name, slice(getattr(_R, name), getattr(_R, name) + 3))
              for name in ("v_WD", "a_WD", "w_WD_D", "dw_WD_D"))


def pack_estimate(est: Estimate, out: np.ndarray) -> None:
    """Write ``est`` into an :data:`ESTIMATE` row ``out`` (overwritten)."""
    out[_S_P] = est.p_WB
    out[_S_V] = est.v_WB_W
    out[_S_RWB] = est.R_WB.reshape(9) if isinstance(est.R_WB, np.ndarray) else np.ravel(est.R_WB)
    out[_S_W] = est.w_WB_B
    out[_E.plate_l] = est.plate_l_m
    out[_E.in_contact] = 1.0 if est.in_contact else 0.0
    out[_E.tilt] = est.tilt_rad


def estimate_of(row: np.ndarray) -> Estimate:
    """The :class:`Estimate` of an :data:`ESTIMATE` row (arrays are copies)."""
    return Estimate(p_WB=row[_S_P].copy(), v_WB_W=row[_S_V].copy(),
                    R_WB=row[_S_RWB].reshape(3, 3).copy(), w_WB_B=row[_S_W].copy(),
                    tilt_rad=float(row[_E.tilt]), plate_l_m=float(row[_E.plate_l]),
                    in_contact=bool(row[_E.in_contact] != 0.0))


def pack_reference(ref: Reference, out: np.ndarray) -> None:
    """Write ``ref`` into a :data:`REFERENCE` row ``out`` (None feed-forwards become zeros).

    Raises:
        ValueError: ``ref.mode`` is not a :class:`Mode` nor one of its values.
    """
    mode = ref.mode
    if mode is not Mode.INTERACTION and mode is not Mode.NAVIGATION:
        mode = Mode(mode)
    out[_R.mode] = 1.0 if mode is Mode.INTERACTION else 0.0
    out[_S_PD] = ref.p_WD
    for name, sl in _S_FF:
        v = getattr(ref, name)
        out[sl] = 0.0 if v is None else v
    out[_R.yaw] = ref.yaw_rad
    out[_R.pitch] = ref.pitch_rad
    out[_R.plate_goal] = ref.plate_goal_m
    if ref.plate_speed_m_s is None:
        out[_R.has_plate_speed] = 0.0
    else:
        out[_R.has_plate_speed] = 1.0
        out[_R.plate_speed] = ref.plate_speed_m_s
    out[_R.dwrench_B:_R.dwrench_B + 6] = 0.0 if ref.dwrench_B is None else ref.dwrench_B


@dataclass(slots=True)
class Command:
    """Actuator commands of one control step.

    Attributes:
        omega_rad_s: (8,) rotor speed commands Omega_1..Omega_8 [rad/s], in [0, omega_max].
        tilt_rad: back-rotor tilt command a* [rad], clamped to the servo range.
        plate_cmd_m: plate position command [m], rate-limited and within the plate limits (the
            plate *goal* is the reference's ``plate_goal_m``).
    """

    omega_rad_s: np.ndarray
    tilt_rad: float
    plate_cmd_m: float


class Diagnostics:
    """Internal signals of one control step, read by name from an :data:`OUTPUT` row.

    Every field of :data:`OUTPUT` is an attribute (its table in ``docs/develop.md`` gives shape,
    unit and frame): arrays are views of the row, flags (unit ``0/1``) are bools, other scalars
    floats. ``t`` and ``mode`` are the step's time [s] and mode.

    Args:
        t: time of the step [s].
        mode: the mode that ran.
        row: (OUTPUT.size,) the step's output row (owned by this object).
    """

    __slots__ = ("mode", "row", "t")

    def __init__(self, t: float, mode: Mode, row: np.ndarray) -> None:
        self.t = t
        self.mode = mode
        self.row = row

    def __getattr__(self, name: str) -> Any:
        try:
            f = OUTPUT.field(name)
        except KeyError:
            raise AttributeError(f"Diagnostics has no field {name!r}") from None
        if f.size > 1:
            return self.row[OUTPUT.slice(name)]
        v = float(self.row[OUTPUT.offset(name)])
        return v != 0.0 if f.unit == "0/1" else v

    def flat(self) -> dict[str, float | bool | str]:
        """One scalar per key, for tabular logs.

        Arrays are split into components: 3-vectors get ``_x/_y/_z`` (``rpy_des`` gets
        ``_roll/_pitch/_yaw``), 6-vector wrenches ``_fx .. _tz`` and 8-vectors the rotor numbers
        ``_1 .. _8``; ``mode`` becomes its value.
        """
        out: dict[str, float | bool | str] = {"t": self.t, "mode": Mode(self.mode).value}
        for f in OUTPUT.fields:
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                names = ("roll", "pitch", "yaw") if f.name == "rpy_des" else _SUFFIXES[f.size]
                for suffix, x in zip(names, v.tolist(), strict=True):
                    out[f"{f.name}_{suffix}"] = x
            else:
                out[f.name] = v
        return out
