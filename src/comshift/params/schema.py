"""Typed, frozen parameter objects of the platform.

Every field carries its unit and the origin of its bundled default value (``paper``: stated in
Hui et al.; ``assumed``: chosen in ``docs/conventions.md`` because the paper omits it) as schema
metadata. Values are SI; angles in files are in degrees only in fields whose name ends in ``_deg``.
The models hold no defaults: the bundled ``default.yaml`` is the single source of default values
(see :mod:`comshift.params.load`).

Every number is finite and within physical bounds before any work (the bounds and their reasons
are the ``bounds`` text of each field's schema and the table "Bounds of the inputs" in
``docs/conventions.md``): they are wide enough for any multirotor from a 10 g micro vehicle to a
1000 kg heavy lifter, and narrow enough that no product of two of them overflows (a mass of
1e308 kg used to pass the hover check: inf and NaN compare false).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, field_validator, model_validator

from comshift.text import needs_escape, printable

Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]
#: One value per coaxial pair, in the order (1,6), (2,7), (3,8), (4,5).
Vec4 = tuple[StrictFloat, StrictFloat, StrictFloat, StrictFloat]


def P(unit: str, source: str, description: str, why: str = "", **constraints: Any) -> Any:
    """Field with unit and source metadata; ``constraints`` are pydantic bounds (gt, ge, le).

    ``why`` says why the bounds are what they are; a value outside them is refused with it.
    """
    extra: dict[str, Any] = {"unit": unit, "source": source}
    if why:
        extra["bounds"] = why
    return Field(description=description, json_schema_extra=extra, **constraints)


# --- Bounds (docs/conventions.md, "Bounds of the inputs") -----------------------------------
#: Gravity [m/s^2]: from a small moon (Ceres 0.28) to four times Jupiter's (24.8).
GRAVITY_M_S2 = (0.1, 100.0)
GRAVITY_WHY = "a celestial body one can fly on, Ceres (0.28) to beyond Jupiter (24.8)"
#: Total mass [kg]: a 10 g micro multirotor to a 1000 kg heavy-lift multirotor.
MASS_KG = (0.01, 1000.0)
MASS_WHY = "a multirotor, 10 g micro vehicle to 1000 kg heavy lifter"
#: Lengths of the airframe [m]: a millimetre to a 20 m frame.
LENGTH_M = (0.001, 10.0)
LENGTH_WHY = "an airframe dimension, 1 mm to 10 m (a 20 m frame)"
#: Moments of inertia [kg m^2]: 10 g at 3 mm to 1000 kg at 10 m.
INERTIA_KGM2 = (1e-7, 1e5)
INERTIA_WHY = "m r^2 of a multirotor, 10 g at 3 mm to 1000 kg at 10 m"
#: Slopes of the inertia fit [kg]: at most the vehicle's mass (parallel axis: m_S (1 - m_S/m)).
SLOPE_KG = 1000.0
SLOPE_WHY = "a mass (parallel axis m_S (1 - m_S/m)), at most the 1000 kg mass bound"
#: Thrust coefficient k_t [N/(rad/s)^2].
K_T = (1e-12, 1.0)
K_T_WHY = "a propeller's k_t (1.2e-5 for 10 inch); the thrust limit k_t Omega_max^2 is checked too"
#: Drag-torque coefficient k_b [N m/(rad/s)^2].
K_B = (1e-15, 1.0)
K_B_WHY = "a propeller's k_b; k_b / k_t (a length) is checked too"
#: k_b / k_t [m]: the drag torque's lever, a fraction of the propeller's radius (0.017 here).
TORQUE_ARM_M = (1e-4, 1.0)
#: Largest rotor speed [rad/s]: 100 rpm to 190 000 rpm.
OMEGA_MAX_RAD_S = (10.0, 2e4)
OMEGA_WHY = "a rotor speed, about 100 rpm to 190 000 rpm"
#: One ideal rotor's thrust limit k_t Omega_max^2 [N].
THRUST_MAX_N = (0.01, 1000.0)
#: First-order time constants of motors and servos [s].
TIME_CONSTANT_S = (1e-3, 10.0)
TIME_CONSTANT_WHY = "an actuator's lag, 1 ms (no motor is faster) to 10 s"
#: Servo rate limit [rad/s].
SERVO_RATE_RAD_S = 1000.0
#: Plate travel and speed.
PLATE_SPEED_M_S = 10.0
#: Contact stiffness [N/m]: up to steel on steel (1e9..1e10) and beyond, not an overflow.
STIFFNESS_N_M = 1e12
STIFFNESS_WHY = "a contact stiffness, up to 1e12 N/m (stiffer than steel on steel)"
#: Contact damping [N s/m].
DAMPING_NS_M = 1e6
DAMPING_WHY = "a contact damping, up to 1e6 N s/m"
#: Friction coefficients [-].
FRICTION = 10.0
FRICTION_WHY = "a friction coefficient, at most 10 (rubber on rough surfaces is about 1-2)"
#: Control rate [Hz]: a flight controller's attitude loop, 10 Hz to 10 kHz.
CONTROL_RATE_HZ = (10.0, 1e4)
CONTROL_RATE_WHY = ("a flight controller's loop rate, 10 Hz (slower cannot hold attitude) to "
                    "10 kHz")
#: Tilt limits [deg]: the hinge turns the back thrust at most to horizontal.
TILT_WHY = "a tilt of the back rotors, at most 90 deg (thrust horizontal)"
#: Heights along z_B [m].
VERTICAL_WHY = "a height on the airframe, within 0.5 m of the rotor plane"
#: Lateral CoM offset [m]: within the rotor footprint (|y_c| < W is checked too).
COM_Y_M = 0.5
COM_Y_WHY = "a lateral CoM offset, within 0.5 m and inside the rotor footprint (|y_c| < W)"
#: Gains of the controller (each component).
GAIN_MAX = 1e6
#: Sensor sample rates [Hz].
SENSOR_RATE_HZ = (1.0, 1e5)
SENSOR_RATE_WHY = "a sensor's sample rate, 1 Hz to 100 kHz"
#: Sensor latencies [s]: a measurement a second old cannot close a flight loop.
LATENCY_S = 1.0
LATENCY_WHY = "a transport delay, at most 1 s (an older measurement cannot close the loop)"
#: Sensor noise (1 sigma), in the channel's unit.
NOISE_MAX = 1e3


def check_label(field: str, v: str, *, lines: bool = False) -> str:
    """``v`` if it holds no control characters (a newline and a tab too, with ``lines``).

    A name is printed in messages, tables and file names: an escape sequence or a line break
    in it would reach the terminal (:func:`comshift.text.printable` shows it escaped).

    Raises:
        ValueError: naming ``field``, the value escaped and the rule.
    """
    bad = [c for c in v if needs_escape(c) and not (lines and c in "\n\t")]
    if bad:
        raise ValueError(f"{field} = '{printable(v, 60)}': must hold no control characters "
                         f"(found {printable(bad[0])!s})")
    return v


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, allow_inf_nan=False)


def _check_vec(name: str, v: Vec3, *, positive: bool, top: float = math.inf,
               why: str = "") -> None:
    for i, x in enumerate(v):
        if not math.isfinite(x) or (x <= 0.0 if positive else x < 0.0) or x > top:
            rule = "positive" if positive else "non-negative"
            rule += f", finite and at most {top:g}" if math.isfinite(top) else " and finite"
            raise ValueError(f"{name}[{i}] = {x} must be {rule}{f' ({why})' if why else ''}")


class Mass(_Frozen):
    """Masses of the vehicle."""

    total_kg: Annotated[StrictFloat, P("kg", "paper", "total vehicle mass m", MASS_WHY,
                                       ge=MASS_KG[0], le=MASS_KG[1])]
    plate_kg: Annotated[StrictFloat, P("kg", "assumed", "shifting-mass plate mass m_S",
                                       "a part of the vehicle (below mass.total_kg)", gt=0,
                                       le=MASS_KG[1])]
    com_y_m: Annotated[StrictFloat, P(
        "m", "assumed", "y_B of the vehicle's CoM (lateral mass asymmetry; the paper: "
        "'not symmetric around the body axes')", COM_Y_WHY, ge=-COM_Y_M, le=COM_Y_M)]

    @model_validator(mode="after")
    def _plate_below_total(self) -> Mass:
        if self.plate_kg >= self.total_kg:
            raise ValueError(
                f"mass.plate_kg = {self.plate_kg} must be below mass.total_kg = {self.total_kg}"
            )
        return self


class Geometry(_Frozen):
    """Airframe geometry in body frame B (FLU, origin at the centre of geometry)."""

    arm_x_m: Annotated[StrictFloat, P("m", "paper", "L: rotor offset along x_B", LENGTH_WHY,
                                      ge=LENGTH_M[0], le=LENGTH_M[1])]
    arm_y_m: Annotated[StrictFloat, P("m", "assumed", "W: rotor offset along y_B", LENGTH_WHY,
                                      ge=LENGTH_M[0], le=LENGTH_M[1])]
    frame_length_m: Annotated[
        StrictFloat, P("m", "assumed", "L0: alignment-frame length beyond the front rotors",
                       LENGTH_WHY, ge=LENGTH_M[0], le=LENGTH_M[1])
    ]
    plate_length_m: Annotated[
        StrictFloat, P("m", "assumed", "l_S: plate length along x_B", LENGTH_WHY,
                       ge=LENGTH_M[0], le=LENGTH_M[1])
    ]


class Inertia(_Frozen):
    """Inertia model I(l) = diag(I_xx, I_yy0 + s_y l^2, I_zz0 + s_z l^2) (paper eq. `inertia`).

    ``model = fit`` uses the values given here (the bundled ones are the paper's regression fits
    of its prototype); ``model = rigid_body`` keeps I_xx, I_yy0, I_zz0 and replaces both slopes by
    the parallel-axis value m_S (1 - m_S / m) about the system CoM (docs/conventions.md, erratum
    7); ``model = layout`` computes all five from the masses and geometry
    (:mod:`comshift.params.layout`); ``model = auto`` (the default) holds the paper's fits for
    the paper's masses and geometry and the layout's values otherwise, filled in when loading
    and again after every change of mass or geometry; inertia values of one's own turn ``auto``
    into ``fit``.
    """

    model: Annotated[Literal["auto", "fit", "rigid_body", "layout"],
                     P("-", "assumed", "auto | fit (the paper's) | rigid_body | layout")]
    ixx_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_xx (constant)", INERTIA_WHY,
                                       ge=INERTIA_KGM2[0], le=INERTIA_KGM2[1])]
    iyy0_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_yy at l = 0", INERTIA_WHY,
                                        ge=INERTIA_KGM2[0], le=INERTIA_KGM2[1])]
    izz0_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_zz at l = 0", INERTIA_WHY,
                                        ge=INERTIA_KGM2[0], le=INERTIA_KGM2[1])]
    iyy_slope_kg: Annotated[StrictFloat, P("kg", "paper", "fit slope of I_yy in l^2", SLOPE_WHY,
                                           ge=0, le=SLOPE_KG)]
    izz_slope_kg: Annotated[StrictFloat, P("kg", "paper", "fit slope of I_zz in l^2", SLOPE_WHY,
                                           ge=0, le=SLOPE_KG)]
    rotor_mass_fraction: Annotated[
        StrictFloat,
        P("-", "assumed", "layout: share of m - m_S at the four rotor pairs",
          "a share of a mass", ge=0, le=1),
    ]
    core_box_per_frame: Annotated[
        Vec3, P("-", "assumed", "layout: core box sides in units of (2L, 2W, 2W)")]

    @model_validator(mode="after")
    def _box(self) -> Inertia:
        _check_vec("inertia.core_box_per_frame", self.core_box_per_frame, positive=True,
                   top=10.0, why="a box inside the frame, in units of the frame")
        return self


class Rotor(_Frozen):
    """Rotor aerodynamics and motor limits. T_i = k_t Omega_i^2, tau_i = (-1)^i k_b Omega_i^2."""

    k_t: Annotated[StrictFloat, P("N/(rad/s)^2", "assumed", "thrust coefficient", K_T_WHY,
                                  ge=K_T[0], le=K_T[1])]
    k_b: Annotated[StrictFloat, P("N m/(rad/s)^2", "assumed", "drag-torque coefficient",
                                  K_B_WHY, ge=K_B[0], le=K_B[1])]
    omega_max_rad_s: Annotated[StrictFloat, P("rad/s", "assumed", "max rotor speed", OMEGA_WHY,
                                              ge=OMEGA_MAX_RAD_S[0], le=OMEGA_MAX_RAD_S[1])]
    time_constant_s: Annotated[
        StrictFloat, P("s", "assumed", "first-order motor time constant", TIME_CONSTANT_WHY,
                       ge=TIME_CONSTANT_S[0], le=TIME_CONSTANT_S[1])
    ]
    coaxial_efficiency: Annotated[
        StrictFloat,
        P("-", "assumed", "thrust factor of the lower rotors 5..8 (1 = ideal)",
          "a fraction of the upper rotor's thrust", gt=0, le=1),
    ]

    @model_validator(mode="after")
    def _rotor(self) -> Rotor:
        thrust = self.k_t * self.omega_max_rad_s**2
        lo, hi = THRUST_MAX_N
        if not lo <= thrust <= hi:
            raise ValueError(
                f"rotor.k_t = {self.k_t:g} and rotor.omega_max_rad_s = {self.omega_max_rad_s:g} "
                f"give one rotor's thrust limit k_t Omega_max^2 = {thrust:.4g} N; it must be in "
                f"[{lo:g}, {hi:g}] N (a propeller of a multirotor)")
        arm = self.k_b / self.k_t
        lo, hi = TORQUE_ARM_M
        if not lo <= arm <= hi:
            raise ValueError(
                f"rotor.k_b = {self.k_b:g} over rotor.k_t = {self.k_t:g} is a drag-torque lever "
                f"k_b / k_t = {arm:.4g} m; it must be in [{lo:g}, {hi:g}] m (a fraction of the "
                "propeller's radius: 0.017 m for the bundled 10 inch propeller)")
        return self


class Tilt(_Frozen):
    """Back-rotor tilt servo; a > 0 tilts the back thrust toward +x_B."""

    min_deg: Annotated[StrictFloat, P("deg", "paper", "lower tilt limit", TILT_WHY, ge=-90,
                                      le=90)]
    max_deg: Annotated[StrictFloat, P("deg", "paper", "upper tilt limit", TILT_WHY, ge=-90,
                                      le=90)]
    time_constant_s: Annotated[StrictFloat, P("s", "assumed", "first-order servo lag",
                                              TIME_CONSTANT_WHY, ge=TIME_CONSTANT_S[0],
                                              le=TIME_CONSTANT_S[1])]
    rate_limit_rad_s: Annotated[StrictFloat, P("rad/s", "assumed", "servo rate limit",
                                               "a servo's speed, at most 1000 rad/s", gt=0,
                                               le=SERVO_RATE_RAD_S)]

    @model_validator(mode="after")
    def _ordered(self) -> Tilt:
        if self.min_deg >= self.max_deg:
            raise ValueError(
                f"tilt.min_deg = {self.min_deg} must be below tilt.max_deg = {self.max_deg}"
            )
        return self


class Plate(_Frozen):
    """Shifting-mass plate on the lead screw; l >= 0 along +x_B from O_B."""

    operational_max_m: Annotated[
        StrictFloat, P("m", "paper", "largest plate position the controller commands",
                       "a position on the airframe", ge=0, le=LENGTH_M[1])
    ]
    speed_m_s: Annotated[StrictFloat, P("m/s", "paper", "lead-screw speed (rate limit)",
                                        "a lead screw's speed, at most 10 m/s", gt=0,
                                        le=PLATE_SPEED_M_S)]


class Contact(_Frozen):
    """Foam at the alignment-frame tip against the wall."""

    stiffness_n_m: Annotated[StrictFloat, P("N/m", "assumed", "foam normal stiffness",
                                            STIFFNESS_WHY, gt=0, le=STIFFNESS_N_M)]
    damping_ns_m: Annotated[StrictFloat, P("N s/m", "assumed", "foam normal damping",
                                           DAMPING_WHY, ge=0, le=DAMPING_NS_M)]
    friction: Annotated[StrictFloat, P("-", "assumed", "Coulomb friction coefficient",
                                       FRICTION_WHY, ge=0, le=FRICTION)]


class Foam(_Frozen):
    """The alignment frame's foam beyond its normal law (conventions.md, "Tip friction").

    ``friction_model = stick_slip``: each contact point holds a tangential spring-damper
    (``shear_stiffness_n_m``, ``shear_damping_ns_m``) anchored where it stuck, slipping at
    mu f_n (the anchor then follows); ``regularised``: the former regularised Coulomb law with
    the scenario's ``wall.friction_v_eps_m_s``. ``patch_span_m`` s > 0 spreads the foam over four
    points in (y_B, z_B) around the tip, each with a quarter of every stiffness and damping:
    ``patch_model = corners`` at (+-s/2, +-s/2) (rotational stiffness k s^2 / 4 about y_B and
    z_B, twist k_s s^2 / 2 about x_B), ``uniform`` at the 2-point Gauss positions
    (+-s / (2 sqrt 3), +-s / (2 sqrt 3)), which give a uniform pad of side s exactly
    (k s^2 / 12, twist k_s s^2 / 6).
    """

    friction_model: Annotated[
        Literal["stick_slip", "regularised"], P("-", "assumed", "tangential contact law")]
    shear_stiffness_n_m: Annotated[
        StrictFloat, P("N/m", "assumed", "tangential (shear) stiffness of the stuck foam",
                       STIFFNESS_WHY, gt=0, le=STIFFNESS_N_M)]
    shear_damping_ns_m: Annotated[
        StrictFloat, P("N s/m", "assumed", "tangential damping of the stuck foam", DAMPING_WHY,
                       ge=0, le=DAMPING_NS_M)]
    patch_span_m: Annotated[StrictFloat, P(
        "m", "assumed", "side s of the square foam patch (0 = one point at the tip)", ge=0,
        le=1.0)]
    patch_model: Annotated[
        Literal["corners", "uniform"],
        P("-", "assumed", "where the patch's four points sit: corners (+-s/2) or a uniform pad "
          "(Gauss points +-s/(2 sqrt 3))")]


class Vertical(_Frozen):
    """Heights along z_B above O_B (docs/conventions.md, "Vertical geometry"); 0 = planar.

    The plants and the analytic model (wrench-map moment arms, gravity torque, the CoM) use them;
    the controller's allocation and the observer keep the paper's planar model.
    """

    com_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the vehicle's CoM at l = 0",
                                      VERTICAL_WHY, ge=-0.5, le=0.5)]
    rotor_front_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the front rotor centres",
                                              VERTICAL_WHY, ge=-0.5, le=0.5)]
    rotor_back_z_m: Annotated[StrictFloat, P(
        "m", "assumed", "z_B of the back rotors' tilt hinge and rotor centres", VERTICAL_WHY,
        ge=-0.5, le=0.5)]
    plate_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the plate's slide",
                                        VERTICAL_WHY, ge=-0.5, le=0.5)]
    tip_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the alignment-frame tip",
                                      VERTICAL_WHY, ge=-0.5, le=0.5)]


class Aero(_Frozen):
    """Rotor aerodynamics beyond T = k_t Omega^2 (docs/conventions.md, "Rotor aerodynamics").

    Per coaxial pair j (pairs (1,6), (2,7), (3,8), (4,5)) the lower rotor's thrust coefficient is
    k_t rotor.coaxial_efficiency pair_efficiency[j] and its drag coefficient k_b
    pair_drag_factor[j]. The battery sag is off at its default (0). The former
    ``wake_loss``, ``wall_effect_gain`` and ``rotor_radius_m`` are removed (issue 24 item 5;
    :data:`comshift.params.load.REMOVED_KEYS` says why when a file still sets them).
    """

    pair_efficiency: Annotated[
        Vec4, P("-", "assumed", "lower-rotor thrust factor per pair (times coaxial_efficiency)")]
    pair_drag_factor: Annotated[
        Vec4, P("-", "assumed", "lower-rotor drag-torque factor per pair")]
    battery_sag_per_s: Annotated[StrictFloat, P(
        "1/s", "assumed", "fall of the thrust ceiling per second, fraction of the fresh one",
        "at most the whole ceiling in one second", ge=0, le=1)]
    battery_sag_floor: Annotated[StrictFloat, P(
        "-", "assumed", "lowest thrust ceiling, fraction of the fresh one", gt=0, le=1)]
    @model_validator(mode="after")
    def _factors(self) -> Aero:
        for name in ("pair_efficiency", "pair_drag_factor"):
            for i, x in enumerate(getattr(self, name)):
                if not (math.isfinite(x) and 0.0 < x <= (1.0 if name == "pair_efficiency"
                                                           else 10.0)):
                    rule = "in (0, 1]" if name == "pair_efficiency" else "in (0, 10]"
                    raise ValueError(f"aero.{name}[{i}] = {x} must be {rule}")
        return self


class Control(_Frozen):
    """Controller gains and rate (paper "Experiment Setup"), plus navigation-mode gains."""

    rate_hz: Annotated[StrictFloat, P("Hz", "paper", "control rate", CONTROL_RATE_WHY,
                                      ge=CONTROL_RATE_HZ[0], le=CONTROL_RATE_HZ[1])]
    K_p: Annotated[Vec3, P("N/m", "paper", "impedance stiffness K (diag, in W)")]
    D: Annotated[Vec3, P("N s/m", "paper", "impedance damping D (diag, in W)")]
    c2: Annotated[StrictFloat, P("1/s", "paper", "weight of e_R in the integral error",
                                 "a rate, at most 1000 1/s", gt=0, le=1000)]
    K_R: Annotated[Vec3, P("N m/rad", "paper", "attitude gain K_R (diag)")]
    K_w: Annotated[Vec3, P("N m s/rad", "paper", "angular-rate gain K_omega (diag)")]
    K_I: Annotated[Vec3, P("N m/rad", "paper", "attitude integral gain K_I (diag)")]
    integral_limit: Annotated[
        StrictFloat, P("rad", "assumed", "anti-windup bound on each |e_I| component",
                       "an angle integral, at most 100 rad", gt=0, le=100)
    ]
    nav_K_p: Annotated[Vec3, P("N/m", "assumed", "navigation position gain (diag, in W)")]
    nav_K_d: Annotated[Vec3, P("N s/m", "assumed", "navigation velocity gain (diag, in W)")]
    nav_K_i: Annotated[Vec3, P("N/(m s)", "assumed", "navigation position integral gain")]
    gains: Annotated[Literal["paper", "scaled"], P(
        "-", "assumed", "paper: the gains as given; scaled: the paper's gains scaled to this "
        "vehicle's mass and inertia, the paper's bandwidths and damping kept "
        "(comshift.params.gains)")] = "paper"

    @model_validator(mode="after")
    def _gains(self) -> Control:
        why = "a gain of a multirotor's controller"
        for name in ("K_p", "D", "K_R", "K_w", "nav_K_p", "nav_K_d"):
            _check_vec(f"control.{name}", getattr(self, name), positive=True, top=GAIN_MAX,
                       why=why)
        for name in ("K_I", "nav_K_i"):
            _check_vec(f"control.{name}", getattr(self, name), positive=False, top=GAIN_MAX,
                       why=why)
        return self


class SensorChannel(_Frozen):
    """One sampled sensor: rate, white noise (1 sigma) and a pure delay."""

    rate_hz: Annotated[StrictFloat, P("Hz", "assumed", "sample rate", SENSOR_RATE_WHY,
                                      ge=SENSOR_RATE_HZ[0], le=SENSOR_RATE_HZ[1])]
    noise: Annotated[StrictFloat, P("see sensor", "assumed", "noise standard deviation",
                                    "a noise level, at most 1000 in the channel's unit", ge=0,
                                    le=NOISE_MAX)]
    latency_s: Annotated[StrictFloat, P("s", "assumed", "transport delay", LATENCY_WHY, ge=0,
                                        le=LATENCY_S)]


class MocapChannel(_Frozen):
    """Motion capture: position and attitude at one rate and latency."""

    rate_hz: Annotated[StrictFloat, P("Hz", "assumed", "sample rate", SENSOR_RATE_WHY,
                                      ge=SENSOR_RATE_HZ[0], le=SENSOR_RATE_HZ[1])]
    pos_noise_m: Annotated[StrictFloat, P("m", "assumed", "position noise (1 sigma)",
                                          "a position noise, at most 10 m", ge=0, le=10)]
    att_noise_deg: Annotated[StrictFloat, P("deg", "assumed", "attitude noise (1 sigma)",
                                            "an angle noise, at most 180 deg", ge=0, le=180)]
    latency_s: Annotated[StrictFloat, P("s", "assumed", "transport delay", LATENCY_WHY, ge=0,
                                        le=LATENCY_S)]
    velocity_cutoff_hz: Annotated[
        StrictFloat, P("Hz", "assumed", "low-pass cut-off of the differenced velocity",
                       SENSOR_RATE_WHY, gt=0, le=SENSOR_RATE_HZ[1])
    ]


class Sensors(_Frozen):
    """Sensors the controller sees (noise units: gyro rad/s, rotor rad/s, tilt deg, plate m)."""

    mocap: MocapChannel
    gyro: SensorChannel
    rotor_speed: SensorChannel
    tilt_encoder: SensorChannel
    plate_encoder: SensorChannel


class PlatformParams(_Frozen):
    """All parameters of one platform. Frozen; derive variants with ``with_overrides``."""

    name: Annotated[str, P("-", "assumed", "label of this parameter set",
                           "a label: at most 200 characters, no control characters",
                           max_length=200)]
    gravity_m_s2: Annotated[StrictFloat, P("m/s^2", "paper", "g, a positive number",
                                           GRAVITY_WHY, ge=GRAVITY_M_S2[0], le=GRAVITY_M_S2[1])]
    mass: Mass
    geometry: Geometry
    inertia: Inertia
    rotor: Rotor
    tilt: Tilt
    plate: Plate
    contact: Contact
    foam: Foam
    aero: Aero
    vertical: Vertical
    control: Control
    sensors: Sensors

    @field_validator("name")
    @classmethod
    def _printable_name(cls, v: str) -> str:
        return check_label("name", v)

    @model_validator(mode="after")
    def _plate_limits(self) -> PlatformParams:
        m, m_s = self.mass.total_kg, self.mass.plate_kg
        g = self.geometry
        if abs(self.mass.com_y_m) >= g.arm_y_m:
            raise ValueError(
                f"mass.com_y_m = {self.mass.com_y_m} puts the CoM outside the rotor footprint "
                f"|y_c| < geometry.arm_y_m = W = {g.arm_y_m} m (the rotors could not hold roll)")
        l_max = self.plate.operational_max_m
        d_max = m_s / m * l_max
        if d_max > g.arm_x_m:
            raise ValueError(
                f"plate.operational_max_m = {l_max} puts the CoM at d = {d_max:.4g} m beyond "
                f"geometry.arm_x_m = L = {g.arm_x_m}; the rule is d = (m_S/m) l <= L, i.e. "
                f"l <= {m / m_s * g.arm_x_m:.4g} m"
            )
        l_phys = g.arm_x_m + g.frame_length_m - 0.5 * g.plate_length_m
        if l_max > l_phys:
            raise ValueError(
                f"plate.operational_max_m = {l_max} exceeds the plate's travel "
                f"L + L0 - l_S/2 = {l_phys:.4g} m"
            )
        return self

    # Derived quantities used everywhere; cheap, so recomputed rather than stored.
    @property
    def com_ratio(self) -> float:
        """m_S / m: CoM travel per unit plate travel [-]."""
        return self.mass.plate_kg / self.mass.total_kg

    @property
    def thrust_max_n(self) -> float:
        """Largest thrust of one ideal rotor, k_t Omega_max^2 [N]."""
        return self.rotor.k_t * self.rotor.omega_max_rad_s**2

    @property
    def tip_x_m(self) -> float:
        """x_B of the alignment-frame tip, L + L0 [m]."""
        return self.geometry.arm_x_m + self.geometry.frame_length_m

    @property
    def tilt_range_rad(self) -> tuple[float, float]:
        """(min, max) tilt angle [rad]."""
        return math.radians(self.tilt.min_deg), math.radians(self.tilt.max_deg)
