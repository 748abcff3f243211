r"""A prioritised, desaturating allocator: a plug-in example for ``comshift simulate --allocator``.

When the paper's pseudo-inverse solution leaves the rotor box [0, Omega_max^2], comshift clips it
(``pinv``): every component of the demanded wrench [F*; Gamma*] then loses accuracy alike, the
attitude torques included. This allocator instead solves a weighted, box-constrained least
squares problem

    min_lambda || W (H(a) lambda - w) ||^2   subject to  0 <= lambda <= Omega_max^2,

with W = diag(weights) over the rows (F_x, F_y, F_z, Gamma_x, Gamma_y, Gamma_z) in N and N m.
By default the forces F_x (the push) and F_z (the weight) weigh 10 times more than the torques;
weighting the torques up instead (try ``weights=(1, 1, 1, 10, 10, 10)``) gives up push force and,
on the push below, a worse attitude. It runs only on the steps the compiled law hands over (those
whose pseudo-inverse solution leaves the box); the others keep the pseudo-inverse.

Compared on the saturating push (``sensitivity-v1`` with 5.55 N rotors, reference engine; the
numbers come from ``tests/test_examples.py``): clipping gives the smaller push force and the larger
attitude error; this allocator pushes harder and keeps the vehicle closer to level.

Use::

    comshift simulate sensitivity-v1 --set thrust_max=5.55 \\
        --allocator examples/prioritised_allocator.py:PrioritisedAllocator

or from Python: ``resolve(scenario, allocator=PrioritisedAllocator)``. The protocol it implements
is :class:`comshift.control.allocation.AllocatorPlugin`: ``factory(params)``, then
``allocate(a, wrench) -> lambda (8,)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import lsq_linear

from comshift.model.wrench import WrenchMap
from comshift.params import PlatformParams

F64 = NDArray[np.float64]

#: Default weights of the rows (F_x, F_y, F_z, Gamma_x, Gamma_y, Gamma_z) [1/N, 1/(N m)].
WEIGHTS = (10.0, 1.0, 10.0, 1.0, 1.0, 1.0)


class PrioritisedAllocator:
    """Weighted box-constrained least squares over the controller's wrench map H(a).

    Args:
        params: the controller's parameter copy (geometry, rotor limits).
        weights: (6,) weights of the wrench rows (F in N, Gamma in N m).
    """

    def __init__(self, params: PlatformParams, weights: tuple[float, ...] = WEIGHTS) -> None:
        self.wmap = WrenchMap(params)
        self.lambda_max = params.rotor.omega_max_rad_s**2
        self.w = np.asarray(weights, dtype=float)

    def allocate(self, a: float, wrench: F64) -> F64:
        """Lambda = Omega^2 (8,) [(rad/s)^2] for ``wrench`` (6,) [N, N m] in B at tilt ``a``."""
        A = self.w[:, None] * self.wmap.matrix(a) * self.lambda_max
        ridge = 1e-4 * np.eye(8)  # the smallest speeds among equal fits (H has a null space)
        res = lsq_linear(np.vstack([A, ridge]), np.concatenate([self.w * wrench, np.zeros(8)]),
                         bounds=(0.0, 1.0), method="bvls")
        return np.clip(res.x, 0.0, 1.0) * self.lambda_max


class ClippedPinvAllocator:
    """The default behaviour as a plug-in: the pseudo-inverse solution clipped to the box.

    Gives exactly the log of a run without a plug-in (a check of the plug-in path).
    """

    def __init__(self, params: PlatformParams) -> None:
        from comshift.control.allocation import Allocator

        self._alloc = Allocator(params, "pinv")

    def allocate(self, a: float, wrench: F64) -> F64:
        """The clipped pseudo-inverse lambda (8,) [(rad/s)^2]."""
        return self._alloc.allocate(a, wrench).lambda_cmd
