"""What a lateral CoM offset does with the paper's K_I,x = 0 (``comshift analyze lateral``).

The plant's CoM sits y_c to the side (``plant.mass.com_y_m``); the controller, as the paper's,
assumes the symmetric vehicle and has no roll integral (K_I,x = 0), so nothing removes the
gravity torque -m g y_c about x_B but a steady roll error. Closed forms (level, small angles):

* the roll error e_R,x = -m g y_c / K_R,x (the law's roll torque -K_R,x e_R,x holds the
  offset's -m g y_c; 4.2 deg at 12 mm with K_R,x = 5 N m/rad);
* in free flight the body levels and the desired roll carries the error: the lateral impedance
  holds the thrust's sideways demand m g |e_R,x| with a steady position error toward the heavy
  side e_y = (m g)^2 y_c / (K_R,x K_y) (8.5 cm per centimetre with K_y = 22 N/m);
* a push approached in free flight (``push``) touches with that error already settled: the
  stuck tip finds the vehicle in equilibrium and takes no sideways force (measured: |f_y| below
  0.01 N), the push inherits the hover's e_y and level body;
* a push whose set point is then moved onto where the tip stuck (``pinned``: the lateral error
  zeroed in contact, as a pilot recentring or a touch before the error has grown): were the
  vehicle unable to turn, the stuck tip would hold the whole tilted thrust, m g sin|e_R,x|
  (1.9 N per centimetre). It turns instead: the sideways thrust yaws it about the stuck tip
  (psi < 0 for y_c > 0), O_B moves sideways by about x_T |psi|, the impedance's demand K_y e_y
  comes back and the push force, turning with the body (desired-angle projection), takes the
  rest. Two static balances hold at any such state and are checked: the roll carries the
  impedance's sideways demand, phi = e_R,x + K_y e_y / (m g), and the forces along y_W on the
  vehicle sum to zero, f_y = m g sin(phi) - f_n sin(psi) (thrust, push along x_B, the tip).

:func:`lateral_effect` measures them by direct simulation: fleets (one compiled loop each) of
steady pushes at each offset, push depth and plate position, both ways, and a free hover at
each offset. Frames: y_c along +y_B [m]; forces on the vehicle in W [N]; angles in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from comshift.errors import ComshiftInputError
from comshift.params import PlatformParams
from comshift.scenarios.schema import Scenario
from comshift.sim.log import LOG

#: Settled window of the hold: its last this many seconds [s].
WINDOW_S = 4.0
#: Most runs of one call.
MAX_RUNS = 2000


def push_scenario(dp_m: float, plate_l_m: float, hold_s: float = 10.0,
                  pin_y_m: float | None = None) -> Scenario:
    """A steady push: approach, hand-over, push at ``dp_m`` held ``hold_s``.

    The plate is at ``plate_l_m`` from the start (the lead screw is self-locking; the paper's
    plate is slow). ``pin_y_m``: then a phase ``pinned`` (16 s, ramp 2 s) moving the set point's
    y to ``pin_y_m`` [m] at the same depth (the ``pinned`` case of the module docstring).
    """
    extra = [] if pin_y_m is None else [
        {"name": "pinned", "duration_s": 16.0, "mode": "interaction", "dp_m": dp_m,
         "position_m": [0.0, pin_y_m, 1.0], "ramp_s": 2.0}]
    return Scenario.model_validate({
        "name": f"lateral-push-dp{dp_m:g}-l{plate_l_m:g}", "seed": 3,
        "wall": {"enabled": True, "x_m": 1.0},
        "initial": {"p_WB_m": [0.0, 0.0, 1.0], "plate_l_m": plate_l_m},
        "phases": [
            {"name": "approach", "duration_s": 6.0, "mode": "navigation",
             "position_m": [0.0, 0.0, 1.0], "dp_m": -0.15, "ramp_s": 4.0},
            {"name": "handover", "duration_s": 2.0, "mode": "interaction"},
            {"name": "hold", "duration_s": hold_s, "mode": "interaction", "dp_m": dp_m,
             "ramp_s": 2.0},
            *extra,
        ]})


def hover_scenario(hold_s: float = 12.0) -> Scenario:
    """Free hover in the interaction law (the paper's free-flight controller), no wall."""
    return Scenario.model_validate({
        "name": "lateral-hover", "seed": 3, "wall": {"enabled": False},
        "initial": {"p_WB_m": [0.0, 0.0, 1.0]},
        "phases": [
            {"name": "hover", "duration_s": 2.0, "mode": "navigation",
             "position_m": [0.0, 0.0, 1.0]},
            {"name": "handover", "duration_s": 1.0, "mode": "interaction"},
            {"name": "hold", "duration_s": hold_s, "mode": "interaction"},
        ]})


@dataclass
class LateralRow:
    """One steady state: the offset, where, and what it does."""

    case: str  # "push", "pinned" or "hover" (module docstring)
    com_y_m: float
    dp_m: float | None  # None: free hover
    plate_l_m: float
    friction: float
    outcome: str
    roll_deg: float  # mean true roll
    yaw_deg: float  # mean true yaw (a turn about the stuck tip)
    e_R_x_deg: float  # mean roll attitude error of the law (e_R, x_B)
    e_R_x_closed_form_deg: float  # -m g y_c / K_R,x (level)
    e_y_m: float  # mean lateral position error p_WB_y - p_WD_y
    e_y_closed_form_m: float  # hover, push: (m g)^2 y_c / (K_R,x K_y), toward the weight; pinned 0
    roll_balance_deg: float  # e_R,x + K_y e_y / (m g), with the measured e_R,x and e_y
    f_n_N: float
    f_y_N: float  # tip force along y_W on the vehicle
    f_y_balance_N: float  # m g sin(phi) - f_n sin(psi), with the measured angles and f_n
    f_y_rigid_N: float  # pinned: m g sin(e_R,x), the tip's force were the body unable to turn
    f_z_N: float  # tip force along z_W on the vehicle
    friction_demand: float  # |f_t| / (mu f_n): share of the friction cone in use
    slip_m: float  # tip (O_B) travel along y_W over the window

    def as_json(self) -> dict[str, Any]:
        """A JSON-ready dict (NaN, e.g. the hover's friction demand, as None)."""
        from comshift.sim.summary import jsonable

        return jsonable(dict(self.__dict__))


def _mean(rows: np.ndarray, name: str, i: int = 0) -> float:
    return float(rows[:, LOG.slice(name)][:, i].mean())


def lateral_effect(*, offsets_m: Sequence[float] = (0.0, 0.005, 0.01, 0.02),
                   dps_m: Sequence[float] = (0.2, 0.6, 1.2),
                   plates_m: Sequence[float] = (0.0, 0.18),
                   frictions: Sequence[float] = (0.4,), engine: str = "reference",
                   params_file: str | None = None,
                   say: Callable[[str], None] = lambda s: None) -> list[LateralRow]:
    """Steady pushes and a free hover with the plant's CoM y_c to the side, controller unaware.

    Args:
        offsets_m: plant lateral CoM offsets y_c [m] (``plant.mass.com_y_m``).
        dps_m: push depths at the tip [m].
        plates_m: plate positions [m].
        frictions: tip-wall friction coefficients (both copies).
        engine: ``reference`` or ``mujoco``.
        params_file: the platform (default: bundled).
        say: progress lines.

    Raises:
        ComshiftInputError: more than :data:`MAX_RUNS` runs.
    """
    from comshift.sim.fleet import Fleet
    from comshift.sim.setup import resolve

    if not offsets_m or not dps_m or not plates_m or not frictions:
        raise ComshiftInputError("analyze lateral: every grid needs at least one value")
    n = len(offsets_m) * (2 * len(dps_m) * len(plates_m) * len(frictions) + 1)
    if n > MAX_RUNS:
        raise ComshiftInputError(f"analyze lateral: {n} runs, more than {MAX_RUNS}")
    from comshift.params import load_params

    base = load_params(params_file)
    m, g = base.mass.total_kg, base.gravity_m_s2
    k_r, k_y = base.control.K_R[0], base.control.K_p[1]
    rows: list[LateralRow] = []
    Case = tuple[str, float, float | None, float, float]
    groups: list[tuple[Scenario, list[Case]]] = []
    for dp in dps_m:
        for l in plates_m:
            groups.append((push_scenario(dp, l), [("push", y, dp, l, mu) for y in offsets_m
                                                  for mu in frictions]))
            for y in offsets_m:  # the set point onto the settled free-flight position
                pin = (m * g) ** 2 * y / (k_r * k_y)
                groups.append((push_scenario(dp, l, pin_y_m=pin),
                               [("pinned", y, dp, l, mu) for mu in frictions]))
    groups.append((hover_scenario(), [("hover", y, None, 0.0, frictions[0]) for y in offsets_m]))
    done = 0
    for scn, cases in groups:
        setups = [resolve(scn, engine=engine, params_file=params_file,
                          sets={"plant.mass.com_y_m": y, "params.contact.friction": mu})
                  for _c, y, _dp, _l, mu in cases]
        res = Fleet.from_setups(setups, record=True).run()
        for j, (case, y, dp, l, mu) in enumerate(cases):
            rows.append(_row(res.logs[j], res.outcome[j], setups[j].plant_params, case, y, dp,
                             l, mu))
        done += len(cases)
        say(f"  lateral: {done}/{n} runs")
    return rows


def _row(log: np.ndarray, outcome: str, params: PlatformParams, case: str, y: float,
         dp: float | None, l: float, mu: float) -> LateralRow:
    ok = ~np.isnan(log[:, 0])
    rows = log[ok]
    t = rows[:, LOG.slice("t")][:, 0]
    win = rows[t >= t[-1] - WINDOW_S]
    m, g = params.mass.total_kg, params.gravity_m_s2
    k_r, k_y = params.control.K_R[0], params.control.K_p[1]
    roll_cf = -m * g * y / k_r
    f_n = _mean(win, "f_n")
    fy, fz = _mean(win, "f_C_W", 1), _mean(win, "f_C_W", 2)
    demand = math.hypot(fy, fz) / (mu * f_n) if dp is not None and mu > 0 and f_n > 0 \
        else math.nan
    p_y = win[:, LOG.slice("p_WB_W")][:, 1]
    e_y_cf = -m * g * roll_cf / k_y if case != "pinned" else 0.0
    roll = _mean(win, "rpy_WB", 0)
    yaw = _mean(win, "rpy_WB", 2)
    e_y = float((p_y - win[:, LOG.slice("p_WD_W")][:, 1]).mean())
    e_rx = _mean(win, "e_R", 0)
    return LateralRow(
        case=case, com_y_m=y, dp_m=dp, plate_l_m=l, friction=mu, outcome=outcome,
        roll_deg=math.degrees(roll), yaw_deg=math.degrees(yaw),
        e_R_x_deg=math.degrees(e_rx),
        e_R_x_closed_form_deg=math.degrees(roll_cf),
        e_y_m=e_y, e_y_closed_form_m=e_y_cf,
        roll_balance_deg=math.degrees(e_rx + k_y * e_y / (m * g)),
        f_n_N=f_n, f_y_N=fy, f_y_balance_N=m * g * math.sin(roll) - f_n * math.sin(yaw),
        f_y_rigid_N=m * g * math.sin(roll_cf) if case == "pinned" else 0.0, f_z_N=fz,
        friction_demand=demand,
        slip_m=float(p_y.max() - p_y.min()))
