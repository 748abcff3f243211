"""Momentum-based external wrench observer (Tomic et al., T-RO 2017; docs/develop.md erratum 8).

Generalised momentum p = [m v_WB_W; I(l) w_WB_B]. The known part of its rate is
u = [R_WB F_a - m g e3; Gamma_a + tau_g(l) - w x I(l) w], with the actuation wrench built from the
thrusts the rotors actually produce: measured rotor speeds through the rotor model, at the measured
tilt. In discrete form, with gain K_o (per component, 1/s):

    I_{k+1} = I_k + (u_k + w_hat_k) dt,    w_hat_{k+1} = K_o (p_{k+1} - p_0 - I_{k+1}),

so that w_hat' = K_o (w_ext - w_hat): a first-order estimate of the external wrench
[F_ext_W (3); Gamma_ext_B (3)] with time constant 1/K_o. Only what the vehicle knows is used:
the controller's parameter copy, mocap pose and differenced velocity, the gyro, the encoders.

The rotor model that turns measured speeds into thrusts is the controller's copy by default
(``k_t`` with ``rotor.coaxial_efficiency`` on the lower rotors, :func:`observer_wrench_map`). The
paper's pipeline read thrust-stand coefficients, measured on one isolated rotor, for all eight
rotors: :func:`stand_coefficients` gives that vector, and ``thrust_coefficients=`` of
:func:`estimate_wrench` and :func:`add_estimates` takes it (or any per-rotor vector). Where the
lower rotors of the real vehicle give eta times the stand's thrust at the same speed, and both
rotors of a pair spin alike (a controller with the stand's model), the thrust-based estimate reads
2 / (1 + eta) times the true force (+8 % at eta = 0.85; :func:`stand_bias`).

The recursion is one kernel, :func:`observer_kernel` (:mod:`comshift.jit`: compiled, or
interpreted under ``COMSHIFT_JIT=0``), over the whole time series; it builds R_WB from the logged
roll/pitch/yaw and the actuation wrench with the model's own kernels
(:func:`~comshift.model.rotations.rpy_to_R_into`,
:func:`~comshift.model.wrench.wrench_apply_into`,
:func:`~comshift.model.dynamics.gravity_torque_xyz` with the CoM at (d, 0, 0),
:func:`~comshift.model.dynamics.gyroscopic_torque`). The plate-dependent CoM offset and inertia
come from :mod:`comshift.model.inertia`, vectorised over the samples before the call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from comshift.jit import jit
from comshift.model import aero
from comshift.model.dynamics import gravity_torque_xyz, gyroscopic_torque
from comshift.model.inertia import com_offset, inertia_diag
from comshift.model.rotations import rpy_to_R_into
from comshift.model.wrench import WrenchMap, wrench_apply_into
from comshift.params import with_overrides
from comshift.params.schema import PlatformParams

F64 = NDArray[np.float64]

#: Default observer gain [1/s] for forces and torques (time constant 0.1 s).
DEFAULT_GAIN = 10.0

#: Log columns the observer reads (:func:`input_from_log`), by :class:`ObserverInput` field.
LOG_COLUMNS: dict[str, list[str]] = {
    "rpy_WB": ["est_rpy_WB_roll_rad", "est_rpy_WB_pitch_rad", "est_rpy_WB_yaw_rad"],
    "v_WB_W": [f"est_v_WB_W_{a}_m_s" for a in "xyz"],
    "w_WB_B": [f"est_w_WB_B_{a}_rad_s" for a in "xyz"],
    "omega": [f"meas_omega_{i}_rad_s" for i in range(1, 9)],
    "tilt": ["meas_tilt_rad"],
    "plate": ["meas_plate_l_m"],
}

#: Names of w_hat's six columns, in w_hat's order (:func:`add_estimates` adds them and
#: ``f_n_est_N``).
ESTIMATE_COLUMNS = (
    *(f"F_ext_W_{a}_N" for a in "xyz"),
    *(f"Gamma_ext_B_{a}_Nm" for a in "xyz"),
)


@dataclass(frozen=True, slots=True)
class ObserverInput:
    """Time series the observer needs, as arrays over n samples (what the vehicle measured).

    Attributes:
        t: (n,) time [s], increasing (the step dt_k = t_{k+1} - t_k may vary).
        rpy_WB: (n, 3) measured attitude as ZYX roll, pitch, yaw of R_WB [rad]
            (R_WB = Rz(yaw) Ry(pitch) Rx(roll)).
        v_WB_W: (n, 3) estimated velocity of O_B in W [m/s].
        w_WB_B: (n, 3) measured body rate of B relative to W, in B [rad/s].
        omega: (n, 8) measured rotor speeds, rotors 1..8 [rad/s].
        tilt: (n,) measured tilt of the back rotors [rad].
        plate: (n,) measured plate position l [m].
    """

    t: F64
    rpy_WB: F64
    v_WB_W: F64
    w_WB_B: F64
    omega: F64
    tilt: F64
    plate: F64

    @property
    def R_WB(self) -> F64:
        """(n, 3, 3) measured attitude R_WB (for Python callers; the kernel builds its own)."""
        rpy = _f64(self.rpy_WB, "rpy_WB", len(self.t), 3)
        R = np.empty((len(rpy), 9))
        _rpy_rows_to_R(rpy, R)
        return R.reshape(-1, 3, 3)


def _f64(a: F64, name: str, n: int, width: int | None) -> F64:
    """``a`` as a C-contiguous float64 array of shape (n,) or (n, width); ValueError otherwise."""
    out = np.ascontiguousarray(a, dtype=np.float64)
    want = (n,) if width is None else (n, width)
    if out.shape != want:
        raise ValueError(f"observer input '{name}' has shape {out.shape}, expected {want}")
    return out


@jit
def _rpy_rows_to_R(rpy: np.ndarray, R: np.ndarray) -> None:
    """R_WB (n, 9) row-major of each row of ``rpy`` (n, 3) [rad] (ZYX roll, pitch, yaw)."""
    for k in range(rpy.shape[0]):
        rpy_to_R_into(rpy[k, 0], rpy[k, 1], rpy[k, 2], R[k])


def input_from_log(log: pd.DataFrame) -> ObserverInput:
    """The observer's input from a ``comshift simulate`` log (its ``est_``/``meas_`` columns).

    Args:
        log: one row per control step with the columns of :data:`LOG_COLUMNS` and ``t_s``.

    Returns:
        The input, each array C-contiguous float64 (see :class:`ObserverInput`).
    """

    def cols(field: str) -> F64:
        names = LOG_COLUMNS[field]
        a = log[names].to_numpy(dtype=np.float64)
        return np.ascontiguousarray(a[:, 0] if len(names) == 1 else a)

    return ObserverInput(t=np.ascontiguousarray(log.t_s.to_numpy(dtype=np.float64)),
                         **{field: cols(field) for field in LOG_COLUMNS})


@jit
def observer_kernel(t: np.ndarray, rpy: np.ndarray, v_W: np.ndarray, w_B: np.ndarray,
                    omega: np.ndarray, tilt: np.ndarray, I_diag: np.ndarray, d: np.ndarray,
                    m: float, g: float, K: np.ndarray, H: np.ndarray, out: np.ndarray) -> None:
    """The observer recursion over n samples (module docstring), written into ``out``.

    Args:
        t: (n,) time [s].
        rpy: (n, 3) ZYX roll, pitch, yaw of R_WB [rad].
        v_W: (n, 3) velocity of O_B in W [m/s].
        w_B: (n, 3) body rate in B [rad/s].
        omega: (n, 8) rotor speeds [rad/s].
        tilt: (n,) back-rotor tilt [rad].
        I_diag: (n, 3) principal inertia I(l) of the controller's model [kg m^2].
        d: (n,) CoM offset d(l) along x_B [m].
        m: total mass [kg].
        g: gravity magnitude [m/s^2].
        K: (6,) observer gain K_o [1/s].
        H: (144,) :meth:`~comshift.model.wrench.WrenchMap.packed` of the controller's model.
        out: (n, 6) written: w_hat_k = [F_ext_W [N]; Gamma_ext_B about O_B [N m]];
            row 0 is zero (the estimate starts at rest).
    """
    n = t.shape[0]
    R = np.empty(9)
    lam = np.empty(8)
    ua = np.empty(6)
    u = np.empty(6)
    p0 = np.empty(6)
    integral = np.zeros(6)
    w_hat = np.zeros(6)
    for i in range(6):
        out[0, i] = 0.0
    for i in range(3):
        p0[i] = m * v_W[0, i]
        p0[3 + i] = I_diag[0, i] * w_B[0, i]
    for k in range(n - 1):
        rpy_to_R_into(rpy[k, 0], rpy[k, 1], rpy[k, 2], R)
        observer_step(t[k + 1] - t[k], R, v_W[k], w_B[k], omega[k], tilt[k], I_diag[k], d[k],
                      v_W[k + 1], w_B[k + 1], I_diag[k + 1], m, g, K, H, p0, integral, w_hat,
                      lam, ua, u)
        for i in range(6):
            out[k + 1, i] = w_hat[i]


@jit
def observer_step(dt: float, R: np.ndarray, v_W: np.ndarray, w_B: np.ndarray,
                  omega: np.ndarray, tilt: float, I_diag: np.ndarray, d: float,
                  v_W1: np.ndarray, w_B1: np.ndarray, I_diag1: np.ndarray, m: float, g: float,
                  K: np.ndarray, H: np.ndarray, p0: np.ndarray, integral: np.ndarray,
                  w_hat: np.ndarray, lam: np.ndarray, ua: np.ndarray, u: np.ndarray) -> None:
    """One step of the recursion (module docstring): sample k to k + 1, in place, no allocation.

    ``R`` (9,) is R_WB at sample k (row-major); ``v_W``, ``w_B``, ``omega``, ``tilt``,
    ``I_diag``, ``d`` are sample k's, ``v_W1``, ``w_B1``, ``I_diag1`` sample k + 1's; ``p0`` the
    momentum at the first sample; ``integral`` and ``w_hat`` (6,) carried from step to step;
    ``lam`` (8,), ``ua``, ``u`` (6,) are scratch.
    """
    for j in range(8):
        lam[j] = omega[j] * omega[j]
    wrench_apply_into(H, 0, tilt, lam, ua)  # [F_a; Gamma_a] in B
    # u = [R_WB F_a - m g e3; Gamma_a + tau_g - w x I w]
    for i in range(3):
        u[i] = R[3 * i] * ua[0] + R[3 * i + 1] * ua[1] + R[3 * i + 2] * ua[2]
    u[2] -= m * g
    tgx, tgy, tgz = gravity_torque_xyz(m * g * d, 0.0, R)
    gy0, gy1, gy2 = gyroscopic_torque(I_diag[0], I_diag[1], I_diag[2], w_B[0], w_B[1], w_B[2])
    u[3] = ua[3] + tgx - gy0
    u[4] = ua[4] + tgy - gy1
    u[5] = ua[5] + tgz - gy2
    for i in range(6):
        integral[i] += (u[i] + w_hat[i]) * dt
    for i in range(3):
        w_hat[i] = K[i] * (m * v_W1[i] - p0[i] - integral[i])
        w_hat[3 + i] = K[3 + i] * (I_diag1[i] * w_B1[i] - p0[3 + i] - integral[3 + i])


class OnlineObserver:
    """The observer run sample by sample (``comshift fly``): the same recursion, no allocation.

    Each :meth:`update` takes the newest sample (R_WB, v, w, rotor speeds, tilt, plate) and
    steps the recursion from the previous one; :attr:`w_hat` is then the estimate after it (zero
    at the first sample), :attr:`f_n` its push force along ``n_W`` (NaN without a wall). The
    plate's inertia and CoM offset are recomputed only when the plate moved by more than
    :data:`PLATE_STEP_M` (they are linear in l: an error below 1e-4 of their change).
    """

    #: Plate motion that makes :class:`OnlineObserver` recompute I(l) and d(l) [m].
    PLATE_STEP_M = 1e-4

    def __init__(self, params: PlatformParams, n_W: F64 | None,
                 gain: float = DEFAULT_GAIN) -> None:
        self.params = params
        self.m, self.g = float(params.mass.total_kg), float(params.gravity_m_s2)
        self.K = np.ascontiguousarray(np.broadcast_to(np.asarray(gain, dtype=np.float64), (6,)))
        self.H = observer_wrench_map(params)
        self.n_W = None if n_W is None else np.asarray(n_W, dtype=float)
        self.w_hat = np.zeros(6)
        self.f_n = math.nan if n_W is None else 0.0
        self._integral, self._p0 = np.zeros(6), np.zeros(6)
        self._lam, self._ua, self._u = np.empty(8), np.empty(6), np.empty(6)
        self._R, self._v, self._w = np.empty(9), np.empty(3), np.empty(3)
        self._omega, self._I, self._I1 = np.empty(8), np.empty(3), np.empty(3)
        self._tilt = self._d = self._d1 = self._l = math.nan
        self._t: float | None = None
        z3, z6 = np.zeros(3), np.zeros(6)  # compile (or load) the kernel now, not mid-flight
        observer_step(0.0, np.eye(3).reshape(9), z3, z3, np.zeros(8), 0.0, np.ones(3), 0.0, z3,
                      z3, np.ones(3), self.m, self.g, self.K, self.H, z6.copy(), z6.copy(),
                      z6.copy(), self._lam, self._ua, self._u)

    def _inertia(self, l: float) -> None:
        if not abs(l - self._l) <= self.PLATE_STEP_M:  # (NaN: the first sample)
            self._l = l
            self._I1[:] = inertia_diag(l, self.params)
            self._d1 = float(com_offset(l, self.params))

    def update(self, t: float, R_WB: F64, v_WB_W: F64, w_WB_B: F64, omega: F64, tilt: float,
               plate_l: float) -> None:
        """Step to the sample at ``t`` [s] (the first one only starts the recursion)."""
        self._inertia(float(plate_l))
        if self._t is None:
            self._p0[:3] = self.m * np.asarray(v_WB_W)
            self._p0[3:] = self._I1 * np.asarray(w_WB_B)
        else:
            observer_step(t - self._t, self._R, self._v, self._w, self._omega, self._tilt,
                          self._I, self._d, v_WB_W, w_WB_B, self._I1, self.m, self.g, self.K,
                          self.H, self._p0, self._integral, self.w_hat, self._lam, self._ua,
                          self._u)
            if self.n_W is not None:
                w = self.w_hat
                self.f_n = w[0] * self.n_W[0] + w[1] * self.n_W[1] + w[2] * self.n_W[2]
        self._t = t
        self._R[:] = R_WB.reshape(9)
        self._v[:] = v_WB_W
        self._w[:] = w_WB_B
        self._omega[:] = omega
        self._tilt, self._d = float(tilt), self._d1
        self._I[:] = self._I1


def stand_coefficients(params: PlatformParams) -> F64:
    """(8,) the thrust-stand coefficient ``rotor.k_t`` for every rotor [N/(rad/s)^2].

    What the paper's pipeline applied to all eight rotors: one isolated rotor on a stand, so no
    coaxial loss on the lower rotors.
    """
    return np.full(8, params.rotor.k_t)


def stand_bias(eta: float) -> float:
    """The stand estimate over the true force, 2 / (1 + eta) [-], for equal speeds in a pair.

    A pair at speed Omega gives k_t (1 + eta) Omega^2; the stand model reads 2 k_t Omega^2, and
    the push force is the (tilted) back pairs' thrust, so the ratio carries over to it.
    """
    return 2.0 / (1.0 + eta)


def shared_model_reading_n(dp_m: float, f_true_n: float, lean: float, eta: float,
                           K_x_n_m: float, k_foam_n_m: float, m_g_n: float) -> float:
    """The stand estimate of a settled push when the controller shares the stand's model [N].

    The controller and the estimate both use the stand's single-rotor coefficients; the plant's
    lower rotors give ``eta`` of them. The impedance (no position integral) commands
    K_x (dp - f / k) along the wall normal for a foam compressed by the true force f; the
    rotors realise (1 + eta) / 2 of every commanded pair thrust and the estimate scales back by
    the same 2 / (1 + eta), so it reads what was commanded, plus the part of the weight that a
    residual lean of the body into the wall (the attitude integral still settling) turns
    towards it, read 2 / (1 + eta) times:

        f_est = K_x (dp - f / k) + 2 / (1 + eta) m g lean.

    Args:
        dp_m: the set-point depth [m].
        f_true_n: the true push [N].
        lean: b3 . (-n_W), the body z axis' component into the wall (the sine of the lean;
            the window's mean) [-].
        eta: the plant's lower-rotor efficiency [-].
        K_x_n_m: the impedance stiffness along the normal [N/m].
        k_foam_n_m: the foam stiffness [N/m].
        m_g_n: the weight [N].
    """
    return K_x_n_m * (dp_m - f_true_n / k_foam_n_m) + stand_bias(eta) * m_g_n * lean


def body_lean_into_wall(log: pd.DataFrame, n_W: F64) -> F64:
    """Per sample, b3 . (-n_W) from the measured roll, pitch and yaw (ZYX) of ``log`` [-]."""
    phi, th, psi = (log[c].to_numpy(np.float64) for c in LOG_COLUMNS["rpy_WB"])
    b3 = np.stack([np.cos(psi) * np.sin(th) * np.cos(phi) + np.sin(psi) * np.sin(phi),
                   np.sin(psi) * np.sin(th) * np.cos(phi) - np.cos(psi) * np.sin(phi),
                   np.cos(th) * np.cos(phi)], axis=1)
    return -(b3 @ np.asarray(n_W, np.float64))


def observer_wrench_map(params: PlatformParams,
                        thrust_coefficients: F64 | None = None) -> F64:
    """(144,) the packed wrench map (:meth:`WrenchMap.packed`) the observer applies to Omega^2.

    Args:
        params: the controller's parameter copy (geometry, k_b, and k_t, eta by default).
        thrust_coefficients: (8,) k_t,i per rotor [N/(rad/s)^2], e.g.
            :func:`stand_coefficients`; None = the model's
            (:func:`comshift.model.aero.thrust_coefficients`: lower rotors times
            ``rotor.coaxial_efficiency`` and ``aero.pair_efficiency``).

    The thrust part of H scales column by column with k_t,i and the drag part does not, so the
    map is the model's drag part plus its thrust part rescaled per rotor; the thrust part is
    H(2 k_t) - H(k_t) (H is linear in k_t).

    Raises:
        ValueError: a vector of the wrong shape, or a negative or non-finite coefficient.
    """
    H = WrenchMap(params).packed()
    if thrust_coefficients is None:
        return H
    k = np.asarray(thrust_coefficients, dtype=np.float64)
    if k.shape != (8,) or not np.all(np.isfinite(k)) or np.any(k < 0):
        raise ValueError(f"thrust_coefficients must be (8,) finite and >= 0, got {k!r}")
    thrust = WrenchMap(with_overrides(params, {"rotor.k_t": 2.0 * params.rotor.k_t})).packed() - H
    k_model = aero.thrust_coefficients(params)
    ratio = np.divide(k, k_model, out=np.zeros(8), where=k_model > 0.0)
    return (H - thrust) + thrust * np.tile(ratio, 18)  # (144,): 18 rows of 8 columns


def estimate_wrench(
    inp: ObserverInput, params: PlatformParams, gain: float | tuple[float, ...] = DEFAULT_GAIN,
    *, thrust_coefficients: F64 | None = None,
) -> F64:
    """External wrench estimates w_hat: (n, 6) = [F_ext_W [N]; Gamma_ext_B about O_B [N m]].

    Row k is the estimate after sample k; row 0 is zero.

    Args:
        inp: measured time series (n samples).
        params: the vehicle's own model (the controller's copy), not the plant's.
        gain: K_o [1/s], scalar or (6,) (forces, then torques).
        thrust_coefficients: (8,) per-rotor k_t,i [N/(rad/s)^2] for the measured speeds
            (:func:`stand_coefficients`: the paper's pipeline); None = the model's.

    Raises:
        ValueError: an input array of the wrong shape.
    """
    n = len(inp.t)
    out = np.zeros((n, 6))
    if n < 2:
        return out
    K = np.ascontiguousarray(np.broadcast_to(np.asarray(gain, dtype=np.float64), (6,)))
    plate = _f64(inp.plate, "plate", n, None)
    observer_kernel(
        _f64(inp.t, "t", n, None), _f64(inp.rpy_WB, "rpy_WB", n, 3),
        _f64(inp.v_WB_W, "v_WB_W", n, 3), _f64(inp.w_WB_B, "w_WB_B", n, 3),
        _f64(inp.omega, "omega", n, 8), _f64(inp.tilt, "tilt", n, None),
        np.ascontiguousarray(inertia_diag(plate, params)),
        np.ascontiguousarray(com_offset(plate, params)),
        float(params.mass.total_kg), float(params.gravity_m_s2), K,
        observer_wrench_map(params, thrust_coefficients), out,
    )
    return out


def push_force_estimate(w_hat: F64, n_W: F64) -> F64:
    """Estimated push force (n,) [N]: the external force along the wall's outward normal.

    Args:
        w_hat: (n, 6) from :func:`estimate_wrench`.
        n_W: (3,) the wall's unit outward normal in W.
    """
    return w_hat[:, :3] @ np.asarray(n_W, dtype=float)


def add_estimates(
    log: pd.DataFrame, params: PlatformParams, n_W: F64 | None,
    gain: float = DEFAULT_GAIN, *, thrust_coefficients: F64 | None = None,
) -> pd.DataFrame:
    """A copy of ``log`` with the observer's columns.

    Adds ``F_ext_W_*_N``, ``Gamma_ext_B_*_Nm`` and ``f_n_est_N`` (NaN without a wall).

    Args:
        log: a ``comshift simulate`` log (see :func:`input_from_log`).
        params: the controller's parameter copy.
        n_W: (3,) the wall's unit outward normal in W, or None without a wall.
        gain: K_o [1/s].
        thrust_coefficients: see :func:`estimate_wrench`.
    """
    w_hat = estimate_wrench(input_from_log(log), params, gain,
                            thrust_coefficients=thrust_coefficients)
    # Under copy-on-write (always on from pandas 3) a shallow copy is an independent copy.
    out = log.copy(deep=int(pd.__version__.split(".")[0]) < 3)
    for i in range(3):  # F_ext_W_x_N, Gamma_ext_B_x_Nm, F_ext_W_y_N, ... (the log's order)
        out[ESTIMATE_COLUMNS[i]] = w_hat[:, i]
        out[ESTIMATE_COLUMNS[3 + i]] = w_hat[:, 3 + i]
    out["f_n_est_N"] = push_force_estimate(w_hat, n_W) if n_W is not None else np.nan
    return out


def nan_mean(a: F64) -> float:
    """Mean of ``a`` with its NaN entries skipped (as pandas' ``mean``); NaN if all are NaN."""
    keep = ~np.isnan(a)
    return float(a[keep].mean()) if keep.any() else float("nan")
