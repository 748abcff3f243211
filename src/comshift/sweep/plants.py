"""Where the two plants disagree (``comshift analyze plants``; issue 24, item 7).

The same steady push, on the reference plant and on MuJoCo, over a grid of push depths dp
(hence the commanded force), plate positions l, tip-wall friction coefficients mu, pitch
references theta* and per-rotor thrust limits T_max: per engine the steady push force, the
project's verdict (:func:`comshift.sweep.verdict.verdict`: ``stable``, ``saturating``,
``creeping``, ``saturated``, ``flipped``, ...) and the tip's slip along the wall, and the
differences.

The push (:func:`push_scenario`): approach in free flight, hand-over, then the push at dp held
``hold_s`` with the plate at l from the start (the lead screw is self-locking). **The pitch
condition** is the phase's pitch reference theta* (``pitch_deg``; positive: nose down, z_B
toward the wall, R_WB = Rz Ry Rx), reached over the push's ramp. In INTERACTION the law enters
it before the force geometry: the impedance force F_W* is unchanged and the tilt and the rotor
thrusts realise it in the pitched frame. The law asks nothing of the wall's friction, the
geometry does: the body turns about the stuck tip, O_B rises by up to x_T sin theta, and the
vertical impedance's pull K_z e_z is carried by the tip as friction (the lean of issue 24's
PPO loophole: dp 2 m, plate 0, 12.8 deg). With the rotors at their limit (the thrust-limit
axis, ``thrust_max``: the learner's draws were 6-9 N) the pitched body's thrust also turns
toward the wall, past the level static envelope.

Columns per engine (``ref_``, ``mj_``; frames: the wall's normal -x_W, forces on the vehicle in
W): ``f_steady_N`` the mean normal force over the settled window (the hold's second half),
``verdict``, ``slip_mm`` the tip's largest excursion along the wall from the end of the ramp
(:func:`comshift.sim.summary.creep_stats`), ``pitch_deg`` the mean true pitch over the window,
``friction_share`` |f_t| / f_n there (the share of the normal force the wall's friction
carries; 0 for a level push on a frictionless model), ``f_z_N`` the wall's vertical force on
the vehicle (> 0: the wall holds the vehicle up), ``e_z_m`` O_B's height above the set point,
``saturated_fraction``, ``impact_peak_N`` (the first contact's peak) and the steady phase's
``pitch_drift_deg`` and ``yaw_drift_deg`` (what the verdict's ``creeping`` looks at).
Beside them ``f_static_N`` = K_x dp / (1 + K_x / k), the level, frictionless static push
(:func:`comshift.model.push.static_push_force_n`), and the differences ``df_N`` = mj - ref,
``dslip_mm`` and ``agree`` (same verdict).
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from comshift.errors import ComshiftInputError
from comshift.scenarios.schema import Scenario

ENGINES = ("reference", "mujoco")
#: Column prefix per engine.
PREFIX = {"reference": "ref", "mujoco": "mj"}
#: The steady phase's name.
PHASE = "hold"
#: Most pushes of one call (each runs on both engines).
MAX_PUSHES = 2000
#: Default grid: push depths [m], plates [m], frictions [-], pitch references [deg].
DPS_M = (0.6, 1.2, 2.0)
PLATES_M = (0.0, 0.18)
FRICTIONS = (0.2, 0.8)
PITCHES_DEG = (0.0, 13.0)


def push_scenario(dp_m: float, plate_l_m: float, pitch_deg: float = 0.0,
                  hold_s: float = 12.0) -> Scenario:
    """A steady push at depth ``dp_m`` [m] with the plate at ``plate_l_m`` [m].

    Approach in NAVIGATION (6 s, the tip 0.15 m short of the wall at x = 1 m), hand-over (2 s),
    then the push (INTERACTION) at ``dp_m`` with the pitch reference ``pitch_deg`` [deg], both
    ramped over 2 s, held ``hold_s`` [s]; its statistics window is its second half.
    """
    return Scenario.model_validate({
        "name": f"plants-dp{dp_m:g}-l{plate_l_m:g}-p{pitch_deg:g}", "seed": 3,
        "wall": {"enabled": True, "x_m": 1.0},
        "initial": {"p_WB_m": [0.0, 0.0, 1.0], "plate_l_m": plate_l_m},
        "phases": [
            {"name": "approach", "duration_s": 6.0, "mode": "navigation",
             "position_m": [0.0, 0.0, 1.0], "dp_m": -0.15, "ramp_s": 4.0},
            {"name": "handover", "duration_s": 2.0, "mode": "interaction"},
            {"name": PHASE, "duration_s": hold_s, "mode": "interaction", "dp_m": dp_m,
             "pitch_deg": pitch_deg, "ramp_s": 2.0, "settle_s": hold_s / 2.0},
        ]})


@dataclass(frozen=True)
class Push:
    """One grid point of steady push.

    Depth dp at the tip [m], plate l [m], friction mu [-], pitch reference theta* [deg] and
    per-rotor thrust limit T_max [N] (None: the platform's).
    """

    dp_m: float
    plate_l_m: float
    friction: float
    pitch_deg: float
    thrust_max_n: float | None = None

    def sets(self) -> dict[str, Any]:
        """The ``resolve`` overrides of this push (both plant and controller copies)."""
        out: dict[str, Any] = {"params.contact.friction": self.friction}
        if self.thrust_max_n is not None:
            out["thrust_max"] = self.thrust_max_n
        return out


@dataclass
class EngineResult:
    """One push on one engine: outcome, verdict and the steady figures (module docstring)."""

    outcome: str
    verdict: str
    f_steady_N: float
    f_std_N: float
    slip_mm: float
    pitch_deg: float
    friction_share: float
    f_z_N: float
    e_z_m: float
    saturated_fraction: float
    impact_peak_N: float
    pitch_drift_deg: float
    yaw_drift_deg: float


@dataclass
class PlantRow:
    """One push on both engines and their differences (module docstring's columns)."""

    push: Push
    f_static_N: float
    by_engine: dict[str, EngineResult] = field(default_factory=dict)

    def flat(self) -> dict[str, Any]:
        """One flat row: the push, ``f_static_N``, ``<ref|mj>_<field>`` and the differences."""
        p = self.push
        row: dict[str, Any] = {"dp_m": p.dp_m, "plate_l_m": p.plate_l_m, "friction": p.friction,
                               "pitch_ref_deg": p.pitch_deg, "thrust_max_n": p.thrust_max_n,
                               "f_static_N": self.f_static_N}
        for eng, r in self.by_engine.items():
            for k, v in r.__dict__.items():
                row[f"{PREFIX[eng]}_{k}"] = v
        if len(self.by_engine) == 2:
            ref, mj = self.by_engine["reference"], self.by_engine["mujoco"]
            row["df_N"] = mj.f_steady_N - ref.f_steady_N
            row["dslip_mm"] = mj.slip_mm - ref.slip_mm
            row["agree"] = ref.verdict == mj.verdict
        return row


#: The columns of :meth:`PlantRow.flat` for both engines, in table order.
COLUMNS = ("dp_m", "plate_l_m", "friction", "pitch_ref_deg", "thrust_max_n", "f_static_N",
           *(f"{PREFIX[e]}_{k}" for e in ENGINES for k in EngineResult.__dataclass_fields__),
           "df_N", "dslip_mm", "agree")


def grid(dps_m: Sequence[float] = DPS_M, plates_m: Sequence[float] = PLATES_M,
         frictions: Sequence[float] = FRICTIONS, pitches_deg: Sequence[float] = PITCHES_DEG,
         thrusts_max_n: Sequence[float | None] = (None,)) -> list[Push]:
    """The cartesian product of the axes as :class:`Push` (dp slowest, thrust fastest)."""
    return [Push(*c) for c in itertools.product(dps_m, plates_m, frictions, pitches_deg,
                                                thrusts_max_n)]


def _window_figures(df: Any, t0: float, t1: float) -> tuple[float, float, float, float]:
    """Means over [t0, t1) of a log: pitch [deg], |f_t| / f_n [-], f_z [N], e_z [m].

    f_t is the contact force's part in the wall's plane (y_W, z_W: the wall faces -x_W in
    :func:`push_scenario`; the share is NaN where the tip never touched in the window); f_z its
    vertical part (> 0: the wall holds the vehicle up); e_z = z of O_B minus the set point's
    (the vertical impedance then pulls with -K_z e_z).
    """
    t = df.t_s.to_numpy()
    win = df[(t >= t0) & (t < t1)]
    if len(win) == 0:
        return math.nan, math.nan, math.nan, math.nan
    pitch = math.degrees(float(win.rpy_WB_pitch_rad.mean()))
    fy, fz = win.f_C_W_y_N.to_numpy(), win.f_C_W_z_N.to_numpy()
    fn = win.f_n_N.to_numpy()
    on = fn > 0
    share = float(np.mean(np.hypot(fy[on], fz[on]) / fn[on])) if on.any() else math.nan
    e_z = float((win.p_WB_W_z_m - win.p_WD_W_z_m).mean())
    return pitch, share, float(fz.mean()), e_z


def engine_result(log: np.ndarray, outcome: str, t_event: float, setup: Any) -> EngineResult:
    """The figures of one fleet vehicle's log (``(n_ctrl, LOG.size)``, NaN-padded rows).

    The verdict is the sweeps' (:func:`comshift.sweep.verdict.verdict` on the run's summary,
    steady phase :data:`PHASE`), so it means here what it means in a sweep.
    """
    from comshift.sim.log import frame
    from comshift.sim.outcomes import Outcome
    from comshift.sim.phases import plan_phases
    from comshift.sim.pool import flatten_summary
    from comshift.sim.summary import summarize
    from comshift.sweep.verdict import verdict

    rows = int(np.count_nonzero(~np.isnan(log[:, 0])))
    df = frame(log[:rows])
    plans = plan_phases(setup.scenario, setup.plant_params.tip_x_m)
    oc = Outcome(outcome)
    summary = summarize(df, plans, setup, outcome=oc, detail="",
                        t_event=None if oc is Outcome.COMPLETE else float(t_event),
                        wall_time_s=0.0, sim_time_s=rows * float(df.t_s.diff().median()))
    flat = flatten_summary(summary)
    ph = next(p for p in summary["phases"] if p["name"] == PHASE)
    pitch, share, f_z, e_z = _window_figures(df, ph["stats_from_s"], ph["t_end_s"])

    def num(v: Any) -> float:
        return math.nan if v is None else float(v)

    return EngineResult(
        outcome=outcome, verdict=verdict(flat, PHASE), f_steady_N=num(ph["f_contact_mean_N"]),
        f_std_N=num(ph["f_contact_std_N"]), slip_mm=1e3 * num(ph.get("tip_slip_m")),
        pitch_deg=pitch, friction_share=share, f_z_N=f_z, e_z_m=e_z,
        saturated_fraction=num(ph["saturated_fraction"]),
        impact_peak_N=num(flat.get("impact.peak_force_N")),
        pitch_drift_deg=math.degrees(num(ph.get("pitch_drift_rad"))),
        yaw_drift_deg=math.degrees(num(ph.get("yaw_drift_rad"))))


def compare(pushes: Sequence[Push], *, engines: Sequence[str] = ENGINES, hold_s: float = 12.0,
            params_file: str | None = None, chunk: int = 24,
            mujoco_friction: tuple[str, float] = ("pyramidal", 1.0),
            say: Callable[[str], None] = lambda s: None) -> tuple[list[PlantRow], float]:
    """Every push on every engine, batched.

    One fleet (one compiled loop; ``mujoco.batch`` on MuJoCo) per scenario (dp, l, theta*) and
    chunk of ``chunk`` vehicles; the friction and the thrust limit vary within a fleet.

    Args:
        pushes: the grid (:func:`grid`).
        engines: a subset of :data:`ENGINES`.
        hold_s: the push's hold [s] (its second half is the statistics window).
        params_file: the platform (default: bundled).
        chunk: most vehicles of one fleet (memory: about 10 MB each, recorded).
        mujoco_friction: MuJoCo's friction cone and impratio
            (:func:`comshift.sim.mujoco_model.friction_options`; MuJoCo's defaults).
        say: progress lines.

    Returns:
        (one :class:`PlantRow` per push, in ``pushes``' order; the wall time [s]).

    Raises:
        ComshiftInputError: no push, too many, an unknown engine, a push that cannot be set up.
    """
    import contextlib

    from comshift.model.push import push_stiffnesses, static_push_force_n
    from comshift.sim.fleet import Fleet
    from comshift.sim.mujoco_model import check_friction_options, friction_options
    from comshift.sim.setup import resolve

    if not pushes:
        raise ComshiftInputError("analyze plants: the grid is empty")
    if len(pushes) > MAX_PUSHES:
        raise ComshiftInputError(f"analyze plants: {len(pushes)} pushes, more than {MAX_PUSHES}")
    bad = [e for e in engines if e not in ENGINES]
    if bad or not engines:
        raise ComshiftInputError(f"analyze plants: engine {bad}: choose among "
                                 f"{', '.join(ENGINES)}")
    check_friction_options(*mujoco_friction)
    t_start = time.perf_counter()
    rows = [PlantRow(p, math.nan) for p in pushes]
    groups: dict[tuple[float, float, float], list[int]] = {}
    for i, p in enumerate(pushes):
        groups.setdefault((p.dp_m, p.plate_l_m, p.pitch_deg), []).append(i)
    total, done = len(pushes) * len(engines), 0
    for eng in engines:
        for (dp, l, pitch), idx in groups.items():
            scn = push_scenario(dp, l, pitch, hold_s)
            for k in range(0, len(idx), chunk):
                part = idx[k:k + chunk]
                with (friction_options(*mujoco_friction) if eng == "mujoco"
                      else contextlib.nullcontext()):
                    setups = [resolve(scn, engine=eng, params_file=params_file,
                                      sets=pushes[i].sets()) for i in part]
                    res = Fleet.from_setups(setups, record=True).run()
                for j, i in enumerate(part):
                    rows[i].by_engine[eng] = engine_result(
                        res.logs[j], res.outcome[j], res.outcome_time_s[j], setups[j])
                    if math.isnan(rows[i].f_static_N):
                        k_x, k_foam = push_stiffnesses(setups[j].controller_params,
                                                       setups[j].plant_params)
                        rows[i].f_static_N = float(static_push_force_n(dp, k_x, k_foam))
                done += len(part)
                say(f"  plants: {done}/{total} runs ({eng})")
    return rows, time.perf_counter() - t_start


def largest_disagreements(rows: Sequence[PlantRow], n: int = 5) -> list[PlantRow]:
    """The ``n`` pushes whose verdicts differ, then the largest |df_N|, first."""
    both = [r for r in rows if len(r.by_engine) == 2]

    def key(r: PlantRow) -> tuple[bool, float]:
        f = r.flat()
        d = f["df_N"]
        return (bool(f["agree"]), -(abs(d) if math.isfinite(d) else math.inf))

    return sorted(both, key=key)[:n]


#: The columns of the text table (the CSV and the JSON carry every column of :data:`COLUMNS`).
TEXT_COLUMNS = ("dp_m", "plate_l_m", "friction", "pitch_ref_deg", "thrust_max_n", "f_static_N",
                "ref_f_steady_N", "mj_f_steady_N", "df_N", "ref_verdict", "mj_verdict",
                "ref_slip_mm", "mj_slip_mm", "ref_pitch_deg", "mj_pitch_deg",
                "ref_friction_share", "mj_friction_share")


def describe(row: PlantRow) -> str:
    """One line naming a push and what each engine made of it."""
    f, p = row.flat(), row.push
    tm = "" if p.thrust_max_n is None else f", T_max {p.thrust_max_n:g} N"
    parts = [f"dp {p.dp_m:g} m, plate {p.plate_l_m:g} m, mu {p.friction:g}, pitch ref "
             f"{p.pitch_deg:g} deg{tm} (static {row.f_static_N:.1f} N):"]
    for eng, r in row.by_engine.items():
        parts.append(f"{eng} {r.f_steady_N:.1f} N {r.verdict}, slip {r.slip_mm:.1f} mm, pitch "
                     f"{r.pitch_deg:.1f} deg, friction {r.friction_share:.2f} f_n;")
    if "df_N" in f:
        parts.append(f"df {f['df_N']:+.1f} N")
    return " ".join(parts)


def as_json(rows: Sequence[PlantRow], wall_time_s: float, *, platform: str,
            engines: Sequence[str], hold_s: float,
            mujoco_friction: tuple[str, float] = ("pyramidal", 1.0)) -> dict[str, Any]:
    """The comparison as a JSON-ready dict (non-finite numbers as None)."""
    from comshift.sim.summary import jsonable

    return jsonable({
        "platform": platform, "engines": list(engines), "hold_s": hold_s,
        "mujoco_friction": {"cone": mujoco_friction[0], "impratio": mujoco_friction[1]},
        "wall_time_s": wall_time_s, "phase": PHASE,
        "pitch_condition": "the push phase's pitch reference theta* [deg], + nose down",
        "f_static": "K_x dp / (1 + K_x / k): level, frictionless static push",
        "rows": [r.flat() for r in rows],
        "largest_disagreements": [describe(r) for r in largest_disagreements(rows)]
        if len(engines) == 2 else []})


def json_text(data: dict[str, Any]) -> str:
    """``data`` as indented JSON text (NaN refused: :func:`as_json` has replaced them)."""
    import json

    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_csv(path: Any, flat_rows: Sequence[dict[str, Any]]) -> None:
    """Write the flat rows (:meth:`PlantRow.flat`) as CSV to ``path``, atomically."""
    import csv

    from comshift.sim.summary import atomic_write

    names = [c for c in COLUMNS if any(c in r for r in flat_rows)]

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=names, extrasaction="ignore")
            w.writeheader()
            w.writerows(flat_rows)

    atomic_write(path, write)
