"""Static push-force envelope of the full octocopter against a vertical wall.

For each plate position l the largest steady normal force f_n the vehicle can hold on a wall in
front of it (outward normal -x_W, vehicle level: roll = pitch = yaw = 0, so B = W in orientation),
touching it with the alignment-frame tip p_BT = (L + L0, 0, 0). The unknowns are the eight rotor
thrusts T (N), the common back tilt a (rad) and the wall's force on the vehicle,
F_C_B = (-f_n, f_ty, f_tz) (N). Equilibrium of all six wrench components about O_B, in B:

    A(a) T + [F_C; p_BT x F_C] + [-m g e3; tau_g(d)] = 0,   d = (m_S / m) l,

with 0 <= T_i <= T_max,i (T_max = k_t Omega_max^2, times ``coaxial_efficiency`` for rotors 5..8),
a in the servo range and, with friction, |f_t| <= mu f_n (else f_t = 0). For a fixed a this is a
linear program in (T, f); it is solved with HiGHS on a tilt grid and the best tilt is refined by a
bounded scalar search.

The LP is written with an exact L1 penalty on the equilibrium residual (weight
:data:`RESIDUAL_WEIGHT`) so that its value is continuous in a and the scalar search can also home in
on a tilt where the feasible set is a single point (e.g. a fixed back-thrust sum without friction).
Wherever the plain LP is feasible and its duals stay below that weight (at most about 20 N per N
for the default platform) the penalty is inactive; solutions whose residual exceeds
:data:`RESIDUAL_TOL` are reported as infeasible.

At the optimal tilt the thrusts are not unique (8 rotors, rank-4 map): the reported set is the
optimum with the most even thrusts within the front and the back group, and a limit is reported as
binding only if every optimum at that tilt touches it (checked with one small LP per limit group),
so a degenerate LP vertex does not produce spurious ``thrust_min`` entries.

The friction cone is replaced by an inscribed 16-gon whose vertices include (f_ty, f_tz) =
(0, +-mu f_n); as the F_y row of A(a) is zero, equilibrium forces f_ty = 0, so the polygon is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import OptimizeResult, linprog, minimize_scalar

from comshift.analysis.static_wrench import planar_push_force, ratio_from_offset
from comshift.errors import ComshiftInputError
from comshift.model.dynamics import gravity_torque_B
from comshift.model.wrench import BACK, FRONT, IS_LOWER, N_ROTORS, thrust_coefficients, wrench_map
from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]

#: Cost per N (N m) of equilibrium residual in the penalised LP.
RESIDUAL_WEIGHT = 1e6
#: Largest equilibrium residual accepted as a solution [N, N m].
RESIDUAL_TOL = 1e-6
#: Sides of the polygon that replaces the friction cone (a multiple of 4).
CONE_SIDES = 16
#: A limit closer than this in every optimum counts as active [N].
ACTIVE_TOL = 1e-6
#: Tilt within this of a servo limit counts as at the limit [rad].
TILT_TOL = 1e-7
#: Default number of tilt grid points over the servo range (5 deg steps for +-90 deg).
TILT_GRID = 37

#: Tighter than HiGHS's default 1e-7, so the reported optima satisfy equilibrium to ~1e-9
#: (HiGHS's defaults are the fallback when it fails to converge at this setting).
_HIGHS_OPTIONS = {"primal_feasibility_tolerance": 1e-9, "dual_feasibility_tolerance": 1e-9}
_N_F = 3  # contact-force unknowns (f_n, f_ty, f_tz)
_N_X = N_ROTORS + _N_F + 12  # thrusts, contact force, residual slacks s+ and s-


@dataclass(frozen=True)
class PushProblem:
    """The data of the envelope LP for one plate position (all in B, SI).

    Attributes:
        params: platform parameters (geometry, drag, masses, gravity).
        d_m: CoM offset along +x_B [m].
        p_BT: (3,) contact point in B [m].
        thrust_max_n: (8,) per-rotor thrust limit [N], or None for unbounded rotors.
        mu: friction coefficient, or None for a frictionless contact (f_t = 0).
        back_thrust_total_n: fixed sum of the back thrusts [N], or None.
        tilt_range_rad: (min, max) tilt [rad].
    """

    params: PlatformParams
    d_m: float
    p_BT: F64
    thrust_max_n: F64 | None
    mu: float | None
    back_thrust_total_n: float | None
    tilt_range_rad: tuple[float, float]


@dataclass(frozen=True)
class TiltSolution:
    """Optimum of the LP at one fixed tilt.

    Attributes:
        tilt_rad: tilt a [rad].
        value: penalised objective f_n - w |residual|_1 [N].
        thrusts_n: (8,) rotor thrusts [N].
        contact_force_B_n: (3,) F_C_B = (-f_n, f_ty, f_tz), wall on vehicle, in B [N].
        residual: (6,) equilibrium residual [N, N m].
    """

    tilt_rad: float
    value: float
    thrusts_n: F64
    contact_force_B_n: F64
    residual: F64

    @property
    def f_n(self) -> float:
        """Normal push force f_n [N]."""
        return float(-self.contact_force_B_n[0])

    @property
    def feasible(self) -> bool:
        """True when the equilibrium residual is within :data:`RESIDUAL_TOL`."""
        return bool(np.max(np.abs(self.residual)) <= RESIDUAL_TOL)


@dataclass(frozen=True)
class EnvelopePoint:
    """Largest push force at one plate position.

    Attributes:
        plate_l_m: plate position l [m].
        f_max_n: largest normal force f_n [N]; NaN when no tilt gives equilibrium.
        tilt_rad: optimal tilt [rad] (NaN if infeasible).
        thrusts_n: (8,) rotor thrusts at the optimum [N] (NaN if infeasible).
        contact_force_B_n: (3,) wall force on the vehicle in B [N] (NaN if infeasible).
        residual: (6,) equilibrium residual at the optimum [N, N m].
        binding: names of the limits active at the optimum (``infeasible`` when none exists).
    """

    plate_l_m: float
    f_max_n: float
    tilt_rad: float
    thrusts_n: F64
    contact_force_B_n: F64
    residual: F64
    binding: tuple[str, ...]

    @property
    def feasible(self) -> bool:
        """False when the vehicle cannot hold any push at this plate position."""
        return "infeasible" not in self.binding

    def as_json(self) -> dict[str, Any]:
        """JSON-ready dict: plate_l_m, f_max_N, tilt_deg, thrusts_N, binding (None: infeasible)."""
        ok = self.feasible
        return {
            "plate_l_m": self.plate_l_m,
            "f_max_N": self.f_max_n if ok else None,
            "tilt_deg": math.degrees(self.tilt_rad) if ok else None,
            "thrusts_N": [float(t) for t in self.thrusts_n] if ok else None,
            "binding": list(self.binding),
        }


@dataclass(frozen=True)
class Envelope:
    """The push-force envelope over the plate range.

    Attributes:
        points: one :class:`EnvelopePoint` per plate position, increasing l.
        friction: whether friction was allowed.
        back_thrust_max_n: sum of the back rotors' limits [N] (None for unbounded rotors); the
            planar comparison uses it as T2.
    """

    points: tuple[EnvelopePoint, ...]
    friction: bool
    back_thrust_max_n: float | None

    @property
    def plate_l_m(self) -> F64:
        """(n,) plate positions [m]."""
        return np.array([p.plate_l_m for p in self.points])

    @property
    def f_max_n(self) -> F64:
        """(n,) largest push forces [N] (NaN where infeasible)."""
        return np.array([p.f_max_n for p in self.points])

    def rows(self) -> list[dict[str, Any]]:
        """JSON-ready rows, see :meth:`EnvelopePoint.as_json`."""
        return [p.as_json() for p in self.points]


def thrust_map(alpha: float, params: PlatformParams) -> F64:
    """A(a): (6, 8) wrench [F; Gamma about O_B] in B per newton of rotor thrust.

    Equal to ``thrust_wrench_map(a, L, W, k_b / k_t)`` for ideal coaxial rotors; for a lower-rotor
    efficiency eta < 1 the drag torque per newton of the lower rotors is k_b / (eta k_t), because
    drag follows Omega^2 while thrust is scaled (as in ``wrench_map``).

    Args:
        alpha: back-rotor tilt [rad].
        params: platform parameters.
    """
    return wrench_map(alpha, params) / thrust_coefficients(params)


def contact_map(p_BT: F64) -> F64:
    """C: (6, 3) wrench about O_B in B of (f_n, f_ty, f_tz), with F_C_B = (-f_n, f_ty, f_tz).

    Args:
        p_BT: (3,) contact point in B [m].
    """
    basis = np.diag([-1.0, 1.0, 1.0])  # columns: F_C per unit f_n, f_ty, f_tz
    return np.vstack([basis, np.cross(p_BT, basis.T).T])


def gravity_wrench(params: PlatformParams, d_m: float) -> F64:
    """(6,) gravity wrench on the level vehicle [R^T(-m g e3); tau_g] in B [N, N m].

    Args:
        params: platform parameters (mass, gravity).
        d_m: CoM offset along +x_B [m].
    """
    m, g = params.mass.total_kg, params.gravity_m_s2
    R = np.eye(3)
    return np.concatenate([R.T @ np.array([0.0, 0.0, -m * g]), gravity_torque_B(R, d_m, m, g)])


def rotor_thrust_limits(params: PlatformParams, thrust_max_n: float | None) -> F64 | None:
    """(8,) per-rotor limits [N]: ``thrust_max_n`` for upper rotors, times eta for rotors 5..8."""
    if thrust_max_n is None:
        return None
    return thrust_max_n * np.where(IS_LOWER, params.rotor.coaxial_efficiency, 1.0)


def _cone_rows(mu: float) -> F64:
    """(CONE_SIDES, 3) rows G with G (f_n, f_ty, f_tz) <= 0 for the inscribed friction polygon."""
    theta = (2 * np.arange(CONE_SIDES) + 1) * np.pi / CONE_SIDES
    rows = np.zeros((CONE_SIDES, _N_F))
    rows[:, 0] = -mu * np.cos(np.pi / CONE_SIDES)
    rows[:, 1] = np.cos(theta)
    rows[:, 2] = np.sin(theta)
    return rows


@dataclass(frozen=True)
class _LP:
    """Linear program data: minimise c x, A_ub x <= b_ub, A_eq x = b_eq, bounds."""

    c: F64
    A_ub: F64
    b_ub: F64
    A_eq: F64
    b_eq: F64
    bounds: list[tuple[float | None, float | None]]

    def solve(self) -> OptimizeResult:
        """Solve with HiGHS; raise RuntimeError unless an optimum is found."""
        for options in (_HIGHS_OPTIONS, {}):
            res = linprog(self.c, A_ub=self.A_ub, b_ub=self.b_ub, A_eq=self.A_eq,
                          b_eq=self.b_eq, bounds=self.bounds, method="highs", options=options)
            if res.status == 0:
                return res
        raise RuntimeError(f"envelope LP failed: {res.message}")

    def with_column(self, c_new: float, bound: tuple[float | None, float | None]) -> _LP:
        """A copy with one extra variable (last column) of cost ``c_new``, absent from all rows."""
        return _LP(
            np.append(self.c, c_new),
            np.hstack([self.A_ub, np.zeros((len(self.b_ub), 1))]),
            self.b_ub,
            np.hstack([self.A_eq, np.zeros((len(self.b_eq), 1))]),
            self.b_eq,
            [*self.bounds, bound],
        )

    def with_rows(self, A: F64, b: F64) -> _LP:
        """A copy with the extra inequality rows A x <= b."""
        return _LP(self.c, np.vstack([self.A_ub, A]), np.append(self.b_ub, b), self.A_eq,
                   self.b_eq, self.bounds)


def _bounds(prob: PushProblem) -> list[tuple[float | None, float | None]]:
    """Variable bounds: thrusts, f_n >= 0, f_t (free with friction, else 0), slacks >= 0."""
    t_max = prob.thrust_max_n
    thrust = [(0.0, None if t_max is None else float(t_max[i])) for i in range(N_ROTORS)]
    f_t: tuple[float | None, float | None] = (None, None) if prob.mu is not None else (0.0, 0.0)
    return [*thrust, (0.0, None), f_t, f_t] + [(0.0, None)] * 12


def _cone_block(prob: PushProblem) -> F64:
    """(k, n_x) rows G with G x <= 0 for the friction polygon (k = 0 without friction)."""
    A = np.zeros((CONE_SIDES if prob.mu is not None else 0, _N_X))
    if prob.mu is not None:
        A[:, N_ROTORS : N_ROTORS + _N_F] = _cone_rows(prob.mu)
    return A


def push_lp(prob: PushProblem, alpha: float) -> _LP:
    """The penalised LP at tilt ``alpha`` [rad] in x = (T (8), f_n, f_ty, f_tz, s+ (6), s- (6)).

    Objective: minimise -f_n + w sum(s+ + s-); rows: A(a) T + C f + s+ - s- = -g_w, the optional
    fixed back-thrust sum, and the friction polygon.
    """
    eye = np.eye(6)
    A_eq = np.hstack([thrust_map(alpha, prob.params), contact_map(prob.p_BT), eye, -eye])
    b_eq = -gravity_wrench(prob.params, prob.d_m)
    if prob.back_thrust_total_n is not None:
        row = np.zeros(_N_X)
        row[BACK] = 1.0
        A_eq = np.vstack([A_eq, row])
        b_eq = np.append(b_eq, prob.back_thrust_total_n)
    A_ub = _cone_block(prob)
    c = np.zeros(_N_X)
    c[N_ROTORS] = -1.0
    c[N_ROTORS + _N_F :] = RESIDUAL_WEIGHT
    return _LP(c, A_ub, np.zeros(len(A_ub)), A_eq, b_eq, _bounds(prob))


def _solution(prob: PushProblem, alpha: float, x: F64, value: float) -> TiltSolution:
    """Unpack an LP point x into a :class:`TiltSolution` (residual recomputed from T and f)."""
    T, f = x[:N_ROTORS], x[N_ROTORS : N_ROTORS + _N_F]
    F_C = np.array([-f[0], f[1], f[2]])
    residual = (thrust_map(alpha, prob.params) @ T + contact_map(prob.p_BT) @ f
                + gravity_wrench(prob.params, prob.d_m))
    return TiltSolution(float(alpha), float(value), T.copy(), F_C, residual)


def solve_at_tilt(prob: PushProblem, alpha: float) -> TiltSolution:
    """Maximise f_n at a fixed tilt (penalised LP, always feasible).

    Args:
        prob: the problem data.
        alpha: back-rotor tilt [rad].

    Returns:
        The optimum; check :attr:`TiltSolution.feasible`.
    """
    res = push_lp(prob, alpha).solve()
    return _solution(prob, alpha, res.x, -res.fun)


def best_tilt(prob: PushProblem, n_grid: int = TILT_GRID) -> TiltSolution:
    """Search the tilt for the largest push force.

    The LP is solved on an even grid over the servo range, then a bounded scalar search refines
    the tilt between the neighbours of the best grid point.

    Args:
        prob: the problem data.
        n_grid: number of grid tilts, >= 2 (the servo limits are grid points).

    Returns:
        The best solution found (grid point or refined tilt, whichever is larger).
    """
    lo, hi = prob.tilt_range_rad
    grid = np.linspace(lo, hi, n_grid)
    sols = [solve_at_tilt(prob, a) for a in grid]
    k = int(np.argmax([s.value for s in sols]))
    a_lo, a_hi = grid[max(k - 1, 0)], grid[min(k + 1, n_grid - 1)]
    # Search the offset from a_lo: Brent's tolerance is relative to |x|, so a small x is sharper.
    opt = minimize_scalar(
        lambda u: -solve_at_tilt(prob, a_lo + u).value,
        bounds=(0.0, a_hi - a_lo),
        method="bounded",
        options={"xatol": 1e-12},
    )
    refined = solve_at_tilt(prob, a_lo + float(opt.x))
    return refined if refined.value > sols[k].value else sols[k]


def _optimal_face(prob: PushProblem, sol: TiltSolution) -> _LP:
    """The LP at ``sol``'s tilt restricted to (near-)optimal points, with a zero objective.

    f_n >= f_max - 1e-9 max(1, f_max) and each residual slack at most the optimum's residual.
    """
    lp = push_lp(prob, sol.tilt_rad)
    r = 1.01 * float(np.max(np.abs(sol.residual))) + 1e-12
    bounds = lp.bounds[: N_ROTORS + _N_F] + [(0.0, r)] * 12
    row = np.zeros((1, _N_X))
    row[0, N_ROTORS] = -1.0
    f_floor = sol.f_n - 1e-9 * max(1.0, sol.f_n)
    face = _LP(np.zeros(_N_X), lp.A_ub, lp.b_ub, lp.A_eq, lp.b_eq, bounds)
    return face.with_rows(row, np.array([-f_floor]))


def _largest_min_slack(face: _LP, G: F64, h: F64) -> float:
    """The largest min_j (h_j - G_j x) over the optimal face: how far the closest limit can be kept.

    Args:
        face: from :func:`_optimal_face`.
        G: (k, n_x) limit rows, G x <= h.
        h: (k,) limit values.
    """
    lp = face.with_column(-1.0, (None, 1e6))  # variable t, maximised
    rows = np.hstack([G, np.ones((len(h), 1))])  # G x + t <= h
    return float(-lp.with_rows(rows, h).solve().fun)


def _limit_rows(prob: PushProblem) -> dict[str, tuple[F64, F64]]:
    """Limits of the LP as rows (G, h) with G x <= h, grouped by report name."""
    eye = np.eye(N_ROTORS, _N_X)
    out = {"thrust_min": (-eye, np.zeros(N_ROTORS))}
    if prob.thrust_max_n is not None:
        out["back_thrust_max"] = (eye[BACK], prob.thrust_max_n[BACK])
        out["front_thrust_max"] = (eye[FRONT], prob.thrust_max_n[FRONT])
    if prob.mu is not None:
        out["friction_cone"] = (_cone_block(prob), np.zeros(CONE_SIDES))
    return out


def binding_limits(prob: PushProblem, sol: TiltSolution) -> tuple[str, ...]:
    """Names of the limits that every optimum at ``sol``'s tilt touches (within ACTIVE_TOL).

    Names: ``back_thrust_max``, ``front_thrust_max``, ``thrust_min`` (some rotor at its limit in
    every optimal thrust set), ``friction_cone``, ``tilt_max``, ``tilt_min``, ``back_thrust_total``
    (the fixed back sum, when given).

    Args:
        prob: the problem data.
        sol: the optimum to classify.
    """
    face = _optimal_face(prob, sol)
    order = ("back_thrust_max", "front_thrust_max", "thrust_min", "friction_cone")
    rows = _limit_rows(prob)
    out = [n for n in order if n in rows and _largest_min_slack(face, *rows[n]) < ACTIVE_TOL]
    lo, hi = prob.tilt_range_rad
    if sol.tilt_rad >= hi - TILT_TOL:
        out.append("tilt_max")
    if sol.tilt_rad <= lo + TILT_TOL:
        out.append("tilt_min")
    if prob.back_thrust_total_n is not None:
        out.append("back_thrust_total")
    return tuple(out)


def balanced_solution(prob: PushProblem, sol: TiltSolution) -> TiltSolution:
    """Among the optima at ``sol``'s tilt, the one with the most even thrusts in each group.

    The LP optimum is a vertex and often loads one rotor of a coaxial pair only; this picks the
    optimal thrusts that minimise u_front + u_back, u_g = max |T_i - T_j| over rotors i, j of
    group g (f_n is kept at its maximum, with a small secondary weight).
    """
    face = _optimal_face(prob, sol).with_column(1.0, (0.0, None)).with_column(1.0, (0.0, None))
    c = face.c.copy()
    c[N_ROTORS] = -1e-3  # secondary: keep f_n at its maximum
    rows = []
    for col, grp in ((-2, FRONT), (-1, BACK)):  # u_front, u_back
        for a, i in enumerate(grp):
            for j in grp[a + 1 :]:
                for sign in (1.0, -1.0):
                    r = np.zeros(_N_X + 2)
                    r[[i, j, col]] = (sign, -sign, -1.0)  # +-(T_i - T_j) - u_g <= 0
                    rows.append(r)
    G = np.array(rows)
    lp = _LP(c, face.A_ub, face.b_ub, face.A_eq, face.b_eq, face.bounds)
    x = lp.with_rows(G, np.zeros(len(G))).solve().x[:_N_X]
    return _solution(prob, sol.tilt_rad, x, float(x[N_ROTORS]))


ThrustLimit = float | None | Literal["params"]


def make_problem(
    params: PlatformParams,
    plate_l_m: float,
    *,
    friction: bool = False,
    thrust_max_n: ThrustLimit = "params",
    back_thrust_total_n: float | None = None,
) -> PushProblem:
    """Assemble the problem data for one plate position.

    Args:
        params: platform parameters.
        plate_l_m: plate position l [m].
        friction: allow friction |f_t| <= mu f_n with mu = ``contact.friction``.
        thrust_max_n: ideal per-rotor limit [N]; ``"params"`` for k_t Omega_max^2, None for
            unbounded rotors. Lower rotors 5..8 get eta times it.
        back_thrust_total_n: fix T_3 + T_4 + T_5 + T_8 to this value [N], or None.

    Raises:
        ComshiftInputError: unbounded rotors without a fixed back sum (unbounded push), or a
            fixed back sum outside [0, sum of the back limits].
    """
    t_ideal = params.thrust_max_n if thrust_max_n == "params" else thrust_max_n
    t_max = rotor_thrust_limits(params, t_ideal)  # type: ignore[arg-type]
    if t_max is None and back_thrust_total_n is None:
        raise ComshiftInputError(
            "unbounded rotors need back_thrust_total_n, otherwise the push force is unbounded"
        )
    if back_thrust_total_n is not None:
        cap = math.inf if t_max is None else float(t_max[BACK].sum())
        if not 0.0 <= back_thrust_total_n <= cap:
            raise ComshiftInputError(
                f"back_thrust_total_n = {back_thrust_total_n}: must be in [0, {cap:.4g}] N"
            )
    return PushProblem(
        params=params,
        d_m=params.com_ratio * plate_l_m,
        p_BT=np.array([params.tip_x_m, 0.0, 0.0]),
        thrust_max_n=t_max,
        mu=params.contact.friction if friction else None,
        back_thrust_total_n=back_thrust_total_n,
        tilt_range_rad=params.tilt_range_rad,
    )


def max_push(prob: PushProblem, plate_l_m: float, n_grid: int = TILT_GRID) -> EnvelopePoint:
    """The largest push force for one problem (one plate position).

    Args:
        prob: problem data from :func:`make_problem`.
        plate_l_m: plate position l [m] (recorded in the result).
        n_grid: tilt grid size for :func:`best_tilt`.
    """
    sol = best_tilt(prob, n_grid)
    if sol.feasible:
        sol = balanced_solution(prob, sol)
    if not sol.feasible:
        nan3, nan8 = np.full(3, np.nan), np.full(N_ROTORS, np.nan)
        return EnvelopePoint(plate_l_m, math.nan, math.nan, nan8, nan3, sol.residual,
                             ("infeasible",))
    return EnvelopePoint(
        plate_l_m=float(plate_l_m),
        f_max_n=sol.f_n,
        tilt_rad=sol.tilt_rad,
        thrusts_n=sol.thrusts_n,
        contact_force_B_n=sol.contact_force_B_n,
        residual=sol.residual,
        binding=binding_limits(prob, sol),
    )


def plate_grid(params: PlatformParams, points: int) -> F64:
    """(n,) evenly spaced plate positions on [0, plate.operational_max_m] [m], no duplicates."""
    if points < 2:
        raise ComshiftInputError(f"points = {points}: need at least 2 plate positions")
    return np.unique(np.linspace(0.0, params.plate.operational_max_m, points))


def push_envelope(
    params: PlatformParams,
    *,
    friction: bool = False,
    points: int = 19,
    plate_l_m: F64 | list[float] | None = None,
    thrust_max_n: ThrustLimit = "params",
    back_thrust_total_n: float | None = None,
    n_grid: int = TILT_GRID,
) -> Envelope:
    """Largest steady push force f_n against plate position l (module docstring for the model).

    Args:
        params: platform parameters.
        friction: allow wall friction |f_t| <= mu f_n (mu = ``contact.friction``); else f_t = 0.
        points: number of plate positions on [0, plate.operational_max_m] (if ``plate_l_m`` is
            None), >= 2.
        plate_l_m: (n,) explicit plate positions [m], instead of the grid.
        thrust_max_n: ideal per-rotor limit [N]; ``"params"`` (default) for k_t Omega_max^2,
            None for unbounded rotors (then ``back_thrust_total_n`` is required).
        back_thrust_total_n: fix the sum of the four back thrusts [N], or None.
        n_grid: tilt grid size of the search.

    Returns:
        One :class:`EnvelopePoint` per plate position.

    Raises:
        ComshiftInputError: fewer than 2 points, or the thrust options described above.
    """
    ls = plate_grid(params, points) if plate_l_m is None else np.asarray(plate_l_m, dtype=float)
    if ls.size == 0:
        raise ComshiftInputError("plate_l_m: need at least one plate position")
    pts = []
    for l in ls:
        prob = make_problem(params, float(l), friction=friction, thrust_max_n=thrust_max_n,
                            back_thrust_total_n=back_thrust_total_n)
        pts.append(max_push(prob, float(l), n_grid))
    t_max = prob.thrust_max_n
    back_max = None if t_max is None else float(t_max[BACK].sum())
    return Envelope(tuple(pts), friction, back_max)


def planar_envelope(params: PlatformParams, plate_l_m: F64, t2_n: float) -> F64:
    """The paper's planar push force sqrt(T2^2 - (m g r_l)^2), r_l = (L - d) / (2 L).

    Args:
        params: platform parameters (m, g, L, m_S).
        plate_l_m: (n,) plate positions [m].
        t2_n: total back thrust T2 [N].

    Returns:
        (n,) push force [N] (0 where m g r_l >= T2).
    """
    d = params.com_ratio * np.asarray(plate_l_m, dtype=float)
    r_l = ratio_from_offset(d, params.geometry.arm_x_m)
    return planar_push_force(t2_n, params.mass.total_kg * params.gravity_m_s2 * r_l)
