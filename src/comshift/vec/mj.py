"""The MuJoCo plant's physics steps inside the compiled closed loop.

:class:`comshift.sim.mujoco_plant.MujocoPlant` turns the commands into MuJoCo controls (thrust
k_t Omega^2 clipped to its range, the tilt and plate ramps of the servo rate and the lead-screw
speed), calls ``mj_step`` and reads the true state back. :func:`mj_vehicle` does the same for a
chunk of control periods without returning to Python: it calls MuJoCo's C function ``mj_step``
directly (the library shipped in the ``mujoco`` package, linked by symbol name so the cached
kernel stays valid in a new process) on the ``MjModel``/``MjData`` addresses, and reads
``qpos``, ``qvel``, ``act``, ``sensordata``, ``time`` and the warning counters through NumPy views
of the ``MjData`` buffers. Physics and results are MuJoCo's own; only the Python around them is
gone. The wall's force on the tip is the plant model's contact sensor
(:data:`comshift.sim.mujoco_plant.CONTACT_SENSOR`), equal to
:meth:`MujocoPlant.contact_force_W` (tested).
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba.core import types

from comshift.vec._jit import ijit, jit
from comshift.vec.control import (
    CI_HAS_SPEED,
    CI_PLATE_SPEED,
    CI_SIZE,
    CO_OMEGA,
    CO_PLATE,
    CO_SIZE,
    CO_TILT,
)
from comshift.vec.loop import (
    LC_NSUB,
    LC_SIZE,
    LS_DONE,
    LS_K,
    LS_SIZE,
    MC_DT,
    MC_KT,
    MC_NW,
    MC_PLATE_HI,
    MC_PLATE_SPEED,
    MC_Q_PLATE,
    MC_Q_TILT,
    MC_SENSOR,
    MC_SIZE,
    MC_TILT_HI,
    MC_TILT_LO,
    MC_TILT_STEP,
    MC_TMAX,
    MS_PLATE,
    MS_SIZE,
    MS_TILT,
    ST_NEED_NOISE,
    ST_OK,
    ST_WARNING,
    V_CI,
    V_CO,
    V_LC,
    V_LS,
    V_MC,
    V_MS,
    V_SC,
    V_SS,
    V_TR,
    period_control,
    period_monitor,
)
from comshift.vec.plant import (
    TS_CONTACT,
    TS_FC,
    TS_FN,
    TS_OMEGA,
    TS_P,
    TS_PLATE,
    TS_R,
    TS_SIZE,
    TS_T,
    TS_TILT,
    TS_V,
    TS_W,
    quat_to_R,
)
from comshift.vec.sensors import (
    NOISE_PER_STEP,
    SC_IDEAL,
    SC_SIZE,
    SS_CURSOR,
    SS_SIZE,
    sensors_sample,
)


def _library() -> Path:
    here = Path(mujoco.__file__).parent
    libs = sorted(here.glob("libmujoco.so*")) or sorted(here.glob("libmujoco*.dylib"))
    if not libs:
        raise ImportError(f"no MuJoCo shared library in {here}")
    return libs[0]


llvm.load_library_permanently(str(_library()))
#: ``void mj_step(const mjModel* m, mjData* d)``, pointers passed as integers.
_mj_step = types.ExternalFunction("mj_step", types.void(types.int64, types.int64))

def time_view(data: mujoco.MjData) -> np.ndarray:
    """A (1,) float64 NumPy view of ``data.time`` (the field inside the ``mjData`` struct).

    The field lies after the diagnostics arrays (``warning`` and the solver statistics) in the
    struct. It is located by writing a sentinel through the binding and scanning forward from
    ``warning`` for it, one aligned double at a time (the scan stops at the field, inside the
    struct), then confirmed with a second sentinel; the binding's value is restored.

    Raises:
        RuntimeError: the field could not be located.
    """
    base = data._address
    start = data.warning.number.ctypes.data - base
    start += -start % 8
    saved = data.time
    try:
        for probe in (1234567.875, -7654321.125, saved):
            data.time = probe
            if probe == 1234567.875:
                off = start
                while off < (1 << 24):
                    if ctypes.c_double.from_address(base + off).value == probe:
                        break
                    off += 8
            elif ctypes.c_double.from_address(base + off).value != probe:
                raise RuntimeError("could not locate mjData.time")
    finally:
        data.time = saved
    return np.ctypeslib.as_array((ctypes.c_double * 1).from_address(base + off))


def pack_config(plant: object) -> np.ndarray:
    """The MuJoCo configuration row (:data:`MC_SIZE`,) of a ``MujocoPlant``."""
    mc = np.zeros(MC_SIZE)
    mc[MC_KT:MC_KT + 8] = plant.k_t  # type: ignore[attr-defined]
    mc[MC_TMAX:MC_TMAX + 8] = plant._t_max  # type: ignore[attr-defined]
    mc[MC_TILT_LO], mc[MC_TILT_HI] = plant._tilt_lo, plant._tilt_hi  # type: ignore[attr-defined]
    mc[MC_TILT_STEP] = plant._tilt_step  # type: ignore[attr-defined]
    mc[MC_PLATE_HI], mc[MC_PLATE_SPEED] = plant._plate_hi, plant._plate_speed  # type: ignore
    mc[MC_DT] = plant.dt  # type: ignore[attr-defined]
    mc[MC_Q_TILT], mc[MC_Q_PLATE] = plant._q_tilt, plant._q_plate  # type: ignore[attr-defined]
    from comshift.sim.mujoco_plant import CONTACT_SENSOR

    m = plant.model  # type: ignore[attr-defined]
    has = plant._wall_geom >= 0  # type: ignore[attr-defined]
    mc[MC_SENSOR] = m.sensor_adr[m.sensor(CONTACT_SENSOR).id] if has else -1
    mc[MC_NW:MC_NW + 3] = plant._n_W  # type: ignore[attr-defined]
    return mc


@ijit
def mj_controls(mc: np.ndarray, ms: np.ndarray, omega_cmd: np.ndarray, tilt_cmd: float,
                plate_cmd: float, has_speed: bool, speed: float, ctrl: np.ndarray) -> None:
    """MujocoPlant.step's controls for one physics step into ``ctrl`` (10,), ramps advanced."""
    for i in range(8):
        th = mc[MC_KT + i] * (omega_cmd[i] * omega_cmd[i])
        tmax = mc[MC_TMAX + i]
        ctrl[i] = tmax if tmax < th else th  # np.minimum, NaN propagating
    lo, hi = mc[MC_TILT_LO], mc[MC_TILT_HI]
    target = lo if lo > tilt_cmd else tilt_cmd
    target = hi if hi < target else target
    ts = mc[MC_TILT_STEP]
    step = target - ms[MS_TILT]
    step = -ts if -ts > step else step
    step = ts if ts < step else step
    ms[MS_TILT] += step
    ctrl[8] = ms[MS_TILT]
    v = speed if has_speed else mc[MC_PLATE_SPEED]
    phi = mc[MC_PLATE_HI]
    target = 0.0 if 0.0 > plate_cmd else plate_cmd
    target = phi if phi < target else target
    ms_ = v * mc[MC_DT]
    d = target - ms[MS_PLATE]
    d = -ms_ if -ms_ > d else d
    d = ms_ if ms_ < d else d
    ms[MS_PLATE] += d
    ctrl[9] = ms[MS_PLATE]


@ijit
def mj_truth(mc: np.ndarray, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray,
             sensordata: np.ndarray, t: float, tr: np.ndarray) -> None:
    """MujocoPlant._update_state: the true state into ``tr``."""
    quat_to_R(qpos[3], qpos[4], qpos[5], qpos[6], tr[TS_R:TS_R + 9])
    tr[TS_T] = t
    for i in range(3):
        tr[TS_P + i] = qpos[i]
        tr[TS_V + i] = qvel[i]
        tr[TS_W + i] = qvel[3 + i]
    for i in range(8):
        a = act[i]
        a = 0.0 if 0.0 > a else a  # np.maximum(act, 0), NaN propagating
        tr[TS_OMEGA + i] = math.sqrt(a / mc[MC_KT + i])
    tr[TS_TILT] = qpos[int(mc[MC_Q_TILT])]
    tr[TS_PLATE] = qpos[int(mc[MC_Q_PLATE])]
    k = int(mc[MC_SENSOR])
    f_n = 0.0
    for i in range(3):
        f = sensordata[k + i] if k >= 0 else 0.0
        tr[TS_FC + i] = f
        f_n += f * mc[MC_NW + i]
    if math.isfinite(f_n):
        f_n = 0.0 if 0.0 > f_n else f_n  # max(f_n, 0.0)
    tr[TS_FN] = f_n
    tr[TS_CONTACT] = 1.0 if f_n > 0.0 else 0.0


@jit
def mj_vehicle(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray,
               k_end: int, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray,
               ctrl: np.ndarray, sensordata: np.ndarray, time: np.ndarray, warning: np.ndarray,
               m_addr: int, d_addr: int) -> int:
    """Advance one vehicle on MuJoCo to control step ``k_end`` (see :mod:`comshift.vec.loop`).

    Args:
        veh: (V_SIZE,) vehicle row.
        plans: (n_phases, PL_SIZE) phase table.
        noise: (M,) standard normals, consumed from the sensor cursor.
        log: (n_ctrl, N_COLUMNS) log.
        k_end: first control step not to run.
        qpos: view of ``MjData.qpos``.
        qvel: view of ``MjData.qvel``.
        act: view of ``MjData.act``.
        ctrl: view of ``MjData.ctrl``, written.
        sensordata: view of ``MjData.sensordata``.
        time: (1,) view of ``mjData.time`` (:func:`time_view`).
        warning: (n_warnings,) int32 view of ``mjData.warning.number``.
        m_addr: ``MjModel._address``.
        d_addr: ``MjData._address`` (0 runs no physics step: a dry call that only loads).

    Returns:
        ST_OK, ST_NEED_NOISE, or ST_WARNING if a step raised a MuJoCo warning (the true state is
        that step's; the vehicle stops).
    """
    lc, ls = veh[V_LC:V_LC + LC_SIZE], veh[V_LS:V_LS + LS_SIZE]
    ci, co = veh[V_CI:V_CI + CI_SIZE], veh[V_CO:V_CO + CO_SIZE]
    mc, ms = veh[V_MC:V_MC + MC_SIZE], veh[V_MS:V_MS + MS_SIZE]
    tr, sc, ss = veh[V_TR:V_TR + TS_SIZE], veh[V_SC:V_SC + SC_SIZE], veh[V_SS:V_SS + SS_SIZE]
    n_sub = int(lc[LC_NSUB])
    need = 0 if sc[SC_IDEAL] != 0.0 else n_sub * NOISE_PER_STEP
    if d_addr == 0:
        return ST_OK
    while ls[LS_DONE] == 0.0 and ls[LS_K] < k_end:
        if ss[SS_CURSOR] + need > noise.shape[0]:
            return ST_NEED_NOISE
        period_control(veh, plans, log)
        has_speed = ci[CI_HAS_SPEED] != 0.0
        omega = co[CO_OMEGA:CO_OMEGA + 8]
        for _ in range(n_sub):
            mj_controls(mc, ms, omega, co[CO_TILT], co[CO_PLATE], has_speed,
                        ci[CI_PLATE_SPEED], ctrl)
            n_warn = 0
            for w in warning:
                n_warn += w
            _mj_step(m_addr, d_addr)
            n_after = 0
            for w in warning:
                n_after += w
            mj_truth(mc, qpos, qvel, act, sensordata, time[0], tr)
            if n_after > n_warn:
                ls[LS_DONE] = 1.0
                return ST_WARNING
            sensors_sample(sc, ss, tr, noise)
        period_monitor(veh, plans)
    return ST_OK


@jit
def replay_controls(mc: np.ndarray, ms: np.ndarray, omega: np.ndarray, tilt: np.ndarray,
                    plate: np.ndarray, has_speed: np.ndarray, speed: np.ndarray, n_sub: int,
                    nu: int) -> np.ndarray:
    """The MuJoCo controls of every physics step of a logged run (for a physics-only replay).

    Args:
        mc: (MC_SIZE,) configuration.
        ms: (MS_SIZE,) ramp state at the start of the run, advanced.
        omega: (n, 8) rotor speed commands per control step [rad/s].
        tilt: (n,) tilt commands [rad].
        plate: (n,) plate commands [m].
        has_speed: (n,) 1 where the phase sets a lead-screw speed.
        speed: (n,) that speed [m/s].
        n_sub: physics steps per control step.
        nu: number of MuJoCo controls.

    Returns:
        (n * n_sub, nu) controls, in step order.
    """
    n = omega.shape[0]
    out = np.zeros((n * n_sub, nu))
    for k in range(n):
        for j in range(n_sub):
            mj_controls(mc, ms, omega[k], tilt[k], plate[k], has_speed[k] != 0.0, speed[k],
                        out[k * n_sub + j])
    return out
