"""Speed benchmarks: control step, closed-loop real-time factors, batched throughput.

:func:`run_benchmarks` measures, in one process (``comshift bench [--json] [--quick]``):

``control_step``
    One full INTERACTION-mode control step (impedance, geometric attitude, tilt and
    pseudo-inverse allocation, diagnostics) on a vehicle in contact with the plate out:
    ``median_us``, ``p99_us`` through the public API :meth:`Controller.step` (objects in and
    out), ``rows_median_us``, ``rows_p99_us`` through :meth:`Controller.step_rows` (packed rows
    in and out, the path of a real-time node), ``samples``. The garbage collector is paused while
    timing.
``mujoco``
    The ``push`` scenario on MuJoCo (1 kHz physics, 250 Hz control, realistic sensors) through
    :func:`comshift.sim.run.run`: ``real_time_factor`` (simulated / wall time of the loop);
    ``raw_real_time_factor`` and ``raw_steps_per_s``, the same model stepped by MuJoCo alone
    (``mujoco.rollout``, no Python) through the very same trajectory, replaying the run's
    controls; ``ratio`` = real_time_factor / raw_real_time_factor (1 means the controller,
    sensors and glue cost nothing); ``contact_fraction``; ``sim_time_s``; ``scenario``;
    ``contact``, the same figures for a push in contact from the first to the last step
    (:func:`batch_scenario`, 30 s; 10 s in quick), and ``contact_real_time_factor``, its
    real-time factor.
``reference``
    The same scenario on the reference plant: ``real_time_factor``, ``sim_time_s``.
``batch``
    :class:`comshift.sim.fleet.Fleet` throughput, vehicles pushing on the wall from the first
    step (each with its own gains, contact parameters and noise seed), controller and sensors
    included: ``reference`` and ``mujoco``, each a list of ``{"n", "vehicle_steps_per_s",
    "sim_time_s", "wall_time_s", "complete_fraction"}``. A vehicle-step is one 1 ms physics step
    of one vehicle (with a quarter of a 250 Hz control step).
``gym``
    The vector environment (:class:`comshift.envs.vector.ComshiftVectorEnv`, ``high`` actions
    holding the batch scenario's dp = 0.4 m, 25 control periods per environment step) on the
    same scenario, sizes and simulated times as ``batch``, timed in the same run:
    ``reference`` and ``mujoco``, each a list of ``{"n", "env_steps_per_s",
    "vehicle_steps_per_s", "steps", "reset_s", "complete_fraction"}`` (``reset_s``: the wall
    time of the first ``reset``, not in the rates; the vehicles carry no per-vehicle
    variations here, unlike the batch's); None without Gymnasium
    (``pip install 'comshift[gym]'``). An environment step of N vehicles is N env-steps.
``targets``
    Each target of the speed issue: ``value``, ``target``, ``met``.
``machine``
    CPU count, Python, NumPy, Numba and MuJoCo versions; ``quick``; ``load_average_1min`` at the
    start (other work on the machine slows every figure).

``--quick`` shortens the push (plate phases 4 s at 0.1 m/s instead of 44/40 s at 5 mm/s: 48 s
simulated instead of 124 s), times fewer control steps and stops the batches at N = 1,000 with
shorter runs.
"""

from __future__ import annotations

import gc
import os
import platform
import time
from typing import Any

import numpy as np

#: Push shortening of ``--quick``: the two 44 s / 40 s plate phases become 4 s each, the plate
#: moving at 0.1 m/s there (1.8 s for its 0.18 m instead of 36 s at 5 mm/s) so that a phase is
#: long enough for its travel (:func:`comshift.sim.setup.resolve` refuses a shorter one).
QUICK_PUSH = {"phases.5.duration_s": 4.0, "phases.6.duration_s": 4.0,
              "phases.5.settle_s": 2.0, "phases.6.settle_s": 2.0,
              "phases.5.plate_speed_m_s": 0.1, "phases.6.plate_speed_m_s": 0.1}
TARGETS = {
    "control_step_median_us": ("<=", 15.0),
    "mujoco_ratio": (">=", 0.85),
    "mujoco_contact_real_time_factor": (">=", 100.0),
    "reference_real_time_factor": (">=", 700.0),
    "batch_reference_n10000_vehicle_steps_per_s": (">=", 2.0e6),
    "batch_mujoco_n1000_vehicle_steps_per_s": (">=", 2.0e5),
}


def bench_control_step(n: int = 20000) -> dict[str, Any]:
    """Median and p99 of one INTERACTION-mode control step [us], objects and packed rows."""
    from comshift.control import Controller, Estimate, Mode, Reference
    from comshift.control.types import ESTIMATE, OUTPUT, REFERENCE, pack_estimate, pack_reference
    from comshift.model.rotations import rpy_to_R
    from comshift.params import load_params

    p = load_params()
    rng = np.random.default_rng(0)
    ests = [Estimate(p_WB=np.array([0.62, 0.0, 1.0]) + 0.01 * rng.normal(size=3),
                     v_WB_W=0.02 * rng.normal(size=3),
                     R_WB=rpy_to_R(*(0.02 * rng.normal(size=3))),
                     w_WB_B=0.05 * rng.normal(size=3), tilt_rad=0.3, plate_l_m=0.12,
                     in_contact=True) for _ in range(64)]
    ref = Reference(mode=Mode.INTERACTION, p_WD=np.array([0.8, 0.0, 1.0]), plate_goal_m=0.18,
                    plate_speed_m_s=0.005)
    est_rows = np.stack([ESTIMATE.zeros() for _ in ests])
    for e, r in zip(ests, est_rows, strict=True):
        pack_estimate(e, r)
    ref_row, out_row = REFERENCE.zeros(), OUTPUT.zeros()
    pack_reference(ref, ref_row)
    out: dict[str, Any] = {"samples": n}
    c = Controller(p)
    for key, call in (("", lambda k: c.step(0.0, ests[k % 64], ref)),
                      ("rows_", lambda k: c.step_rows(est_rows[k % 64], ref_row, out_row))):
        c.reset(ests[0], Mode.INTERACTION)
        for k in range(500):
            call(k)
        ts = np.empty(n)
        clock = time.perf_counter_ns
        gc.disable()
        try:
            for k in range(n):
                t0 = clock()
                call(k)
                ts[k] = clock() - t0
        finally:
            gc.enable()
        ts *= 1e-3
        out[f"{key}median_us"] = float(np.median(ts))
        out[f"{key}p99_us"] = float(np.percentile(ts, 99))
    return out


def _push_setup(engine: str, quick: bool) -> Any:
    from comshift.scenarios import load_scenario
    from comshift.sim.setup import resolve

    return resolve(load_scenario("push", QUICK_PUSH if quick else {}), engine=engine)


def mujoco_closed_and_raw(setup: Any) -> dict[str, Any]:
    """A MuJoCo run's real-time factor and that of MuJoCo alone on the same trajectory.

    The run goes through :func:`comshift.sim.run.run`; then a fresh plant replays the run's
    controls (every physics step's, rebuilt from the logged commands and the plant's ramps)
    with ``mujoco.rollout``: no Python per step, the same states, the same contacts.
    """
    import mujoco
    from mujoco import rollout

    from comshift.sim.mujoco_plant import mj_controls
    from comshift.sim.run import control_rate, run
    from comshift.sim.setup import make_plant

    res = run(setup, observer=False)
    s, log = res.summary, res.log
    scn = setup.scenario
    plant = make_plant(setup, 1.0 / scn.physics_rate_hz)
    _, n_sub = control_rate(setup)
    speeds = [p.spec.plate_speed_m_s for p in res_plans(setup)]
    phase = log.phase_index.to_numpy()
    omega = log[[f"omega_cmd_{i}_rad_s" for i in range(1, 9)]].to_numpy()
    tilt, plate = log.tilt_cmd_rad.to_numpy(), log.plate_cmd_m.to_numpy()
    controls = np.zeros((len(log) * n_sub, plant.model.nu))
    ms = plant.actuator_row.copy()
    for k in range(len(log)):  # MujocoPlant.step's controls, rebuilt from the logged commands
        v = speeds[phase[k]]
        for j in range(n_sub):
            mj_controls(plant.config, ms, omega[k], tilt[k], plate[k], v is not None,
                        0.0 if v is None else v, plant.state.row, controls[k * n_sub + j])
    m, d = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    seg = 4000
    out_state = np.empty((1, seg, state.size))
    out_sens = np.empty((1, seg, m.nsensordata))
    t_raw = 0.0
    for a in range(0, len(controls), seg):
        c = np.ascontiguousarray(controls[None, a:a + seg])
        k = c.shape[1]
        t0 = time.perf_counter()
        rollout.rollout(m, d, state, c, state=out_state[:, :k], sensordata=out_sens[:, :k])
        t_raw += time.perf_counter() - t0
        state = out_state[0, k - 1].copy()
    sim, rtf = s["sim_time_s"], s["real_time_factor"]
    raw_rtf = sim / t_raw
    return {"sim_time_s": sim, "wall_time_s": s["wall_time_s"], "real_time_factor": rtf,
            "raw_real_time_factor": raw_rtf, "raw_steps_per_s": len(controls) / t_raw,
            "ratio": rtf / raw_rtf, "contact_fraction": float(log.in_contact.mean()),
            "outcome": s["outcome"]}


def res_plans(setup: Any) -> list:
    """The phase plans of a setup."""
    from comshift.sim.phases import plan_phases

    return plan_phases(setup.scenario, setup.plant_params.tip_x_m)


def bench_mujoco(quick: bool) -> dict[str, Any]:
    """``push`` on MuJoCo: closed-loop and raw real-time factors; and a push in contact only."""
    from comshift.sim.setup import resolve

    out = mujoco_closed_and_raw(_push_setup("mujoco", quick))
    out["scenario"] = "push" + (" (quick: plate phases 4 s)" if quick else "")
    contact = mujoco_closed_and_raw(resolve(batch_scenario(10.0 if quick else 30.0),
                                            engine="mujoco"))
    out["contact"] = contact
    out["contact_real_time_factor"] = contact["real_time_factor"]
    return out


def bench_reference(quick: bool) -> dict[str, Any]:
    """Closed-loop real-time factor of ``push`` on the reference plant."""
    from comshift.sim.run import run

    s = run(_push_setup("reference", quick), observer=False).summary
    return {"scenario": "push" + (" (quick: plate phases 4 s)" if quick else ""),
            "sim_time_s": s["sim_time_s"], "wall_time_s": s["wall_time_s"],
            "real_time_factor": s["real_time_factor"], "outcome": s["outcome"]}


def batch_scenario(duration_s: float) -> Any:
    """A push from the first step: the tip starts on the wall, dp = 0.4 m in 0.5 s."""
    from comshift.params import load_params
    from comshift.scenarios import Scenario

    x0 = 1.0 - load_params().tip_x_m
    return Scenario.model_validate({
        "name": "batch_push", "seed": 0, "wall": {"enabled": True, "x_m": 1.0},
        "initial": {"p_WB_m": [x0, 0.0, 1.0]},
        "phases": [{"name": "push", "duration_s": duration_s, "mode": "interaction",
                    "dp_m": 0.4, "ramp_s": min(0.5, duration_s)}]})


def bench_batch(engine: str, sizes: tuple[int, ...], sim_s: dict[int, float]) -> list[dict]:
    """Throughput of :class:`Fleet` at each N (vehicles with their own gains and seeds)."""
    from comshift.sim.fleet import Fleet
    from comshift.sim.setup import resolve

    rows = []
    for n in sizes:
        setup = resolve(batch_scenario(sim_s[n]), engine=engine)
        b = Fleet.perturbed(setup, n, seed=n)
        r = b.run()
        rows.append({"n": n, "vehicle_steps_per_s": r.vehicle_steps_per_s,
                     "sim_time_s": sim_s[n], "wall_time_s": r.wall_time_s,
                     "complete_fraction": float(np.mean([o == "complete" for o in r.outcome]))})
    return rows


def bench_gym(engine: str, sizes: tuple[int, ...],
              sim_s: dict[int, float]) -> list[dict] | None:
    """Throughput of the vector environment at each N (see ``gym`` in the module docstring).

    Args:
        engine: ``reference`` or ``mujoco``.
        sizes: the numbers of vehicles N.
        sim_s: simulated time [s] timed per N (at least one environment step).

    Returns:
        One row per N, or None when Gymnasium is not installed.
    """
    try:
        from comshift.envs.vector import ComshiftVectorEnv
    except ImportError:
        return None
    from comshift.sim.run import control_rate
    from comshift.sim.setup import resolve

    rate, n_sub = control_rate(resolve(batch_scenario(1.0), engine=engine))
    rows = []
    for n in sizes:
        venv = ComshiftVectorEnv(1, batch_scenario(1.0), "high", engine=engine)
        h = venv.task.periods / rate  # one environment step [s]
        steps = max(1, round(sim_s[n] / h))
        # a warm-up step (loads the kernels), then the timed ones, all before the scenario ends
        venv = ComshiftVectorEnv(n, batch_scenario((steps + 2) * h), "high",
                                 action_scale="physical", engine=engine)
        t0 = time.perf_counter()
        venv.reset(seed=n)
        reset_s = time.perf_counter() - t0
        act = np.tile([0.4, 0.0], (n, 1))
        venv.step(act)
        t0 = time.perf_counter()
        for _ in range(steps):
            info = venv.step(act)[4]
        wall = time.perf_counter() - t0
        rows.append({"n": n, "env_steps_per_s": n * steps / wall,
                     "vehicle_steps_per_s": n * steps * venv.task.periods * n_sub / wall,
                     "steps": steps, "reset_s": reset_s,
                     "complete_fraction": float(np.mean(np.isin(info["outcome"],
                                                                   ("running", "complete"))))})
        del venv
    return rows


def run_benchmarks(*, quick: bool = False) -> dict[str, Any]:
    """All benchmarks (see the module docstring for the keys)."""
    import mujoco
    import numba

    out: dict[str, Any] = {"machine": {
        "cpus": os.cpu_count(), "python": platform.python_version(), "numpy": np.__version__,
        "numba": numba.__version__, "mujoco": mujoco.__version__, "quick": quick,
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}}
    out["control_step"] = bench_control_step(5000 if quick else 20000)
    out["mujoco"] = bench_mujoco(quick)
    out["reference"] = bench_reference(quick)
    if quick:
        ref_sizes = mj_sizes = (1, 100, 1000)
        ref_s = {1: 2.0, 100: 1.0, 1000: 0.5}
        mj_s = {1: 1.0, 100: 0.4, 1000: 0.2}
    else:
        ref_sizes = mj_sizes = (1, 100, 1000, 10000)
        ref_s = {1: 4.0, 100: 2.0, 1000: 1.0, 10000: 0.5}
        mj_s = {1: 2.0, 100: 1.0, 1000: 0.5, 10000: 0.2}
    out["batch"] = {"reference": bench_batch("reference", ref_sizes, ref_s),
                    "mujoco": bench_batch("mujoco", mj_sizes, mj_s)}
    out["gym"] = {"reference": bench_gym("reference", ref_sizes, ref_s),
                  "mujoco": bench_gym("mujoco", mj_sizes, mj_s)}
    out["targets"] = targets(out)
    return out


def targets(out: dict[str, Any]) -> dict[str, Any]:
    """Each target with its measured value (None where not measured, e.g. N = 10,000 in quick)."""

    def batch(engine: str, n: int) -> float | None:
        row = [r for r in out["batch"][engine] if r["n"] == n]
        return row[0]["vehicle_steps_per_s"] if row else None

    values = {
        "control_step_median_us": out["control_step"]["median_us"],
        "mujoco_ratio": out["mujoco"]["ratio"],
        "mujoco_contact_real_time_factor": out["mujoco"]["contact_real_time_factor"],
        "reference_real_time_factor": out["reference"]["real_time_factor"],
        "batch_reference_n10000_vehicle_steps_per_s": batch("reference", 10000),
        "batch_mujoco_n1000_vehicle_steps_per_s": batch("mujoco", 1000),
    }
    res = {}
    for key, (op, goal) in TARGETS.items():
        v = values[key]
        met = None if v is None else (v <= goal if op == "<=" else v >= goal)
        res[key] = {"value": v, "target": f"{op} {goal:g}", "met": met}
    return res
