"""``comshift reproduce``: re-run the paper's analyses and experiments and write a report.

Stages: the wrench analysis, the free-flight tests, Scenario 1, Scenario 2, a small set of
sensitivity reruns (what would make the simulation disagree less with the paper), the linearised
push (critical force per mode), Scenario 2's approach transient and the force estimate under
one shared thrust model and a mixed one (the paper's stand coefficients), the h_f table,
then ``report.md``, ``report.html`` (figures embedded, no server needed) and ``results.json``.
A failing stage is reported and the others still run.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from comshift import __version__
from comshift.model.push import static_push_force_n
from comshift.params import PlatformParams, load_params
from comshift.scenarios import load_scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve
from comshift.sim.summary import RunResult, atomic_write_text, jsonable, write_outputs

#: The paper's measured push forces [N] per set-point depth dp [m] (Sec. V, figure reaction).
PAPER_FORCES: dict[str, list[tuple[str, float, float, str]]] = {
    # (phase name, dp, force, note)
    "scenario1": [
        ("dp_0.6", 0.6, 13.0, "plate at 0, before the CoM moves"),
        ("plate_to_0.18", 0.6, 13.0, "plate moved to 0.18 m while pushing"),
        ("dp_0.8", 0.8, 19.0, "plate at 0.18 m"),
        ("dp_1.0", 1.0, 23.0, "plate at 0.18 m"),
        ("dp_1.2", 1.2, 28.0, "plate at 0.18 m; stable"),
    ],
    "scenario2": [
        ("dp_0.2", 0.2, 10.0, "plate at 0"),
        ("dp_0.6", 0.6, 15.0, "plate at 0; more oscillation"),
        ("dp_0.8", 0.8, 20.0, "plate at 0; impulsive, risky state"),
    ],
}

#: Sensitivity reruns of the dp = 0.8 m push, with the plate at 0 (Scenario 2) and 0.18 m
#: (Scenario 1): what would make the fixed-CoM push fail where the displaced one holds.
SENSITIVITY: list[tuple[str, dict[str, Any]]] = [
    ("nominal", {}),
    ("thrust limit 5.55 N per rotor", {"params.rotor.omega_max_rad_s": 680.0}),
    ("lower coaxial rotors at 80 % (plant only)", {"plant.rotor.coaxial_efficiency": 0.8}),
    ("frictionless wall", {"params.contact.friction": 0.0}),
    ("friction 0.05", {"params.contact.friction": 0.05}),
    ("friction 1.0", {"params.contact.friction": 1.0}),
    ("soft foam 800 N/m", {"params.contact.stiffness_n_m": 800.0}),
    ("mocap latency 40 ms", {"params.sensors.mocap.latency_s": 0.04}),
]


@dataclass
class Stage:
    """One stage of the pipeline and how it went."""

    name: str
    ok: bool = False
    seconds: float = 0.0
    message: str = ""
    data: dict[str, Any] = field(default_factory=dict)


def _names(fast: bool) -> dict[str, str]:
    sfx = "-fast-v1" if fast else "-v1"
    return {k: f"{k}{sfx}" for k in ("freeflight", "scenario1", "scenario2")}


def smoke_sets(name: str, cap_s: float = 1.0) -> dict[str, Any]:
    """Overrides that cut every phase of a scenario to at most ``cap_s`` (smoke tests only).

    A cut phase that moves the plate gets the plate speed that still covers its travel (a phase
    too short for its plate travel is an error).
    """
    sets: dict[str, Any] = {}
    scn = load_scenario(name)
    speed0 = load_params().plate.speed_m_s
    goal = scn.initial.plate_l_m
    for i, ph in enumerate(scn.phases):
        d = min(ph.duration_s, cap_s)
        sets[f"phases.{i}.duration_s"] = d
        sets[f"phases.{i}.ramp_s"] = min(ph.ramp_s, 0.5 * d)
        sets[f"phases.{i}.settle_s"] = None
        if ph.plate_target_m is not None:
            travel, goal = abs(ph.plate_target_m - goal), ph.plate_target_m
            if travel > (ph.plate_speed_m_s or speed0) * d:
                sets[f"phases.{i}.plate_speed_m_s"] = travel / d
    return sets


def plate_sets(name: str, params: PlatformParams) -> dict[str, float]:
    """Plate targets of scenario ``name`` beyond the platform's plate range, held at its end.

    The paper drove the plate to 0.18 m; a platform whose range (``plate.operational_max_m``,
    derived from its frame and masses) ends short of that runs the scenario to the end of its
    range instead (the report says so), rather than not at all.
    """
    top = params.plate.operational_max_m
    scn = load_scenario(name)
    out = {f"phases.{i}.plate_target_m": top for i, ph in enumerate(scn.phases)
           if ph.plate_target_m is not None and ph.plate_target_m > top}
    if scn.initial.plate_l_m > top:
        out["initial.plate_l_m"] = top
    return out


def _run_scenario(name: str, engine: str, out: Path, smoke: bool = False,
                  params_file: str | None = None) -> RunResult:
    sets = {**(smoke_sets(name) if smoke else {}), **plate_sets(name, load_params(params_file))}
    res = run(resolve(load_scenario(name, sets or None), engine=engine,
                      params_file=params_file))
    write_outputs(res, out / "runs" / name)
    return res


def _stage(stages: list[Stage], name: str, fn: Callable[[Stage], None],
           say: Callable[[str], None]) -> Stage:
    st = Stage(name)
    say(f"[{len(stages) + 1}] {name} ...")
    t0 = time.perf_counter()
    try:
        fn(st)
        st.ok = True
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # reported in the report; the other stages still run
        st.message = f"{type(exc).__name__}: {exc}"
        st.data["traceback"] = traceback.format_exc(limit=6)
    st.seconds = time.perf_counter() - t0
    say(f"    {'ok' if st.ok else 'FAILED'} in {st.seconds:.1f} s"
        + (f": {st.message}" if st.message else ""))
    stages.append(st)
    return st


def force_rows(results: dict[str, RunResult]) -> list[dict[str, Any]]:
    """Per set-point depth: simulated push force (mean, std, peak, estimate) and the paper's."""
    rows = []
    for scn, entries in PAPER_FORCES.items():
        res = results.get(scn)
        phases = {p["name"]: p for p in res.summary["phases"]} if res else {}
        for phase, dp, f_paper, note in entries:
            ph = phases.get(phase, {})
            f = ph.get("f_contact_mean_N")
            rows.append({
                "scenario": scn, "phase": phase, "dp_m": dp, "plate_l_m": ph.get("plate_l_m"),
                "f_sim_mean_N": f, "f_sim_std_N": ph.get("f_contact_std_N"),
                "f_sim_max_N": ph.get("f_contact_max_N"), "f_est_mean_N": ph.get("f_est_mean_N"),
                "contact_fraction": ph.get("contact_fraction"),
                "f_impedance_N": None, "f_paper_N": f_paper,
                "difference_N": None if f is None else f - f_paper, "note": note,
                "stable": stable(ph) if ph else None,
            })
    return rows


def stable(ph: dict[str, Any]) -> bool:
    """Whether a pushing phase was stable.

    Stable: contact never broke, the force std is below 10 % of the mean (after the phase's
    settling time) and the tip neither slipped nor the attitude drifted beyond the creep limits
    (:func:`comshift.sweep.verdict.creep_within_limits`: slip along the wall, yaw and pitch
    drift).
    """
    from comshift.sweep.verdict import creep_within_limits

    f, s, c = ph.get("f_contact_mean_N"), ph.get("f_contact_std_N"), ph.get("contact_fraction")
    return bool(f and c == 1.0 and s is not None and s < 0.1 * f and creep_within_limits(ph))


def hf_rows(results: dict[str, RunResult], params: PlatformParams) -> list[dict[str, Any]]:
    """The paper's h_f table plus simulated rows (f_p = largest stable steady push force)."""
    from comshift.analysis.hf import PAPER_ROWS, force_factor

    rows = [dict(r.as_json(), source="paper") for r in PAPER_ROWS]
    m = params.mass.total_kg
    for scn in ("scenario1", "scenario2"):
        res = results.get(scn)
        if res is None:
            continue
        ok = [p["f_contact_mean_N"] for p in res.summary["phases"]
              if p["dp_m"] is not None and p["dp_m"] > 0 and stable(p)]
        if not ok:
            continue
        f_p = max(ok)
        rows.append({"system": f"s1 ({scn}, simulated)", "mass_kg": m, "dof": 5, "n_tilt": 1,
                     "f_p_N": f_p, "h_f": force_factor(f_p, m, 1), "h_f_paper": None,
                     "source": "simulation"})
    return rows


def tracking_metrics(res: RunResult) -> dict[str, Any]:
    """Per phase of the free flight: position and attitude RMS error, and the final errors."""
    log = res.log
    out = {}
    for ph in res.summary["phases"]:
        seg = log[(log.t_s >= ph["t_start_s"]) & (log.t_s < ph["t_end_s"])]
        if seg.empty:
            continue
        e = seg[[f"p_WB_W_{a}_m" for a in "xyz"]].to_numpy() - seg[
            [f"p_WD_W_{a}_m" for a in "xyz"]].to_numpy()
        att = seg[["rpy_WB_pitch_rad", "rpy_WB_yaw_rad"]].to_numpy() - seg[
            ["rpy_WD_pitch_rad", "rpy_WD_yaw_rad"]].to_numpy()
        out[ph["name"]] = {
            "pos_rmse_m": ph["pos_rmse_m"], "att_rmse_rad": ph["att_rmse_rad"],
            "final_pos_error_m": float(np.linalg.norm(e[-1])),
            "final_pitch_error_deg": float(np.degrees(att[-1, 0])),
            "final_yaw_error_deg": float(np.degrees(att[-1, 1])),
        }
    return out


def sensitivity(engine: str, fast: bool, say: Callable[[str], None],
                params_file: str | None = None) -> list[dict[str, Any]]:
    """Short reruns of the dp = 0.8 m push at l = 0 and l = 0.18 m under :data:`SENSITIVITY`."""
    from comshift.sim.pool import make_specs, run_batch

    hold = 6.0 if fast else 10.0
    base = {"phases.3.duration_s": hold}
    variations = []
    for label, over in SENSITIVITY:
        for plate in (0.0, 0.18):
            variations.append({**base, **over, "initial.plate_l_m": plate, "_label": label})
    specs = make_specs("sensitivity-v1", [{k: v for k, v in v_.items() if k != "_label"}
                                          for v_ in variations], seeds=(0,), engine=engine,
                       params_file=params_file)
    done = []
    table = run_batch(specs, workers=2, on_row=lambda r: (done.append(r), say(
        f"    rerun {len(done)}/{len(specs)}: {r['outcome']}")))
    rows = []
    for v, (_, r) in zip(variations, table.iterrows(), strict=True):
        f = r.get("push.f_contact_mean_N")
        rows.append({
            "variation": v["_label"], "plate_l_m": v["initial.plate_l_m"], "dp_m": 0.8,
            "outcome": r["outcome"],
            "error": _error_text(r.get("error")),
            "f_mean_N": None if f is None or (isinstance(f, float) and math.isnan(f)) else f,
            "f_std_N": r.get("push.f_contact_std_N"),
            "contact_fraction": r.get("push.contact_fraction"),
            "stable": bool(r["outcome"] == "complete" and stable({
                "f_contact_mean_N": f, "f_contact_std_N": r.get("push.f_contact_std_N"),
                "contact_fraction": r.get("push.contact_fraction")})),
        })
    return rows


def _error_text(err: Any) -> str | None:
    """A row's error as one short line (None without one)."""
    if not isinstance(err, str) or not err:
        return None
    line = " ".join(err.split())
    return line if len(line) <= 160 else line[:157] + "..."


def static_demand(params: PlatformParams, dp: float) -> list[dict[str, float]]:
    """Per-rotor thrust [N] a level, frictionless push at depth dp needs, at l = 0 and 0.18 m.

    From the statics of erratum 2 with f = K_x dp / (1 + K_x / k): back rotors
    T_b = sqrt((m g (1 - d/L) / 2)^2 + f^2), front rotors T_f = m g (1 + d/L) / 2, each over 4.
    """
    m, g, L = params.mass.total_kg, params.gravity_m_s2, params.geometry.arm_x_m
    f = static_push_force_n(dp, params.control.K_p[0], params.contact.stiffness_n_m)
    rows = []
    for l in (0.0, params.plate.operational_max_m):
        d = params.com_ratio * l
        back = math.hypot(m * g * (1 - d / L) / 2, f) / 4
        rows.append({"plate_l_m": l, "push_N": f, "back_rotor_N": back,
                     "front_rotor_N": m * g * (1 + d / L) / 2 / 4})
    return rows


#: Foam patch span of the report's patch case [m].
PATCH_SPAN_M = 0.1
#: Cases of the linearised push the report shows: (key, label, projection, friction or None
#: for the platform's, engine, parameter overrides).
STABILITY_CASES: list[tuple[str, str, str, float | None, str, dict[str, Any]]] = [
    ("implemented", "as implemented: desired angles, wall friction", "desired", None,
     "reference", {}),
    ("frictionless", "desired angles, frictionless wall", "desired", 0.0, "reference", {}),
    ("measured_frictionless", "measured angles (literal), frictionless wall", "measured", 0.0,
     "reference", {}),
    ("measured", "measured angles (literal), wall friction", "measured", None, "reference", {}),
    ("regularised", "the former regularised friction (a damper)", "desired", None, "reference",
     {"foam.friction_model": "regularised"}),
    ("patch_frictionless", "measured angles, frictionless, foam patch 0.1 m", "measured", 0.0,
     "reference", {"foam.patch_span_m": PATCH_SPAN_M}),
    ("mujoco_implemented", "MuJoCo, as implemented", "desired", None, "mujoco", {}),
    ("mujoco_measured", "MuJoCo, measured angles (literal)", "measured", None, "mujoco", {}),
]
#: The lower-rotor efficiency of the thrust-model reruns [-] (issue 12: thrust stand at eta 0.85).
STAND_ETA = 0.85

def stability(params: PlatformParams, fast: bool, smoke: bool, figure: Path,
              params_file: str | None = None) -> dict[str, Any]:
    """The linearised push (:mod:`comshift.analysis.stability`) for :data:`STABILITY_CASES`.

    Both plants (the reference plant's regularised friction, MuJoCo's soft contact), the sensors
    without noise, the controller as compiled. Per case: the
    critical force of each mode [N] (None: stable on the grid) and, for the former regularised
    friction, the slow creep mode's period at 20 N [s] and critical forces against friction; the
    frictionless closed forms; the figure of the implemented case (growth rate against force);
    and, beside these local thresholds, the nonlinear margins of steady pushes against friction
    (:func:`comshift.analysis.robustness.margins`: the largest sideways impulse and force step at
    the tip that a push survives, by batched simulation; not in the smoke run).
    """
    from comshift.analysis import stability as sa

    if smoke:
        forces: tuple[float, ...] = (4.0, 8.0, 12.0)
    elif fast:  # a coarser grid: the thresholds are bisected between its points all the same
        forces = tuple(float(f) for f in range(4, 44, 4))
    else:
        forces = sa.DEFAULT_FORCES
    out: dict[str, Any] = {"forces_N": list(forces), "K_y_N_m": params.control.K_p[1],
                           "tip_x_m": params.tip_x_m, "patch_span_m": PATCH_SPAN_M,
                           "foam_k_N_m": params.contact.stiffness_n_m,
                           "friction_model": params.foam.friction_model,
                           "closed_forms_N": sa.closed_forms(params), "cases": {}}
    for key, label, projection, mu, engine, over in (STABILITY_CASES[:1] if smoke
                                                     else STABILITY_CASES):
        case = sa.StabilityCase(projection=projection, friction=mu, engine=engine,
                                overrides=over)
        sweeps = ({"friction": (0.0, 0.4) if fast else (0.0, 0.2, 0.4, 0.8)}
                  if key == "regularised" and not smoke else {})
        grid = forces if engine == "reference" or smoke else forces[1::2]  # MuJoCo: coarser
        res = sa.analyse(params, case, grid, sweeps)
        entry: dict[str, Any] = {"label": label, "projection": projection, "engine": engine,
                                 "friction": params.contact.friction if mu is None else mu,
                                 "critical_N": res.critical}
        if key == "implemented":
            sa.plot_stability(res, str(figure))
        if key == "regularised":
            if not smoke:
                lin = sa.linearise(params, replace(case, push_N=20.0))
                creep = [z for z, lb in zip(lin.s, lin.labels, strict=True) if lb == "creep"]
                if creep:
                    z = max(creep, key=lambda c: c.real)
                    entry["creep_at_20N"] = {"re_s_1_s": float(z.real),
                                             "period_s": (2 * math.pi / abs(z.imag)
                                                          if z.imag else None)}
                entry["friction_sweep"] = res.sweeps
        out["cases"][key] = entry
    out["local_note"] = sa.LOCAL_NOTE
    if not smoke:
        from comshift.analysis.robustness import margins

        rows = margins(frictions=(0.02, 0.1, 0.4) if fast else (0.02, 0.05, 0.1, 0.2, 0.4, 1.0),
                       dps_m=(0.6, 1.2), plates_m=(0.0,) if fast else (0.0, 0.18),
                       params_file=params_file)
        out["margins"] = [r.as_json() for r in rows]
    return out


def impact(res: RunResult, phase: str = "dp_0.2") -> dict[str, Any]:
    """The approach transient of a push phase: first contact, approach speed, peak force.

    Args:
        res: a run whose phase ``phase`` brings the tip onto the wall.
        phase: the phase's name.

    Returns:
        ``t_contact_s`` (first contact at or after the phase start), ``approach_speed_m_s`` (the
        tip's speed into the wall then, from O_B's velocity along -n_W), ``peak_N`` and
        ``peak_t_s`` (the largest normal force within 3 s of the contact), ``steady_N`` (the
        phase's settled mean), ``set_point_speed_m_s`` (the depth ramp's rate).
    """
    ph = next(p for p in res.summary["phases"] if p["name"] == phase)
    log = res.log
    seg = log[(log.t_s >= ph["t_start_s"]) & (log.t_s < ph["t_end_s"])]
    touch = seg[seg.in_contact > 0.5]
    if touch.empty:
        return {"t_contact_s": None}
    t0 = float(touch.t_s.iloc[0])
    i0 = touch.index[0]
    wall = res.setup.scenario.wall
    n_W = np.array([-math.cos(math.radians(wall.yaw_deg)), -math.sin(math.radians(wall.yaw_deg)),
                    0.0])
    v = log.loc[max(i0 - 1, log.index[0]), [f"v_WB_W_{a}_m_s" for a in "xyz"]].to_numpy(float)
    win = seg[(seg.t_s >= t0) & (seg.t_s < t0 + 3.0)]
    k = int(np.argmax(win.f_n_N.to_numpy()))
    spec = next(p for p in res.setup.scenario.phases if p.name == phase)
    rate = None
    if spec.ramp_s > 0:  # the set point's speed along -n_W over the depth ramp
        p_D = seg[[f"p_WD_W_{a}_m" for a in "xyz"]].to_numpy(float)
        t = seg.t_s.to_numpy(float)
        j = int(np.searchsorted(t, t[0] + spec.ramp_s - 1e-9))
        j = min(j, len(t) - 1)
        rate = float(-(p_D[j] - p_D[0]) @ n_W / (t[j] - t[0])) if t[j] > t[0] else None
    return {"t_contact_s": t0, "approach_speed_m_s": float(-(v @ n_W)),
            "peak_N": float(win.f_n_N.iloc[k]), "peak_t_s": float(win.t_s.iloc[k]),
            "steady_N": ph.get("f_contact_mean_N"), "set_point_speed_m_s": rate,
            "foam_k_N_m": res.setup.plant_params.contact.stiffness_n_m,
            "mass_kg": res.setup.plant_params.mass.total_kg}


def paper_readings() -> list[tuple[str, str, float, float]]:
    """The paper's distinct force readings: (scenario, phase, dp [m], force [N]).

    Scenario 1's ``plate_to_0.18`` repeats its 13 N at dp 0.6 m and is left out.
    """
    return [(scn, name, dp, f) for scn, rows in PAPER_FORCES.items()
            for name, dp, f, _ in rows if name != "plate_to_0.18"]


def _fit_row(scn: str, phase: str, dp: float, f: float, pred: float) -> dict[str, Any]:
    return {"scenario": scn, "phase": phase, "dp_m": dp, "f_paper_N": f, "f_model_N": pred,
            "error_N": f - pred}


def offset_fits(params: PlatformParams) -> dict[str, Any]:
    """What could explain the paper's readings above the consistent model's estimate.

    Under one thrust model shared by the controller and the estimate the settled estimate
    reads K_x dp / (1 + K_x / k) (within K_x / k and a residual-lean term:
    :func:`comshift.estimation.observer.shared_model_reading_n`), whatever the plant's rotors
    give. Against the paper's seven distinct readings (:func:`paper_readings`):

    * ``ratios``: paper over K_x dp / (1 + K_x / k) and over K_x dp, per reading;
    * ``gain``: one factor g on the estimate (the estimate's thrust model not the
      controller's: a controller that knows a lower-rotor loss eta and an estimate that does
      not reads about 2 / (1 + eta), so g reads as eta = 2 / g - 1), fitted (log least
      squares) to Scenario 1's three readings with the plate at 0.18 m, with its error on all
      seven readings [N];
    * ``offset``: a set-point (wall position) offset dz [m], K_x (dp + dz) / (1 + K_x / k),
      fitted (least squares) to the same three readings, its errors on all seven;
    * ``same_condition``: Scenario 1 and Scenario 2 at dp = 0.6 m with the plate at 0 (one
      condition, two readings): any map of (dp, plate) misses one of them by half the gap.
    """
    K, k = params.control.K_p[0], params.contact.stiffness_n_m
    reads = paper_readings()
    model = {(s_, ph): static_push_force_n(dp, K, k) for s_, ph, dp, _ in reads}
    fit_on = [(s_, ph, dp, f) for s_, ph, dp, f in reads
              if s_ == "scenario1" and ph != "dp_0.6"]  # the plate at 0.18 m
    g = math.exp(sum(math.log(f / model[(s_, ph)]) for s_, ph, _, f in fit_on) / len(fit_on))
    kc = static_push_force_n(1.0, K, k)  # K_x / (1 + K_x / k) [N/m]
    dz = sum(f / kc - dp for _, _, dp, f in fit_on) / len(fit_on)

    def rms(rows: list[dict[str, Any]], on: list[tuple[str, str, float, float]]) -> float:
        keys = {(s_, ph) for s_, ph, _, _ in on}
        e = [r["error_N"] for r in rows if (r["scenario"], r["phase"]) in keys]
        return math.sqrt(sum(x * x for x in e) / len(e))

    gain_rows = [_fit_row(s_, ph, dp, f, g * model[(s_, ph)]) for s_, ph, dp, f in reads]
    off_rows = [_fit_row(s_, ph, dp, f, kc * (dp + dz)) for s_, ph, dp, f in reads]
    by = {(s_, ph): f for s_, ph, _, f in reads}
    return {
        "K_x_N_m": K, "foam_k_N_m": k,
        "ratios": [{"scenario": s_, "phase": ph, "dp_m": dp, "f_paper_N": f,
                    "f_consistent_N": model[(s_, ph)], "over_consistent": f / model[(s_, ph)],
                    "over_K_dp": f / (K * dp)} for s_, ph, dp, f in reads],
        "gain": {"g": g, "eta_equivalent": 2.0 / g - 1.0, "rows": gain_rows,
                 "rms_fitted_N": rms(gain_rows, fit_on), "rms_all_N": rms(gain_rows, reads)},
        "offset": {"dz_m": dz, "rows": off_rows, "rms_fitted_N": rms(off_rows, fit_on),
                   "rms_all_N": rms(off_rows, reads)},
        "same_condition": {"dp_m": 0.6, "plate_m": 0.0,
                           "scenario1_N": by[("scenario1", "dp_0.6")],
                           "scenario2_N": by[("scenario2", "dp_0.6")]}}


def _reading(res: RunResult, eta: float, shares: bool) -> dict[str, Any]:
    """The stand estimate of a run's settled push against the model's closed forms [N]."""
    from comshift.estimation.observer import (
        add_estimates,
        body_lean_into_wall,
        shared_model_reading_n,
        stand_bias,
        stand_coefficients,
    )

    ph = next(p for p in res.summary["phases"] if p["name"] == "push")
    log = res.log
    win = ((log.t_s >= ph["stats_from_s"] - 1e-9) & (log.t_s < ph["t_end_s"] - 1e-9)).to_numpy()
    cp = res.setup.controller_params
    wall = res.setup.scenario.wall
    n_W = np.array([-math.cos(math.radians(wall.yaw_deg)), -math.sin(math.radians(wall.yaw_deg)),
                    0.0])
    dp = next(p.dp_m for p in res.setup.scenario.phases if p.name == "push")
    K, k = cp.control.K_p[0], cp.contact.stiffness_n_m
    f_true = float(log.f_n_N[win].mean())
    f_est = float(add_estimates(log, cp, n_W, thrust_coefficients=stand_coefficients(cp))
                  .f_n_est_N[win].mean())
    lean = float(body_lean_into_wall(log, n_W)[win].mean())
    out = {"controller_eta": cp.rotor.coaxial_efficiency, "outcome": res.summary["outcome"],
           "dp_m": dp, "f_true_N": f_true, "f_stand_estimate_N": f_est, "lean": lean,
           "f_consistent_N": static_push_force_n(dp, K, k), "K_dp_N": K * dp,
           "estimate_over_true": f_est / f_true, "stand_bias": stand_bias(eta)}
    if shares:
        out["f_closed_form_N"] = shared_model_reading_n(dp, f_true, lean, eta, K, k,
                                                        cp.mass.total_kg * cp.gravity_m_s2)
    return out


def pipeline_reading(engine: str, fast: bool, smoke: bool,
                     params_file: str | None = None) -> dict[str, Any]:
    """The paper's pipeline under two thrust models: the dp = 0.8 m push, lower rotors at eta.

    The plant's lower rotors give :data:`STAND_ETA` of the stand's thrust; the estimate uses
    the stand's coefficients on all eight rotors (the paper's pipeline). ``shared``: the
    controller uses the stand's model too (one consistent model): the estimate reads what was
    commanded, K_x (dp - f / k) (:func:`comshift.estimation.observer.shared_model_reading_n`
    gives its closed form, ``f_closed_form_N``) and the loss lowers the true push.
    ``controller_knows_eta``: the controller's copy has the plant's eta and the estimate does
    not (a mixed model): the true push is K_x dp / (1 + K_x / k) and the estimate reads about
    2 / (1 + eta) of it. Means over the settled push [N]. ``params_file``: the platform (None:
    the bundled default).
    """
    name = "sensitivity-v1"
    base: dict[str, Any] = smoke_sets(name) if smoke else {}
    if fast and not smoke:
        base["phases.3.duration_s"] = 6.0
    out: dict[str, Any] = {"eta": STAND_ETA}
    for key, sets in (("shared", {"plant.rotor.coaxial_efficiency": STAND_ETA}),
                      ("controller_knows_eta", {"params.rotor.coaxial_efficiency": STAND_ETA})):
        res = run(resolve(load_scenario(name), sets={**base, **sets}, engine=engine,
                          params_file=params_file), observer=False)
        out[key] = _reading(res, STAND_ETA, shares=key == "shared")
    return out


def identified_contrast(engine: str, fast: bool, smoke: bool, params_file: str | None,
                        out: Path, results: dict[str, RunResult],
                        say: Callable[[str], None]) -> dict[str, Any]:
    """The paper's S1/S2 contrast with the identified unknowns beside the bundled assumptions.

    Runs ``comshift analyze identify`` (the fast grid, reference fleet kernels), writes the
    calibrated platform to ``out/identified-platform.yaml``, reruns Scenario 1 and Scenario 2
    on ``engine`` with the chosen set (the unknowns on their copies, the controller keeping the
    paper's model: :func:`comshift.analysis.identify.controller_sets`) and judges every pushing
    phase of both runs with the same tests (:func:`comshift.analysis.identify.push_stable`,
    :func:`~comshift.analysis.identify.push_risky`).
    """
    from comshift.analysis import identify as idf

    # the smoke run: two sets (the bundled 12 N rotors and 6 N ones), a pipeline check only
    grids = ({"thrust_max_n": (6.0, 12.0), "coaxial_efficiency": (1.0,), "com_y_m": (0.0,),
              "friction": (0.4,)} if smoke else None)
    ident = idf.identify(fast=True, params_file=params_file, grids=grids, say=say)
    atomic_write_text(out / "identified-platform.yaml", idf.calibrated_yaml(ident))
    ch = ident.chosen()
    sets = {**idf.overrides(ch.values), **idf.controller_sets()}
    names = _names(fast)
    crit = idf.Criteria()
    runs = {}
    for key, which in (("scenario1", "s1"), ("scenario2", "s2")):
        name = names[key]
        res = run(resolve(load_scenario(name, smoke_sets(name) if smoke else None),
                          engine=engine, params_file=params_file, sets=sets))
        write_outputs(res, out / "runs" / f"{name}-identified")
        runs[which] = res
    rows = []
    for which, key in (("s1", "scenario1"), ("s2", "scenario2")):
        for phase, dp, f_paper, note in PAPER_FORCES[key]:
            row = {"scenario": key, "phase": phase, "dp_m": dp, "f_paper_N": f_paper,
                   "note": note}
            for tag, res in (("bundled", results.get(key)), ("identified", runs[which])):
                m = _judged_phase(res, phase) if res is not None else None
                row[f"{tag}_f_N"] = None if m is None else m["f_mean_N"]
                row[f"{tag}_peak_N"] = None if m is None else m["f_peak_N"]
                row[f"{tag}_verdict"] = (None if m is None else
                                         "risky" if idf.push_risky(m, crit) else
                                         "stable" if idf.push_stable(m, crit) else "kept")
            rows.append(row)
    return {"chosen": ch.values, "passes": ch.passes, "fit": ch.fit,
            "n_sets": len(ident.sets), "n_consistent": len(ident.consistent),
            "never_passed": ident.never(), "unexplained_by_best": ident.unexplained(),
            "per_observation": ident.per_observation(),
            "static_constraints": idf.static_constraints(load_params(params_file)),
            "observation_text": idf.OBSERVATION_TEXT, "sets_applied": sets, "rows": rows,
            "outcomes": {k: r.summary["outcome"] for k, r in runs.items()},
            "platform_file": "identified-platform.yaml"}


def _judged_phase(res: RunResult, phase: str) -> dict[str, Any] | None:
    """One phase of a run in the terms of :func:`comshift.analysis.identify.push_risky`."""
    ph = next((p for p in res.summary["phases"] if p["name"] == phase), None)
    if ph is None or ph.get("f_contact_mean_N") is None:
        return None
    log = res.log
    seg = log[(log.t_s >= ph["t_start_s"]) & (log.t_s < ph["t_end_s"])]
    stop = res.summary.get("outcome") in ("diverged", "flipped", "non_finite_state",
                                          "physics_warning")
    t_stop = res.summary.get("outcome_time_s")
    failed = bool(stop and (t_stop is None or t_stop < ph["t_end_s"]))
    return {"failed": failed, "f_mean_N": ph["f_contact_mean_N"],
            "f_std_N": ph["f_contact_std_N"] or 0.0,
            "f_peak_N": float(seg["f_n_N"].max()) if not seg.empty else math.nan,
            "contact_fraction": ph["contact_fraction"],
            "saturated_fraction": ph.get("saturated_fraction") or 0.0,
            "att_err_max_rad": float(seg["att_err_rad"].max()) if not seg.empty else math.nan}


def platform_differences(params: PlatformParams) -> list[dict[str, Any]]:
    """The parameters of ``params`` that differ from the bundled (the paper's) platform.

    Returns:
        Rows ``key``, ``value``, ``paper_value`` (the bundled default), ``unit`` and ``source``
        (``override``, ``layout``: computed by the inertia layout, ...).
    """
    from comshift.params import field_table

    ref = {k: v for k, v, _, _ in field_table(load_params())}
    return [{"key": k, "value": v, "paper_value": ref.get(k), "unit": u, "source": src}
            for k, v, u, src in field_table(params)
            if k != "name" and ref.get(k) != v]


def platform_blocks(data: dict[str, Any]) -> list[Any]:
    """Report blocks naming the platform and every value that differs from the paper's."""
    pl = data.get("platform")
    if not pl or not pl.get("differences"):
        return []
    rows = [[d["key"], _cell(d["value"]), _cell(d["paper_value"]), d["unit"], d["source"]]
            for d in pl["differences"]]
    return [
        ("h2", f"Platform: {pl['name']}"),
        ("p", f"**This report is for the platform `{pl['name']}`** (parameters "
              f"`{pl['params_file']}`, file sha1 {pl['params_file_sha1']}: its bytes), not the "
              "paper's "
              "prototype: the simulated figures below are this platform's, the paper's numbers "
              "beside them are the paper's prototype's. The stages still run the paper's "
              "scenarios (their depths, plate targets and timing). Values that differ from the "
              "paper's:"),
        ("table", ["key", "this platform", "paper's platform", "unit", "source"], rows),
        *([("p", f"The plate's range on this platform ends at {pl['plate_max_m']:.4g} m "
                 "(`plate.operational_max_m`): the scenarios' plate targets beyond it (the "
                 "paper's 0.18 m) are held at its end.")]
          if pl.get("plate_max_m") is not None and pl["plate_max_m"] < 0.18 else []),
    ]


def provenance_block(data: dict[str, Any]) -> tuple[str, str]:
    """One report paragraph: how this report was made (command, parameters and their hash)."""
    pv = data["provenance"]
    where = f"`{pv['params_file']}`" if pv["params_file"] else "the bundled default"
    return ("p", f"Provenance: `{pv['command']}`; parameters {where} (resolved-parameter "
                 f"sha1 {pv['params_hash']}: every value after the defaults, derivations and "
                 "overrides, so it differs from the file's own sha1; all of them in results.json "
                 "under provenance); each "
                 "run's summary.json records its own (`comshift rerun runs/NAME` repeats it).")


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return str(v)


def reproduce(
    out_dir: str | Path, *, fast: bool = False, engine: str = "mujoco",
    say: Callable[[str], None] = print, smoke: bool = False, params_file: str | None = None,
) -> dict[str, Any]:
    """Run every stage and write the report; returns the results dict (``results.json``).

    ``smoke`` cuts every phase to 1 s and skips the sensitivity reruns: a test of the pipeline,
    not of the physics (labelled as such in the report). ``params_file`` runs every stage on
    that platform (a partial parameter YAML); the report then names it and lists the values
    that differ from the paper's (:func:`platform_differences`).
    """
    from comshift.analysis import plots, push_envelope, wrench_analysis
    from comshift.report import figures
    out = Path(out_dir)
    (out / "figures").mkdir(parents=True, exist_ok=True)
    names = _names(fast)
    from comshift.sim.summary import command_line, params_hash

    params = load_params(params_file)
    pfile = None if params_file is None else str(Path(params_file).resolve())
    stages: list[Stage] = []
    results: dict[str, RunResult] = {}
    data: dict[str, Any] = {"engine": engine, "fast": fast, "smoke": smoke,
                            "comshift_version": __version__, "scenarios": {}, "figures": {}}
    data["provenance"] = {
        "comshift_version": __version__, "command": command_line(), "engine": engine,
        "params_file": pfile, "params": params.model_dump(mode="json"),
        "params_hash": params_hash(params)}
    if params_file is not None:
        import hashlib

        data["platform"] = {
            "name": params.name, "params_file": pfile,
            "params_file_sha1": hashlib.sha1(Path(params_file).read_bytes()).hexdigest()[:16],
            "differences": platform_differences(params),
            "plate_max_m": params.plate.operational_max_m}
    tag = " [FAST FORM]" if fast else ""

    def wrench(st: Stage) -> None:
        if params_file is None:
            res = wrench_analysis(30.0, 20.0, 0.27, 101)
        else:  # the platform's weight, back-rotor limit and rotor spacing
            t2 = push_envelope(params, points=2).back_thrust_max_n or math.inf
            res = wrench_analysis(params.mass.total_kg * params.gravity_m_s2, t2,
                                  2.0 * params.geometry.arm_x_m, 101)
        plots.plot_wrench(res, out / "figures" / "force_com.png")
        data["figures"]["force_com"] = "figures/force_com.png"
        rows = res.rows()
        pick = {0.0: None, 0.5: None}
        for r in rows:
            if r["r_l"] in pick:
                pick[r["r_l"]] = r["f_c_N"]
        data["wrench"] = {"f_c_at_r_l_0_N": pick[0.0], "f_c_at_r_l_0.5_N": pick[0.5],
                          "r_l_zero_force": res.r_l_critical, "rows": rows}

    def freeflight(st: Stage) -> None:
        res = _run_scenario(names["freeflight"], engine, out, smoke, params_file)
        results["freeflight"] = res
        phases = [p.name for p in res.setup.scenario.phases]
        figures.tracking_position(res.log, out / "figures" / "real_tests_lin.png",
                                  f"Position tracking ({names['freeflight']}, {engine}){tag}",
                                  phases)
        figures.tracking_attitude(res.log, out / "figures" / "real_tests_att.png",
                                  f"Attitude tracking ({names['freeflight']}, {engine}){tag}",
                                  phases)
        data["figures"].update(real_tests_lin="figures/real_tests_lin.png",
                               real_tests_att="figures/real_tests_att.png")
        data["tracking"] = {"scenario": names["freeflight"], "outcome": res.summary["outcome"],
                            "phases": tracking_metrics(res)}
        if res.summary["outcome"] != "complete":
            raise RuntimeError(f"free flight ended {res.summary['outcome']}")

    def scenario(key: str) -> Callable[[Stage], None]:
        def go(st: Stage) -> None:
            res = _run_scenario(names[key], engine, out, smoke, params_file)
            results[key] = res
            data["scenarios"][key] = {k: v for k, v in res.summary.items()}
            if res.summary["outcome"] != "complete":
                st.message = f"outcome {res.summary['outcome']}: {res.summary['outcome_message']}"
        return go

    def reaction(st: Stage) -> None:
        logs = {k: results[k].log for k in ("scenario1", "scenario2") if k in results}
        depth = {k: (results[k].setup.scenario.wall.x_m, results[k].setup.plant_params.tip_x_m)
                 for k in logs}
        figures.reaction(logs, out / "figures" / "reaction.png",
                         f"Plate, set point and push force ({engine}){tag}", depth)
        rows = force_rows(results)
        for r in rows:
            r["f_impedance_N"] = static_push_force_n(r["dp_m"], params.control.K_p[0],
                                                     params.contact.stiffness_n_m)
        figures.force_comparison(rows, out / "figures" / "forces.png",
                                 f"Steady push force: simulation vs paper{tag}")
        data["figures"].update(reaction="figures/reaction.png", forces="figures/forces.png")
        data["forces"] = rows

    def sens(st: Stage) -> None:
        if not smoke:
            data["sensitivity"] = sensitivity(engine, fast, say, params_file)
        env = push_envelope(params, points=2)
        low = load_params(params_file, overrides={"rotor.omega_max_rad_s": 680.0})
        data["envelope"] = {"nominal": env.rows(),
                            "thrust_limit_5.55N": push_envelope(low, points=2).rows()}
        data["static_demand_dp_0.8"] = static_demand(params, 0.8)

    def stab(st: Stage) -> None:
        data["stability"] = stability(params, fast, smoke, out / "figures" / "stability.png",
                                      params_file)
        data["figures"]["stability"] = "figures/stability.png"

    def estimate(st: Stage) -> None:
        if "scenario2" in results:
            data["impact"] = impact(results["scenario2"])
        data["estimate"] = offset_fits(params)
        data["estimate"]["pipeline"] = pipeline_reading(engine, fast, smoke, params_file)

    def hf(st: Stage) -> None:
        data["hf"] = hf_rows(results, params)

    def identified(st: Stage) -> None:
        data["identified"] = identified_contrast(engine, fast, smoke, params_file, out,
                                                 results, say)

    _stage(stages, "wrench analysis (paper eqs. force_com..force_com3)", wrench, say)
    _stage(stages, f"free flight ({names['freeflight']})", freeflight, say)
    _stage(stages, f"Scenario 1 ({names['scenario1']})", scenario("scenario1"), say)
    _stage(stages, f"Scenario 2 ({names['scenario2']})", scenario("scenario2"), say)
    _stage(stages, "push forces against the paper (figure reaction)", reaction, say)
    _stage(stages, "S1/S2 contrast with the identified unknowns (comshift analyze identify)",
           identified, say)
    _stage(stages, "sensitivity reruns and envelope", sens, say)
    _stage(stages, "linearised stability (comshift analyze stability)", stab, say)
    _stage(stages, "approach transient and the force estimate's thrust models", estimate, say)
    _stage(stages, "h_f comparison table", hf, say)
    data["stages"] = [{"name": s.name, "ok": s.ok and not s.message.startswith("outcome"),
                       "seconds": s.seconds, "message": s.message} for s in stages]
    data["all_passed"] = all(s["ok"] for s in data["stages"])
    atomic_write_text(out / "results.json", json.dumps(jsonable(data), indent=2, allow_nan=False))
    # the report's blocks; the provenance and the platform right after the intro
    from comshift.report.write import blocks, to_html, to_markdown

    bl = blocks(data)
    bl[2:2] = [provenance_block(data), *platform_blocks(data)]
    atomic_write_text(out / "report.md", to_markdown(bl))
    atomic_write_text(out / "report.html", to_html(bl, out))
    say(f"wrote {out / 'report.md'}, {out / 'report.html'} and {out / 'results.json'}")
    return data
