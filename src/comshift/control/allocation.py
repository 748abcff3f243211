"""Control allocation (paper sec. "Control Allocation", errata 4-6).

The tilt comes first, in closed form (erratum 5):

    a* = atan2(2 L F1*, F3* L + Gamma2*)

It is the angle for which the demanded (F1*, F3*, Gamma2*) lies in the range of H(a*): with
T_b, T_f the back and front thrust sums, F1 = T_b sin a, F3 = T_b cos a + T_f and
Gamma2 = L (T_b cos a - T_f), so F3 L + Gamma2 = 2 L T_b cos a. A non-positive second argument
would need negative back thrust. It is guarded continuously: the second argument is raised to a
floor x_min = 2 L T_min (the controller uses T_min = 5 % of the weight), so the tilt tends to 0
as F1* -> 0 and to +-90 deg only for a real F1* demand, instead of jumping between +-90 deg with
the sign of a tiny F1*. A floor that acts is flagged as saturation; the result is clamped to the
servo range.

The rotor speeds follow from lambda = Omega^2 (eq. `lambda`):

* ``"pinv"`` (the paper's reference): lambda* = H(a*)^+ [F*; Gamma*], then clipped to
  [0, omega_max^2]; the residual is the demanded wrench minus H(a*) lambda_clipped.
* ``"bounded"`` (erratum 6): min ||H(a*) lambda - w|| subject to 0 <= lambda <= omega_max^2
  (SciPy's BVLS, with a tiny ridge term that picks the smallest-speed solution among the many
  minimisers, H having a 4-dimensional null space). Where the pseudo-inverse solution already
  lies in the box it is the answer and no solver runs.

H is built from the commanded tilt a* (as in the paper), not from the measured tilt: the
allocation answers "which speeds realise the wrench once the servo has reached a*". With a servo
lag the achieved wrench differs; the plant, not the controller, accounts for it.

H(a) is 6 x 8 of rank 4 for a fixed a: F_x, F_z and Gamma_y all depend on T_b and T_f only. The
allocator uses this: with H(a) = P(a) N(a), P (6 x 4) of full column rank and N (4 x 8) of full row
rank (rows: back thrust, front thrust, Gamma_x and Gamma_z of H), the Moore-Penrose inverse is
H^+ = N^T (N N^T)^-1 (P^T P)^-1 P^T, a 4 x 4 and a 2 x 2 solve instead of an SVD per step. The
factorisation is checked against :func:`comshift.model.wrench_map` at construction; if a changed
model breaks it, the allocator falls back to ``numpy.linalg.pinv``.
"""

from __future__ import annotations

import math
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from comshift.model import wrench_map
from comshift.params import PlatformParams

F64 = NDArray[np.float64]

AllocatorName = Literal["pinv", "bounded"]
#: Least back-rotor thrust sum the tilt formula assumes, as a fraction of m g (tilt guard) [-].
TILT_MIN_BACK_THRUST_FRACTION = 0.05
#: Relative singular-value cut-off of the fallback pseudo-inverse.
PINV_RCOND = 1e-10
#: Ridge weight of the bounded solver, relative to unit-scaled lambda / omega_max^2 [-].
BOUNDED_RIDGE = 1e-4
#: Tolerance on the box [0, omega_max^2] before a solution counts as saturated [-, of omega_max^2].
BOX_TOL = 1e-9


def tilt_from_wrench(F1: float, F3: float, Gamma2: float, L: float) -> float:
    """Tilt a = atan2(2 L F1, F3 L + Gamma2), unguarded and unclamped (erratum 5).

    Args:
        F1: body-x force [N].
        F3: body-z force [N].
        Gamma2: torque about y_B [N m].
        L: rotor offset along x_B [m].

    Returns:
        Tilt of the back rotors [rad], in (-pi, pi].
    """
    return math.atan2(2.0 * L * F1, F3 * L + Gamma2)


def tilt_command(
    F1: float,
    F3: float,
    Gamma2: float,
    *,
    L: float,
    a_min: float,
    a_max: float,
    x_min: float = 0.0,
) -> tuple[float, float, bool]:
    """Guarded and clamped tilt command a = clamp(atan2(2 L F1, max(F3 L + Gamma2, x_min))).

    Args:
        F1: body-x force demand [N].
        F3: body-z force demand [N].
        Gamma2: torque demand about y_B [N m].
        L: rotor offset along x_B [m].
        a_min: lower servo limit [rad].
        a_max: upper servo limit [rad].
        x_min: floor of the second argument, 2 L times the least back-rotor thrust [N m];
            with 0 a non-positive argument gives +-pi/2 with the sign of F1 (0 for F1 = 0).

    Returns:
        (a_cmd, a_raw, saturated): the command in [a_min, a_max] [rad], the unguarded formula
        value [rad], and whether the floor (or a non-positive argument) or the clamp acted.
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
    return min(max(a, a_min), a_max), raw, saturated


class AllocationResult(NamedTuple):
    """Output of :meth:`Allocator.allocate`.

    Attributes:
        lambda_des: (8,) pseudo-inverse solution Omega^2 [(rad/s)^2], unconstrained.
        lambda_cmd: (8,) allocated Omega^2 in [0, omega_max^2] [(rad/s)^2].
        omega: (8,) rotor speed commands sqrt(lambda_cmd) [rad/s].
        residual: (6,) demanded minus achieved wrench, w - H(a) lambda_cmd [N, N m].
        saturated: True where lambda_des leaves the box.
    """

    lambda_des: F64
    lambda_cmd: F64
    omega: F64
    residual: F64
    saturated: bool


class Allocator:
    """Rotor allocation lambda = Omega^2 for a given tilt.

    Precomputes H(a) = A0 + cos(a) A_c + sin(a) A_s from :func:`comshift.model.wrench_map` (the
    wrench map is linear in each rotor's axis, and the back axes are (sin a, 0, cos a)).

    Args:
        params: platform parameters (read at construction only).
        method: ``"pinv"`` (clip the pseudo-inverse) or ``"bounded"`` (box-constrained least
            squares).

    Raises:
        ValueError: unknown method, or a wrench map that is not affine in (cos a, sin a).
    """

    def __init__(self, params: PlatformParams, method: AllocatorName = "pinv") -> None:
        if method not in ("pinv", "bounded"):
            raise ValueError(f"allocator = {method!r}: must be 'pinv' or 'bounded'")
        self.method: AllocatorName = method
        self.L = float(params.geometry.arm_x_m)
        self.lambda_max = float(params.rotor.omega_max_rad_s) ** 2
        H_0 = wrench_map(0.0, params)
        H_pi = wrench_map(math.pi, params)
        H_half = wrench_map(0.5 * math.pi, params)
        self._A0 = 0.5 * (H_0 + H_pi)
        self._Ac = 0.5 * (H_0 - H_pi)
        self._As = H_half - self._A0
        rng = np.random.default_rng(0)
        checks = np.concatenate([[-1.4, -0.3, 0.2, 1.1], rng.uniform(-1.6, 1.6, 4)])
        scale = float(np.abs(H_0).max())
        for a in checks:
            if np.abs(self.wrench_map(a) - wrench_map(a, params)).max() > 1e-12 * scale:
                raise ValueError(
                    "model.wrench_map is not affine in (cos a, sin a); the allocator needs updating"
                )
        # Rank factorisation H = P N; rows of N: back thrust, front thrust, Gamma_x, Gamma_z.
        self._N = np.empty((4, 8))
        self._N[0] = self._Ac[2]
        self._N[1] = self._A0[2]
        self._N0 = self._A0[[3, 5]].copy()
        self._Nc = self._Ac[[3, 5]].copy()
        self._Ns = self._As[[3, 5]].copy()
        self._tmp = np.empty((2, 8))
        self.structured = all(
            np.abs(self._P(a) @ self._N_of(a) - self.wrench_map(a)).max() <= 1e-12 * scale
            and np.linalg.matrix_rank(self._N_of(a), tol=1e-9 * scale) == 4
            for a in checks
        )
        self._lsq = None
        if method == "bounded":
            from scipy.optimize import lsq_linear  # imported only when needed

            self._lsq = lsq_linear
            self._ridge = BOUNDED_RIDGE * np.eye(8)
            self._zeros8 = np.zeros(8)

    def wrench_map(self, a: float) -> F64:
        """H(a): (6, 8) with [F_a; Gamma_a] = H(a) lambda, identical to ``model.wrench_map``.

        Args:
            a: back-rotor tilt [rad].

        Returns:
            (6, 8) allocation matrix, rows F_x, F_y, F_z [N] and Gamma about O_B [N m] in B.
        """
        return self._A0 + math.cos(a) * self._Ac + math.sin(a) * self._As

    def _P(self, a: float) -> F64:
        c, s, L = math.cos(a), math.sin(a), self.L
        return np.array(
            [
                [s, 0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0, 0.0],
                [c, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 0.0],
                [L * c, -L, 0.0, 0.0],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )

    def _N_of(self, a: float) -> F64:
        """N(a) (4, 8), written into the internal buffer (no allocation)."""
        return self._fill_N(math.cos(a), math.sin(a))

    def _fill_N(self, c: float, s: float) -> F64:
        N = self._N
        rows = N[2:]
        np.multiply(self._Nc, c, out=rows)
        rows += self._N0
        np.multiply(self._Ns, s, out=self._tmp)
        rows += self._tmp
        return N

    def _pinv_structured(self, c: float, s: float, N: F64, wrench: F64) -> F64:
        L = self.L
        fx, _, fz, g1, g2, g3 = wrench.tolist()
        # z = (P^T P)^-1 P^T w; the top-left 2 x 2 block of P^T P is
        # [[1 + L^2 c^2, c (1 - L^2)], [c (1 - L^2), 1 + L^2]], the rest is identity.
        b0 = s * fx + c * fz + L * c * g2
        b1 = fz - L * g2
        m00 = 1.0 + L * L * c * c
        m01 = c * (1.0 - L * L)
        m11 = 1.0 + L * L
        det = m00 * m11 - m01 * m01
        z0 = (m11 * b0 - m01 * b1) / det
        z1 = (m00 * b1 - m01 * b0) / det
        y = _solve_spd4((N @ N.T).tolist(), (z0, z1, g1, g3))
        return np.array(y) @ N

    def _achieved_structured(self, c: float, s: float, N: F64, lam: F64) -> F64:
        q0, q1, q2, q3 = (N @ lam).tolist()
        return np.array([s * q0, 0.0, c * q0 + q1, q2, self.L * (c * q0 - q1), q3])

    def pinv_solution(self, a: float, wrench: F64) -> F64:
        """Pseudo-inverse solution lambda = H(a)^+ wrench (eq. `lambda`), min-norm least squares.

        Args:
            a: back-rotor tilt [rad].
            wrench: (6,) [F; Gamma] in B [N, N m].

        Returns:
            (8,) Omega^2 [(rad/s)^2], unconstrained (may be negative).
        """
        if not self.structured:
            return np.linalg.pinv(self.wrench_map(a), rcond=PINV_RCOND) @ wrench
        c, s = math.cos(a), math.sin(a)
        return self._pinv_structured(c, s, self._fill_N(c, s), wrench)

    def achieved(self, a: float, lam: F64) -> F64:
        """H(a) lambda: (6,) the wrench the allocated speeds produce [N, N m].

        Args:
            a: back-rotor tilt [rad].
            lam: (8,) Omega^2 [(rad/s)^2].

        Returns:
            (6,) [F; Gamma] in B [N, N m].
        """
        if not self.structured:
            return self.wrench_map(a) @ lam
        c, s = math.cos(a), math.sin(a)
        return self._achieved_structured(c, s, self._fill_N(c, s), lam)

    def allocate(self, a: float, wrench: F64) -> AllocationResult:
        """Rotor speeds realising ``wrench`` at tilt ``a`` within [0, omega_max].

        Args:
            a: back-rotor tilt used in H [rad] (the commanded tilt).
            wrench: (6,) demanded [F*; Gamma*] in B, torque about O_B [N, N m].

        Returns:
            :class:`AllocationResult`.
        """
        lam_max = self.lambda_max
        if self.structured:
            c, s = math.cos(a), math.sin(a)
            N = self._fill_N(c, s)
            lam = self._pinv_structured(c, s, N, wrench)
        else:
            lam = np.linalg.pinv(self.wrench_map(a), rcond=PINV_RCOND) @ wrench
        values = lam.tolist()
        lo, hi = min(values), max(values)
        tol = BOX_TOL * lam_max
        saturated = lo < -tol or hi > lam_max + tol
        if lo >= 0.0 and hi <= lam_max:
            lam_cmd = lam.copy()
        elif saturated and self._lsq is not None and math.isfinite(lo + hi):
            lam_cmd = self._bounded(a, wrench)
        else:  # clip (also the round-off that stays within the tolerance)
            lam_cmd = np.minimum(np.maximum(lam, 0.0), lam_max)
        if self.structured:
            residual = wrench - self._achieved_structured(c, s, N, lam_cmd)
        else:
            residual = wrench - self.wrench_map(a) @ lam_cmd
        return AllocationResult(lam, lam_cmd, np.sqrt(lam_cmd), residual, saturated)

    def _bounded(self, a: float, wrench: F64) -> F64:
        """Bounded least squares: argmin ||H x lam_max - w||^2 + ridge^2 ||x||^2, x in [0, 1]^8."""
        assert self._lsq is not None
        A = np.vstack([self.wrench_map(a) * self.lambda_max, self._ridge])
        b = np.concatenate([wrench, self._zeros8])
        res = self._lsq(A, b, bounds=(0.0, 1.0), method="bvls")
        return np.clip(res.x, 0.0, 1.0) * self.lambda_max  # lambda = x lam_max


def _solve_spd4(G: list[list[float]], z: tuple[float, float, float, float]) -> list[float]:
    """Solve G y = z for a symmetric positive-definite 4 x 4 G (Cholesky, unrolled, floats)."""
    (g00, _, _, _), (g10, g11, _, _), (g20, g21, g22, _), (g30, g31, g32, g33) = G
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
    z0, z1, z2, z3 = z
    y0 = z0 / l00
    y1 = (z1 - l10 * y0) / l11
    y2 = (z2 - l20 * y0 - l21 * y1) / l22
    y3 = (z3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return [x0, x1, x2, x3]
