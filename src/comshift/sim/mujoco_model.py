"""Generate the MuJoCo (MJCF) model of the platform from a parameter set.

Bodies (frame B of the airframe = the free joint's frame, origin O_B at the centre of geometry):

- ``airframe`` on a free joint: the H frame, front rotors, alignment frame; it carries the rest of
  the mass and inertia, chosen so the whole vehicle has the parameter file's total mass and, at
  l = 0, its CoM at O_B and the paper's inertia diag(I_xx, I_yy(0), I_zz(0)).
- ``tilt``: the back-rotor assembly on a hinge about y_B at (-L, 0, 0); its mass sits on the hinge
  axis (so tilting does not move the CoM). Position servo with the configured time constant.
- ``plate``: the shifting-mass plate (mass m_S) on a slide along x_B, driven by a stiff lead-screw
  position actuator.
- ``tip``: a light foam carrier on a slide along x_B at the end of the alignment frame; a spring-
  damper on that slide is the foam (stiffness and damping from ``contact``), and its sphere geom
  touches the wall through a stiff MuJoCo contact with the configured friction. With a contact
  patch (``foam.patch_span_m`` > 0) four carriers ``tip``, ``tip_2`` .. ``tip_4`` at the patch's
  points (its corners or a uniform pad's Gauss points, ``foam.patch_model``:
  :func:`comshift.sim.contact.contact_points`) share the mass and each holds a quarter of the
  foam, inside a fixed body ``patch``.

Rotor actuators act at sites whose z axis is the thrust axis: control = thrust [N] in
[0, k_t,i Omega_max^2] (k_t,i, k_b,i: :mod:`comshift.model.aero`), gear (0, 0, 1, 0, 0, (-1)^i k_b,i / k_t,i) so the
reaction torque is the drag torque, with first-order dynamics (``dyntype=filterexact``, tau = motor time constant;
on thrust, where the reference plant lags the speed).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from comshift.errors import ComshiftInputError
from comshift.model.aero import drag_coefficients
from comshift.model.wrench import IS_BACK, SPIN_SIGN, params_rotor_positions, thrust_coefficients
from comshift.params.schema import PlatformParams
from comshift.sim.contact import Wall, contact_points

#: Share of the non-plate mass in the tilting assembly and in the foam carrier.
TILT_MASS_FRACTION = 0.15
TIP_MASS_FRACTION = 0.015
TIP_RADIUS_M = 0.02
TIP_INERTIA = 1e-6  # central inertia of the foam carrier, each axis [kg m^2]
PLATE_THICKNESS_M = 0.02
#: Stiff MuJoCo contact between the tip and the wall, in series with the foam spring.
CONTACT_SOLREF = (0.002, 1.0)
CONTACT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
#: MuJoCo's friction cone and impratio (its defaults: pyramidal, 1), the model's unless
#: :func:`friction_options` changes them (issue 24: an experiment switch, not a parameter).
FRICTION_DEFAULTS: tuple[str, float] = ("pyramidal", 1.0)
_friction_now: list[tuple[str, float]] = [FRICTION_DEFAULTS]
#: Radius of gyration of the tilting assembly about its hinge [m].
TILT_GYRATION_M = 0.03
#: Servo bandwidths [rad/s] (critically damped): tilt hinge, lead screw.
TILT_SERVO_RAD_S = 150.0
PLATE_SERVO_RAD_S = 70.0


@dataclass(frozen=True, slots=True)
class MassLayout:
    """Masses [kg], CoM offset of the airframe body [m] and its central inertia [kg m^2]."""

    airframe_kg: float
    tilt_kg: float
    tip_kg: float
    plate_kg: float
    airframe_com_x_m: float
    airframe_com_z_m: float
    airframe_com_y_m: float
    airframe_inertia: tuple[float, float, float]
    tilt_inertia: tuple[float, float, float]
    plate_inertia: tuple[float, float, float]


#: The (x, y) diagonal of a parallel-axis term of a height along z_B: (z^2, z^2, 0).
ZZ = np.array([1.0, 1.0, 0.0])
#: The diagonal of a parallel-axis term of a lateral offset along y_B: (y^2, 0, y^2).
YY = np.array([1.0, 0.0, 1.0])


def _box_inertia(m: float, a: float, b: float, c: float) -> np.ndarray:
    """Central inertia (3,) of a solid box with side lengths a, b, c along x, y, z."""
    return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def mass_layout(params: PlatformParams) -> MassLayout:
    """Split mass and inertia over the bodies (see the module docstring).

    Raises:
        ComshiftInputError: if the paper's inertia cannot hold the bodies at their positions.
    """
    m, m_s = params.mass.total_kg, params.mass.plate_kg
    g, v = params.geometry, params.vertical
    L, W, xT = g.arm_x_m, g.arm_y_m, params.tip_x_m
    target = np.array([params.inertia.ixx_kgm2, params.inertia.iyy0_kgm2, params.inertia.izz0_kgm2])
    pts = contact_points(params)
    plate_I = _box_inertia(m_s, g.plate_length_m, g.plate_length_m, PLATE_THICKNESS_M)
    frac_t, frac_tip = TILT_MASS_FRACTION, TIP_MASS_FRACTION
    for _ in range(30):
        m_t, m_tip = frac_t * (m - m_s), frac_tip * (m - m_s)
        m_a = m - m_s - m_t - m_tip
        x_tip = xT - TIP_RADIUS_M  # the foam carriers' centres, at (x_tip, y_j, z_j)
        x_a = (m_t * L - m_tip * x_tip) / m_a  # airframe CoM: total CoM at O_B at l = 0
        r2 = TILT_GYRATION_M**2
        tilt_I = np.array([m_t * (W * W + r2), m_t * r2, m_t * (W * W + r2)])
        others = plate_I + tilt_I + m_t * np.array([0.0, L * L, L * L])
        for p in pts:  # each carrier: m_tip / n at its point, its own central inertia
            q = np.array([x_tip, p[1], p[2]])
            others = others + m_tip / len(pts) * (q @ q - q * q) + TIP_INERTIA
        # vertical offsets: the airframe's CoM height puts the total CoM at (0, 0, z_c) at l = 0;
        # parallel-axis terms about O_B of the heights, the target moved from the CoM to O_B
        # (products of inertia of the x-z offsets are not compensated: diagonal bodies)
        z_a = (m * v.com_z_m - m_t * v.rotor_back_z_m - m_s * v.plate_z_m
               - m_tip * v.tip_z_m) / m_a
        zz = (m * v.com_z_m**2 - m_t * v.rotor_back_z_m**2 - m_s * v.plate_z_m**2
              - m_a * z_a * z_a)
        air = target - others - m_a * np.array([0.0, x_a * x_a, x_a * x_a]) + zz * ZZ
        # lateral offset (mass.com_y_m): the airframe's CoM alone carries it (every other body
        # is on the x-z plane), so the total CoM is at (0, y_c, z_c) at l = 0; its
        # parallel-axis terms are moved like the heights' (products of inertia not compensated)
        y_a = m * params.mass.com_y_m / m_a
        if y_a != 0.0:
            air = air + (m * params.mass.com_y_m**2 - m_a * y_a * y_a) * YY
        if np.all(air > 0) and all(air[i] + air[j] >= air[k] * (1 + 1e-9)
                                   for i, j, k in ((0, 1, 2), (1, 2, 0), (0, 2, 1))):
            return MassLayout(m_a, m_t, m_tip, m_s, x_a, z_a, y_a, tuple(air), tuple(tilt_I),
                              tuple(plate_I))
        frac_t, frac_tip = 0.7 * frac_t, 0.7 * frac_tip
    raise ComshiftInputError(
        f"inertia diag({target[0]:.4g}, {target[1]:.4g}, {target[2]:.4g}) kg m^2 is too small for "
        f"a {m} kg vehicle with rotors at L = {L} m, W = {W} m and the tip at {xT} m"
    )


def _v(x: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(v):.10g}" for v in x)


def check_friction_options(cone: str, impratio: float) -> None:
    """Refuse a friction cone other than pyramidal/elliptic or an impratio outside [1, 1e4]."""
    if cone not in ("pyramidal", "elliptic"):
        raise ComshiftInputError(f"friction cone '{cone}': choose pyramidal or elliptic")
    if not (math.isfinite(impratio) and 1.0 <= impratio <= 1e4):
        raise ComshiftInputError(f"impratio {impratio}: must be in [1, 10000]")


@contextmanager
def friction_options(cone: str = "pyramidal", impratio: float = 1.0) -> Iterator[None]:
    """Build MuJoCo models with this friction cone and impratio inside the ``with`` block.

    MuJoCo's friction is a soft, velocity-level constraint: with its defaults (a pyramidal cone,
    impratio 1) a tip under a sustained tangential load slides; an elliptic cone and a large
    impratio (the ratio of the frictional to the normal constraint's impedance) make it hold
    (``comshift analyze plants --mujoco-cone elliptic --mujoco-impratio 50``). At the defaults
    the MJCF text is the usual one, byte for byte.

    Args:
        cone: ``pyramidal`` or ``elliptic``.
        impratio: >= 1 (MuJoCo's ``opt.impratio``).

    Raises:
        ComshiftInputError: another cone, an impratio below 1 or not finite.
    """
    check_friction_options(cone, impratio)
    _friction_now.append((cone, float(impratio)))
    try:
        yield
    finally:
        _friction_now.pop()


def _friction_option_xml() -> str:
    """The ``<option>`` attributes of :func:`friction_options` ("" at MuJoCo's defaults)."""
    cone, ratio = _friction_now[-1]
    out = "" if cone == FRICTION_DEFAULTS[0] else f'cone="{cone}" '
    return out + ("" if ratio == FRICTION_DEFAULTS[1] else f'impratio="{ratio:.10g}" ')


def build_mjcf(
    params: PlatformParams,
    *,
    wall: Wall | None = None,
    timestep_s: float = 0.001,
    p_WB0: tuple[float, float, float] = (0.0, 0.0, 1.0),
    friction: float | None = None,
) -> str:
    """MJCF text of the scene: floor, optional wall, the vehicle and a ``hover`` keyframe.

    Args:
        params: the plant's parameters.
        wall: the wall, or None for free flight.
        timestep_s: physics step [s].
        p_WB0: initial position of O_B in W [m] (also the keyframe's).
        friction: tip-wall friction coefficient; None = ``params.contact.friction``.
    """
    lay = mass_layout(params)
    g, r = params.geometry, params.rotor
    L, xT = g.arm_x_m, params.tip_x_m
    k_t, k_b = thrust_coefficients(params), drag_coefficients(params)
    t_max = k_t * r.omega_max_rad_s**2
    mu = params.contact.friction if friction is None else friction
    lo, hi = params.tilt.min_deg, params.tilt.max_deg
    plate_hi = g.arm_x_m + g.frame_length_m - 0.5 * g.plate_length_m
    pos = params_rotor_positions(params)
    # foam spring in series with the stiff contact: correct the spring so the series is exact
    pts = contact_points(params)
    tips = _tip_bodies(params, lay, pts, mu)

    sites_front, sites_back, actuators = [], [], []
    for i in range(8):
        name = f"rotor{i + 1}"
        if IS_BACK[i]:
            sites_back.append(f'<site name="{name}" pos="0 {pos[i, 1]:.10g} 0" size="0.01"/>')
        else:
            sites_front.append(f'<site name="{name}" pos="{_v(pos[i])}" size="0.01"/>')
        ratio = SPIN_SIGN[i] * k_b[i] / k_t[i]
        actuators.append(
            f'<general name="thrust{i + 1}" site="{name}" gear="0 0 1 0 0 {ratio:.10g}" '
            f'ctrllimited="true" ctrlrange="0 {t_max[i]:.10g}" dyntype="filterexact" '
            f'dynprm="{r.time_constant_s:.10g}"/>'
        )
    props = []
    for i in range(8):
        x = -L if IS_BACK[i] else pos[i, 0]
        z = 0.03 if i < 4 else -0.03  # upper rotors 1..4, lower 5..8
        if not IS_BACK[i]:
            props.append(f'<geom class="visual" type="cylinder" size="0.12 0.003" '
                         f'pos="{x:.10g} {pos[i, 1]:.10g} {z}" rgba="0.2 0.6 0.9 0.4"/>')
    wall_xml = ""
    if wall is not None:
        n = wall.n_W
        c = np.array(wall.p_W0) - 0.05 * n + np.array([0.0, 0.0, 1.5])  # box centre behind face
        wall_xml = (
            f'<geom name="wall" type="box" size="0.05 2 1.5" pos="{_v(c)}" '
            f'euler="0 0 {wall.yaw_rad:.10g}" rgba="0.8 0.7 0.5 1" friction="{mu:.10g} 0.005 0.0001" '
            f'solref="{_v(CONTACT_SOLREF)}" solimp="{_v(CONTACT_SOLIMP)}"/>'
        )
    hover_ctrl = _hover_thrusts(params)
    I_tilt = lay.tilt_inertia[1]
    tilt_kp, tilt_kv = I_tilt * TILT_SERVO_RAD_S**2, 2.0 * I_tilt * TILT_SERVO_RAD_S
    m_s = lay.plate_kg
    plate_kp, plate_kv = m_s * PLATE_SERVO_RAD_S**2, 2.0 * m_s * PLATE_SERVO_RAD_S
    nq_free = f"{_v(p_WB0)} 1 0 0 0"
    return f"""<mujoco model={quoteattr(params.name)}>
  <compiler angle="radian" autolimits="true"/>
  <option {_friction_option_xml()}timestep="{timestep_s:.10g}" integrator="implicitfast" gravity="0 0 {-params.gravity_m_s2:.10g}">
    <flag warmstart="enable"/>
  </option>
  <default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1" mass="0"/></default>
    <default class="collision"><geom group="3" mass="0"/></default>
  </default>
  <visual><global offwidth="1280" offheight="720"/></visual>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 0.1" rgba="0.9 0.9 0.9 1"/>
    {wall_xml}
    <body name="airframe" pos="{_v(p_WB0)}">
      <freejoint name="root"/>
      <inertial pos="{lay.airframe_com_x_m:.10g} {lay.airframe_com_y_m:.10g} {lay.airframe_com_z_m:.10g}" mass="{lay.airframe_kg:.10g}" diaginertia="{_v(lay.airframe_inertia)}"/>
      <geom class="visual" type="box" size="{L:.10g} 0.015 0.01" rgba="0.1 0.1 0.1 1"/>
      <geom class="visual" type="box" size="0.015 {g.arm_y_m:.10g} 0.01" pos="{L:.10g} 0 0" rgba="0.1 0.1 0.1 1"/>
      <geom class="visual" type="box" size="0.015 {g.arm_y_m:.10g} 0.01" pos="{-L:.10g} 0 0" rgba="0.1 0.1 0.1 1"/>
      <geom class="visual" type="capsule" fromto="{L:.10g} 0 0 {xT - 2 * TIP_RADIUS_M:.10g} 0 0" size="0.008" rgba="0.3 0.3 0.3 1"/>
      <geom class="collision" type="box" size="{L + 0.05:.10g} {g.arm_y_m + 0.05:.10g} 0.04"/>
      {"".join(props)}
      {"".join(sites_front)}
      <body name="tilt" pos="{-L:.10g} 0 {params.vertical.rotor_back_z_m:.10g}">
        <joint name="tilt" type="hinge" axis="0 1 0" range="{math.radians(lo):.10g} {math.radians(hi):.10g}" damping="0.01"/>
        <inertial pos="0 0 0" mass="{lay.tilt_kg:.10g}" diaginertia="{_v(lay.tilt_inertia)}"/>
        <geom class="visual" type="cylinder" size="0.01 {g.arm_y_m:.10g}" euler="1.5708 0 0" rgba="0.5 0.1 0.1 1"/>
        <geom class="visual" type="cylinder" size="0.12 0.003" pos="0 {g.arm_y_m:.10g} 0.03" rgba="0.9 0.4 0.2 0.4"/>
        <geom class="visual" type="cylinder" size="0.12 0.003" pos="0 {-g.arm_y_m:.10g} 0.03" rgba="0.9 0.4 0.2 0.4"/>
        {"".join(sites_back)}
      </body>
      <body name="plate" pos="0 0 {params.vertical.plate_z_m:.10g}">
        <joint name="plate" type="slide" axis="1 0 0" range="0 {plate_hi:.10g}" damping="1"/>
        <inertial pos="0 0 0" mass="{lay.plate_kg:.10g}" diaginertia="{_v(lay.plate_inertia)}"/>
        <geom class="visual" type="box" size="{g.plate_length_m / 2:.10g} {g.plate_length_m / 2:.10g} {PLATE_THICKNESS_M / 2:.10g}" rgba="0.2 0.7 0.3 1"/>
      </body>
      {tips}
    </body>
  </worldbody>
  <contact>
    {"".join(f'<exclude body1="airframe" body2="{n}"/>' for n in tip_names(len(pts)))}
  </contact>
  <actuator>
    {"".join(actuators)}
    <position name="tilt_servo" joint="tilt" kp="{tilt_kp:.10g}" kv="{tilt_kv:.10g}" timeconst="{params.tilt.time_constant_s:.10g}" ctrlrange="{math.radians(lo):.10g} {math.radians(hi):.10g}"/>
    <position name="lead_screw" joint="plate" kp="{plate_kp:.10g}" kv="{plate_kv:.10g}" ctrlrange="0 {plate_hi:.10g}"/>
  </actuator>
  <sensor>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
  </sensor>
  <keyframe>
    <key name="hover" qpos="{nq_free} 0 0 0" ctrl="{_v(hover_ctrl)} 0 0" act="{_v(hover_ctrl)} 0"/>
  </keyframe>
</mujoco>
"""


def tip_names(n: int) -> list[str]:
    """Names of the foam carriers (bodies, geoms, sites): ``tip``, then ``tip_2`` .. ``tip_n``."""
    return ["tip"] + [f"tip_{j + 1}" for j in range(1, n)]


def _tip_bodies(params: PlatformParams, lay: MassLayout, pts: np.ndarray, mu: float) -> str:
    """MJCF of the foam carriers: one per contact point, each on a slide along x_B.

    Each carrier holds 1/n of the foam: its slide's spring, corrected for the stiff MuJoCo contact
    in series, and damper; its sphere touches the wall at the contact point. With a patch
    (n = 4) the carriers sit in a fixed body ``patch`` that the contact sensor names.
    """
    n = len(pts)
    k_c = contact_stiffness(lay.tip_kg / n)
    k_foam = params.contact.stiffness_n_m / n
    k_spring = 1.0 / (1.0 / k_foam - 1.0 / k_c) if k_c > k_foam * 10 else k_foam
    c_foam = params.contact.damping_ns_m / n
    out = []
    for name, p in zip(tip_names(n), pts, strict=True):
        joint = "foam" if name == "tip" else f"foam_{name[4:]}"
        out.append(f"""<body name="{name}" pos="{p[0] - TIP_RADIUS_M:.10g} {p[1]:.10g} {p[2]:.10g}">
        <joint name="{joint}" type="slide" axis="1 0 0" stiffness="{k_spring:.10g}" damping="{c_foam:.10g}" range="-0.1 0.02"/>
        <inertial pos="0 0 0" mass="{lay.tip_kg / n:.10g}" diaginertia="{TIP_INERTIA} {TIP_INERTIA} {TIP_INERTIA}"/>
        <geom name="{name}" type="sphere" size="{TIP_RADIUS_M}" rgba="1 0.8 0.2 1" friction="{mu:.10g} 0.005 0.0001" solref="{_v(CONTACT_SOLREF)}" solimp="{_v(CONTACT_SOLIMP)}"/>
        <site name="{name}" pos="{TIP_RADIUS_M}  0 0" size="0.005"/>
      </body>""")
    if n == 1:
        return out[0]
    return f'<body name="patch" pos="0 0 0">{"".join(out)}</body>'


def contact_stiffness(tip_mass_kg: float) -> float:
    """Approximate static stiffness [N/m] of the tip-wall MuJoCo contact.

    In steady state MuJoCo's soft constraint gives f = m_eff d/(1-d) k_ref r with the mass-
    normalised reference stiffness k_ref = 1/(tc^2 dr^2) (solref) and impedance d (solimp). The
    effective mass at the contact is about the foam carrier's own mass.
    """
    tc, dr = CONTACT_SOLREF
    d = CONTACT_SOLIMP[1]
    return tip_mass_kg * d / (1.0 - d) / (tc * tc * dr * dr)


def _hover_thrusts(params: PlatformParams) -> np.ndarray:
    """Thrusts (8,) [N] of level hover at l = 0 with the back rotors at a = 0."""
    from comshift.model.wrench import hover_speeds

    return thrust_coefficients(params) * hover_speeds(params, 0.0) ** 2
