"""The paper's unknowns, identified from its experiments (``comshift analyze identify``).

The paper gives the mass, the rotor spacing, the inertia and the gains, but not the per-rotor
thrust limit, the lower coaxial rotors' efficiency, the tip-wall friction, how its mass
distribution is asymmetric (it says it is) nor how its offline force estimate relates to the
true push. Its experiments constrain them. This module searches a grid of the unknowns for the
sets consistent with every observation the paper reports, running the paper's experiments on
each set with the batched fleet kernels (:class:`comshift.sim.fleet.Fleet`, one compiled loop
for many vehicles, reference plant by default), and states how each observation constrains each
unknown: by closed forms where one exists (:func:`static_constraints`) and by the grid's
marginals otherwise.

Unknowns (:data:`UNKNOWNS`; the searched copy in brackets: the paper's controller used a
single-rotor thrust model and the symmetric CoM, so the plant's lower-rotor efficiency and
lateral offset are model error it does not know):

* ``rotor.thrust_max_n`` T_max [N] (both copies: the controller's box is the real limit);
* ``rotor.coaxial_efficiency`` eta [-] (plant);
* ``mass.com_y_m`` y_c [m] (plant; the sign only mirrors the motion, so y_c >= 0 is searched);
* ``contact.friction`` mu [-] (both; the controller does not use it);
* the force estimate's map f_paper = g f_est + b [-, N], fitted in closed form (least squares)
  per set over the paper's eight readings, f_est being the stand-coefficient estimate the paper
  used (quasi-static: the rotors' force along the wall normal from their speeds and the tilt,
  through the controller's rotor model; equal to the observer's estimate in a settled push).

Observations (:data:`OBSERVATIONS`), each a pass/fail test on the simulated runs, with the
thresholds of :class:`Criteria` (assumed where the paper gives no number; every one an option):

* ``s1_stable``: Scenario 1's five pushes (13 N at dp 0.6 m, kept while the plate moves to
  0.18 m, then 19 / 23 / 28 N at dp 0.8 / 1.0 / 1.2 m) are stable: no failure, contact kept,
  force std below 10 % of the mean, the allocation saturated below 20 % of the settled time;
* ``s2_low_kept``: Scenario 2's pushes at dp 0.2 and 0.6 m keep contact without a failure
  (the paper reports them with more oscillation, but flown);
* ``s2_top_risky``: Scenario 2's push at dp 0.8 m is risky: a failure, contact lost, the
  allocation saturated at least 20 % of the settled time, a force std of 10 % of the mean, a
  peak 20 % above the settled mean (impulsive), or an attitude error above 10 deg;
* ``s2_oscillates_more``: Scenario 2's force at dp 0.6 m oscillates more than Scenario 1's at
  dp 0.6 m (the same state, plate at 0: only the history differs): its std 50 % and 0.25 N
  above;
* ``forces``: one affine map of the simulated estimate onto the paper's eight readings leaves
  every residual within ``force_tol_n`` (Scenario 2's 20 N, "impulsively generated", against the
  phase's peak, the others against settled means);
* ``free_flight``: the paper's free flight (shortened form) completes with every position step's
  final error within ``free_flight_tol_m`` (the paper's tracking figures are not in its text:
  "promising orientation and position control" is all there is to compare with).

The consistent sets are those passing every observation; :func:`identify` also returns the
largest subsets of observations some set passes, and which observations no set passes.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from comshift.analysis.unknowns import UNKNOWNS
from comshift.errors import ComshiftInputError
from comshift.model.wrench import WrenchMap
from comshift.params import PlatformParams, load_params
from comshift.scenarios import load_scenario
from comshift.scenarios.schema import Scenario
from comshift.sim.log import LOG

#: The paper's push-force readings (Sec. V, figure `reaction`): (scenario, phase, dp [m], force
#: [N], what is compared: the settled mean or the phase's peak).
PAPER_READINGS: tuple[tuple[str, str, float, float, str], ...] = (
    ("s1", "dp_0.6", 0.6, 13.0, "mean"),
    ("s1", "plate_to_0.18", 0.6, 13.0, "mean"),
    ("s1", "dp_0.8", 0.8, 19.0, "mean"),
    ("s1", "dp_1.0", 1.0, 23.0, "mean"),
    ("s1", "dp_1.2", 1.2, 28.0, "mean"),
    ("s2", "dp_0.2", 0.2, 10.0, "mean"),
    ("s2", "dp_0.6", 0.6, 15.0, "mean"),
    ("s2", "dp_0.8", 0.8, 20.0, "peak"),
)

#: The bundled scenarios the experiments run as, and how many of their phases (the retreat and
#: the plate's return are not observed).
SCENARIOS = {"s1": ("scenario1-fast-v1", 7), "s2": ("scenario2-fast-v1", 5),
             "ff": ("freeflight-fast-v1", 10)}

#: Pushing phases of each scenario that ``s1_stable`` and ``s2_low_kept`` test.
S1_PUSHES = ("dp_0.6", "plate_to_0.18", "dp_0.8", "dp_1.0", "dp_1.2")
S2_LOW = ("dp_0.2", "dp_0.6")
S2_TOP = "dp_0.8"
#: Free-flight phases whose final position error ``free_flight`` tests.
FF_STEPS = ("x_step", "y_step", "z_step")

OBSERVATIONS = ("s1_stable", "s2_low_kept", "s2_top_risky", "s2_oscillates_more", "forces",
                "free_flight")
OBSERVATION_TEXT = {
    "s1_stable": "S1: stable at 13 N (dp 0.6 m), while the plate moves to 0.18 m, then 19/23/28 N",
    "s2_low_kept": "S2: 10 N and 15 N (dp 0.2, 0.6 m, plate at 0) flown, contact kept",
    "s2_top_risky": "S2: dp 0.8 m (plate at 0) impulsive 20 N, risky",
    "s2_oscillates_more": "S2 oscillates more than S1 (dp 0.6 m, plate at 0 in both)",
    "forces": "the eight force readings, through one affine map of the estimate",
    "free_flight": "free flight: position and attitude set points tracked",
}


#: Largest grid of one search (runs: three scenarios per set).
MAX_SETS = 5000


@dataclass(frozen=True)
class Criteria:
    """Thresholds of the observations (assumed where the paper gives no number)."""

    force_tol_n: float = 1.5  #: largest residual of the force map [N]
    std_frac: float = 0.10  #: force std over mean above which a push oscillates [-]
    saturated_frac: float = 0.20  #: settled share of saturated allocation that caps the push [-]
    peak_frac: float = 0.20  #: peak above the settled mean that counts as impulsive [-]
    att_err_rad: float = math.radians(10.0)  #: attitude error that counts as risky [rad]
    free_flight_tol_m: float = 0.05  #: final error of a free-flight position step [m]
    more_frac: float = 0.5  #: "more oscillation": S2's force std this much above S1's [-]
    more_n: float = 0.25  #: ... and at least this much [N] (visible in the paper's figure)


@dataclass
class SetResult:
    """One parameter set: its values, its metrics and which observations it passes."""

    values: dict[str, float]
    passes: dict[str, bool]
    metrics: dict[str, Any] = field(default_factory=dict)
    fit: dict[str, Any] = field(default_factory=dict)
    note: str = ""

    @property
    def consistent(self) -> bool:
        """Whether the set passes every observation."""
        return all(self.passes.values())


# ---------------------------------------------------------------------------- scenarios
def scenario(which: str) -> Scenario:
    """The bundled scenario of ``which`` (s1, s2, ff) cut to its observed phases."""
    name, n = SCENARIOS[which]
    scn = load_scenario(name)
    return scn.model_copy(update={"phases": list(scn.phases[:n])})


def phase_windows(scn: Scenario) -> dict[str, tuple[float, float, float]]:
    """Per phase name: (t_start, t_settled, t_end) [s]; settled from ``settle_s`` or half-way."""
    out, t = {}, 0.0
    for ph in scn.phases:
        settle = ph.settle_s if ph.settle_s is not None else 0.5 * ph.duration_s
        out[ph.name] = (t, t + settle, t + ph.duration_s)
        t += ph.duration_s
    return out


# ---------------------------------------------------------------------------- metrics
def _col(rows: np.ndarray, name: str) -> np.ndarray:
    return rows[:, LOG.slice(name)]


def stand_estimate_x_W(rows: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Quasi-static stand-coefficient push estimate (n,) [N] along +x_W (the wall at yaw 0).

    The rotors' force R_WB H(a) Omega^2 from the logged speeds and tilt through the controller's
    rotor model (the paper's thrust-stand coefficients); in a settled push it is the observer's
    estimate of the force the wall takes.

    Args:
        rows: (n, LOG.size) log rows.
        H: (144,) :meth:`~comshift.model.wrench.WrenchMap.packed` of the controller's model.
    """
    lam = _col(rows, "omega") ** 2
    a = _col(rows, "tilt")[:, 0]
    H3 = H.reshape(3, 6, 8)[:, :3, :]  # force rows of H_0, H_s, H_c
    F_B = (np.einsum("rj,nj->nr", H3[0], lam)
           + np.sin(a)[:, None] * np.einsum("rj,nj->nr", H3[1], lam)
           + np.cos(a)[:, None] * np.einsum("rj,nj->nr", H3[2], lam))
    r, p, y = _col(rows, "rpy_WB").T
    # first row of R_WB = Rz(y) Ry(p) Rx(r)
    cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
    R0 = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    return np.einsum("ni,ni->n", R0, F_B)


def phase_metrics(log: np.ndarray, windows: dict[str, tuple[float, float, float]],
                  H: np.ndarray, t_fail: float) -> dict[str, dict[str, float]]:
    """Per phase: force (true mean, std, peak; estimate mean), contact, saturation, attitude.

    Args:
        log: (n_ctrl, LOG.size) one vehicle's log (NaN rows after its stop).
        windows: :func:`phase_windows`.
        H: the controller's packed wrench map (:func:`stand_estimate_x_W`).
        t_fail: time the run stopped on a failure [s] (inf when it did not).
    """
    ok = ~np.isnan(log[:, 0])
    rows = log[ok]
    t = rows[:, LOG.slice("t")][:, 0]
    out = {}
    for name, (t0, ts, t1) in windows.items():
        whole = rows[(t >= t0) & (t < t1)]
        win = rows[(t >= ts) & (t < t1)]
        failed = t_fail < t1
        if len(win) == 0:
            out[name] = {"failed": True}
            continue
        fn = _col(win, "f_n")[:, 0]
        est = stand_estimate_x_W(win, H)
        fmean = float(fn.mean())
        out[name] = {
            "failed": bool(failed),
            "f_mean_N": fmean, "f_std_N": float(fn.std()),
            "f_peak_N": float(_col(whole, "f_n")[:, 0].max()),
            "f_est_mean_N": float(est.mean()),
            "contact_fraction": float(_col(win, "in_contact")[:, 0].mean()),
            "saturated_fraction": float(_col(win, "rotor_saturated")[:, 0].mean()),
            "att_err_max_rad": float(_col(whole, "att_err")[:, 0].max()),
            "roll_mean_rad": float(_col(win, "rpy_WB")[:, 0].mean()),
            "pos_err_final_m": float(np.linalg.norm(_col(win, "p_WB_W")[-1]
                                                    - _col(win, "p_WD_W")[-1])),
        }
    return out


# ---------------------------------------------------------------------------- observations
def push_stable(m: dict[str, float], c: Criteria) -> bool:
    """A settled push that holds: no failure, contact kept, small force std, little saturation."""
    return bool(not m.get("failed", True) and m["contact_fraction"] >= 0.999
                and m["f_std_N"] < c.std_frac * max(m["f_mean_N"], 1e-9)
                and m["saturated_fraction"] < c.saturated_frac)


def push_risky(m: dict[str, float], c: Criteria) -> bool:
    """A push the paper would call risky (see the module docstring)."""
    if m.get("failed", True):
        return True
    return bool(m["contact_fraction"] < 0.999 or m["saturated_fraction"] >= c.saturated_frac
                or m["f_std_N"] >= c.std_frac * max(m["f_mean_N"], 1e-9)
                or m["f_peak_N"] >= (1.0 + c.peak_frac) * m["f_mean_N"]
                or m["att_err_max_rad"] >= c.att_err_rad)


def fit_force_map(sim: Sequence[float], paper: Sequence[float]) -> dict[str, Any]:
    """Least-squares f_paper = g f_sim + b over the readings; residuals [N].

    Args:
        sim: the simulated estimates, one per reading [N] (NaN where the run had stopped).
        paper: the paper's readings [N].
    """
    x, y = np.asarray(sim, dtype=float), np.asarray(paper, dtype=float)
    if not np.all(np.isfinite(x)):
        return {"gain": None, "offset_N": None, "residuals_N": None, "max_abs_residual_N": None}
    A = np.c_[x, np.ones_like(x)]
    (g, b), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ (g, b)
    return {"gain": float(g), "offset_N": float(b), "residuals_N": [float(r) for r in res],
            "max_abs_residual_N": float(np.abs(res).max())}


def judge(metrics: dict[str, dict[str, dict[str, float]]], c: Criteria,
          ) -> tuple[dict[str, bool], dict[str, Any]]:
    """Pass/fail of every observation for one set, and its force map.

    Args:
        metrics: {"s1" | "s2" | "ff": :func:`phase_metrics`}.
        c: the thresholds.
    """
    s1, s2, ff = metrics["s1"], metrics["s2"], metrics["ff"]
    sim = []
    for scn, phase, _dp, _f, what in PAPER_READINGS:
        m = metrics[scn].get(phase, {})
        if m.get("failed", True) and "f_est_mean_N" not in m:
            sim.append(math.nan)
            continue
        if what == "peak":  # the true peak, scaled as the estimate reads the settled force
            scale = m["f_est_mean_N"] / m["f_mean_N"] if m["f_mean_N"] > 0 else 1.0
            sim.append(m["f_peak_N"] * scale)
        else:
            sim.append(m["f_est_mean_N"])
    fit = fit_force_map(sim, [r[3] for r in PAPER_READINGS])
    fit["sim_N"] = sim
    passes = {
        "s1_stable": all(push_stable(s1[p], c) for p in S1_PUSHES if p in s1),
        "s2_low_kept": all(not s2[p].get("failed", True) and s2[p]["contact_fraction"] >= 0.999
                           for p in S2_LOW),
        "s2_top_risky": push_risky(s2[S2_TOP], c),
        "s2_oscillates_more": bool(
            not s2["dp_0.6"].get("failed", True) and not s1["dp_0.6"].get("failed", True)
            and s2["dp_0.6"]["f_std_N"] >= (1.0 + c.more_frac) * s1["dp_0.6"]["f_std_N"]
            and s2["dp_0.6"]["f_std_N"] - s1["dp_0.6"]["f_std_N"] >= c.more_n),
        "forces": fit["max_abs_residual_N"] is not None
        and fit["max_abs_residual_N"] <= c.force_tol_n,
        "free_flight": all(not ff[p].get("failed", True)
                           and ff[p]["pos_err_final_m"] <= c.free_flight_tol_m
                           for p in FF_STEPS),
    }
    return passes, fit


# ---------------------------------------------------------------------------- closed forms
def static_constraints(params: PlatformParams, plate_s1_m: float = 0.18) -> list[dict[str, Any]]:
    """What the level, frictionless statics say each observation requires of T_max and eta.

    The back rotors carry the push F and the vertical share f_g = m g (1 - d / L) / 2 (eq.
    `force_com`, erratum 2). The controller, unaware of eta, commands the model thrust
    sqrt(F^2 + (f_g / c)^2) / 4 per back rotor, c = (1 + eta) / 2 (its altitude loop raises
    the vertical demand until the weaker pairs hold m g; along the wall normal nothing corrects
    the push, F = K_x dp); that is what saturates against k_t Omega_max^2 = T_max. S1's hold at
    dp 1.2 m (l = 0.18 m) needs T_max at least its demand; S2's saturation at dp 0.8 m (l = 0)
    would need T_max below its demand. Returns one row per eta: both demands and whether any
    T_max satisfies both (it cannot: f_g falls by m g (m_S / m) l / (2 L) as the plate moves,
    while F rises from K_x 0.8 to K_x 1.2).
    """
    m, g = params.mass.total_kg, params.gravity_m_s2
    L, K = params.geometry.arm_x_m, params.control.K_p[0]
    out = []
    for eta in (1.0, 0.85, 0.7):
        c = 0.5 * (1.0 + eta)

        def per_rotor(F: float, l: float, c: float = c) -> float:
            # the controller's model thrust per back rotor, against its box k_t Omega_max^2
            d = params.com_ratio * l
            return math.hypot(F, 0.5 * m * g * (1.0 - d / L) / c) / 4.0

        s1 = per_rotor(K * 1.2, plate_s1_m)
        s2 = per_rotor(K * 0.8, 0.0)
        out.append({"coaxial_efficiency": eta, "s1_needs_T_max_at_least_N": s1,
                    "s2_saturates_if_T_max_below_N": s2, "overlap": s2 > s1})
    return out


# ---------------------------------------------------------------------------- the search
def grid_sets(fast: bool = False, grids: dict[str, Sequence[float]] | None = None,
              ) -> list[dict[str, float]]:
    """Every combination of the unknowns' grids (``grids`` replaces named ones).

    Raises:
        ComshiftInputError: an unknown name, an empty grid, or more than :data:`MAX_SETS` sets.
    """
    names = {u.name for u in UNKNOWNS}
    for k in grids or {}:
        if k not in names:
            raise ComshiftInputError(f"identify: unknown '{k}': choose among "
                                     f"{', '.join(sorted(names))}")
    axes = []
    for u in UNKNOWNS:
        g = tuple((grids or {}).get(u.name, u.fast_grid if fast else u.grid))
        if not g:
            raise ComshiftInputError(f"identify: the grid of {u.name} is empty")
        axes.append([(u.name, float(v)) for v in g])
    n = math.prod(len(a) for a in axes)
    if n > MAX_SETS:
        raise ComshiftInputError(f"identify: {n} parameter sets, more than {MAX_SETS}")
    return [dict(c) for c in itertools.product(*axes)]


def overrides(values: dict[str, float]) -> dict[str, float]:
    """The ``resolve`` sets of one parameter set (each unknown on its copy)."""
    out = {}
    for u in UNKNOWNS:
        if u.name in values:
            out[f"{u.copy}.{u.key}"] = values[u.name]
    return out


def _run_group(which: str, sets: list[dict[str, float]], engine: str, params_file: str | None,
               chunk: int, say: Callable[[str], None], done: list[int], total: int,
               ) -> list[dict[str, dict[str, float]] | str]:
    """Run one scenario for every set in fleets of ``chunk`` vehicles.

    Returns per set its :func:`phase_metrics`, or the reason it could not run (a setup whose
    plant cannot hover).
    """
    from comshift.sim.fleet import Fleet
    from comshift.sim.setup import resolve

    scn = scenario(which)
    windows = phase_windows(scn)
    out: list[Any] = [None] * len(sets)
    setups, idx = [], []
    for i, v in enumerate(sets):
        try:
            setups.append(resolve(scn, engine=engine, params_file=params_file,
                                  sets=overrides(v)))
            idx.append(i)
        except ComshiftInputError as e:  # cannot hover: the set fails what needs the flight
            out[i] = str(e)
            done[0] += 1
    for k in range(0, len(setups), chunk):
        part = setups[k:k + chunk]
        res = Fleet.from_setups(part, record=True).run()
        for j, s in enumerate(part):
            H = WrenchMap(s.controller_params).packed()
            t_fail = res.outcome_time_s[j]
            failed = res.outcome[j] in ("diverged", "flipped", "non_finite_state",
                                        "physics_warning")
            out[idx[k + j]] = phase_metrics(res.logs[j], windows, H,
                                            float(t_fail) if failed else math.inf)
        done[0] += len(part)
        say(f"  identify: {done[0]}/{total} runs ({which})")
    return out


def _failed_metrics(which: str) -> dict[str, dict[str, float]]:
    return {name: {"failed": True} for name in phase_windows(scenario(which))}


@dataclass
class Identification:
    """What :func:`identify` found."""

    unknowns: list[dict[str, Any]]
    criteria: dict[str, float]
    sets: list[SetResult]
    engine: str
    wall_time_s: float
    fast: bool
    params_file: str | None = None

    @property
    def consistent(self) -> list[SetResult]:
        """The sets passing every observation."""
        return [s for s in self.sets if s.consistent]

    def per_observation(self) -> list[dict[str, Any]]:
        """Per observation: how many sets pass it and the range of each unknown among them."""
        rows = []
        for ob in OBSERVATIONS:
            ok = [s for s in self.sets if s.passes.get(ob)]
            ranges = {}
            for u in UNKNOWNS:
                vals = sorted({s.values[u.name] for s in ok})
                full = sorted({s.values[u.name] for s in self.sets})
                ranges[u.name] = {"values": vals, "constrains": vals != full}
            rows.append({"observation": ob, "text": OBSERVATION_TEXT[ob], "passing_sets": len(ok),
                         "unknowns": ranges})
        return rows

    def best(self) -> list[SetResult]:
        """The sets passing the most observations (the consistent ones when there are any)."""
        top = max(sum(s.passes.values()) for s in self.sets)
        return [s for s in self.sets if sum(s.passes.values()) == top]

    def unexplained(self) -> list[str]:
        """Observations that none of the best sets passes (:meth:`best`)."""
        return [ob for ob in OBSERVATIONS if not any(s.passes[ob] for s in self.best())]

    def never(self) -> list[str]:
        """Observations no set of the grid passes at all."""
        return [ob for ob in OBSERVATIONS if not any(s.passes[ob] for s in self.sets)]

    def chosen(self) -> SetResult:
        """The calibrated set: the best force fit among :meth:`best`, then the nearest.

        Nearest to the bundled assumptions (T_max 12 N, eta 1, y_c 0, mu 0.4), each unknown
        measured over its grid's span.
        """
        spans = {u.name: (max(u.grid) - min(u.grid)) or 1.0 for u in UNKNOWNS}
        home = {"thrust_max_n": 12.0, "coaxial_efficiency": 1.0, "com_y_m": 0.0, "friction": 0.4}
        best = self.best()
        # within the best, prefer the set whose force map fits best, then the nearest to home
        def key(s: SetResult) -> tuple[float, float]:
            r = s.fit.get("max_abs_residual_N")
            dist = sum(((s.values[k] - home[k]) / spans[k]) ** 2 for k in home)
            return (round(r, 1) if r is not None else math.inf, dist)
        return min(best, key=key)

    def as_json(self) -> dict[str, Any]:
        """A JSON-ready record (every set, the per-observation ranges, the choice)."""
        from comshift.sim.summary import jsonable

        ch = self.chosen()
        return jsonable({
            "engine": self.engine, "fast": self.fast, "wall_time_s": self.wall_time_s,
            "unknowns": self.unknowns, "criteria": self.criteria,
            "observations": [{"name": o, "text": OBSERVATION_TEXT[o]} for o in OBSERVATIONS],
            "paper_readings": [{"scenario": r[0], "phase": r[1], "dp_m": r[2], "f_N": r[3],
                                "compared_with": r[4]} for r in PAPER_READINGS],
            "n_sets": len(self.sets), "n_consistent": len(self.consistent),
            "per_observation": self.per_observation(),
            "best_passes": sum(self.best()[0].passes.values()),
            "unexplained_by_best": self.unexplained(), "never_passed": self.never(),
            "chosen": asdict(ch),
            "static_constraints": static_constraints(load_params(self.params_file)),
            "sets": [asdict(s) for s in self.sets],
        })


def identify(*, fast: bool = False, engine: str = "reference", params_file: str | None = None,
             grids: dict[str, Sequence[float]] | None = None, criteria: Criteria | None = None,
             chunk: int = 12, say: Callable[[str], None] = lambda s: None) -> Identification:
    """Search the unknowns for the sets consistent with the paper's observations.

    Args:
        fast: the coarse grids (``Unknown.fast_grid``).
        engine: ``reference`` (the fleet kernels in parallel) or ``mujoco`` (``mujoco.batch``).
        params_file: the platform under the unknowns (default: the bundled one).
        grids: grids of one's own per unknown name.
        criteria: the observations' thresholds.
        chunk: vehicles per fleet (memory: chunk x 13 500 log rows of Scenario 1).
        say: progress lines.
    """
    c = criteria or Criteria()
    sets = grid_sets(fast, grids)
    t0 = time.perf_counter()
    # free flight does not see the friction: one run per set of the other unknowns
    ff_keys = sorted({tuple((k, v) for k, v in s.items() if k != "friction") for s in sets})
    total = 2 * len(sets) + len(ff_keys)
    say(f"identify: {len(sets)} parameter sets, {total} runs on {engine}")
    done = [0]
    m1 = _run_group("s1", sets, engine, params_file, chunk, say, done, total)
    m2 = _run_group("s2", sets, engine, params_file, chunk, say, done, total)
    mf_list = _run_group("ff", [dict(k) for k in ff_keys], engine, params_file, chunk, say, done,
                         total)
    mf = dict(zip(ff_keys, mf_list, strict=True))
    results = []
    for v, a, b in zip(sets, m1, m2, strict=True):
        f = mf[tuple((k, x) for k, x in v.items() if k != "friction")]
        note = next((x for x in (a, b, f) if isinstance(x, str)), "")
        metrics = {"s1": a if isinstance(a, dict) else _failed_metrics("s1"),
                   "s2": b if isinstance(b, dict) else _failed_metrics("s2"),
                   "ff": f if isinstance(f, dict) else _failed_metrics("ff")}
        passes, fit = judge(metrics, c)
        results.append(SetResult(values=v, passes=passes, metrics=metrics, fit=fit, note=note))
    unknowns = [{"name": u.name, "key": u.key, "copy": u.copy, "unit": u.unit, "text": u.text,
                 "grid": sorted({s[u.name] for s in sets})} for u in UNKNOWNS]
    return Identification(unknowns, asdict(c), results, engine, time.perf_counter() - t0, fast,
                          params_file)


def calibrated_yaml(ident: Identification, base_name: str = "hui2024-prototype") -> str:
    """A partial parameter file of the chosen set, with a header naming what it explains."""
    ch = ident.chosen()
    v = ch.values
    lines = [
        "# comshift platform calibrated by `comshift analyze identify` (issue 24): the unknowns",
        "# of the paper, chosen among the sets that pass the most of its observations.",
        f"# passes: {', '.join(o for o in OBSERVATIONS if ch.passes[o]) or 'none'}",
        f"# fails:  {', '.join(o for o in OBSERVATIONS if not ch.passes[o]) or 'none'}",
        f"# sets searched: {len(ident.sets)}, consistent with every observation: "
        f"{len(ident.consistent)} ({ident.engine} plant{', fast grid' if ident.fast else ''})",
        "# The paper's controller did not know eta nor y_c (a single-rotor thrust model, the",
        "# symmetric CoM): the search ran them as plant-only model error; reproduce it with",
        "#   --set controller.rotor.coaxial_efficiency=1.0 --set controller.mass.com_y_m=0.0",
    ]
    if ch.fit.get("gain") is not None:
        lines.append(f"# force estimate map: f_paper = {ch.fit['gain']:.3f} f_est "
                     f"{ch.fit['offset_N']:+.2f} N (largest residual "
                     f"{ch.fit['max_abs_residual_N']:.2f} N)")
    lines += [
        f"name: {base_name}-identified",
        f"mass: {{com_y_m: {v['com_y_m']:g}}}",
        f"rotor: {{thrust_max_n: {v['thrust_max_n']:g}, coaxial_efficiency: "
        f"{v['coaxial_efficiency']:g}}}",
        f"contact: {{friction: {v['friction']:g}}}",
        "",
    ]
    return "\n".join(lines)


def controller_sets() -> dict[str, float]:
    """Controller-copy overrides: the paper's controller model on a calibrated platform.

    The search's conditions: the controller assumes eta = 1 and y_c = 0.
    """
    return {"controller.rotor.coaxial_efficiency": 1.0, "controller.mass.com_y_m": 0.0}


def plot_identify(ident: Identification, path: str) -> None:
    """Figure: per observation, the share of sets passing it against T_max, one line per eta.

    Args:
        ident: from :func:`identify`.
        path: the PNG file.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from comshift.sim.summary import atomic_write

    fig = Figure(figsize=(12, 6.5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3, sharex=True, sharey=True)
    T = sorted({s.values["thrust_max_n"] for s in ident.sets})
    etas = sorted({s.values["coaxial_efficiency"] for s in ident.sets})
    for ax, ob in zip(axes.ravel(), OBSERVATIONS, strict=True):
        for eta in etas:
            share = []
            for t in T:
                group = [s for s in ident.sets if s.values["thrust_max_n"] == t
                         and s.values["coaxial_efficiency"] == eta]
                share.append(sum(s.passes[ob] for s in group) / max(len(group), 1))
            ax.plot(T, share, marker="o", label=f"eta {eta:g}")
        ax.set_title(ob, fontsize=10)
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("per-rotor thrust limit T_max [N]")
    for ax in axes[:, 0]:
        ax.set_ylabel("share of sets passing")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"comshift analyze identify: {len(ident.sets)} sets on the {ident.engine} "
                 f"plant; over the other unknowns (y_c, mu)", fontsize=11)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
