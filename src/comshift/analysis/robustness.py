"""Nonlinear robustness of a steady push by direct batched simulation (issue 24, item 2).

The linearised push (:mod:`comshift.analysis.stability`) is a statement about infinitesimal
disturbances: with the tip held by friction it finds no force threshold, because in the linear
model the stuck tip never slides. A finite sideways disturbance can slide it: this module
measures the largest one a steady push survives, by simulating it.

For a steady push (depth dp, plate l, friction mu) on the reference plant, every vehicle of one
fleet (:class:`comshift.sim.fleet.Fleet`, one compiled loop) settles, then gets one disturbance
of its own size, sideways along y_W at the alignment-frame tip:

* ``impulse`` J [N s]: an instantaneous change of the rigid body's momentum, as a blow at the
  tip: Delta v_W = J e_y / m and Delta w_B = I^-1 (p_BT x R_WB^T J e_y) (no contact force acts
  during it; the foam's spring and friction then answer);
* ``step`` F [N] for ``duration_s``: an external force at the tip (the plant's injected-force
  channel, as the ``force`` fault at the tip), then nothing.

The push *survives* when, ``after_s`` later, the run has not failed (flipped, diverged), the tip
touches the wall, the push force is within 20 % of its value before the disturbance and the
body has moved along the wall less than ``slide_tol_m``. The margin is the largest size of the
grid below which every size survives; a margin is "none" when the smallest size already fails
and "beyond the grid" when the largest survives (words and their own JSON fields, never a
number standing for them).

Approximations: the reference plant only (the MuJoCo fleet's state lives in ``mujoco.batch``);
the impulse changes the body's velocities only (rotor speeds, tilt, plate and the contact's
anchors are left as they are).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.errors import ComshiftInputError
from comshift.model.inertia import inertia_diag
from comshift.model.rotations import quat_to_R
from comshift.sim.state import TRUTH

KINDS = ("impulse", "step")
#: Default grids of disturbance sizes: impulses [N s] and force steps [N].
IMPULSES_N_S = (0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 5.0)
STEPS_N = (0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0)
#: Most vehicles of one call.
MAX_RUNS = 5000


@dataclass
class MarginRow:
    """One steady push and its margin for one kind of disturbance."""

    kind: str
    dp_m: float
    plate_l_m: float
    friction: float
    f_push_N: float  # settled push force before the disturbance
    margin: float | None  # largest surviving size with every smaller one surviving
    margin_text: str  # "0.75 N s", "none survives", "beyond the grid (>= 5 N s)"
    none_survives: bool
    beyond_grid: bool
    sizes: list[float]
    survived: list[bool]
    slide_m: list[float]
    unit: str

    def as_json(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite values as None)."""
        from comshift.sim.summary import jsonable

        return jsonable(dict(self.__dict__))


def _margin(sizes: Sequence[float], ok: Sequence[bool], unit: str
            ) -> tuple[float | None, str, bool, bool]:
    n = next((i for i, s in enumerate(ok) if not s), len(ok))
    if n == 0:
        return None, f"none survives (fails at {sizes[0]:g} {unit})", True, False
    if n == len(ok):
        return sizes[-1], f"beyond the grid (>= {sizes[-1]:g} {unit})", False, True
    return sizes[n - 1], f"{sizes[n - 1]:g} {unit} (fails at {sizes[n]:g})", False, False


def margins(*, kinds: Sequence[str] = KINDS, frictions: Sequence[float] = (0.05, 0.2, 0.4, 1.0),
            dps_m: Sequence[float] = (0.6, 1.2), plates_m: Sequence[float] = (0.0, 0.18),
            impulses_n_s: Sequence[float] = IMPULSES_N_S, steps_n: Sequence[float] = STEPS_N,
            duration_s: float = 0.3, settle_s: float = 6.0, after_s: float = 4.0,
            slide_tol_m: float = 0.05, params_file: str | None = None,
            sets: dict[str, Any] | None = None,
            say: Callable[[str], None] = lambda s: None) -> list[MarginRow]:
    """The largest sideways impulse and force step each steady push survives.

    Args:
        kinds: ``impulse`` and/or ``step``.
        frictions: tip-wall friction coefficients.
        dps_m: push depths at the tip [m].
        plates_m: plate positions [m].
        impulses_n_s: increasing impulse sizes [N s].
        steps_n: increasing force-step sizes [N].
        duration_s: how long a force step lasts [s].
        settle_s: the push's settling time before the disturbance [s].
        after_s: how long after the disturbance the survival is judged [s].
        slide_tol_m: largest travel of the body along the wall that still counts as held [m].
        params_file: the platform (default: bundled).
        sets: more ``resolve`` overrides (both plant and controller keys).
        say: progress lines.

    Raises:
        ComshiftInputError: an unknown kind, unsorted or non-positive sizes, too many runs.
    """
    from comshift.analysis.lateral import push_scenario
    from comshift.sim import loop as lp
    from comshift.sim.fleet import Fleet
    from comshift.sim.reference import BODY, PLANT_CONFIG, PLANT_STATE
    from comshift.sim.setup import resolve

    for k in kinds:
        if k not in KINDS:
            raise ComshiftInputError(f"margins: kind '{k}': choose among {', '.join(KINDS)}")
    grids = {"impulse": tuple(impulses_n_s), "step": tuple(steps_n)}
    for k in kinds:
        g = grids[k]
        if not g or any(not (math.isfinite(x) and x > 0) for x in g) or list(g) != sorted(g):
            raise ComshiftInputError(f"margins: the {k} sizes must be positive and increasing")
    n = sum(len(grids[k]) for k in kinds) * len(frictions) * len(dps_m) * len(plates_m)
    if n > MAX_RUNS:
        raise ComshiftInputError(f"margins: {n} runs, more than {MAX_RUNS}")
    V, VN = lp.V, lp.VN
    SX, BX, PC = PLANT_STATE.ix, BODY.ix, PLANT_CONFIG.ix
    rows: list[MarginRow] = []
    done = 0
    for dp in dps_m:
        for l in plates_m:
            hold = settle_s + duration_s + after_s
            scn = push_scenario(dp, l, hold_s=hold)
            cases = [(k, mu, s) for k in kinds for mu in frictions for s in grids[k]]
            setups = [resolve(scn, engine="reference", params_file=params_file,
                              sets={**(sets or {}), "params.contact.friction": mu})
                      for _k, mu, _s in cases]
            fleet = Fleet.from_setups(setups)
            rate = fleet.ctrl_rate
            t_kick = sum(p.duration_s for p in scn.phases[:2]) + settle_s
            k_kick = round(t_kick * rate)
            fleet.run(max_steps=k_kick)
            tr = fleet.vehs[:, V.tr:V.tr + VN.tr]
            f_pre = tr[:, TRUTH.ix.f_n].copy()
            y_pre = tr[:, TRUTH.ix.p_WB + 1].copy()
            pp = setups[0].plant_params
            m = pp.mass.total_kg
            I = inertia_diag(l, pp)
            p_BT = np.array([pp.tip_x_m, 0.0, pp.vertical.tip_z_m])
            for i, (k, _mu, s) in enumerate(cases):
                if k == "impulse":
                    ps = fleet.vehs[i, V.ps:V.ps + VN.ps]
                    x = ps[SX.x:SX.x + BODY.size]
                    R = quat_to_R(x[BX.q_WB:BX.q_WB + 4])
                    J_W = np.array([0.0, s, 0.0])
                    J_B = R.T @ J_W
                    x[BX.v_WB_B:BX.v_WB_B + 3] += J_B / m
                    x[BX.w_WB_B:BX.w_WB_B + 3] += np.cross(p_BT, J_B) / I
                else:
                    pc = fleet.vehs[i, V.pc:V.pc + VN.pc]
                    pc[PC.f_ext_W + 1] = s
                    pc[PC.f_ext_at_tip] = 1.0
            fleet.run(max_steps=k_kick + round(duration_s * rate))
            for i, (k, _mu, _s) in enumerate(cases):
                if k == "step":
                    pc = fleet.vehs[i, V.pc:V.pc + VN.pc]
                    pc[PC.f_ext_W + 1] = 0.0
            res = fleet.run()
            tr = fleet.vehs[:, V.tr:V.tr + VN.tr]
            ok, slide = [], []
            for i in range(len(cases)):
                y_end = tr[i, TRUTH.ix.p_WB + 1]
                d = abs(y_end - y_pre[i])
                slide.append(float(d))
                ok.append(bool(res.outcome[i] not in ("diverged", "flipped", "non_finite_state")
                               and tr[i, TRUTH.ix.in_contact] != 0.0
                               and abs(tr[i, TRUTH.ix.f_n] - f_pre[i]) <= 0.2 * f_pre[i]
                               and d <= slide_tol_m))
            done += len(cases)
            say(f"  margins: {done}/{n} runs")
            for k in kinds:
                unit = "N s" if k == "impulse" else "N"
                for mu in frictions:
                    idx = [i for i, c in enumerate(cases) if c[0] == k and c[1] == mu]
                    sizes = [cases[i][2] for i in idx]
                    surv = [ok[i] for i in idx]
                    mg, text, none, beyond = _margin(sizes, surv, unit)
                    rows.append(MarginRow(
                        kind=k, dp_m=dp, plate_l_m=l, friction=mu,
                        f_push_N=float(np.mean(f_pre[idx])), margin=mg, margin_text=text,
                        none_survives=none, beyond_grid=beyond, sizes=sizes, survived=surv,
                        slide_m=[slide[i] for i in idx], unit=unit))
    return rows
