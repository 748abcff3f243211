"""Typed, frozen parameter objects of the platform.

Every field carries its unit and the origin of its bundled default value (``paper``: stated in
Hui et al.; ``assumed``: chosen in ``docs/conventions.md`` because the paper omits it) as schema
metadata. Values are SI; angles in files are in degrees only in fields whose name ends in ``_deg``.
The models hold no defaults: the bundled ``default.yaml`` is the single source of default values
(see :mod:`comshift.params.load`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictFloat, model_validator

Vec3 = tuple[StrictFloat, StrictFloat, StrictFloat]
#: One value per coaxial pair, in the order (1,6), (2,7), (3,8), (4,5).
Vec4 = tuple[StrictFloat, StrictFloat, StrictFloat, StrictFloat]


def P(unit: str, source: str, description: str, **constraints: Any) -> Any:
    """Field with unit and source metadata; ``constraints`` are pydantic bounds (gt, ge, le)."""
    return Field(
        description=description,
        json_schema_extra={"unit": unit, "source": source},
        **constraints,
    )


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, allow_inf_nan=False)


def _check_vec(name: str, v: Vec3, *, positive: bool) -> None:
    for i, x in enumerate(v):
        if not math.isfinite(x) or (x <= 0.0 if positive else x < 0.0):
            rule = "positive" if positive else "non-negative"
            raise ValueError(f"{name}[{i}] = {x} must be {rule} and finite")


class Mass(_Frozen):
    """Masses of the vehicle."""

    total_kg: Annotated[StrictFloat, P("kg", "paper", "total vehicle mass m", gt=0)]
    plate_kg: Annotated[StrictFloat, P("kg", "assumed", "shifting-mass plate mass m_S", gt=0)]

    @model_validator(mode="after")
    def _plate_below_total(self) -> Mass:
        if self.plate_kg >= self.total_kg:
            raise ValueError(
                f"mass.plate_kg = {self.plate_kg} must be below mass.total_kg = {self.total_kg}"
            )
        return self


class Geometry(_Frozen):
    """Airframe geometry in body frame B (FLU, origin at the centre of geometry)."""

    arm_x_m: Annotated[StrictFloat, P("m", "paper", "L: rotor offset along x_B", gt=0)]
    arm_y_m: Annotated[StrictFloat, P("m", "assumed", "W: rotor offset along y_B", gt=0)]
    frame_length_m: Annotated[
        StrictFloat, P("m", "assumed", "L0: alignment-frame length beyond the front rotors", gt=0)
    ]
    plate_length_m: Annotated[
        StrictFloat, P("m", "assumed", "l_S: plate length along x_B", gt=0)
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
    ixx_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_xx (constant)", gt=0)]
    iyy0_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_yy at l = 0", gt=0)]
    izz0_kgm2: Annotated[StrictFloat, P("kg m^2", "paper", "I_zz at l = 0", gt=0)]
    iyy_slope_kg: Annotated[StrictFloat, P("kg", "paper", "fit slope of I_yy in l^2", ge=0)]
    izz_slope_kg: Annotated[StrictFloat, P("kg", "paper", "fit slope of I_zz in l^2", ge=0)]
    rotor_mass_fraction: Annotated[
        StrictFloat,
        P("-", "assumed", "layout: share of m - m_S at the four rotor pairs", ge=0, le=1),
    ]
    core_box_per_frame: Annotated[
        Vec3, P("-", "assumed", "layout: core box sides in units of (2L, 2W, 2W)")]

    @model_validator(mode="after")
    def _box(self) -> Inertia:
        _check_vec("inertia.core_box_per_frame", self.core_box_per_frame, positive=True)
        return self


class Rotor(_Frozen):
    """Rotor aerodynamics and motor limits. T_i = k_t Omega_i^2, tau_i = (-1)^i k_b Omega_i^2."""

    k_t: Annotated[StrictFloat, P("N/(rad/s)^2", "assumed", "thrust coefficient", gt=0)]
    k_b: Annotated[StrictFloat, P("N m/(rad/s)^2", "assumed", "drag-torque coefficient", gt=0)]
    omega_max_rad_s: Annotated[StrictFloat, P("rad/s", "assumed", "max rotor speed", gt=0)]
    time_constant_s: Annotated[
        StrictFloat, P("s", "assumed", "first-order motor time constant", gt=0)
    ]
    coaxial_efficiency: Annotated[
        StrictFloat,
        P("-", "assumed", "thrust factor of the lower rotors 5..8 (1 = ideal)", gt=0, le=1),
    ]


class Tilt(_Frozen):
    """Back-rotor tilt servo; a > 0 tilts the back thrust toward +x_B."""

    min_deg: Annotated[StrictFloat, P("deg", "paper", "lower tilt limit", ge=-90, le=90)]
    max_deg: Annotated[StrictFloat, P("deg", "paper", "upper tilt limit", ge=-90, le=90)]
    time_constant_s: Annotated[StrictFloat, P("s", "assumed", "first-order servo lag", gt=0)]
    rate_limit_rad_s: Annotated[StrictFloat, P("rad/s", "assumed", "servo rate limit", gt=0)]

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
        StrictFloat, P("m", "paper", "largest plate position the controller commands", ge=0)
    ]
    speed_m_s: Annotated[StrictFloat, P("m/s", "paper", "lead-screw speed (rate limit)", gt=0)]


class Contact(_Frozen):
    """Foam at the alignment-frame tip against the wall."""

    stiffness_n_m: Annotated[StrictFloat, P("N/m", "assumed", "foam normal stiffness", gt=0)]
    damping_ns_m: Annotated[StrictFloat, P("N s/m", "assumed", "foam normal damping", ge=0)]
    friction: Annotated[StrictFloat, P("-", "assumed", "Coulomb friction coefficient", ge=0)]


class Foam(_Frozen):
    """The alignment frame's foam beyond its normal law (conventions.md, "Tip friction").

    ``friction_model = stick_slip``: each contact point holds a tangential spring-damper
    (``shear_stiffness_n_m``, ``shear_damping_ns_m``) anchored where it stuck, slipping at
    mu f_n (the anchor then follows); ``regularised``: the former regularised Coulomb law with
    the scenario's ``wall.friction_v_eps_m_s``. ``patch_span_m`` s > 0 spreads the foam over four
    points at (+-s/2, +-s/2) in (y_B, z_B) around the tip, each with a quarter of every
    stiffness and damping (rotational stiffness k s^2 / 4 about y_B and z_B).
    """

    friction_model: Annotated[
        Literal["stick_slip", "regularised"], P("-", "assumed", "tangential contact law")]
    shear_stiffness_n_m: Annotated[
        StrictFloat, P("N/m", "assumed", "tangential (shear) stiffness of the stuck foam", gt=0)]
    shear_damping_ns_m: Annotated[
        StrictFloat, P("N s/m", "assumed", "tangential damping of the stuck foam", ge=0)]
    patch_span_m: Annotated[StrictFloat, P(
        "m", "assumed", "side s of the square foam patch (0 = one point at the tip)", ge=0,
        le=1.0)]


class Vertical(_Frozen):
    """Heights along z_B above O_B (docs/conventions.md, "Vertical geometry"); 0 = planar.

    The plants and the analytic model (wrench-map moment arms, gravity torque, the CoM) use them;
    the controller's allocation and the observer keep the paper's planar model.
    """

    com_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the vehicle's CoM at l = 0",
                                      ge=-0.5, le=0.5)]
    rotor_front_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the front rotor centres",
                                              ge=-0.5, le=0.5)]
    rotor_back_z_m: Annotated[StrictFloat, P(
        "m", "assumed", "z_B of the back rotors' tilt hinge and rotor centres", ge=-0.5, le=0.5)]
    plate_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the plate's slide",
                                        ge=-0.5, le=0.5)]
    tip_z_m: Annotated[StrictFloat, P("m", "assumed", "z_B of the alignment-frame tip",
                                      ge=-0.5, le=0.5)]


class Aero(_Frozen):
    """Rotor aerodynamics beyond T = k_t Omega^2 (docs/conventions.md, "Rotor aerodynamics").

    Per coaxial pair j (pairs (1,6), (2,7), (3,8), (4,5)) the lower rotor's thrust coefficient is
    k_t rotor.coaxial_efficiency pair_efficiency[j] and its drag coefficient k_b
    pair_drag_factor[j]. The optional effects below are off at their defaults (0).
    """

    pair_efficiency: Annotated[
        Vec4, P("-", "assumed", "lower-rotor thrust factor per pair (times coaxial_efficiency)")]
    pair_drag_factor: Annotated[
        Vec4, P("-", "assumed", "lower-rotor drag-torque factor per pair")]
    battery_sag_per_s: Annotated[StrictFloat, P(
        "1/s", "assumed", "fall of the thrust ceiling per second, fraction of the fresh one",
        ge=0)]
    battery_sag_floor: Annotated[StrictFloat, P(
        "-", "assumed", "lowest thrust ceiling, fraction of the fresh one", gt=0, le=1)]
    wake_loss: Annotated[StrictFloat, P(
        "-", "assumed", "back-rotor thrust loss c_w sin^2(a) of the tilted wake", ge=0, lt=1)]
    wall_effect_gain: Annotated[StrictFloat, P(
        "-", "assumed", "front rotors near the wall: T / T_inf = 1 / (1 - g (R / 4 d)^2)",
        ge=0, le=1)]
    rotor_radius_m: Annotated[StrictFloat, P("m", "assumed", "propeller radius R", gt=0)]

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

    rate_hz: Annotated[StrictFloat, P("Hz", "paper", "control rate", gt=0)]
    K_p: Annotated[Vec3, P("N/m", "paper", "impedance stiffness K (diag, in W)")]
    D: Annotated[Vec3, P("N s/m", "paper", "impedance damping D (diag, in W)")]
    c2: Annotated[StrictFloat, P("1/s", "paper", "weight of e_R in the integral error", gt=0)]
    K_R: Annotated[Vec3, P("N m/rad", "paper", "attitude gain K_R (diag)")]
    K_w: Annotated[Vec3, P("N m s/rad", "paper", "angular-rate gain K_omega (diag)")]
    K_I: Annotated[Vec3, P("N m/rad", "paper", "attitude integral gain K_I (diag)")]
    integral_limit: Annotated[
        StrictFloat, P("rad", "assumed", "anti-windup bound on each |e_I| component", gt=0)
    ]
    nav_K_p: Annotated[Vec3, P("N/m", "assumed", "navigation position gain (diag, in W)")]
    nav_K_d: Annotated[Vec3, P("N s/m", "assumed", "navigation velocity gain (diag, in W)")]
    nav_K_i: Annotated[Vec3, P("N/(m s)", "assumed", "navigation position integral gain")]

    @model_validator(mode="after")
    def _gains(self) -> Control:
        for name in ("K_p", "D", "K_R", "K_w", "nav_K_p", "nav_K_d"):
            _check_vec(f"control.{name}", getattr(self, name), positive=True)
        for name in ("K_I", "nav_K_i"):
            _check_vec(f"control.{name}", getattr(self, name), positive=False)
        return self


class SensorChannel(_Frozen):
    """One sampled sensor: rate, white noise (1 sigma) and a pure delay."""

    rate_hz: Annotated[StrictFloat, P("Hz", "assumed", "sample rate", gt=0)]
    noise: Annotated[StrictFloat, P("see sensor", "assumed", "noise standard deviation", ge=0)]
    latency_s: Annotated[StrictFloat, P("s", "assumed", "transport delay", ge=0)]


class MocapChannel(_Frozen):
    """Motion capture: position and attitude at one rate and latency."""

    rate_hz: Annotated[StrictFloat, P("Hz", "assumed", "sample rate", gt=0)]
    pos_noise_m: Annotated[StrictFloat, P("m", "assumed", "position noise (1 sigma)", ge=0)]
    att_noise_deg: Annotated[StrictFloat, P("deg", "assumed", "attitude noise (1 sigma)", ge=0)]
    latency_s: Annotated[StrictFloat, P("s", "assumed", "transport delay", ge=0)]
    velocity_cutoff_hz: Annotated[
        StrictFloat, P("Hz", "assumed", "low-pass cut-off of the differenced velocity", gt=0)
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

    name: Annotated[str, P("-", "assumed", "label of this parameter set")]
    gravity_m_s2: Annotated[StrictFloat, P("m/s^2", "paper", "g, a positive number", gt=0)]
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

    @model_validator(mode="after")
    def _plate_limits(self) -> PlatformParams:
        m, m_s = self.mass.total_kg, self.mass.plate_kg
        g = self.geometry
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
