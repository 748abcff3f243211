"""Reference plant: the paper's rigid-body model (eq. `dyn_model`, errata 1-3) integrated with RK4.

One physics step, written once over packed rows (:mod:`comshift.rows`) and run compiled or
interpreted (:mod:`comshift.jit`):

1. actuators, each discretised exactly under a zero-order-hold command and saturated as the
   hardware would: eight first-order motors on the rotor speed, ``Omega <- c + (Omega - c)
   e^{-dt/tau_m}`` with ``c = clip(Omega_cmd, 0, Omega_max sqrt(s(t)))`` (s: the battery-sag
   ceiling of :func:`comshift.model.aero.thrust_ceiling`); the back-rotor tilt servo, a
   first-order lag with a rate limit inside its mechanical range; the lead-screw plate, moving
   toward its target at most at its speed (self-locking: its own dynamics are neglected, as in
   the paper);
2. the actuation wrench ``u = H(a) Omega^2`` (eqs. `f_a`, `t_a`,
   :func:`comshift.model.wrench.wrench_apply_into`), inertia ``I(l)`` and CoM offset
   ``d = (m_S/m) l`` (eqs. `inertia`, `shift_com`), held over the step;
3. one RK4 step of x = [p_WB (3), q_WB (4, scalar first), v_WB_B (3), w_WB_B (3)]
   (:func:`comshift.model.dynamics.body_accel_into`,
   :func:`comshift.model.rotations.quat_rate_into`) with the wall contact at the
   foam's contact points evaluated in every stage (:func:`contact_wrench`, the anchors held
   over the step), then the quaternion renormalised and the anchors updated.

Wall contact: a vertical plane through ``p_W0`` with unit outward normal ``n_W`` (toward the
vehicle), touched by the foam's contact points p_BC,j (:func:`contact_points`: the tip
p_BT = (x_T, 0, 0), or four points of a patch of side s around it: its corners, or a uniform
pad's Gauss points, ``foam.patch_model``). Point j at
``p_WC = p_WB + R_WB p_BC,j`` penetrates by ``delta = n . (p_W0 - p_WC)`` (:func:`contact_point`,
the one place both the wrench and the anchors take it from); with n points, each
carries 1/n of every stiffness and damping: the foam gives ``f_n = k delta - c (n . v_WC)`` for
``delta > 0`` (clipped at 0) and, by default, stick-slip friction: a tangential spring-damper
``f_t = -k_s e_t - c_s v_t`` from the point's anchor (where it stuck), capped at ``mu f_n``; after
each step the anchors follow a slipping point to the slip limit (:func:`update_anchors`). The
former regularised Coulomb law ``f_t = -mu f_n v_t / sqrt(|v_t|^2 + v_eps^2)`` is the option
``foam.friction_model: regularised`` (:func:`contact_wrench`; docs/conventions.md, "Tip friction
and the contact patch").

Rows: :data:`PLANT_CONFIG` (from :func:`reference_config`), :data:`PLANT_STATE` (from
:func:`reference_state`; its first 13 slots are the rigid-body state :data:`BODY`),
:data:`PLANT_WORK` (scratch), and the published true state
:data:`comshift.sim.state.TRUTH` (from :func:`plant_truth`). :class:`ReferencePlant` is a thin
stateful wrapper that owns them.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from comshift.jit import ijit, jit
from comshift.model.aero import AERO_CONFIG, aero_config, thrust_ceiling
from comshift.model.dynamics import body_accel_into
from comshift.model.inertia import inertia_at, inertia_slopes
from comshift.model.rotations import quat_rate_into, quat_to_R, quat_to_R_into
from comshift.model.wrench import WrenchMap, wrench_apply_into
from comshift.params.schema import PlatformParams
from comshift.rows import Field, row
from comshift.sim.contact import Wall, WallContact, contact_points
from comshift.sim.state import TRUTH, InitialState, TrueState

__all__ = [
    "BODY",
    "PLANT_CONFIG",
    "PLANT_STATE",
    "PLANT_WORK",
    "TRUTH",
    "InitialState",
    "ReferencePlant",
    "TrueState",
    "contact_points",
    "contact_wrench",
    "plant_step",
    "plant_truth",
    "reference_config",
    "reference_state",
    "reference_step",
    "update_anchors",
]

F64 = NDArray[np.float64]

#: Configuration of the reference plant, built from parameters by :func:`reference_config`.
PLANT_CONFIG = row(
    "reference plant configuration",
    Field("m", 1, "kg", "", "total mass"),
    Field("g", 1, "m/s^2", "W", "gravity magnitude (gravity is -g e3)"),
    Field("x_T", 1, "m", "B", "tip position along x_B, L + L0"),
    Field("H", 144, "N/(rad/s)^2, N m/(rad/s)^2", "B",
          "wrench map H(a) = H_0 + sin(a) H_s + cos(a) H_c, three (6, 8) row-major"),
    Field("omega_max", 1, "rad/s", "", "rotor speed limit Omega_max"),
    Field("motor_decay", 1, "-", "", "exp(-dt / tau_m) of the motor lag"),
    Field("tilt_lo", 1, "rad", "B", "lower end of the tilt range"),
    Field("tilt_hi", 1, "rad", "B", "upper end of the tilt range"),
    Field("tilt_gain", 1, "-", "", "1 - exp(-dt / tau_a) of the servo lag"),
    Field("tilt_step", 1, "rad", "B", "servo rate limit times dt"),
    Field("plate_hi", 1, "m", "B", "plate travel end, L + L0 - l_S / 2"),
    Field("plate_step", 1, "m", "B", "lead-screw speed times dt"),
    Field("I0", 3, "kg m^2", "B", "principal inertia at l = 0 (eq. `inertia`)"),
    Field("I2", 3, "kg", "B", "coefficients of l^2 in I(l) (x: 0)"),
    Field("com_ratio", 1, "-", "", "m_S / m: CoM offset d = (m_S/m) l (eq. `shift_com`)"),
    Field("com_z", 1, "m", "B", "CoM height z_c along z_B (vertical.com_z_m)"),
    Field("com_y", 1, "m", "B", "CoM lateral offset y_c along y_B (mass.com_y_m)"),
    Field("dt", 1, "s", "", "physics step"),
    Field("has_wall", 1, "0/1", "", "a wall is present (else free flight)"),
    Field("n_W", 3, "-", "W", "unit outward wall normal, toward the vehicle"),
    Field("p_W0", 3, "m", "W", "a point on the wall"),
    Field("k", 1, "N/m", "", "foam stiffness"),
    Field("c", 1, "N s/m", "", "foam damping"),
    Field("mu", 1, "-", "", "Coulomb friction coefficient"),
    Field("v_eps2", 1, "m^2/s^2", "", "square of the friction regularisation speed v_eps"),
    Field("stick", 1, "0/1", "", "1: stick-slip friction; 0: regularised Coulomb friction"),
    Field("ks", 1, "N/m", "", "tangential (shear) stiffness of the stuck foam, all points"),
    Field("cs", 1, "N s/m", "", "tangential damping of the stuck foam, all points"),
    Field("n_pts", 1, "-", "", "number of contact points (1: the tip; 4: a patch)"),
    Field("p_BC", 3 * 4, "m", "B", "contact points p_BC (4, 3) row-major; the first n_pts used"),
    Field("aero", AERO_CONFIG.size, "", "", "rotor aerodynamics, an AERO_CONFIG row "
          "(comshift.model.aero)"),
    Field("f_ext_W", 3, "N", "W", "injected external force (comshift.sim.faults), 0 = none"),
    Field("f_ext_at_tip", 1, "0/1", "", "it acts at the tip T (else at O_B)"),
)

#: Rigid-body state x of eq. `dyn_model` (the order :func:`body_accel_into` reads).
BODY = row(
    "rigid body state",
    Field("p_WB", 3, "m", "W", "position of O_B"),
    Field("q_WB", 4, "-", "W<-B", "attitude quaternion (w, x, y, z), unit"),
    Field("v_WB_B", 3, "m/s", "B", "velocity of O_B"),
    Field("w_WB_B", 3, "rad/s", "B", "angular velocity of B relative to W"),
)
assert (BODY.ix.v_WB_B, BODY.ix.w_WB_B, BODY.size) == (7, 10, 13)  # body_accel_into's layout

#: State of the reference plant (advanced in place by :func:`plant_step`).
PLANT_STATE = row(
    "reference plant state",
    Field("x", BODY.size, "", "", "rigid-body state, a BODY row"),
    Field("omega", 8, "rad/s", "", "rotor speeds Omega_1..Omega_8"),
    Field("tilt", 1, "rad", "B", "back-rotor tilt a"),
    Field("plate_l", 1, "m", "B", "plate position l along +x_B"),
    Field("t", 1, "s", "", "time"),
    Field("anchor", 3 * 4, "m", "W", "stick points of the contact points (4, 3) row-major"),
    Field("stuck", 4, "0/1", "", "contact point j holds an anchor (touching since a step)"),
)

#: Scratch of one physics step (no allocation per step); not state.
PLANT_WORK = row(
    "reference plant scratch",
    Field("lam", 8, "(rad/s)^2", "", "Omega^2"),
    Field("u", 6, "N, N m", "B", "actuation wrench [F; Gamma] about O_B"),
    Field("I", 3, "kg m^2", "B", "principal inertia I(l)"),
    Field("R", 9, "-", "W<-B", "R_WB of a stage, row-major"),
    Field("f", 3, "N", "W", "contact force of a stage"),
    Field("tau", 3, "N m", "B", "contact torque about O_B of a stage"),
    Field("k1", 13, "", "", "RK4 stage derivative"),
    Field("k2", 13, "", "", "RK4 stage derivative"),
    Field("k3", 13, "", "", "RK4 stage derivative"),
    Field("k4", 13, "", "", "RK4 stage derivative"),
    Field("xs", 13, "", "", "RK4 stage state"),
)

_C, _S, _X, _K = PLANT_CONFIG.ix, PLANT_STATE.ix, BODY.ix, PLANT_WORK.ix
_T = TRUTH.ix


# -------------------------------------------------------------------------------------------
# Rows from parameters
# -------------------------------------------------------------------------------------------
def plate_travel_m(params: PlatformParams) -> float:
    """The plate's mechanical travel end L + L0 - l_S / 2 [m] (its travel is [0, that])."""
    g = params.geometry
    return g.arm_x_m + g.frame_length_m - 0.5 * g.plate_length_m


def reference_config(
    params: PlatformParams,
    dt: float,
    wall: Wall | None = None,
    *,
    stiffness_n_m: float | None = None,
    damping_ns_m: float | None = None,
    friction: float | None = None,
    v_eps_m_s: float = 0.05,
) -> F64:
    """The configuration row (:data:`PLANT_CONFIG`) of the reference plant of ``params``.

    Args:
        params: the plant's own parameter copy.
        dt: physics step [s].
        wall: the wall, or None for free flight (the contact values are then unused).
        stiffness_n_m: foam stiffness k [N/m]; None = ``params.contact.stiffness_n_m``.
        damping_ns_m: foam damping c [N s/m]; None = ``params.contact.damping_ns_m``.
        friction: Coulomb coefficient mu [-]; None = ``params.contact.friction``.
        v_eps_m_s: friction regularisation speed v_eps [m/s].

    Returns:
        ``(PLANT_CONFIG.size,)`` float64 row.
    """
    pc = PLANT_CONFIG.zeros()
    i = params.inertia
    s_y, s_z = inertia_slopes(params)
    lo, hi = params.tilt_range_rad
    PLANT_CONFIG.pack(
        pc, m=params.mass.total_kg, g=params.gravity_m_s2, x_T=params.tip_x_m,
        H=WrenchMap(params, vertical=True).packed(), omega_max=params.rotor.omega_max_rad_s,
        motor_decay=math.exp(-dt / params.rotor.time_constant_s), tilt_lo=lo, tilt_hi=hi,
        tilt_gain=1.0 - math.exp(-dt / params.tilt.time_constant_s),
        tilt_step=params.tilt.rate_limit_rad_s * dt, plate_hi=plate_travel_m(params),
        plate_step=params.plate.speed_m_s * dt, I0=(i.ixx_kgm2, i.iyy0_kgm2, i.izz0_kgm2),
        I2=(0.0, s_y, s_z), com_ratio=params.com_ratio, dt=dt,
        com_z=params.vertical.com_z_m, com_y=params.mass.com_y_m,
        aero=aero_config(params),
    )
    pts = contact_points(params)
    fo = params.foam
    PLANT_CONFIG.pack(pc, stick=1.0 if fo.friction_model == "stick_slip" else 0.0,
                      ks=fo.shear_stiffness_n_m, cs=fo.shear_damping_ns_m, n_pts=len(pts))
    pc[PLANT_CONFIG.offset("p_BC"):PLANT_CONFIG.offset("p_BC") + pts.size] = pts.ravel()
    if wall is not None:
        c = params.contact
        PLANT_CONFIG.pack(
            pc, has_wall=1.0, n_W=wall.n_W, p_W0=wall.p_W0,
            k=c.stiffness_n_m if stiffness_n_m is None else stiffness_n_m,
            c=c.damping_ns_m if damping_ns_m is None else damping_ns_m,
            mu=c.friction if friction is None else friction, v_eps2=v_eps_m_s**2,
        )
    return pc


def reference_state(params: PlatformParams, init: InitialState) -> F64:
    """The state row (:data:`PLANT_STATE`) at ``init``, time 0.

    The quaternion is normalised, the velocity expressed in B, the tilt clamped to the servo
    range and the plate to its travel.

    Args:
        params: the plant's parameters (tilt range, plate travel).
        init: initial state.

    Returns:
        ``(PLANT_STATE.size,)`` float64 row.
    """
    q = np.asarray(init.q_WB, dtype=float)
    q = q / np.linalg.norm(q)
    v_B = quat_to_R(q).T @ np.asarray(init.v_WB_W, dtype=float)
    lo, hi = params.tilt_range_rad
    ps = PLANT_STATE.zeros()
    PLANT_STATE.pack(
        ps, x=np.concatenate([init.p_WB, q, v_B, init.w_WB_B]),
        omega=np.zeros(8) if init.omega is None else init.omega,
        tilt=min(max(float(init.tilt_rad), lo), hi),
        plate_l=min(max(float(init.plate_l_m), 0.0), plate_travel_m(params)),
    )
    return ps


# -------------------------------------------------------------------------------------------
# Kernels
# -------------------------------------------------------------------------------------------
@ijit
def _clamp(x: float, lo: float, hi: float) -> float:
    """Python's ``min(max(x, lo), hi)`` (NaN passes through)."""
    y = lo if lo > x else x
    return hi if hi < y else y


@ijit
def contact_point(pc: np.ndarray, x: np.ndarray, R: np.ndarray, j: int,
                  share: float) -> tuple[float, ...]:
    """Contact point j of the foam against the wall: where it is, how deep, how fast, how hard.

    The one penetration computation of the plant (module docstring), used by both
    :func:`contact_wrench` and :func:`update_anchors`: ``p_WC = p_WB + R_WB p_BC,j``, its
    penetration ``delta = n . (p_W0 - p_WC)``, its velocity ``v_WC = R_WB (v_WB_B + w_WB_B x
    p_BC,j)`` and the foam's normal force ``f_n = share (k delta - c n . v_WC)`` (each point
    carries ``share`` = 1/n_pts of the stiffness and damping; negative when the foam would pull).
    Scalars only: no allocation.

    Args:
        pc: :data:`PLANT_CONFIG` row (``p_BC``, ``n_W``, ``p_W0``, ``k``, ``c``, ``n_pts``).
        x: (13,) rigid-body state (:data:`BODY`).
        R: (9,) R_WB of ``x``, row-major.
        j: the point's index, 0 .. n_pts - 1.
        share: 1 / n_pts [-].

    Returns:
        9 floats: p_WC (3) in W [m], v_WC (3) in W [m/s], n . v_WC [m/s], delta [m], f_n [N];
        the point touches where ``delta > 0`` and ``f_n > 0`` (f_n means nothing otherwise).
    """
    r0, r1, r2 = pc[_C.p_BC + 3 * j], pc[_C.p_BC + 3 * j + 1], pc[_C.p_BC + 3 * j + 2]
    p0 = x[_X.p_WB] + R[0] * r0 + R[1] * r1 + R[2] * r2
    p1 = x[_X.p_WB + 1] + R[3] * r0 + R[4] * r1 + R[5] * r2
    p2 = x[_X.p_WB + 2] + R[6] * r0 + R[7] * r1 + R[8] * r2
    n0, n1, n2 = pc[_C.n_W], pc[_C.n_W + 1], pc[_C.n_W + 2]
    delta = n0 * (pc[_C.p_W0] - p0) + n1 * (pc[_C.p_W0 + 1] - p1) + n2 * (pc[_C.p_W0 + 2] - p2)
    # point velocity v_C_B = v_B + w x p_BC in B, then in W; delta' = -n . v_WC
    w0, w1, w2 = x[_X.w_WB_B], x[_X.w_WB_B + 1], x[_X.w_WB_B + 2]
    b0 = x[_X.v_WB_B] + (w1 * r2 - w2 * r1)
    b1 = x[_X.v_WB_B + 1] + (w2 * r0 - w0 * r2)
    b2 = x[_X.v_WB_B + 2] + (w0 * r1 - w1 * r0)
    v0 = R[0] * b0 + R[1] * b1 + R[2] * b2
    v1 = R[3] * b0 + R[4] * b1 + R[5] * b2
    v2 = R[6] * b0 + R[7] * b1 + R[8] * b2
    vn = n0 * v0 + n1 * v1 + n2 * v2
    f_n = (pc[_C.k] * delta - pc[_C.c] * vn) * share
    return p0, p1, p2, v0, v1, v2, vn, delta, f_n


@ijit
def contact_wrench(pc: np.ndarray, ps: np.ndarray, R: np.ndarray, x: np.ndarray, f: np.ndarray,
                   tau: np.ndarray) -> float:
    """Wall force and torque on the vehicle from the foam's contact points (module docstring).

    Each point j at p_BC,j (1 at the tip, or 4 of a patch, each with 1/n of every stiffness
    and damping) penetrating the wall by delta_j gives the normal force
    f_n,j = k_j delta_j - c_j (n . v_C) (none when delta_j <= 0 or f_n,j <= 0: no adhesion) and a
    tangential force: stick-slip, f_t = -k_s,j e_t - c_s,j v_t with e_t the tangential offset of
    the point from its anchor (:data:`PLANT_STATE` ``anchor``; 0 on the first touch), capped at
    mu f_n,j along itself (slip); or regularised Coulomb, f_t = -mu f_n,j v_t /
    sqrt(|v_t|^2 + v_eps^2).

    Args:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row (its anchors; the rigid body is ``x``).
        R: (9,) R_WB of ``x``, row-major.
        x: (13,) rigid-body state (:data:`BODY`).
        f: (3,) written: the total force of the wall on the vehicle, in W [N].
        tau: (3,) written: its torque about O_B, in B [N m].

    Returns:
        The total normal force sum f_n,j >= 0 [N].
    """
    f[0] = f[1] = f[2] = 0.0
    tau[0] = tau[1] = tau[2] = 0.0
    if pc[_C.has_wall] == 0.0:
        return 0.0
    n_pts = int(pc[_C.n_pts])
    share = 1.0 / n_pts
    n0, n1, n2 = pc[_C.n_W], pc[_C.n_W + 1], pc[_C.n_W + 2]
    f_n_sum = 0.0
    for j in range(n_pts):
        pT0, pT1, pT2, v0, v1, v2, vn, delta, f_n = contact_point(pc, x, R, j, share)
        if delta <= 0.0 or f_n <= 0.0:
            continue
        t0, t1, t2 = v0 - vn * n0, v1 - vn * n1, v2 - vn * n2
        if pc[_C.stick] != 0.0:
            e0 = e1 = e2 = 0.0
            if ps[_S.stuck + j] != 0.0:
                a = _S.anchor + 3 * j
                e0, e1, e2 = pT0 - ps[a], pT1 - ps[a + 1], pT2 - ps[a + 2]
                en = n0 * e0 + n1 * e1 + n2 * e2
                e0, e1, e2 = e0 - en * n0, e1 - en * n1, e2 - en * n2
            ks, cs = pc[_C.ks] * share, pc[_C.cs] * share
            ft0, ft1, ft2 = -ks * e0 - cs * t0, -ks * e1 - cs * t1, -ks * e2 - cs * t2
            mag = math.sqrt(ft0 * ft0 + ft1 * ft1 + ft2 * ft2)
            lim = pc[_C.mu] * f_n
            if mag > lim:
                scale = lim / mag
                ft0, ft1, ft2 = ft0 * scale, ft1 * scale, ft2 * scale
        else:
            scale = -pc[_C.mu] * f_n / math.sqrt(t0 * t0 + t1 * t1 + t2 * t2 + pc[_C.v_eps2])
            ft0, ft1, ft2 = scale * t0, scale * t1, scale * t2
        fw0, fw1, fw2 = f_n * n0 + ft0, f_n * n1 + ft1, f_n * n2 + ft2
        f[0] += fw0
        f[1] += fw1
        f[2] += fw2
        # torque about O_B in B: p_BC x (R^T f_W)
        r0, r1, r2 = pc[_C.p_BC + 3 * j], pc[_C.p_BC + 3 * j + 1], pc[_C.p_BC + 3 * j + 2]
        fb0 = R[0] * fw0 + R[3] * fw1 + R[6] * fw2
        fb1 = R[1] * fw0 + R[4] * fw1 + R[7] * fw2
        fb2 = R[2] * fw0 + R[5] * fw1 + R[8] * fw2
        tau[0] += r1 * fb2 - r2 * fb1
        tau[1] += r2 * fb0 - r0 * fb2
        tau[2] += r0 * fb1 - r1 * fb0
        f_n_sum += f_n
    return f_n_sum


@ijit
def update_anchors(pc: np.ndarray, ps: np.ndarray, R: np.ndarray) -> None:
    """Stick-slip bookkeeping after a step: anchors set on touch, dragged while slipping.

    A point out of contact drops its anchor; a point that touches without one anchors where it
    is; a point whose spring force k_s,j |e_t| exceeds mu f_n,j moves its anchor toward it until
    the spring is at the slip limit (the foam slid).

    Args:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row after the step (its ``anchor`` and ``stuck`` are updated).
        R: (9,) scratch.
    """
    if pc[_C.has_wall] == 0.0 or pc[_C.stick] == 0.0:
        return
    x = ps[_S.x:_S.x + 13]
    quat_to_R_into(x[_X.q_WB], x[_X.q_WB + 1], x[_X.q_WB + 2], x[_X.q_WB + 3], R)
    n_pts = int(pc[_C.n_pts])
    share = 1.0 / n_pts
    n0, n1, n2 = pc[_C.n_W], pc[_C.n_W + 1], pc[_C.n_W + 2]
    for j in range(n_pts):
        pT0, pT1, pT2, _v0, _v1, _v2, _vn, delta, f_n = contact_point(pc, x, R, j, share)
        a = _S.anchor + 3 * j
        if delta <= 0.0 or f_n <= 0.0:
            ps[_S.stuck + j] = 0.0
            continue
        if ps[_S.stuck + j] == 0.0:
            ps[a], ps[a + 1], ps[a + 2] = pT0, pT1, pT2
            ps[_S.stuck + j] = 1.0
            continue
        e0, e1, e2 = pT0 - ps[a], pT1 - ps[a + 1], pT2 - ps[a + 2]
        en = n0 * e0 + n1 * e1 + n2 * e2
        e0, e1, e2 = e0 - en * n0, e1 - en * n1, e2 - en * n2
        mag = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        reach = pc[_C.mu] * f_n / (pc[_C.ks] * share)  # the spring's length at the slip limit
        if mag > reach:
            back = reach / mag
            ps[a], ps[a + 1], ps[a + 2] = pT0 - back * e0, pT1 - back * e1, pT2 - back * e2


@ijit
def _deriv(pc: np.ndarray, ps: np.ndarray, x: np.ndarray, u: np.ndarray, I: np.ndarray,
           d: float, R: np.ndarray, f: np.ndarray, tau: np.ndarray, out: np.ndarray) -> None:
    """dx/dt (13,) into ``out`` (eq. `dyn_model`, errata 1-3) with the wall contact.

    Args:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row (the contact's anchors, held over the step).
        x: (13,) rigid-body state (:data:`BODY`).
        u: (6,) actuation wrench [F; Gamma] in B, torque about O_B [N, N m].
        I: (3,) principal inertia [kg m^2].
        d: CoM offset along x_B [m].
        R: (9,) scratch: R_WB of ``x``.
        f: (3,) scratch: the contact force in W.
        tau: (3,) scratch: the contact torque about O_B in B.
        out: (13,) written: p' [m/s] in W, q' [1/s], v'_B [m/s^2], w'_B [rad/s^2].
    """
    quat_to_R_into(x[_X.q_WB], x[_X.q_WB + 1], x[_X.q_WB + 2], x[_X.q_WB + 3], R)
    contact_wrench(pc, ps, R, x, f, tau)
    # contact force and an injected external force (comshift.sim.faults) in B; the latter at
    # O_B, or at the tip (the mean of the contact points) with its torque about O_B
    fx0, fx1, fx2 = pc[_C.f_ext_W], pc[_C.f_ext_W + 1], pc[_C.f_ext_W + 2]
    f0, f1, f2 = f[0] + fx0, f[1] + fx1, f[2] + fx2
    fb0 = R[0] * f0 + R[3] * f1 + R[6] * f2
    fb1 = R[1] * f0 + R[4] * f1 + R[7] * f2
    fb2 = R[2] * f0 + R[5] * f1 + R[8] * f2
    t0, t1, t2 = tau[0], tau[1], tau[2]
    if pc[_C.f_ext_at_tip] != 0.0:
        n_pts = int(pc[_C.n_pts])
        px = py = pz = 0.0
        for j in range(n_pts):
            px += pc[_C.p_BC + 3 * j] / n_pts
            py += pc[_C.p_BC + 3 * j + 1] / n_pts
            pz += pc[_C.p_BC + 3 * j + 2] / n_pts
        e0 = R[0] * fx0 + R[3] * fx1 + R[6] * fx2
        e1 = R[1] * fx0 + R[4] * fx1 + R[7] * fx2
        e2 = R[2] * fx0 + R[5] * fx1 + R[8] * fx2
        t0 += py * e2 - pz * e1
        t1 += pz * e0 - px * e2
        t2 += px * e1 - py * e0
    v0, v1, v2 = x[_X.v_WB_B], x[_X.v_WB_B + 1], x[_X.v_WB_B + 2]
    out[0] = R[0] * v0 + R[1] * v1 + R[2] * v2
    out[1] = R[3] * v0 + R[4] * v1 + R[5] * v2
    out[2] = R[6] * v0 + R[7] * v1 + R[8] * v2
    quat_rate_into(x[_X.q_WB], x[_X.q_WB + 1], x[_X.q_WB + 2], x[_X.q_WB + 3], x[_X.w_WB_B],
                   x[_X.w_WB_B + 1], x[_X.w_WB_B + 2], out, _X.q_WB)
    body_accel_into(R, x, u[0] + fb0, u[1] + fb1, u[2] + fb2, u[3] + t0, u[4] + t1,
                    u[5] + t2, pc[_C.m], I, d, pc[_C.com_z], pc[_C.g], out, _X.v_WB_B,
                    pc[_C.com_y])


@jit
def plant_step(pc: np.ndarray, ps: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
               plate_cmd: float, has_speed: bool, speed: float, wk: np.ndarray) -> None:
    """One physics step of the reference plant, in place on ``ps`` (see the module docstring).

    Args:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row, advanced by dt.
        omega_cmd: (8,) rotor speed commands [rad/s].
        tilt_cmd: tilt command [rad].
        plate_cmd: plate position command [m].
        has_speed: a lead-screw speed is given for this step (else the configured one).
        speed: that speed [m/s].
        wk: :data:`PLANT_WORK` row (scratch).
    """
    dt = pc[_C.dt]
    lam, u, I = wk[_K.lam:_K.lam + 8], wk[_K.u:_K.u + 6], wk[_K.I:_K.I + 3]
    k1, k2 = wk[_K.k1:_K.k1 + 13], wk[_K.k2:_K.k2 + 13]
    k3, k4, xs = wk[_K.k3:_K.k3 + 13], wk[_K.k4:_K.k4 + 13], wk[_K.xs:_K.xs + 13]
    R, f, tau = wk[_K.R:_K.R + 9], wk[_K.f:_K.f + 3], wk[_K.tau:_K.tau + 3]
    # motors: Omega <- c + (Omega - c) e^{-dt/tau_m}, c = clip(cmd, 0, Omega_max), NaN passes;
    # battery sag lowers the ceiling to Omega_max sqrt(s(t)) (comshift.model.aero)
    omax = pc[_C.omega_max] * math.sqrt(thrust_ceiling(pc, _C.aero, ps[_S.t]))
    decay = pc[_C.motor_decay]
    for i in range(8):
        c = omega_cmd[i]
        if c < 0.0:
            c = 0.0
        if c > omax:
            c = omax
        o = ps[_S.omega + i]
        o -= c
        o *= decay
        o += c
        ps[_S.omega + i] = o
        lam[i] = o * o
    # tilt servo: first-order lag toward the clamped command, rate-limited
    target = _clamp(tilt_cmd, pc[_C.tilt_lo], pc[_C.tilt_hi])
    ms = pc[_C.tilt_step]
    ps[_S.tilt] += _clamp((target - ps[_S.tilt]) * pc[_C.tilt_gain], -ms, ms)
    tilt = ps[_S.tilt]
    # plate: toward the clamped command at most at the lead-screw speed
    max_step = speed * dt if has_speed else pc[_C.plate_step]
    target = _clamp(plate_cmd, 0.0, pc[_C.plate_hi])
    ps[_S.plate_l] += _clamp(target - ps[_S.plate_l], -max_step, max_step)
    l = ps[_S.plate_l]
    x = ps[_S.x:_S.x + 13]
    # wrench, inertia I(l) = I0 + I2 l^2 and CoM offset d = (m_S/m) l, held over the step
    wrench_apply_into(pc, _C.H, tilt, lam, u)
    for i in range(3):
        I[i] = inertia_at(pc[_C.I0 + i], pc[_C.I2 + i], l)
    d = pc[_C.com_ratio] * l
    # RK4
    _deriv(pc, ps, x, u, I, d, R, f, tau, k1)
    h = 0.5 * dt
    for i in range(13):
        xs[i] = x[i] + h * k1[i]
    _deriv(pc, ps, xs, u, I, d, R, f, tau, k2)
    for i in range(13):
        xs[i] = x[i] + h * k2[i]
    _deriv(pc, ps, xs, u, I, d, R, f, tau, k3)
    for i in range(13):
        xs[i] = x[i] + dt * k3[i]
    _deriv(pc, ps, xs, u, I, d, R, f, tau, k4)
    c6 = dt / 6.0
    for i in range(13):
        x[i] += c6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    q = _X.q_WB
    nq = math.sqrt(x[q] * x[q] + x[q + 1] * x[q + 1] + x[q + 2] * x[q + 2] + x[q + 3] * x[q + 3])
    for i in range(q, q + 4):
        x[i] /= nq
    ps[_S.t] += dt
    update_anchors(pc, ps, R)


@jit
def plant_truth(pc: np.ndarray, ps: np.ndarray, tr: np.ndarray, contact: bool,
                wk: np.ndarray) -> None:
    """The true state row ``tr`` (:data:`~comshift.sim.state.TRUTH`) of the plant state ``ps``.

    Args:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row.
        tr: ``TRUTH`` row, written.
        contact: evaluate the contact force too (else its fields keep their values: a loop
            may read them after a control period's last step only).
        wk: :data:`PLANT_WORK` row (scratch).
    """
    x = ps[_S.x:_S.x + 13]
    R, f, tau = wk[_K.R:_K.R + 9], wk[_K.f:_K.f + 3], wk[_K.tau:_K.tau + 3]
    quat_to_R_into(x[_X.q_WB], x[_X.q_WB + 1], x[_X.q_WB + 2], x[_X.q_WB + 3], R)
    tr[_T.t] = ps[_S.t]
    for i in range(3):
        tr[_T.p_WB + i] = x[_X.p_WB + i]
        tr[_T.w_WB_B + i] = x[_X.w_WB_B + i]
        tr[_T.v_WB_W + i] = (R[3 * i] * x[_X.v_WB_B] + R[3 * i + 1] * x[_X.v_WB_B + 1]
                             + R[3 * i + 2] * x[_X.v_WB_B + 2])
    for i in range(9):
        tr[_T.R_WB + i] = R[i]
    for i in range(8):
        tr[_T.omega + i] = ps[_S.omega + i]
    tr[_T.tilt] = ps[_S.tilt]
    tr[_T.plate_l] = ps[_S.plate_l]
    tr[_T.thrust_ceiling] = thrust_ceiling(pc, _C.aero, ps[_S.t])
    if contact:
        f_n = contact_wrench(pc, ps, R, x, f, tau)
        for i in range(3):
            tr[_T.f_C_W + i] = f[i]
        tr[_T.f_n] = f_n
        tr[_T.in_contact] = 1.0 if f_n > 0.0 else 0.0


@jit
def reference_step(pc: np.ndarray, ps: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
                   plate_cmd: float, has_speed: bool, speed: float, tr: np.ndarray,
                   wk: np.ndarray) -> None:
    """:func:`plant_step`, then :func:`plant_truth` with the contact force (one call a step)."""
    plant_step(pc, ps, omega_cmd, tilt_cmd, plate_cmd, has_speed, speed, wk)
    plant_truth(pc, ps, tr, True, wk)


# -------------------------------------------------------------------------------------------
# Stateful wrapper
# -------------------------------------------------------------------------------------------
class ReferencePlant:
    """The paper's rigid-body model with motor lag, tilt servo, plate drive and wall contact.

    Owns the rows of the kernels above and calls them; :attr:`state` views the published true
    state row.

    Args:
        params: the plant's own parameter copy (not the controller's).
        dt: physics step [s].
        init: initial state.
        contact: wall and foam values, or None for free flight.

    Attributes:
        pc: :data:`PLANT_CONFIG` row.
        ps: :data:`PLANT_STATE` row (advanced in place).
        state: the true state (a view of its ``TRUTH`` row, updated in place by :meth:`step`).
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
        if contact is None:
            self.pc = reference_config(params, dt)
        else:
            self.pc = reference_config(params, dt, contact.wall, stiffness_n_m=contact.k,
                                       damping_ns_m=contact.c, friction=contact.mu,
                                       v_eps_m_s=contact.v_eps)
        self.ps = reference_state(params, init)
        self.wk = PLANT_WORK.zeros()
        self.state = TrueState()
        plant_truth(self.pc, self.ps, self.state.row, True, self.wk)

    @property
    def x(self) -> F64:
        """(13,) rigid-body state [p_WB, q_WB, v_WB_B, w_WB_B] (a view of :attr:`ps`)."""
        return self.ps[_S.x:_S.x + 13]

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
        reference_step(self.pc, self.ps, np.ascontiguousarray(omega_cmd, dtype=float),
                       float(tilt_cmd), float(plate_cmd), plate_speed_m_s is not None,
                       0.0 if plate_speed_m_s is None else float(plate_speed_m_s),
                       self.state.row, self.wk)
        return self.state
