"""Control allocation (paper sec. "Control Allocation", errata 4-6), for Python callers.

The tilt comes first, in closed form (erratum 5, :func:`comshift.control.law.tilt_command`),
then the rotor speeds from lambda = Omega^2 (eq. `lambda`):

* ``"pinv"`` (the paper's reference): lambda* = H(a*)^+ [F*; Gamma*]
  (:func:`comshift.control.law.pinv_allocate`, the structured pseudo-inverse), then clipped to
  [0, omega_max^2]; the residual is the demanded wrench minus H(a*) lambda_clipped.
* ``"bounded"`` (erratum 6): min ||H(a*) lambda - w|| subject to 0 <= lambda <= omega_max^2
  (:func:`bounded_lambda`: SciPy's BVLS with a tiny ridge term that picks the smallest-speed
  solution among the many minimisers, H having a 4-dimensional null space). Where the
  pseudo-inverse solution already lies in the box it is the answer and no solver runs; the
  control step reports ``needs_bounded`` and its caller runs the solver (one step handed to
  SciPy, then the loop resumes).

H is built from the commanded tilt a* (as in the paper), not from the measured tilt: the
allocation answers "which speeds realise the wrench once the servo has reached a*".

:class:`Allocator` wraps the kernels of :mod:`comshift.control.law` for analyses and tests; the
controller calls the kernels directly.

A user's allocator (:class:`AllocatorPlugin`, ``comshift simulate --allocator module:Class``)
takes the place of the bounded solver: it gets the steps whose pseudo-inverse solution leaves the
rotor box, through the same hand-off to Python (``examples/prioritised_allocator.py``).
"""

from __future__ import annotations

from typing import Literal, NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from comshift.control import law
from comshift.model.wrench import WrenchMap
from comshift.params import PlatformParams

F64 = NDArray[np.float64]

AllocatorName = Literal["pinv", "bounded"]
#: The allocators :class:`Allocator` and the scenarios accept.
ALLOCATORS: tuple[AllocatorName, ...] = ("pinv", "bounded")
#: Ridge weight of the bounded solver, relative to unit-scaled lambda / omega_max^2 [-].
BOUNDED_RIDGE = 1e-4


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


def bounded_lambda(wmap: WrenchMap, lambda_max: float, a: float, wrench: F64) -> F64:
    """Bounded least squares: argmin ||H(a) lambda - w||^2 + ridge, 0 <= lambda <= lambda_max.

    Args:
        wmap: the controller's wrench map.
        lambda_max: omega_max^2 [(rad/s)^2].
        a: tilt used in H [rad].
        wrench: (6,) demanded [F*; Gamma*] in B [N, N m].

    Returns:
        (8,) Omega^2 in the box [(rad/s)^2].
    """
    from scipy.optimize import lsq_linear  # imported only when needed

    A = np.vstack([wmap.matrix(a) * lambda_max, BOUNDED_RIDGE * np.eye(8)])
    b = np.concatenate([np.asarray(wrench, dtype=float), np.zeros(8)])
    res = lsq_linear(A, b, bounds=(0.0, 1.0), method="bvls")
    return np.clip(res.x, 0.0, 1.0) * lambda_max  # lambda = x lambda_max


@runtime_checkable
class AllocatorPlugin(Protocol):
    """What a user's allocator implements (built once per run as ``factory(params)``).

    The compiled law computes the tilt a* (erratum 5) and the demanded wrench, allocates with
    the structured pseudo-inverse and, where that solution leaves the box [0, omega_max^2],
    hands the step to Python: :meth:`allocate` then gives lambda. Steps whose pseudo-inverse
    solution fits the box keep it (no call). The result is clipped to the box; the residual and
    ``omega = sqrt(lambda)`` are computed from it.
    """

    def allocate(self, a: float, wrench: F64) -> F64:
        """Lambda = Omega^2 (8,) [(rad/s)^2], rotors 1..8 as indices 0..7.

        Args:
            a: the commanded tilt [rad].
            wrench: (6,) the demanded [F*; Gamma*] in B [N, N m].
        """


def plugin_lambda(allocator: AllocatorPlugin, lambda_max: float, a: float, wrench: F64) -> F64:
    """A plug-in's lambda for one step, checked and clipped to [0, lambda_max].

    Raises:
        PluginError: the plug-in raised or did not return 8 finite numbers (its name in the
            message; a :class:`~comshift.errors.ComshiftInputError`).
    """
    from comshift.errors import PluginError
    from comshift.text import printable

    name = getattr(allocator, "name", None) or type(allocator).__name__
    raw = allocator.allocate(float(a), np.array(wrench, dtype=float))
    try:
        lam = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        lam = None
    if lam is None or lam.shape != (8,) or not np.isfinite(lam).all():
        shown = printable(repr(raw), 160)
        raise PluginError(f"plug-in {printable(name)}: allocate returned {shown}: expected 8 "
                          "finite numbers (Omega^2 [(rad/s)^2])")
    return np.clip(lam, 0.0, lambda_max)


class Allocator:
    """Rotor allocation lambda = Omega^2 for a given tilt, over the controller's kernels.

    Args:
        params: the controller's parameters (read at construction only).
        method: ``"pinv"`` (clip the pseudo-inverse) or ``"bounded"`` (box-constrained least
            squares).

    Raises:
        ValueError: an unknown method, or a wrench map the structured pseudo-inverse cannot
            factor.
    """

    def __init__(self, params: PlatformParams, method: AllocatorName = "pinv") -> None:
        if method not in ALLOCATORS:
            raise ValueError(f"allocator = {method!r}: must be one of {', '.join(ALLOCATORS)}")
        self.method: AllocatorName = method
        self.lambda_max = float(params.rotor.omega_max_rad_s) ** 2
        self._wmap = WrenchMap(params)
        self._cc = law.config(params, bounded=method == "bounded")
        self._wk = np.zeros(law.STATE.size)

    def wrench_map(self, a: float) -> F64:
        """H(a): (6, 8) with [F_a; Gamma_a] = H(a) lambda (a new array).

        Args:
            a: back-rotor tilt [rad].

        Returns:
            Rows F_x, F_y, F_z [N] and Gamma about O_B [N m] in B.
        """
        return self._wmap.matrix(a).copy()

    def pinv_solution(self, a: float, wrench: F64) -> F64:
        """Lambda = H(a)^+ wrench (eq. `lambda`), min-norm least squares; (8,), may be negative."""
        lam = np.empty(8)
        law.pinv_allocate(self._cc, float(a), np.asarray(wrench, dtype=float), lam, self._wk)
        return lam

    def achieved(self, a: float, lam: F64) -> F64:
        """H(a) lambda: (6,) the wrench the speeds ``lam`` (8,) [(rad/s)^2] produce [N, N m]."""
        res = np.empty(6)
        law.allocation_residual(self._cc, float(a), np.zeros(6), np.asarray(lam, dtype=float),
                                res, self._wk)
        return -res

    def allocate(self, a: float, wrench: F64) -> AllocationResult:
        """Rotor speeds realising ``wrench`` (6,) at tilt ``a`` [rad] within [0, omega_max]."""
        w = np.asarray(wrench, dtype=float)
        lam = self.pinv_solution(a, w)
        lam_cmd, omega = np.empty(8), np.empty(8)
        saturated, finite = law.clip_to_box(self._cc, lam, lam_cmd, omega)
        if saturated and finite and self.method == "bounded":
            lam_cmd = bounded_lambda(self._wmap, self.lambda_max, a, w)
            omega = np.sqrt(lam_cmd)
        return AllocationResult(lam, lam_cmd, omega, w - self.achieved(a, lam_cmd),
                                bool(saturated))
