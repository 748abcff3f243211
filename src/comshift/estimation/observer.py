"""Momentum-based external wrench observer (Tomic et al., T-RO 2017; CONVENTIONS erratum 8).

Generalised momentum p = [m v_WB_W; I(l) w_WB_B]. The known part of its rate is
u = [R_WB F_a - m g e3; Gamma_a + tau_g(l) - w x I(l) w], with the actuation wrench built from the
thrusts the rotors actually produce: measured rotor speeds through the rotor model, at the measured
tilt. In discrete form, with gain K_o (per component, 1/s):

    I_{k+1} = I_k + (u_k + w_hat_k) dt,    w_hat_{k+1} = K_o (p_{k+1} - p_0 - I_{k+1}),

so that w_hat' = K_o (w_ext - w_hat): a first-order estimate of the external wrench
[F_ext_W (3); Gamma_ext_B (3)] with time constant 1/K_o. Only what the vehicle knows is used:
the controller's parameter copy, mocap pose and differenced velocity, the gyro, the encoders.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from comshift.model.dynamics import gravity_torque_B
from comshift.model.inertia import com_offset, inertia_diag
from comshift.model.rotations import rpy_to_R
from comshift.model.wrench import WrenchMap
from comshift.params.schema import PlatformParams

if TYPE_CHECKING:
    from comshift.sim.runner import RunResult

F64 = NDArray[np.float64]

#: Default observer gain [1/s] for forces and torques (time constant 0.1 s).
DEFAULT_GAIN = 10.0


@dataclass(frozen=True, slots=True)
class ObserverInput:
    """Time series the observer needs, as arrays over n samples (what the vehicle measured).

    Attributes:
        t: (n,) time [s], uniformly spaced.
        R_WB: (n, 3, 3) measured attitude.
        v_WB_W: (n, 3) estimated velocity of O_B in W [m/s].
        w_WB_B: (n, 3) measured body rate [rad/s].
        omega: (n, 8) measured rotor speeds [rad/s].
        tilt: (n,) measured tilt [rad].
        plate: (n,) measured plate position [m].
    """

    t: F64
    R_WB: F64
    v_WB_W: F64
    w_WB_B: F64
    omega: F64
    tilt: F64
    plate: F64


def input_from_log(log: pd.DataFrame) -> ObserverInput:
    """The observer's input from a ``comshift simulate`` log (its ``est_``/``meas_`` columns)."""
    rpy = log[["est_rpy_WB_roll_rad", "est_rpy_WB_pitch_rad", "est_rpy_WB_yaw_rad"]].to_numpy()
    return ObserverInput(
        t=log.t_s.to_numpy(),
        R_WB=np.stack([rpy_to_R(*r) for r in rpy]) if len(rpy) else np.zeros((0, 3, 3)),
        v_WB_W=log[[f"est_v_WB_W_{a}_m_s" for a in "xyz"]].to_numpy(),
        w_WB_B=log[[f"est_w_WB_B_{a}_rad_s" for a in "xyz"]].to_numpy(),
        omega=log[[f"meas_omega_{i}_rad_s" for i in range(1, 9)]].to_numpy(),
        tilt=log.meas_tilt_rad.to_numpy(),
        plate=log.meas_plate_l_m.to_numpy(),
    )


def estimate_wrench(
    inp: ObserverInput, params: PlatformParams, gain: float | tuple[float, ...] = DEFAULT_GAIN
) -> F64:
    """External wrench estimates w_hat: (n, 6) = [F_ext_W [N]; Gamma_ext_B about O_B [N m]].

    Args:
        inp: measured time series.
        params: the vehicle's own model (the controller's copy), not the plant's.
        gain: K_o [1/s], scalar or (6,).
    """
    n = len(inp.t)
    out = np.zeros((n, 6))
    if n < 2:
        return out
    K = np.broadcast_to(np.asarray(gain, dtype=float), (6,))
    m, g = params.mass.total_kg, params.gravity_m_s2
    H = WrenchMap(params)
    I_all = inertia_diag(inp.plate, params)  # (n, 3)
    d_all = com_offset(inp.plate, params)
    mge3 = np.array([0.0, 0.0, m * g])
    p0 = _momentum(m, inp.v_WB_W[0], I_all[0], inp.w_WB_B[0])
    integral = np.zeros(6)
    w_hat = np.zeros(6)
    for k in range(n - 1):
        R, w, I = inp.R_WB[k], inp.w_WB_B[k], I_all[k]
        wrench_B = H.apply(inp.tilt[k], inp.omega[k] ** 2)
        u = np.empty(6)
        u[:3] = R @ wrench_B[:3] - mge3
        u[3:] = wrench_B[3:] + gravity_torque_B(R, float(d_all[k]), m, g) - np.cross(w, I * w)
        dt = inp.t[k + 1] - inp.t[k]
        integral += (u + w_hat) * dt
        p = _momentum(m, inp.v_WB_W[k + 1], I_all[k + 1], inp.w_WB_B[k + 1])
        w_hat = K * (p - p0 - integral)
        out[k + 1] = w_hat
    return out


def _momentum(m: float, v_W: F64, I_diag: F64, w_B: F64) -> F64:
    return np.concatenate([m * v_W, I_diag * w_B])


def push_force_estimate(w_hat: F64, n_W: F64) -> F64:
    """Estimated push force (n,) [N]: the external force along the wall's outward normal."""
    return w_hat[:, :3] @ np.asarray(n_W, dtype=float)


def add_estimates(
    log: pd.DataFrame, params: PlatformParams, n_W: F64 | None,
    gain: float = DEFAULT_GAIN,
) -> pd.DataFrame:
    """A copy of ``log`` with the observer's columns.

    Adds ``F_ext_W_*_N``, ``Gamma_ext_B_*_Nm`` and ``f_n_est_N`` (NaN without a wall).
    """
    w_hat = estimate_wrench(input_from_log(log), params, gain)
    out = log.copy()
    for i, a in enumerate("xyz"):
        out[f"F_ext_W_{a}_N"] = w_hat[:, i]
        out[f"Gamma_ext_B_{a}_Nm"] = w_hat[:, 3 + i]
    out["f_n_est_N"] = push_force_estimate(w_hat, n_W) if n_W is not None else np.nan
    return out


def attach_observer(result: RunResult, gain: float = DEFAULT_GAIN) -> RunResult:
    """Run the observer offline on a finished run.

    Adds the estimate columns to the log and, per phase, ``f_est_mean_N``, ``f_est_bias_N``
    (mean of estimate minus truth) and ``f_est_rmse_N`` over the phase's statistics window; the
    summary gains ``observer``.
    """
    from comshift.sim.runner import RunResult, wall_of

    scn = result.setup.scenario
    n_W = wall_of(scn).n_W if scn.wall.enabled else None
    log = add_estimates(result.log, result.setup.controller_params, n_W, gain)
    summary = dict(result.summary)
    phases = []
    for ph in summary["phases"]:
        ph = dict(ph)
        win = log[(log.t_s >= ph["stats_from_s"] - 1e-9) & (log.t_s < ph["t_end_s"] - 1e-9)]
        if n_W is None or win.empty:
            ph.update(f_est_mean_N=None, f_est_bias_N=None, f_est_rmse_N=None)
        else:
            err = win.f_n_est_N.to_numpy() - win.f_n_N.to_numpy()
            ph.update(f_est_mean_N=float(win.f_n_est_N.mean()), f_est_bias_N=float(err.mean()),
                      f_est_rmse_N=float(np.sqrt(np.mean(err**2))))
        phases.append(ph)
    summary["phases"] = phases
    summary["observer"] = {
        "method": "momentum-based external wrench observer (Tomic et al. 2017), offline on the "
        "measured log with the controller's parameter copy",
        "gain_1_s": gain,
    }
    return RunResult(log, summary, result.setup)
