"""Injecting a scenario's faults into a running vehicle, on either engine.

A scenario's ``faults`` (:mod:`comshift.scenarios.faults`) become :class:`FaultEvent` s with a
start and an end control step. :class:`FaultInjector` makes the run stop its kernel at every step
where a fault starts or ends (and at every step while a force acts on MuJoCo, whose applied
force is re-aimed each period), and there rewrites the fault-affected fields from their fault-free
values and the faults then active, so overlapping faults combine and an ended fault leaves
nothing behind:

=================  ==================================  =======================================
kind               reference plant                     MuJoCo
=================  ==================================  =======================================
rotor              column i of H(a) x scale            actuator gear (thrust, drag) x scale
wall remove        ``has_wall`` 0                      wall geom's contype/conaffinity 0
wall move          wall point - dx n_W                 wall geom moved by - dx n_W
wall slippery      ``mu``                              tip and wall geoms' sliding friction
battery sag        ceiling from the start time on      the same (:func:`~comshift.model.aero.
                                                       thrust_ceiling`)
force              ``f_ext_W`` at O_B or at the tip    ``xfrc_applied`` on the airframe (with
                                                       the torque of O_B about its CoM) or on
                                                       the tip body
plate/tilt stall   the loop commands the actuator to where it is (both engines)
mocap, gyro        the sensor configuration's fault fields (:mod:`comshift.sim.sensors`)
=================  ==================================  =======================================

Faults act from the control period that starts at or after their start time; fleets
(:class:`~comshift.sim.fleet.Fleet`) do not take faults (a single run, a sweep or a process-pool
batch does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.scenarios.faults import FaultSpec
from comshift.scenarios.schema import Scenario
from comshift.sim import loop as lp
from comshift.sim import sensors as sn
from comshift.sim.reference import PLANT_CONFIG

_PC = PLANT_CONFIG.ix
_SC = sn.SENSOR_CONFIG.ix


@dataclass(frozen=True)
class FaultEvent:
    """One scheduled fault.

    Attributes:
        index: position in the scenario's ``faults`` list.
        spec: the fault.
        t_start_s: start [s] from the run's start.
        t_end_s: end [s] (inf: to the end of the run).
    """

    index: int
    spec: FaultSpec
    t_start_s: float
    t_end_s: float

    def summary(self) -> dict[str, Any]:
        """The event as summary.json records it."""
        return {"index": self.index, "kind": self.spec.kind, "label": self.spec.label(),
                "t_start_s": self.t_start_s,
                "t_end_s": None if math.isinf(self.t_end_s) else self.t_end_s,
                "spec": self.spec.model_dump(exclude_defaults=True)}


def _has(model: Any, kind: str, name: str) -> bool:
    """Whether the MuJoCo model has a ``kind`` ('geom', 'body') called ``name``."""
    try:
        getattr(model, kind)(name)
    except KeyError:
        return False
    return True


def schedule(scenario: Scenario) -> list[FaultEvent]:
    """The scenario's faults with absolute start and end times [s]."""
    starts = scenario.phase_starts_s
    return [FaultEvent(i, f, f.start_s(starts), f.end_s(starts))
            for i, f in enumerate(scenario.faults)]


def max_extra_mocap_latency_s(scenario: Scenario) -> float:
    """The largest extra mocap latency the scenario's faults inject [s] (0 if none)."""
    return max((float(f.extra_s or 0.0) for f in scenario.faults if f.kind == "mocap_latency"),
               default=0.0)


def active_mask(events: list[FaultEvent], t: np.ndarray, rate_hz: float) -> np.ndarray:
    """Bit i set where fault i acts, per control-step time ``t`` [s] (n,) -> (n,) int64."""
    k = np.rint(np.asarray(t) * rate_hz).astype(np.int64)
    mask = np.zeros(k.shape, dtype=np.int64)
    for e in events:
        k0, k1 = _steps(e, rate_hz)
        mask |= np.where((k >= k0) & (k < k1), np.int64(1) << e.index, 0)
    return mask


def _steps(e: FaultEvent, rate_hz: float) -> tuple[int, float]:
    """First control step the fault acts in, and the first it no longer acts in (may be inf)."""
    k0 = math.ceil(e.t_start_s * rate_hz - 1e-9)
    k1 = math.inf if math.isinf(e.t_end_s) else math.ceil(e.t_end_s * rate_hz - 1e-9)
    return k0, k1


#: Window before a fault over which the push force it may lose is averaged [s].
BEFORE_S = 2.0
#: Forces are compared as centred means over this window [s] (impacts are not pushes).
SMOOTH_S = 0.5
#: Recovered: the push force back within this fraction of its pre-fault value ...
RECOVER_FRACTION = 0.1
#: ... and held there this long [s] of pushing ...
RECOVER_HOLD_S = 1.0
#: ... judged where the reference pushes with at least this force [N].
PUSHING_N = 0.5
#: Share of the reference's force below which the push counts as lost [-] (``push_lost_s``).
LOST_FRACTION = 0.5


def _smooth(x: np.ndarray, t: np.ndarray, window_s: float) -> np.ndarray:
    """Centred moving mean of ``x`` over ``window_s`` (ends: the available samples)."""
    if x.size < 2:
        return x.astype(float)
    n = max(1, round(window_s / float(np.median(np.diff(t)))))
    if n < 2:
        return x.astype(float)
    c = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    lo = np.clip(np.arange(x.size) - n // 2, 0, x.size)
    hi = np.clip(np.arange(x.size) + (n - n // 2), 0, x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def _kept_and_lost(fa: np.ndarray, ref: np.ndarray, ta: np.ndarray, pushing: np.ndarray,
                   t0: float, t_stop_s: float | None, dt: float) -> dict[str, Any]:
    """``f_kept_N``, ``f_kept_frac`` and ``push_lost_s`` of :func:`fault_metrics`.

    The force kept is the mean while the vehicle flies (to the stop or the log's end, where
    the reference pushes): what the vehicle still pushes; ``push_lost_s`` and
    ``vehicle_lost_s`` say for how long.
    """
    ref_mean = float(np.mean(ref[pushing]))
    f_kept = float(np.mean(fa[pushing]))
    out: dict[str, Any] = {"f_kept_N": f_kept,
                           "f_kept_frac": f_kept / ref_mean if ref_mean > 0 else None,
                           "push_lost_s": None}
    # lost from the first pushing sample whose next RECOVER_HOLD_S hold less than LOST_FRACTION
    # of the reference's force over the same span (intermittent contact counts as lost)
    j = np.searchsorted(ta, ta + RECOVER_HOLD_S - 0.5 * dt)
    cf = np.concatenate([[0.0], np.cumsum(fa)])
    cr = np.concatenate([[0.0], np.cumsum(ref)])
    idx = np.arange(fa.size)
    low = pushing & (cf[j] - cf[idx] < LOST_FRACTION * (cr[j] - cr[idx]))
    if low.any():
        out["push_lost_s"] = float(ta[int(np.argmax(low))] - t0)
    if out["push_lost_s"] is None and t_stop_s is not None:
        out["push_lost_s"] = max(0.0, t_stop_s - t0)
    return out


def fault_metrics(t: np.ndarray, f_n: np.ndarray, event: FaultEvent, t_stop_s: float | None,
                  f_ref: np.ndarray | None = None) -> dict[str, Any]:
    """What a fault cost in push force, and the time to recover or to fail.

    Args:
        t: (n,) control-step times of the log [s].
        f_n: (n,) true push force [N].
        event: the fault.
        t_stop_s: when the run stopped on a terminal outcome [s], or None.
        f_ref: (n,) the push force of the same run without the fault on the same times [N]
            (the fault matrix gives it); None: the mean over :data:`BEFORE_S` before the start
            stands for it (right for a fault during a steady hold).

    Returns:
        What a reader needs first (issue 24): ``f_kept_N`` (the mean push force from the start
        while the vehicle flies, to a terminal stop or the run's end; None where the reference
        never pushes), ``f_kept_frac`` (over the reference's mean on the same span), ``push_lost_s``
        (from the start to the first time from which the force stays below
        :data:`LOST_FRACTION` of the reference while it pushes, for :data:`RECOVER_HOLD_S` or
        to the end or stop; None: the push was kept) and ``vehicle_lost_s`` (from the start to
        a terminal stop, or None; the same as ``fail_s``); then
        ``f_before_N`` (mean over :data:`BEFORE_S` before the start), ``f_lost_N`` (largest
        shortfall against the reference from the start on, both as :data:`SMOOTH_S`
        means; the run's end counts as 0 N after a
        terminal stop), ``recover_s`` (from the start to the first time from which the force
        stays within :data:`RECOVER_FRACTION` of the reference wherever the reference pushes
        with at least :data:`PUSHING_N`, for at least :data:`RECOVER_HOLD_S` of pushing; 0 if it
        never left; None if it never came back) and ``fail_s`` (from the start to a
        terminal stop, or None). Force figures are None where the vehicle was not pushing
        (``f_before_N`` below 0.5 N and no reference).
    """
    t0 = event.t_start_s
    before = (t >= t0 - BEFORE_S) & (t < t0)
    after = t >= t0
    fail = None if t_stop_s is None else max(0.0, t_stop_s - t0)
    out: dict[str, Any] = {"f_kept_N": None, "f_kept_frac": None, "push_lost_s": None,
                           "vehicle_lost_s": fail, "f_before_N": None, "f_lost_N": None,
                           "recover_s": None, "fail_s": fail}
    if before.any():
        out["f_before_N"] = float(np.mean(f_n[before]))
    if f_ref is None:
        if out["f_before_N"] is None or out["f_before_N"] < 0.5:
            return out
        ref = np.full(int(after.sum()), out["f_before_N"])
    else:
        ref = np.asarray(f_ref)[after]
    fa, ta = _smooth(f_n, t, SMOOTH_S)[after], t[after]
    if fa.size == 0:
        return out
    if f_ref is not None:  # the fault-free run's impacts are transients, not a push to lose
        ref = _smooth(np.asarray(f_ref), t, SMOOTH_S)[after]
    short = ref - fa
    out["f_lost_N"] = float(max(np.max(short), np.max(ref) if t_stop_s is not None else 0.0))
    pushing = ref >= PUSHING_N
    dt = float(np.median(np.diff(ta))) if ta.size > 1 else 0.0
    if pushing.any():
        out.update(_kept_and_lost(fa, ref, ta, pushing, t0, t_stop_s, dt))
    if t_stop_s is not None:
        return out
    # recovery is judged while the reference pushes (two idle vehicles agree on nothing)
    if not pushing.any():
        return out
    ok = np.abs(fa - ref) <= RECOVER_FRACTION * np.abs(ref)
    bad = pushing & ~ok
    if not bad.any():
        out["recover_s"] = 0.0
        return out
    last_bad = int(np.flatnonzero(bad)[-1])
    later = pushing[last_bad + 1:]
    if later.sum() * dt >= RECOVER_HOLD_S:
        out["recover_s"] = float(ta[last_bad + 1 + int(np.argmax(later))] - t0)
    return out


class FaultInjector:
    """Applies a vehicle's scheduled faults at control-period boundaries (module docstring).

    Args:
        veh: the packed vehicle (:class:`comshift.sim.run.Vehicle`), before its first step.
    """

    def __init__(self, veh: Any) -> None:
        self.veh = veh
        self.rate = float(veh.rate)
        self.events = schedule(veh.setup.scenario)
        self.spans = [_steps(e, self.rate) for e in self.events]
        self.plant = veh.plant  # MujocoPlant, or None on the reference plant
        row = veh.row
        self.sc = row[lp.V_SC:lp.V_SS]
        self.ls = row[lp.V.ls:lp.V.ls + lp.VN.ls]
        if self.plant is None:
            self.pc = row[lp.V.pc:lp.V.pc + lp.VN.pc]
            self._pc0 = self.pc.copy()
        else:
            m = self.plant.model
            self.mc = row[lp.V.mc:lp.V.mc + lp.VN.mc]
            self._mc0 = self.mc.copy()
            self._gear0 = m.actuator_gear[:8].copy()
            self._wall_geom = m.geom("wall").id if veh.setup.scenario.wall.enabled else -1
            from comshift.sim.mujoco_model import tip_names

            names = [n for n in tip_names(4) if _has(m, "geom", n)]
            self._tips = [m.geom(n).id for n in names]  # one carrier, or a patch's four
            if self._wall_geom >= 0:
                self._wall_pos0 = m.geom_pos[self._wall_geom].copy()
                self._wall_type0 = (int(m.geom_contype[self._wall_geom]),
                                    int(m.geom_conaffinity[self._wall_geom]))
                self._fric0 = (float(m.geom_friction[self._wall_geom, 0]),
                               [float(m.geom_friction[g, 0]) for g in self._tips])
            self._frame = m.body("airframe").id
            self._tip_bodies = [m.body(n).id for n in names]
        self._force_active = False

    @property
    def any(self) -> bool:
        """The scenario injects faults."""
        return bool(self.events)

    def active(self, k: int) -> list[FaultEvent]:
        """The faults acting in control step ``k``."""
        return [e for e, (k0, k1) in zip(self.events, self.spans, strict=True) if k0 <= k < k1]

    def stop(self, k0: int, k_end: int) -> int:
        """Where the kernel must stop when asked to run from ``k0`` to ``k_end``."""
        if self._force_active and self.plant is not None:
            return min(k_end, k0 + 1)
        nxt = [k for span in self.spans for k in span if k0 < k < k_end]
        return int(min(nxt, default=k_end))

    def apply(self, k: int) -> None:
        """Set every fault-affected field for control step ``k`` (idempotent)."""
        act = self.active(k)
        self._sensors(act)
        self.ls[lp.LS.tilt_stall] = float(any(e.spec.kind == "tilt_stall" for e in act))
        self.ls[lp.LS.plate_stall] = float(any(e.spec.kind == "plate_stall" for e in act))
        forces = [e.spec for e in act if e.spec.kind == "force"]
        self._force_active = bool(forces)
        if self.plant is None:
            self._reference(act, forces)
        else:
            self._mujoco(act, forces)

    # -------------------------------------------------------------------- per part
    def _sensors(self, act: list[FaultEvent]) -> None:
        kinds = {e.spec.kind for e in act}
        mode = (sn.MOCAP_DROPOUT if "mocap_dropout" in kinds
                else sn.MOCAP_FREEZE if "mocap_freeze" in kinds else sn.MOCAP_OK)
        self.sc[_SC.fault_mocap] = mode
        self.sc[_SC.fault_latency] = sum(float(e.spec.extra_s or 0.0) for e in act
                                         if e.spec.kind == "mocap_latency")
        bias = np.zeros(3)
        for e in act:
            if e.spec.kind == "gyro_bias":
                bias += np.asarray(e.spec.bias_rad_s)
        self.sc[_SC.fault_gyro_bias:_SC.fault_gyro_bias + 3] = bias

    @staticmethod
    def _rotor_scale(act: list[FaultEvent]) -> np.ndarray:
        scale = np.ones(8)
        for e in act:
            if e.spec.kind == "rotor":
                scale[int(e.spec.rotor) - 1] *= e.spec.scale
        return scale

    @staticmethod
    def _wall(act: list[FaultEvent]) -> tuple[bool, float, float | None]:
        """(present, moved away by [m], friction or None)."""
        present, dx, mu = True, 0.0, None
        for e in act:
            if e.spec.kind != "wall":
                continue
            if e.spec.action == "remove":
                present = False
            elif e.spec.action == "move":
                dx += e.spec.dx_m
            else:
                mu = e.spec.friction
        return present, dx, mu

    @staticmethod
    def _sag(act: list[FaultEvent]) -> tuple[float, float, float] | None:
        """(rate [1/s], floor, start [s]) of the latest-starting sag fault, or None."""
        sags = [e for e in act if e.spec.kind == "battery_sag"]
        if not sags:
            return None
        e = max(sags, key=lambda e: e.t_start_s)
        return float(e.spec.per_s), float(e.spec.floor), e.t_start_s

    def _aero(self, row: np.ndarray, row0: np.ndarray, k: int, act: list[FaultEvent]) -> None:
        """The aerodynamic block (battery sag) at offset ``k`` of ``row``."""
        from comshift.model.aero import AERO_CONFIG

        a = AERO_CONFIG.ix
        for name in ("sag_rate", "sag_floor", "sag_t0"):
            row[k + getattr(a, name)] = row0[k + getattr(a, name)]
        sag = self._sag(act)
        if sag is not None:
            row[k + a.sag_rate], row[k + a.sag_floor], row[k + a.sag_t0] = sag

    def _reference(self, act: list[FaultEvent], forces: list[FaultSpec]) -> None:
        pc, pc0 = self.pc, self._pc0
        H0 = pc0[_PC.H:_PC.H + 144].reshape(3, 6, 8)
        pc[_PC.H:_PC.H + 144] = (H0 * self._rotor_scale(act)).ravel()
        present, dx, mu = self._wall(act)
        pc[_PC.has_wall] = pc0[_PC.has_wall] if present else 0.0
        n = pc0[_PC.n_W:_PC.n_W + 3]
        pc[_PC.p_W0:_PC.p_W0 + 3] = pc0[_PC.p_W0:_PC.p_W0 + 3] - dx * n
        pc[_PC.mu] = pc0[_PC.mu] if mu is None else mu
        self._aero(pc, pc0, _PC.aero, act)
        f = np.zeros(3)
        at_tip = 0.0
        for spec in forces:
            f += np.asarray(spec.f_W_N)
            at_tip = 1.0 if spec.at == "tip" else at_tip
        pc[_PC.f_ext_W:_PC.f_ext_W + 3] = f
        pc[_PC.f_ext_at_tip] = at_tip

    def _mujoco(self, act: list[FaultEvent], forces: list[FaultSpec]) -> None:
        from comshift.sim.mujoco_plant import MJ_CONFIG

        m, d = self.plant.model, self.plant.data
        scale = self._rotor_scale(act)
        m.actuator_gear[:8] = self._gear0 * scale[:, None]
        present, dx, mu = self._wall(act)
        if self._wall_geom >= 0:
            ct, ca = self._wall_type0
            m.geom_contype[self._wall_geom] = ct if present else 0
            m.geom_conaffinity[self._wall_geom] = ca if present else 0
            n = self.mc[MJ_CONFIG.ix.n_W:MJ_CONFIG.ix.n_W + 3]
            m.geom_pos[self._wall_geom] = self._wall_pos0 - dx * n
            mu_w, mu_t = self._fric0
            m.geom_friction[self._wall_geom, 0] = mu_w if mu is None else mu
            for g, mu_g in zip(self._tips, mu_t, strict=True):
                m.geom_friction[g, 0] = mu_g if mu is None else mu
        self._aero(self.mc, self._mc0, MJ_CONFIG.ix.aero, act)
        d.xfrc_applied[self._frame] = 0.0
        d.xfrc_applied[self._tip_bodies] = 0.0
        for spec in forces:
            f = np.asarray(spec.f_W_N, dtype=float)
            if spec.at == "tip":  # shared by the foam carriers (the patch's centre)
                d.xfrc_applied[self._tip_bodies, :3] += f / len(self._tip_bodies)
            else:  # at O_B: the force on the airframe's CoM plus the torque of moving it there
                r = d.xpos[self._frame] - d.xipos[self._frame]
                d.xfrc_applied[self._frame, :3] += f
                d.xfrc_applied[self._frame, 3:] += np.cross(r, f)


def record(result: Any, events: list[FaultEvent], rate_hz: float) -> None:
    """Add the faults to a finished run: the log's ``fault_mask`` column, ``summary['faults']``.

    Each summary entry is :meth:`FaultEvent.summary` with :func:`fault_metrics`.
    """
    log, summary = result.log, result.summary
    t = log["t_s"].to_numpy()
    log["fault_mask"] = active_mask(events, t, rate_hz)
    terminal = summary.get("outcome") in {"flipped", "diverged", "non_finite_state",
                                          "physics_warning"}
    t_stop = summary.get("outcome_time_s") if terminal else None
    f_n = log["f_n_N"].to_numpy()
    summary["faults"] = [{**e.summary(), **fault_metrics(t, f_n, e, t_stop)} for e in events]


__all__ = ["FaultEvent", "FaultInjector", "active_mask", "fault_metrics",
           "max_extra_mocap_latency_s", "record", "schedule"]
