"""``comshift reproduce``: re-run the paper's analyses and experiments and write a report.

Stages: the wrench analysis, the free-flight tests, Scenario 1, Scenario 2, a small set of
sensitivity reruns (what would make the simulation disagree less with the paper), the h_f table,
then ``report.md``, ``report.html`` (figures embedded, no server needed) and ``results.json``.
A failing stage is reported and the others still run.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from comshift import __version__
from comshift.params import PlatformParams, load_params
from comshift.scenarios import load_scenario
from comshift.sim.run import run
from comshift.sim.setup import resolve
from comshift.sim.summary import RunResult, write_outputs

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


def _run_scenario(name: str, engine: str, out: Path, smoke: bool = False,
                  params_file: str | None = None) -> RunResult:
    sets = smoke_sets(name) if smoke else None
    res = run(resolve(load_scenario(name, sets), engine=engine, params_file=params_file))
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

    Stable: contact never broke and the force std is below 10 % of the mean (after the phase's
    settling time).
    """
    f, s, c = ph.get("f_contact_mean_N"), ph.get("f_contact_std_N"), ph.get("contact_fraction")
    return bool(f and c == 1.0 and s is not None and s < 0.1 * f)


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
            "f_mean_N": None if f is None or (isinstance(f, float) and math.isnan(f)) else f,
            "f_std_N": r.get("push.f_contact_std_N"),
            "contact_fraction": r.get("push.contact_fraction"),
            "stable": bool(r["outcome"] == "complete" and stable({
                "f_contact_mean_N": f, "f_contact_std_N": r.get("push.f_contact_std_N"),
                "contact_fraction": r.get("push.contact_fraction")})),
        })
    return rows


def static_demand(params: PlatformParams, dp: float) -> list[dict[str, float]]:
    """Per-rotor thrust [N] a level, frictionless push at depth dp needs, at l = 0 and 0.18 m.

    From the statics of erratum 2 with f = K_x dp / (1 + K_x / k): back rotors
    T_b = sqrt((m g (1 - d/L) / 2)^2 + f^2), front rotors T_f = m g (1 + d/L) / 2, each over 4.
    """
    m, g, L = params.mass.total_kg, params.gravity_m_s2, params.geometry.arm_x_m
    K, k = params.control.K_p[0], params.contact.stiffness_n_m
    f = K * dp / (1 + K / k)
    rows = []
    for l in (0.0, params.plate.operational_max_m):
        d = params.com_ratio * l
        back = math.hypot(m * g * (1 - d / L) / 2, f) / 4
        rows.append({"plate_l_m": l, "push_N": f, "back_rotor_N": back,
                     "front_rotor_N": m * g * (1 + d / L) / 2 / 4})
    return rows


def pitch_stiffness(params: PlatformParams) -> dict[str, float]:
    """Pitch stiffnesses of a level push [N m/rad] and the force where the wall's wins.

    The normal force f at the tip, (L + L0) ahead of O_B, gives a destabilising pitch stiffness
    f (L + L0) (pitching tilts its lever arm); the attitude law's K_R,y resists. With the tip pinned
    by friction, pitching must also lift O_B against the impedance K_z: K_z (L + L0)^2 more.
    """
    x_T = params.tip_x_m
    k_R = params.control.K_R[1]
    return {"K_R_pitch_Nm_rad": k_R, "tip_x_m": x_T,
            "critical_force_frictionless_N": k_R / x_T,
            "friction_pinned_extra_Nm_rad": params.control.K_p[2] * x_T**2}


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
              f"`{pl['params_file']}`, sha1 {pl['params_file_sha1']}), not the paper's "
              "prototype: the simulated figures below are this platform's, the paper's numbers "
              "beside them are the paper's prototype's. The stages still run the paper's "
              "scenarios (their depths, plate targets and timing). Values that differ from the "
              "paper's:"),
        ("table", ["key", "this platform", "paper's platform", "unit", "source"], rows),
    ]


def provenance_block(data: dict[str, Any]) -> tuple[str, str]:
    """One report paragraph: how this report was made (command, parameters and their hash)."""
    pv = data["provenance"]
    where = f"`{pv['params_file']}`" if pv["params_file"] else "the bundled default"
    return ("p", f"Provenance: `{pv['command']}`; parameters {where} (resolved, sha1 "
                 f"{pv['params_hash']}; every value in results.json under provenance); each "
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
            "differences": platform_differences(params)}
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
        figures.tracking_position(res.log, out / "figures" / "real_tests_lin.png",
                                  f"Position tracking ({names['freeflight']}, {engine}){tag}")
        figures.tracking_attitude(res.log, out / "figures" / "real_tests_att.png",
                                  f"Attitude tracking ({names['freeflight']}, {engine}){tag}")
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
        K, k = params.control.K_p[0], params.contact.stiffness_n_m
        for r in rows:
            r["f_impedance_N"] = K * r["dp_m"] / (1 + K / k)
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
        data["pitch_stiffness"] = pitch_stiffness(params)

    def hf(st: Stage) -> None:
        data["hf"] = hf_rows(results, params)

    _stage(stages, "wrench analysis (paper eqs. force_com..force_com3)", wrench, say)
    _stage(stages, f"free flight ({names['freeflight']})", freeflight, say)
    _stage(stages, f"Scenario 1 ({names['scenario1']})", scenario("scenario1"), say)
    _stage(stages, f"Scenario 2 ({names['scenario2']})", scenario("scenario2"), say)
    _stage(stages, "push forces against the paper (figure reaction)", reaction, say)
    _stage(stages, "sensitivity reruns and envelope", sens, say)
    _stage(stages, "h_f comparison table", hf, say)
    data["stages"] = [{"name": s.name, "ok": s.ok and not s.message.startswith("outcome"),
                       "seconds": s.seconds, "message": s.message} for s in stages]
    data["all_passed"] = all(s["ok"] for s in data["stages"])
    (out / "results.json").write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False))
    # the report's blocks; the provenance and the platform right after the intro
    from comshift.report.write import blocks, to_html, to_markdown

    bl = blocks(data)
    bl[2:2] = [provenance_block(data), *platform_blocks(data)]
    (out / "report.md").write_text(to_markdown(bl), encoding="utf-8")
    (out / "report.html").write_text(to_html(bl, out), encoding="utf-8")
    say(f"wrote {out / 'report.md'}, {out / 'report.html'} and {out / 'results.json'}")
    return data


def _jsonable(x: Any) -> Any:
    """NaN and inf to None, NumPy scalars to Python, recursively."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
