"""The closed loop on MuJoCo: :mod:`comshift.sim.loop`'s control period around ``mj_step``.

:func:`mujoco_vehicle` runs a chunk of control periods without returning to Python: per physics
step it writes the controls (:func:`comshift.sim.mujoco_plant.mj_controls`), calls MuJoCo's C
function ``mj_step`` on the ``MjModel``/``MjData`` addresses (the library shipped in the
``mujoco`` package, linked by symbol name so a cached kernel stays valid in a new process; under
``COMSHIFT_JIT=0`` the same function is called through ``ctypes``) and reads the true state back
through the NumPy views the bindings give of ``qpos``, ``qvel``, ``act``, ``sensordata`` and
``warning.number`` (:func:`comshift.sim.mujoco_plant.mj_truth`). MuJoCo advances ``time`` by the
timestep in every step; the kernel keeps the same sum in the true state, and
:class:`~comshift.sim.mujoco_plant.MujocoPlant` reads ``MjData.time`` through the bindings.
Physics and results are MuJoCo's own; only the Python around them is gone.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import mujoco
import numpy as np

from comshift import jit as _jit
from comshift.control.types import OUTPUT, REFERENCE
from comshift.jit import ijit, jit
from comshift.sim import sensors as sn
from comshift.sim.loop import LC as _LC
from comshift.sim.loop import LS as _LS
from comshift.sim.loop import (
    ST_OK,
    ST_WARNING,
    V_SC,
    V_SS,
    VN,
    period_monitor,
    period_start,
)
from comshift.sim.loop import V as _V
from comshift.sim.mujoco_plant import MJ_CONFIG, MJ_STATE, mj_controls, mj_truth
from comshift.sim.outcomes import OC_WARNING
from comshift.sim.state import TRUTH

O, RF, M, T, _MS = OUTPUT.ix, REFERENCE.ix, MJ_CONFIG.ix, TRUTH.ix, MJ_STATE.ix


def _library() -> Path:
    here = Path(mujoco.__file__).parent
    libs = sorted(here.glob("libmujoco.so*")) or sorted(here.glob("libmujoco*.dylib"))
    if not libs:
        raise ImportError(f"no MuJoCo shared library in {here}")
    return libs[0]


if _jit.ENABLED:
    import llvmlite.binding as llvm
    from numba.core import types

    llvm.load_library_permanently(str(_library()))
    #: ``void mj_step(const mjModel* m, mjData* d)``, pointers passed as integers.
    _mj_step = types.ExternalFunction("mj_step", types.void(types.int64, types.int64))
else:
    _c_mj_step = ctypes.CDLL(str(_library())).mj_step
    _c_mj_step.argtypes = (ctypes.c_void_p, ctypes.c_void_p)
    _c_mj_step.restype = None

    def _mj_step(m_addr: int, d_addr: int) -> None:
        _c_mj_step(int(m_addr), int(d_addr))


@ijit
def warning_stop(ls: np.ndarray, t: float) -> None:
    """Stop a vehicle whose physics step raised a MuJoCo warning in its current control period.

    The period counts as run, as a period that ends in another stop (flipped, diverged,
    non-finite: :func:`comshift.sim.loop.period_monitor`): the control step advances to
    ``rows``, the log's length, so that ``k / rate`` is the run's ``sim_time_s``. The single
    kernel (:func:`mujoco_vehicle`) and the fleet's (:func:`comshift.sim.fleet.fleet_sense`)
    both stop through here.

    Args:
        ls: the vehicle's LOOP_STATE row, written (outcome, event time, done, control step).
        t: simulation time after the step that warned [s].
    """
    ls[_LS.outcome], ls[_LS.t_event], ls[_LS.done] = OC_WARNING, t, 1.0
    ls[_LS.k] += 1.0


@jit
def mujoco_vehicle(veh: np.ndarray, plans: np.ndarray, noise: np.ndarray, log: np.ndarray,
                   k_end: int, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray,
                   ctrl: np.ndarray, sensordata: np.ndarray, warning: np.ndarray,
                   m_addr: int, d_addr: int) -> int:
    """Advance one vehicle on MuJoCo to control step ``k_end`` (or its stop).

    Args:
        veh: vehicle row (:data:`comshift.sim.loop.VEHICLE` and the sensor rows).
        plans: (n_phases, PLAN.size) phase table.
        noise: (M,) standard normals, consumed from the sensor cursor.
        log: (n_ctrl, LOG.size) log.
        k_end: first control step not to run.
        qpos: view of ``MjData.qpos``.
        qvel: view of ``MjData.qvel``.
        act: view of ``MjData.act``.
        ctrl: view of ``MjData.ctrl``, written.
        sensordata: view of ``MjData.sensordata``.
        warning: int32 view of ``MjData.warning.number``.
        m_addr: ``MjModel._address``.
        d_addr: ``MjData._address`` (0 runs no physics step: a dry call that only loads).

    Returns:
        ST_OK, ST_NEED_NOISE, ST_NEED_ALLOCATION or ST_WARNING (a step raised a MuJoCo
        warning: the true state is that step's; the vehicle stops, :func:`warning_stop`).
    """
    ls = veh[_V.ls:_V.ls + VN.ls]
    ref, co = veh[_V.ref:_V.ref + VN.ref], veh[_V.co:_V.co + VN.co]
    mc, ms = veh[_V.mc:_V.mc + VN.mc], veh[_V.ms:_V.ms + VN.ms]
    tr, sc, ss = veh[_V.tr:_V.tr + VN.tr], veh[V_SC:V_SS], veh[V_SS:]
    n_sub = int(veh[_V.lc + _LC.n_sub])
    if d_addr == 0:
        return ST_OK
    while ls[_LS.done] == 0.0 and ls[_LS.k] < k_end:
        status = period_start(veh, plans, noise, log)
        if status != ST_OK:
            return status
        has_speed = ref[RF.has_plate_speed] != 0.0
        omega = co[O.omega:O.omega + 8]
        for _ in range(n_sub):
            # a stalled actuator's ramp holds (comshift.sim.faults)
            tilt_cmd = ms[_MS.tilt_cmd] if ls[_LS.tilt_stall] != 0.0 else co[O.tilt_cmd]
            plate_cmd = ms[_MS.plate_cmd] if ls[_LS.plate_stall] != 0.0 else co[O.plate_cmd]
            mj_controls(mc, ms, omega, tilt_cmd, plate_cmd, has_speed,
                        ref[RF.plate_speed], tr, ctrl)
            n_warn = 0
            for w in warning:
                n_warn += w
            _mj_step(m_addr, d_addr)
            n_after = 0
            for w in warning:
                n_after += w
            mj_truth(mc, qpos, qvel, act, sensordata, tr[T.t] + mc[M.dt], tr)
            if n_after > n_warn:
                warning_stop(ls, tr[T.t])
                return ST_WARNING
            sn.sensors_sample(sc, ss, tr, noise)
        period_monitor(veh, plans)
    return ST_OK
