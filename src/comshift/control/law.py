"""The paper's control law, written once: every equation of the controller as hot code.

One control step (:func:`ctrl_step`) at ``dt = 1 / control.rate_hz``:

1. model at the measured plate position l: d = (m_S/m) l (eq. `shift_com`), I(l) (eq.
   `inertia`), tau_g(l) (erratum 2);
2. force law: selective impedance F_W* = m a_D - D e_v - K e_p + m g e3 (eq. `impedance`, errata
   1, 3) with the desired roll and body force (eq. `desired_roll` and the two after it), or, in
   NAVIGATION, a geometric position law whose thrust direction gives roll and pitch;
3. geometric attitude law Gamma* (eq. `torque`, erratum 2: it cancels tau_g) with its integral;
4. allocation: the tilt a* in closed form (erratum 5), then lambda = H(a*)^+ [F*; Gamma*]
   (eq. `lambda`) by the structured pseudo-inverse of :mod:`comshift.control.allocation`;
5. plate command: clamped, rate-limited, moving only in INTERACTION (and in contact).

Mode switches are bumpless. At a switch the controller keeps the previous step's desired attitude
and body force y = (phi*, theta*, psi*, F1*, F3*) and evaluates the incoming law; their difference
is added to the incoming law's output and decays as exp(-t / blend_time_s), so the first step
after the switch commands exactly the previous step's attitude and thrust. Into INTERACTION the
pitch and yaw offsets enter before the force geometry (the roll and tilt then still realise the
impedance force with the offset pitch); into NAVIGATION all five offsets are added after the law,
so the tilt returns to 0 smoothly. The attitude integral carries over; the navigation position
integral restarts at 0 at every switch. Integrators freeze while the allocation saturates (rotors
outside [0, omega_max^2] or the tilt guarded or clamped): conditional integration as anti-windup.

Everything runs over packed rows (:mod:`comshift.rows`), so one function serves the
:class:`~comshift.control.controller.Controller`, the closed loop of ``comshift simulate``, the
in-kernel fleets and a flight node alike, compiled or interpreted (:mod:`comshift.jit`):

* :data:`CONFIG` the controller's constants, built from its parameter copy by :func:`config`;
* :data:`STATE` its state (mode, integrators, blend, plate command) and scratch space
  (:data:`WORK`);
* :data:`~comshift.control.types.ESTIMATE` what the vehicle measured, :data:`REFERENCE` the set
  point, :data:`OUTPUT` the command and every diagnostic.

Frames: W world (z up), B body (FLU, origin O_B at the centre of geometry), D desired. SI units
and radians.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE
from comshift.jit import ijit, jit
from comshift.model.dynamics import gravity_torque_xyz, gyroscopic_torque
from comshift.model.inertia import inertia_at, inertia_diag
from comshift.model.rotations import R_to_rpy_into, rpy_to_R_into
from comshift.model.wrench import WrenchMap
from comshift.params import PlatformParams
from comshift.rows import Field, row

#: Roll limit of the interaction law [rad] (as the navigation tilt limit).
ROLL_MAX_RAD = math.radians(45.0)
#: Floor of the vertical demand used for the roll, as a fraction of m g [-].
MIN_VERTICAL_FRACTION = 0.1
#: Largest angle between the desired thrust axis and e3 in NAVIGATION [rad] (PX4's
#: MPC_TILTMAX_AIR default).
NAV_MAX_TILT_RAD = math.radians(45.0)
#: Anti-windup bound of the navigation position integral as a force, per axis, in m g [-].
NAV_INTEGRAL_FORCE_FRACTION = 0.25
#: Least back-rotor thrust sum the tilt formula assumes, as a fraction of m g (tilt guard) [-].
TILT_MIN_BACK_THRUST_FRACTION = 0.05
#: Tolerance on the box [0, omega_max^2] before a solution counts as saturated [-, of omega_max^2].
BOX_TOL = 1e-9
#: Blend weight below which the switch offsets are dropped [-].
BLEND_EPS = 1e-12
#: Plate target and command closer than this count as equal [m].
PLATE_TOL_M = 1e-9

_TWO_PI = 2.0 * math.pi

#: The angles the desired-roll step may project the impedance force with (:func:`config`).
FORCE_PROJECTIONS = ("desired", "measured")

CONFIG = row(
    "controller configuration",
    Field("m", 1, "kg", "", "total mass"),
    Field("g", 1, "m/s^2", "", "gravity magnitude"),
    Field("K_p", 3, "N/m", "W", "impedance stiffness K"),
    Field("D", 3, "N s/m", "W", "impedance damping D"),
    Field("K_R", 3, "N m", "B", "attitude gain"),
    Field("K_w", 3, "N m s", "B", "rate gain"),
    Field("K_I", 3, "N m", "B", "attitude integral gain"),
    Field("c2", 1, "1/s", "", "weight of e_R in the attitude integral"),
    Field("e_I_limit", 1, "rad", "", "clamp of each attitude-integral component"),
    Field("nav_K_p", 3, "N/m", "W", "navigation position gain"),
    Field("nav_K_d", 3, "N s/m", "W", "navigation velocity gain"),
    Field("nav_K_i", 3, "N/(m s)", "W", "navigation integral gain"),
    Field("e_pI_limit", 3, "m s", "W", "clamp of the navigation integral (inf: none)"),
    Field("nav_max_tilt", 1, "rad", "", "largest thrust-axis tilt in NAVIGATION"),
    Field("min_vertical", 1, "N", "", "floor of the vertical demand used for the roll"),
    Field("roll_max", 1, "rad", "", "roll limit in INTERACTION"),
    Field("I0", 3, "kg m^2", "B", "inertia diag at l = 0"),
    Field("I2", 3, "kg", "B", "coefficients of l^2 in the inertia diag"),
    Field("com_ratio", 1, "-", "", "m_S / m: d = com_ratio l"),
    Field("com_y", 1, "m", "B", "the model's lateral CoM offset y_c (mass.com_y_m)"),
    Field("L", 1, "m", "B", "rotor offset along x_B"),
    Field("a_min", 1, "rad", "", "lower tilt-servo limit"),
    Field("a_max", 1, "rad", "", "upper tilt-servo limit"),
    Field("tilt_x_min", 1, "N m", "", "floor of the tilt formula's second argument"),
    Field("plate_max", 1, "m", "B", "upper plate command limit"),
    Field("plate_speed", 1, "m/s", "", "plate rate limit (the platform's)"),
    Field("blend_decay", 1, "-", "", "exp(-dt / blend time): per-step decay of the switch blend"),
    Field("dt", 1, "s", "", "control period"),
    Field("plate_requires_contact", 1, "0/1", "", "plate moves only while in contact"),
    Field("lambda_max", 1, "(rad/s)^2", "", "omega_max^2"),
    Field("box_tol", 1, "(rad/s)^2", "", "tolerance of the box before saturation counts"),
    Field("bounded", 1, "0/1", "", "hand saturated steps to the bounded allocator"),
    Field("force_measured", 1, "0/1", "",
          "project the impedance force with the measured pitch and yaw (else the desired)"),
    Field("N_thrust", 16, "N/(rad/s)^2", "B", "(2, 8) rows of N: back and front thrust sums"),
    Field("N_0", 16, "N m/(rad/s)^2", "B", "(2, 8) Gamma_x, Gamma_z rows of N, constant part"),
    Field("N_c", 16, "N m/(rad/s)^2", "B", "(2, 8) their cos(a) part"),
    Field("N_s", 16, "N m/(rad/s)^2", "B", "(2, 8) their sin(a) part"),
)

#: Scratch of one step, the state row's ``scratch`` block (no allocation per step): what the
#: steps of :func:`ctrl_step` hand on that :data:`OUTPUT` does not report, and the
#: allocation's work space.
WORK = row(
    "controller scratch",
    Field("y", 5, "rad, N", "", "phi*, theta*, psi*, F1*, F3* of the law, then blended"),
    Field("rpy_WB", 3, "rad", "", "measured roll, pitch, yaw (the measured force projection)"),
    Field("R_D", 9, "-", "W<-D", "desired attitude, row-major"),
    Field("M", 9, "-", "", "R_D^T R_WB, row-major"),
    Field("ff", 3, "rad/s^2", "B", "S(w) R^T R_D w_D - R^T R_D w_D'"),
    Field("N", 32, "N/(rad/s)^2", "B", "(4, 8) N(a) of the allocation, row-major"),
    Field("G", 16, "", "", "(4, 4) N N^T"),
    Field("z", 4, "", "", "(N N^T)^-1 (P^T P)^-1 P^T w"),
)
_WORK_SIZE = WORK.size

STATE = row(
    "controller state",
    Field("mode", 1, "0/1", "", "0 NAVIGATION, 1 INTERACTION"),
    Field("e_I", 3, "rad", "B", "attitude integral"),
    Field("e_pI", 3, "m s", "W", "navigation position integral"),
    Field("has_prev", 1, "0/1", "", "a previous output exists"),
    Field("prev", 5, "rad, N", "", "previous phi*, theta*, psi*, F1*, F3*"),
    Field("blend", 1, "-", "", "weight of the switch offsets"),
    Field("pre", 2, "rad", "", "pitch and yaw offsets (into INTERACTION)"),
    Field("post", 5, "rad, N", "", "phi, theta, psi, F1, F3 offsets"),
    Field("has_plate", 1, "0/1", "", "the plate command is set"),
    Field("plate_cmd", 1, "m", "B", "plate command"),
    Field("scratch", WORK.size, "", "", "work space of one step (WORK), not state"),
)

C, S, W, E, RF, O = CONFIG.ix, STATE.ix, WORK.ix, ESTIMATE.ix, REFERENCE.ix, OUTPUT.ix


def config(
    params: PlatformParams,
    *,
    bounded: bool = False,
    plate_requires_contact: bool = True,
    blend_time_s: float = 0.25,
    force_projection: str = "desired",
) -> np.ndarray:
    """The configuration row (:data:`CONFIG`) of a controller with parameters ``params``.

    Args:
        params: the controller's own parameter copy.
        bounded: saturated steps are handed to the bounded allocator (erratum 6).
        plate_requires_contact: move the plate only while the tip is in contact.
        blend_time_s: time constant of the bumpless mode-switch blend [s]; 0 switches hard.
        force_projection: the angles with which the desired-roll step (eq. `desired_roll` and
            the two after it) projects the impedance force F_W* on the body axes: ``"desired"``
            (theta*, psi*, the default and the behaviour of every earlier release: the rotor
            force turns with the body) or ``"measured"`` (theta, psi of the measured R_WB, the
            paper's equation read literally: the force stays fixed in W). See
            docs/conventions.md, "Force projection".

    Returns:
        (CONFIG.size,) float64 row.

    Raises:
        ValueError: a negative or non-finite blend time, an unknown force projection, or a
            wrench map the structured pseudo-inverse cannot factor.
    """
    if blend_time_s < 0.0 or not math.isfinite(blend_time_s):
        raise ValueError(f"blend_time_s = {blend_time_s}: must be finite and >= 0")
    if force_projection not in FORCE_PROJECTIONS:
        raise ValueError(f"force_projection = {force_projection!r}: choose one of "
                         f"{', '.join(FORCE_PROJECTIONS)}")
    c = params.control
    m, g = params.mass.total_kg, params.gravity_m_s2
    dt = 1.0 / c.rate_hz
    nav_K_i = np.array(c.nav_K_i, dtype=float)
    f_lim = NAV_INTEGRAL_FORCE_FRACTION * m * g
    e_pI_limit = np.where(nav_K_i > 0.0, f_lim / np.maximum(nav_K_i, 1e-300), np.inf)
    I0 = inertia_diag(0.0, params)
    L = params.geometry.arm_x_m
    a_min, a_max = params.tilt_range_rad
    lam_max = params.rotor.omega_max_rad_s**2
    fac = allocation_factors(params)
    cc = CONFIG.zeros()
    CONFIG.pack(
        cc, m=m, g=g, K_p=c.K_p, D=c.D, K_R=c.K_R, K_w=c.K_w, K_I=c.K_I, c2=c.c2,
        e_I_limit=c.integral_limit, nav_K_p=c.nav_K_p, nav_K_d=c.nav_K_d, nav_K_i=nav_K_i,
        e_pI_limit=e_pI_limit, nav_max_tilt=NAV_MAX_TILT_RAD,
        min_vertical=MIN_VERTICAL_FRACTION * m * g, roll_max=ROLL_MAX_RAD, I0=I0,
        I2=inertia_diag(1.0, params) - I0, com_ratio=params.com_ratio,
        com_y=params.mass.com_y_m, L=L, a_min=a_min,
        a_max=a_max, tilt_x_min=2.0 * L * TILT_MIN_BACK_THRUST_FRACTION * m * g,
        plate_max=plate_limit_m(params), plate_speed=params.plate.speed_m_s,
        blend_decay=math.exp(-dt / blend_time_s) if blend_time_s > 0.0 else 0.0, dt=dt,
        plate_requires_contact=plate_requires_contact, lambda_max=lam_max,
        box_tol=BOX_TOL * lam_max, bounded=bounded,
        force_measured=force_projection == "measured", **fac,
    )
    return cc


def allocation_factors(params: PlatformParams) -> dict[str, np.ndarray]:
    """The rank factorisation H(a) = P(a) N(a) of the wrench map, as the allocation uses it.

    For a fixed tilt H(a) (6 x 8) has rank 4 (erratum 4): F_x, F_z and Gamma_y depend only on the
    back and front thrust sums T_b, T_f. With N (4 x 8) holding the rows T_b, T_f, Gamma_x and
    Gamma_z of H, and P(a) of :func:`P_times`, H(a) = P(a) N(a) for every a.

    Args:
        params: the controller's parameters.

    Returns:
        ``N_thrust`` (2, 8) rows T_b and T_f [N/(rad/s)^2]; ``N_0``, ``N_c``, ``N_s`` (2, 8): the
        Gamma_x, Gamma_z rows as N_0 + cos(a) N_c + sin(a) N_s [N m/(rad/s)^2].

    Raises:
        ValueError: the wrench map does not factor so (a changed rotor model).
    """
    H = WrenchMap(params)
    fac = {"N_thrust": np.vstack([H.H_c[2], H.H_0[2]]), "N_0": H.H_0[[3, 5]].copy(),
           "N_c": H.H_c[[3, 5]].copy(), "N_s": H.H_s[[3, 5]].copy()}
    L = params.geometry.arm_x_m
    scale = float(np.abs(H.H_0).max() + np.abs(H.H_c).max())
    for a in (-1.4, -0.3, 0.0, 0.2, 1.1, 1.5):
        c, s = math.cos(a), math.sin(a)
        P = np.array([P_times(L, c, s, *e) for e in np.eye(4)]).T
        N = np.vstack([fac["N_thrust"], fac["N_0"] + c * fac["N_c"] + s * fac["N_s"]])
        if (np.abs(P @ N - H.matrix(a)).max() > 1e-12 * scale
                or not np.array_equal(P[:, 2:], np.eye(6)[:, [3, 5]])  # pinv_allocate's form
                or np.linalg.matrix_rank(N, tol=1e-9 * scale) != 4):
            raise ValueError("the wrench map does not factor as P(a) N(a): the allocation "
                             "needs updating for this rotor model")
    return fac


def plate_limit_m(params: PlatformParams) -> float:
    """Largest plate command l_max = min(plate.operational_max_m, L / (m_S/m)) [m].

    The second bound keeps the CoM between the rotor rows (d <= L); the lower limit is 0.
    """
    return min(params.plate.operational_max_m, params.geometry.arm_x_m / params.com_ratio)


def reset_state(cs: np.ndarray, cc: np.ndarray, interaction: bool,
                plate_l_m: float | None) -> None:
    """Clear the integrators and the switch blend of ``cs`` in place; start in a mode.

    Args:
        cs: (STATE.size,) state row.
        cc: (CONFIG.size,) configuration row.
        interaction: start in INTERACTION (else NAVIGATION); a first step in the other mode
            switches without blending (there is no previous command to match).
        plate_l_m: measured plate position [m]: the plate command starts there (clamped);
            None defers that to the first step.
    """
    cs[:] = 0.0
    cs[S.mode] = 1.0 if interaction else 0.0
    if plate_l_m is not None:
        cs[S.has_plate] = 1.0
        cs[S.plate_cmd] = min(max(plate_l_m, 0.0), cc[C.plate_max])


# ------------------------------------------------------------------------------------------
# Scalar helpers with Python's min/max semantics (NaN handling included)
# ------------------------------------------------------------------------------------------
@ijit
def _pmax(a: float, b: float) -> float:
    """Python's ``max(a, b)``."""
    return b if b > a else a


@ijit
def _clamp(x: float, lo: float, hi: float) -> float:
    """Python's ``min(max(x, lo), hi)``."""
    y = lo if lo > x else x
    return hi if hi < y else y


@jit
def ieee_remainder(x: float, y: float) -> float:
    """``math.remainder(x, y)`` for finite y > 0 (CPython's algorithm, exact)."""
    if not math.isfinite(x):
        return math.nan
    absx = abs(x)
    m = np.fmod(absx, y)
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * np.fmod(0.5 * (absx - m), y)
    return math.copysign(1.0, x) * r


@ijit
def wrap_angle(x: float) -> float:
    """Angle wrapped to [-pi, pi] [rad]."""
    return ieee_remainder(x, _TWO_PI)


# ------------------------------------------------------------------------------------------
# The equations
# ------------------------------------------------------------------------------------------
@ijit
def roll_and_body_force(f1: float, f2: float, f3: float, pitch: float, yaw: float,
                        max_roll: float, min_vertical: float) -> tuple[float, float, float, bool]:
    """Desired roll and body force of a world-force demand (eq. `desired_roll` and after).

    The paper's phi* = atan2(num, den), den the demand's component along the pitched vertical,
    and F1*, F3* such that Rz(yaw) Ry(pitch) Rx(phi*) [F1*, 0, F3*] = F_W*. With the bounds the
    roll is phi* = clamp(atan2(num, max(den, min_vertical)), +-max_roll), continuous in the demand
    for min_vertical > 0, and F3* is the demand projected on the resulting thrust axis, clipped at
    0: the closest force the vehicle can produce upright. Where no bound acts both forms agree
    exactly; ``max_roll = pi, min_vertical = -inf`` is the unlimited formula.

    Args:
        f1: x_W component of the desired actuation force F_W* [N].
        f2: its y_W component [N].
        f3: its z_W component [N].
        pitch: theta* [rad] (the pitch reference).
        yaw: psi* [rad] (the yaw reference).
        max_roll: roll limit [rad].
        min_vertical: floor of den used for the roll [N].

    Returns:
        (phi* [rad], F1* [N], F3* [N], whether a bound acted).
    """
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    num = sy * f1 - cy * f2
    den = sp * cy * f1 + sp * sy * f2 + cp * f3
    F1 = cp * cy * f1 + cp * sy * f2 - sp * f3
    phi = math.atan2(num, _pmax(den, min_vertical))
    if den < min_vertical or abs(phi) > max_roll:
        phi = _clamp(phi, -max_roll, max_roll)
        return phi, F1, _pmax(num * math.sin(phi) + den * math.cos(phi), 0.0), True
    return math.atan2(num, den), F1, math.hypot(num, den), False


@ijit
def thrust_direction_attitude(f1: float, f2: float, f3: float, yaw: float,
                              max_tilt: float) -> tuple[float, float]:
    """Roll and pitch that point z_B along a force demand F_W for a given yaw (NAVIGATION).

    Solves Rz(yaw) Ry(pitch) Rx(roll) e3 = F_W / |F_W| after limiting the angle between the
    demand and e3 to ``max_tilt``. A +x_W demand at yaw 0 gives positive pitch, a +y_W demand
    negative roll; a zero demand gives level attitude.

    Args:
        f1: x_W component of the force demand [N].
        f2: its y_W component [N].
        f3: its z_W component [N].
        yaw: psi* [rad].
        max_tilt: largest angle between the thrust axis and e3 [rad], in (0, pi/2).

    Returns:
        (roll, pitch) [rad].
    """
    sy, cy = math.sin(yaw), math.cos(yaw)
    u1 = cy * f1 + sy * f2  # the demand in the yawed frame Rz(yaw)^T F_W
    u2 = -sy * f1 + cy * f2
    u3 = f3
    h = math.hypot(u1, u2)
    if math.atan2(h, u3) > max_tilt:
        sc = math.sin(max_tilt) / h
        u1, u2, u3 = u1 * sc, u2 * sc, math.cos(max_tilt)
    return math.atan2(-u2, math.hypot(u1, u3)), math.atan2(u1, u3)


@ijit
def tilt_command(F1: float, F3: float, Gamma2: float, L: float, a_min: float, a_max: float,
                 x_min: float) -> tuple[float, float, bool]:
    """Guarded, clamped tilt a* = clamp(atan2(2 L F1*, max(F3* L + Gamma2*, x_min))) (erratum 5).

    With T_b, T_f the back and front thrust sums, F1 = T_b sin a, F3 = T_b cos a + T_f and
    Gamma2 = L (T_b cos a - T_f), so F3 L + Gamma2 = 2 L T_b cos a: this a* puts the demanded
    (F1*, F3*, Gamma2*) in the range of H(a*). A second argument at or below the floor x_min =
    2 L T_min would need (nearly) negative back thrust; it is replaced by the floor (the tilt
    then tends to 0 as F1* -> 0) and flagged as saturation.

    Args:
        F1: body-x force demand [N].
        F3: body-z force demand [N].
        Gamma2: torque demand about y_B [N m].
        L: rotor offset along x_B [m].
        a_min: lower servo limit [rad].
        a_max: upper servo limit [rad].
        x_min: floor of the second argument [N m]; 0 gives +-pi/2 for a non-positive one.

    Returns:
        (a_cmd in [a_min, a_max] [rad], the unguarded formula value [rad], saturated).
    """
    y = 2.0 * L * F1
    x = F3 * L + Gamma2
    raw = math.atan2(y, x)
    if x > x_min and x > 0.0:
        a = raw
        saturated = a < a_min or a > a_max
    else:
        a = math.atan2(y, x_min) if x_min > 0.0 else math.atan2(y, 0.0)
        saturated = True
    return _clamp(a, a_min, a_max), raw, saturated


@ijit
def P_times(L: float, c: float, s: float, q0: float, q1: float, q2: float,
            q3: float) -> tuple[float, float, float, float, float, float]:
    """P(a) q: the wrench [F; Gamma] in B of q = (T_b, T_f, Gamma_x, Gamma_z) (erratum 4).

    P(a) = [[s, 0, 0, 0], [0, 0, 0, 0], [c, 1, 0, 0], [0, 0, 1, 0], [L c, -L, 0, 0],
    [0, 0, 0, 1]], c = cos a, s = sin a: the one place the allocation writes it. Its last two
    columns are e4 and e6, orthogonal to the first two (the pseudo-inverse uses that).
    """
    return s * q0, 0.0, c * q0 + q1, q2, L * (c * q0 - q1), q3


@ijit
def _dot6(u: Any, v: Any) -> float:
    """The dot product of two 6-vectors (tuples or arrays)."""
    acc = 0.0
    for i in range(6):
        acc += u[i] * v[i]
    return acc


@ijit
def _fill_N(cc: np.ndarray, c: float, s: float, N: np.ndarray) -> None:
    """N(a) (4, 8) row-major into ``N``: back thrust, front thrust, Gamma_x, Gamma_z rows."""
    for j in range(8):
        N[j] = cc[C.N_thrust + j]
        N[8 + j] = cc[C.N_thrust + 8 + j]
        for r in range(2):
            k = 8 * r + j
            N[8 * (2 + r) + j] = (cc[C.N_c + k] * c + cc[C.N_0 + k]) + cc[C.N_s + k] * s


@ijit
def _solve_spd4(G: np.ndarray, z0: float, z1: float, z2: float, z3: float,
                y: np.ndarray) -> None:
    """Solve G y = z for a symmetric positive-definite (4, 4) G (Cholesky, unrolled)."""
    g00 = G[0]
    g10, g11 = G[4], G[5]
    g20, g21, g22 = G[8], G[9], G[10]
    g30, g31, g32, g33 = G[12], G[13], G[14], G[15]
    l00 = math.sqrt(g00)
    l10 = g10 / l00
    l20 = g20 / l00
    l30 = g30 / l00
    l11 = math.sqrt(g11 - l10 * l10)
    l21 = (g21 - l20 * l10) / l11
    l31 = (g31 - l30 * l10) / l11
    l22 = math.sqrt(g22 - l20 * l20 - l21 * l21)
    l32 = (g32 - l30 * l20 - l31 * l21) / l22
    l33 = math.sqrt(g33 - l30 * l30 - l31 * l31 - l32 * l32)
    y0 = z0 / l00
    y1 = (z1 - l10 * y0) / l11
    y2 = (z2 - l20 * y0 - l21 * y1) / l22
    y3 = (z3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    y[0], y[1], y[2], y[3] = x0, x1, x2, x3


@ijit
def pinv_allocate(cc: np.ndarray, a: float, wrench: np.ndarray, lam: np.ndarray,
                  wk: np.ndarray) -> None:
    """Lambda = H(a)^+ w (eq. `lambda`), min-norm least squares, by the rank factorisation.

    H(a) = P(a) N(a) with P (6, 4) of full column rank and N (4, 8) of full row rank, so
    H^+ = N^T (N N^T)^-1 (P^T P)^-1 P^T: a 2 x 2 and a 4 x 4 solve instead of an SVD.

    Args:
        cc: (CONFIG.size,) configuration.
        a: tilt used in H [rad] (the commanded tilt).
        wrench: (6,) demanded [F*; Gamma*] in B [N, N m].
        lam: (8,) Omega^2 [(rad/s)^2], written (unconstrained: may be negative).
        wk: scratch (the state row's ``scratch`` block).
    """
    L = cc[C.L]
    c, s = math.cos(a), math.sin(a)
    N = wk[W.N:W.N + 32]
    _fill_N(cc, c, s, N)
    # z = (P^T P)^-1 P^T w; P = [p0, p1, e4, e6], so P^T P is the 2 x 2 Gram matrix of p0, p1
    # beside an identity, and z2, z3 are Gamma_x*, Gamma_z*
    p0 = P_times(L, c, s, 1.0, 0.0, 0.0, 0.0)
    p1 = P_times(L, c, s, 0.0, 1.0, 0.0, 0.0)
    b0, b1 = _dot6(p0, wrench), _dot6(p1, wrench)
    m00, m01, m11 = _dot6(p0, p0), _dot6(p0, p1), _dot6(p1, p1)
    det = m00 * m11 - m01 * m01
    z0 = (m11 * b0 - m01 * b1) / det
    z1 = (m00 * b1 - m01 * b0) / det
    G = wk[W.G:W.G + 16]
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(8):
                acc += N[8 * i + k] * N[8 * j + k]
            G[4 * i + j] = acc
    y = wk[W.z:W.z + 4]
    _solve_spd4(G, z0, z1, wrench[3], wrench[5], y)
    for j in range(8):
        lam[j] = ((y[0] * N[j] + y[1] * N[8 + j]) + y[2] * N[16 + j]) + y[3] * N[24 + j]


@ijit
def allocation_residual(cc: np.ndarray, a: float, wrench: np.ndarray, lam: np.ndarray,
                        res: np.ndarray, wk: np.ndarray) -> None:
    """Demanded minus achieved wrench, w - H(a) lambda, into ``res`` (6,) [N, N m].

    Args:
        cc: (CONFIG.size,) configuration.
        a: tilt used in H [rad].
        wrench: (6,) demanded [F*; Gamma*] in B.
        lam: (8,) allocated Omega^2 [(rad/s)^2].
        res: (6,) written.
        wk: scratch (the state row's ``scratch`` block).
    """
    L = cc[C.L]
    c, s = math.cos(a), math.sin(a)
    N = wk[W.N:W.N + 32]
    _fill_N(cc, c, s, N)
    q0 = q1 = q2 = q3 = 0.0
    for j in range(8):
        lj = lam[j]
        q0 += N[j] * lj
        q1 += N[8 + j] * lj
        q2 += N[16 + j] * lj
        q3 += N[24 + j] * lj
    achieved = P_times(L, c, s, q0, q1, q2, q3)
    for i in range(6):
        res[i] = wrench[i] - achieved[i]


@ijit
def clip_to_box(cc: np.ndarray, lam: np.ndarray, lam_cmd: np.ndarray,
                omega: np.ndarray) -> tuple[bool, bool]:
    """Clip lambda (8,) to [0, omega_max^2] into ``lam_cmd``, and omega = sqrt(lam_cmd).

    Args:
        cc: (CONFIG.size,) configuration.
        lam: (8,) pseudo-inverse solution [(rad/s)^2].
        lam_cmd: (8,) written: the clipped solution (``lam`` itself where it is inside the box).
        omega: (8,) written: rotor speed commands [rad/s].

    Returns:
        (saturated: ``lam`` left the box by more than the tolerance, finite: ``lam`` is finite).
    """
    lam_max = cc[C.lambda_max]
    lo = hi = lam[0]
    for j in range(1, 8):
        lo = lam[j] if lam[j] < lo else lo
        hi = lam[j] if lam[j] > hi else hi
    tol = cc[C.box_tol]
    inside = lo >= 0.0 and hi <= lam_max
    for j in range(8):
        lj = lam[j]
        if not inside:  # clip, NaN propagating
            if lj < 0.0:
                lj = 0.0
            if lj > lam_max:
                lj = lam_max
        lam_cmd[j] = lj
        omega[j] = math.sqrt(lj)
    return lo < -tol or hi > lam_max + tol, math.isfinite(lo + hi)


@ijit
def plate_step(cmd: float, goal: float, max_step: float, l_max: float,
               allowed: bool) -> tuple[float, bool]:
    """Advance the plate command by one control step.

    Args:
        cmd: current plate command [m].
        goal: requested plate position [m]; clamped to [0, l_max].
        max_step: largest move this step, speed * dt [m] (negative counts as 0).
        l_max: upper plate limit [m].
        allowed: whether the plate may move this step (mode and contact gating).

    Returns:
        (new command [m], blocked): blocked when the command differs from the clamped goal but
        may not move.
    """
    goal = _clamp(goal, 0.0, l_max)
    delta = goal - cmd
    if abs(delta) <= PLATE_TOL_M:
        return (goal if allowed else cmd), False
    if not allowed:
        return cmd, True
    st = _pmax(max_step, 0.0)
    return cmd + _clamp(delta, -st, st), False


@ijit
def _tracking_errors(est: np.ndarray, ref: np.ndarray, co: np.ndarray) -> None:
    """Step 1: e_p = p_WB - p_WD and e_v = v_WB_W - v_WD into ``co``."""
    for i in range(3):
        co[O.e_p_W + i] = est[E.p_WB + i] - ref[RF.p_WD + i]
        co[O.e_v_W + i] = est[E.v_WB_W + i] - ref[RF.v_WD + i]


@ijit
def _model_at_plate(cc: np.ndarray, est: np.ndarray, co: np.ndarray) -> None:
    """Step 2: d = (m_S/m) l (eq. `shift_com`) and I(l) (eq. `inertia`) at the measured l."""
    l = est[E.plate_l]
    co[O.d] = cc[C.com_ratio] * l
    for i in range(3):
        co[O.I_diag + i] = inertia_at(cc[C.I0 + i], cc[C.I2 + i], l)


@ijit
def _set_y(wk: np.ndarray, phi: float, theta: float, psi: float, F1: float, F3: float) -> None:
    wk[W.y], wk[W.y + 1], wk[W.y + 2], wk[W.y + 3], wk[W.y + 4] = phi, theta, psi, F1, F3


@ijit
def _law(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, ref: np.ndarray, interaction: bool,
         wk: np.ndarray, co: np.ndarray) -> bool:
    """The mode's force law: F_law_W into ``co``, y = (phi, theta, psi, F1, F3) into ``wk``.

    INTERACTION: selective impedance (eq. `impedance`, errata 1 and 3) and the desired roll
    (eq. `desired_roll`), with the pitch and yaw switch offsets; the force is projected with the
    desired theta*, psi* or, with ``force_measured``, the measured ones (the desired attitude
    keeps theta*, psi* either way). NAVIGATION: F_W* = m a_D - K_p e_p
    - K_d e_v - K_i int(e_p) + m g e3, roll and pitch from its direction, F3* its projection on
    the measured thrust axis R_WB e3, F1* = 0.

    Returns:
        Whether the roll limit acted (always False in NAVIGATION).
    """
    m, g = cc[C.m], cc[C.g]
    F = co[O.F_law_W:O.F_law_W + 3]
    R = est[E.R_WB:E.R_WB + 9]
    if interaction:
        for i in range(3):
            F[i] = (-(cc[C.D + i] * co[O.e_v_W + i]) - cc[C.K_p + i] * co[O.e_p_W + i]
                    + m * ref[RF.a_WD + i])
        F[2] += m * g
        b = cs[S.blend]
        theta = ref[RF.pitch] + cs[S.pre] * b
        psi = ref[RF.yaw] + cs[S.pre + 1] * b
        theta_f, psi_f = theta, psi  # the projection's angles: desired, or measured (ZYX)
        if cc[C.force_measured] != 0.0:
            R_to_rpy_into(R, wk, W.rpy_WB)
            theta_f, psi_f = wk[W.rpy_WB + 1], wk[W.rpy_WB + 2]
        phi, F1, F3, limited = roll_and_body_force(F[0], F[1], F[2], theta_f, psi_f,
                                                   cc[C.roll_max], cc[C.min_vertical])
        _set_y(wk, phi, theta, psi, F1, F3)
        return limited
    for i in range(3):
        F[i] = (-(cc[C.nav_K_p + i] * co[O.e_p_W + i]) - cc[C.nav_K_d + i] * co[O.e_v_W + i]
                - cc[C.nav_K_i + i] * cs[S.e_pI + i] + m * ref[RF.a_WD + i])
    F[2] += m * g
    psi = ref[RF.yaw]
    phi, theta = thrust_direction_attitude(F[0], F[1], F[2], psi, cc[C.nav_max_tilt])
    _set_y(wk, phi, theta, psi, 0.0, F[0] * R[2] + F[1] * R[5] + F[2] * R[8])
    return False


@ijit
def _enter_mode(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, ref: np.ndarray,
                interaction: bool, wk: np.ndarray, co: np.ndarray) -> bool:
    """Switch to the reference's mode: reset the position integral, set up the blend, run the law.

    Returns:
        Whether the roll limit acted.
    """
    cs[S.mode] = 1.0 if interaction else 0.0
    cs[S.e_pI:S.e_pI + 3] = 0.0
    cs[S.pre:S.pre + 2] = 0.0
    cs[S.post:S.post + 5] = 0.0
    cs[S.blend] = 0.0
    if cs[S.has_prev] == 0.0 or cc[C.blend_decay] == 0.0:
        return _law(cc, cs, est, ref, interaction, wk, co)
    cs[S.blend] = 1.0
    if interaction:
        cs[S.pre] = cs[S.prev + 1] - ref[RF.pitch]
        cs[S.pre + 1] = wrap_angle(cs[S.prev + 2] - ref[RF.yaw])
    limited = _law(cc, cs, est, ref, interaction, wk, co)
    for i in range(5):  # y's angles phi, psi wrapped
        dy = cs[S.prev + i] - wk[W.y + i]
        cs[S.post + i] = wrap_angle(dy) if i == 0 or i == 2 else dy
    return limited


@ijit
def _force_law(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, ref: np.ndarray,
               interaction: bool, wk: np.ndarray, co: np.ndarray) -> bool:
    """Step 3: the reference mode's law (switching into it first) with the switch offsets.

    Returns whether the roll limit acted; reports the navigation integral used in ``co``.
    """
    if (cs[S.mode] != 0.0) == interaction:
        roll_limited = _law(cc, cs, est, ref, interaction, wk, co)
    else:
        roll_limited = _enter_mode(cc, cs, est, ref, interaction, wk, co)
    for i in range(3):
        co[O.e_pI_W + i] = cs[S.e_pI + i]
    b = cs[S.blend]
    if b != 0.0:
        for i in range(5):
            wk[W.y + i] += cs[S.post + i] * b
    return roll_limited


@ijit
def _attitude_errors(est: np.ndarray, ref: np.ndarray, wk: np.ndarray, co: np.ndarray) -> None:
    """Step 4: R_D of y and the errors of Lee et al. (2013) with M = R_D^T R.

    e_R = 0.5 vee(M - M^T) and e_w = w - M^T w_D into ``co``; the feed-forward
    ff = S(w) R^T R_D w_D - R^T R_D w_D' into ``wk``.
    """
    R = est[E.R_WB:E.R_WB + 9]
    R_D = wk[W.R_D:W.R_D + 9]
    rpy_to_R_into(wk[W.y], wk[W.y + 1], wk[W.y + 2], R_D)
    M = wk[W.M:W.M + 9]
    for i in range(3):
        for j in range(3):
            M[3 * i + j] = R_D[i] * R[j] + R_D[3 + i] * R[3 + j] + R_D[6 + i] * R[6 + j]
    co[O.e_R] = 0.5 * (M[7] - M[5])
    co[O.e_R + 1] = 0.5 * (M[2] - M[6])
    co[O.e_R + 2] = 0.5 * (M[3] - M[1])
    wd0, wd1, wd2 = ref[RF.w_WD_D], ref[RF.w_WD_D + 1], ref[RF.w_WD_D + 2]
    u0 = M[0] * wd0 + M[3] * wd1 + M[6] * wd2  # R^T R_D w_D
    u1 = M[1] * wd0 + M[4] * wd1 + M[7] * wd2
    u2 = M[2] * wd0 + M[5] * wd1 + M[8] * wd2
    w0, w1, w2 = est[E.w_WB_B], est[E.w_WB_B + 1], est[E.w_WB_B + 2]
    co[O.e_w], co[O.e_w + 1], co[O.e_w + 2] = w0 - u0, w1 - u1, w2 - u2
    dd0, dd1, dd2 = ref[RF.dw_WD_D], ref[RF.dw_WD_D + 1], ref[RF.dw_WD_D + 2]
    a0 = M[0] * dd0 + M[3] * dd1 + M[6] * dd2  # R^T R_D w_D'
    a1 = M[1] * dd0 + M[4] * dd1 + M[7] * dd2
    a2 = M[2] * dd0 + M[5] * dd1 + M[8] * dd2
    wk[W.ff] = (w1 * u2 - w2 * u1) - a0
    wk[W.ff + 1] = (w2 * u0 - w0 * u2) - a1
    wk[W.ff + 2] = (w0 * u1 - w1 * u0) - a2


@ijit
def _attitude_law(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, wk: np.ndarray,
                  co: np.ndarray) -> None:
    """Step 5: Gamma* = w x I w - tau_g - K_R e_R - K_w e_w - K_I e_I - I ff (eq. `torque`).

    tau_g of the CoM at (d, y_c, 0) (erratum 2; y_c the model's lateral offset
    ``mass.com_y_m``, 0 in the paper). The integral used, e_I, is reported in ``co``.
    """
    R = est[E.R_WB:E.R_WB + 9]
    mg = cc[C.m] * cc[C.g]
    tg = gravity_torque_xyz(mg * co[O.d], 0.0, R, mg * cc[C.com_y])
    I = co[O.I_diag:O.I_diag + 3]
    gy = gyroscopic_torque(I[0], I[1], I[2], est[E.w_WB_B], est[E.w_WB_B + 1],
                           est[E.w_WB_B + 2])
    for i in range(3):
        co[O.e_I + i] = cs[S.e_I + i]
        co[O.Gamma_des_B + i] = ((gy[i] - tg[i]) - cc[C.K_R + i] * co[O.e_R + i]
                                 - cc[C.K_w + i] * co[O.e_w + i] - cc[C.K_I + i] * cs[S.e_I + i]
                                 - I[i] * wk[W.ff + i])


@ijit
def _demanded_wrench(ref: np.ndarray, wk: np.ndarray, co: np.ndarray) -> None:
    """Step 6: [F1*, 0, F3*; Gamma*] + the set point's ``dwrench_B``, and R_D F_des_B.

    y keeps the law's F1*, F3* (the switch memory).
    """
    dw = ref[RF.dwrench_B:RF.dwrench_B + 6]
    co[O.F_des_B] = wk[W.y + 3] + dw[0]
    co[O.F_des_B + 1] = dw[1]
    co[O.F_des_B + 2] = wk[W.y + 4] + dw[2]
    R_D = wk[W.R_D:W.R_D + 9]
    for i in range(3):
        co[O.Gamma_des_B + i] += dw[3 + i]
        co[O.wrench_des_B + i] = co[O.F_des_B + i]
        co[O.wrench_des_B + 3 + i] = co[O.Gamma_des_B + i]
        co[O.rpy_des + i] = wk[W.y + i]
    for i in range(3):
        co[O.F_des_W + i] = (R_D[3 * i] * co[O.F_des_B] + R_D[3 * i + 1] * co[O.F_des_B + 1]
                             + R_D[3 * i + 2] * co[O.F_des_B + 2])


@ijit
def _tilt(cc: np.ndarray, co: np.ndarray, tilting: bool) -> bool:
    """Step 7: the tilt a* (erratum 5), 0 unless ``tilting``; whether its guard or clamp acted."""
    if not tilting:
        co[O.tilt_cmd] = 0.0
        co[O.tilt_des] = 0.0
        return False
    a_cmd, a_raw, saturated = tilt_command(co[O.F_des_B], co[O.F_des_B + 2],
                                           co[O.Gamma_des_B + 1], cc[C.L], cc[C.a_min],
                                           cc[C.a_max], cc[C.tilt_x_min])
    co[O.tilt_cmd], co[O.tilt_des] = a_cmd, a_raw
    return saturated


@ijit
def _allocate(cc: np.ndarray, wk: np.ndarray, co: np.ndarray) -> tuple[bool, bool]:
    """Step 8: lambda = H(a*)^+ w (eq. `lambda`), clipped to the box; (saturated, finite)."""
    a = co[O.tilt_cmd]
    wrench = co[O.wrench_des_B:O.wrench_des_B + 6]
    lam = co[O.lambda_des:O.lambda_des + 8]
    lam_cmd = co[O.lambda_cmd:O.lambda_cmd + 8]
    pinv_allocate(cc, a, wrench, lam, wk)
    saturated, finite = clip_to_box(cc, lam, lam_cmd, co[O.omega:O.omega + 8])
    allocation_residual(cc, a, wrench, lam_cmd, co[O.wrench_residual_B:O.wrench_residual_B + 6],
                        wk)
    return saturated, finite


@ijit
def _integrate(cc: np.ndarray, cs: np.ndarray, co: np.ndarray, interaction: bool) -> None:
    """Step 9: e_I' = e_w + c2 e_R and, in NAVIGATION, e_pI' = e_p, each clamped."""
    dt, c2, lim = cc[C.dt], cc[C.c2], cc[C.e_I_limit]
    for i in range(3):
        cs[S.e_I + i] = _clamp(cs[S.e_I + i] + dt * (co[O.e_w + i] + c2 * co[O.e_R + i]),
                               -lim, lim)
    if not interaction:
        for i in range(3):
            lim_i = cc[C.e_pI_limit + i]
            cs[S.e_pI + i] = _clamp(cs[S.e_pI + i] + dt * co[O.e_p_W + i], -lim_i, lim_i)


@ijit
def _plate(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, ref: np.ndarray,
           interaction: bool, co: np.ndarray) -> bool:
    """Step 10: the plate command (:func:`plate_step`); whether it wants to move but may not."""
    plate_max = cc[C.plate_max]
    cmd = cs[S.plate_cmd] if cs[S.has_plate] != 0.0 else _clamp(est[E.plate_l], 0.0, plate_max)
    allowed = interaction and (est[E.in_contact] != 0.0 or cc[C.plate_requires_contact] == 0.0)
    speed = ref[RF.plate_speed] if ref[RF.has_plate_speed] != 0.0 else cc[C.plate_speed]
    cmd, blocked = plate_step(cmd, ref[RF.plate_goal], speed * cc[C.dt], plate_max, allowed)
    cs[S.has_plate] = 1.0
    cs[S.plate_cmd] = cmd
    co[O.plate_cmd] = cmd
    return blocked


@ijit
def _remember(cc: np.ndarray, cs: np.ndarray, wk: np.ndarray) -> None:
    """Step 11: keep y for the next switch; decay the switch blend (dropped below BLEND_EPS)."""
    cs[S.has_prev] = 1.0
    cs[S.prev:S.prev + 5] = wk[W.y:W.y + 5]
    b = cs[S.blend]
    if b != 0.0:
        b_next = b * cc[C.blend_decay]
        if b_next < BLEND_EPS:
            b_next = 0.0
            cs[S.pre:S.pre + 2] = 0.0
            cs[S.post:S.post + 5] = 0.0
        cs[S.blend] = b_next


@jit
def ctrl_step(cc: np.ndarray, cs: np.ndarray, est: np.ndarray, ref: np.ndarray,
              co: np.ndarray) -> bool:
    """One control step: updates ``cs`` and writes the command and diagnostics to ``co``.

    The steps below pass their results through the declared rows: ``co`` (:data:`OUTPUT`,
    what each step reports) and the scratch block of ``cs`` (:data:`WORK`).

    Args:
        cc: (CONFIG.size,) configuration from :func:`config`.
        cs: (STATE.size,) controller state, updated in place.
        est: (ESTIMATE.size,) what the vehicle measured.
        ref: (REFERENCE.size,) the set point; its mode selects the law; its ``dwrench_B``
            (zero by default) is added to the law's [F1*, 0, F3*, Gamma*] in B before the
            tilt formula and the allocation (the residual interface of :mod:`comshift.envs`).
        co: (OUTPUT.size,) command and diagnostics, written.

    Returns:
        Whether the bounded allocator must replace ``lambda_cmd`` (configured ``bounded``,
        saturated and finite): the caller then runs
        :func:`comshift.control.allocation.bounded_lambda` and :func:`allocation_residual`
        before the command is used. A non-finite estimate gives a non-finite command.
    """
    interaction = ref[RF.mode] != 0.0
    wk = cs[S.scratch:S.scratch + _WORK_SIZE]
    _tracking_errors(est, ref, co)
    _model_at_plate(cc, est, co)
    roll_limited = _force_law(cc, cs, est, ref, interaction, wk, co)
    b = cs[S.blend]
    _attitude_errors(est, ref, wk, co)
    _attitude_law(cc, cs, est, wk, co)
    _demanded_wrench(ref, wk, co)
    tilt_sat = _tilt(cc, co, interaction or b != 0.0)
    rotor_sat, finite = _allocate(cc, wk, co)
    frozen = rotor_sat or tilt_sat  # conditional integration (anti-windup)
    if not frozen:
        _integrate(cc, cs, co, interaction)
    co[O.plate_blocked] = _plate(cc, cs, est, ref, interaction, co)
    _remember(cc, cs, wk)
    needs_bounded = cc[C.bounded] != 0.0 and rotor_sat and finite
    co[O.rotor_saturated] = rotor_sat
    co[O.tilt_saturated] = tilt_sat
    co[O.roll_limited] = roll_limited
    co[O.integrators_frozen] = frozen
    co[O.blend] = b
    co[O.needs_bounded] = needs_bounded
    return needs_bounded
