"""Learn a plate schedule with the cross-entropy method (NumPy only) on comshift/Push-v1.

The platform: 7 N per rotor (``studies/push_map_low_thrust.yaml``), with the robustness
study's wall friction U(0.2, 0.8) and motion-capture latency U(5, 40) ms drawn per episode
(``studies/push_map_robust.yaml``; its thrust draw is replaced by the fixed 7 N). The episode
(``push_map`` with its last phases replaced, reference plant): approach, contact at dp = 0.4 m,
20 s for the plate to reach its first target at 10 mm/s, then the push depth ramps from 0.4 m to
``DP_TOP`` (1.4 m, beyond what 7 N rotors can hold at any plate position) over 20 s and holds.
The episode stops at the first run outcome (saturated, contact lost, ...).

* **largest stable push** of an episode: the largest 1 s mean of the true normal force before
  the first outcome event [N];
* **success** at a push depth: the episode got past that depth of the ramp without an event.

The policy is a plate schedule over the commanded push depth: plate targets at dp = 0.4, 0.733,
1.067 and 1.4 m, linear in between (4 numbers in [0, 0.18] m), acting through the ``high``
interface (the push depth follows the scenario's own schedule). The cross-entropy method maximises
the mean largest stable push over ``N_TRAIN`` training draws; every candidate of a generation
is one vehicle of one :class:`~comshift.envs.vector.ComshiftVectorEnv` (one compiled kernel).

The comparison, on ``N_TEST`` held-out draws (other seeds): the paper's fixed plate (0.18 m), the
best fixed plate of the grid 0, 0.03, ..., 0.18 m (chosen on the training draws, as the learned
schedule is), the most robust plate of the robustness map (0.15 m, README) and the learned
schedule; with ``--mujoco-test N`` all of them again on the first N
held-out draws on MuJoCo (single environments: a transfer test, trained on the reference plant).

    PYTHONPATH=src python examples/learn_plate_schedule.py [--quick] [--mujoco-test N] [--out F]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from comshift.envs.vector import ComshiftVectorEnv

DP_TOP = 1.4
#: The episode: push_map's first three phases, the plate phase, the ramp, a short hold.
SETS = {
    "thrust_max": 7.0,
    "phases.plate.plate_target_m": 0.0, "phases.plate.duration_s": 20.0,
    "phases.plate.settle_s": 19.0,
    "phases.hold.dp_m": DP_TOP, "phases.hold.ramp_s": 20.0, "phases.hold.duration_s": 22.0,
    "phases.hold.plate_speed_m_s": 0.01, "phases.hold.settle_s": 1.0,
}
DRAWS = ("friction=uniform:0.2:0.8", "latency=uniform:0.005:0.04")
KNOTS_DP = np.linspace(0.4, DP_TOP, 4)
PLATE_MAX = 0.18
PERIODS = 25  # 0.1 s per environment step
#: The most robust plate position for the largest pushes of the robustness map (README,
#: "Robustness": ``comshift sweep --study studies/push_map_robust.yaml``, MuJoCo).
ROBUST_MAP_BEST = ("robustness_map_best_0.15", 0.15)


def evaluate(schedules: np.ndarray, seeds: list[int]) -> dict[str, np.ndarray]:
    """Run every schedule on every draw: one vehicle each, one vector environment.

    Args:
        schedules: (P, 4) plate targets at :data:`KNOTS_DP` [m].
        seeds: the draws' seeds (the environment seeds of the vehicles).

    Returns:
        ``largest_push_N`` (P, D), ``dp_reached_m`` (P, D): the ramp's push depth at the
        first event (DP_TOP when none), ``outcome`` (P, D).
    """
    p, d = len(schedules), len(seeds)
    n = p * d
    venv = ComshiftVectorEnv(n, "push_map", "high", action_scale="physical", sets=SETS,
                             draws=DRAWS, periods=PERIODS)
    venv.reset(seed=[s for _ in range(p) for s in seeds])
    plate_at = np.repeat(schedules, d, axis=0)
    live = np.ones(n, bool)
    force_hist: list[np.ndarray] = []
    best = np.zeros(n)
    dp_reached = np.full(n, DP_TOP)
    outcome = np.array(["complete"] * n, dtype=object)
    window = round(1.0 / (PERIODS / 250.0))
    while live.any():
        sched = venv.scheduled_actions()  # (n, 2): the scenario's dp and plate target
        dp = sched[:, 0]
        plate = np.array([np.interp(dp[i], KNOTS_DP, plate_at[i]) for i in range(n)])
        _, _, te, tr, info = venv.step(np.c_[dp, plate])
        force_hist.append(np.where(live, info["f_n"], np.nan))
        if len(force_hist) >= window:
            mean = np.mean(force_hist[-window:], axis=0)
            ok = live & ~te
            best[ok] = np.maximum(best[ok], mean[ok])
        ended = live & (te | tr)
        hit = live & te
        dp_reached[hit] = np.minimum(dp[hit], DP_TOP)
        outcome[hit] = info["outcome"][hit]
        live &= ~ended
    return {"largest_push_N": best.reshape(p, d), "dp_reached_m": dp_reached.reshape(p, d),
            "outcome": outcome.reshape(p, d)}


def evaluate_single(schedules: np.ndarray, seeds: list[int], engine: str) -> dict[str, np.ndarray]:
    """:func:`evaluate` with one single environment per episode (any engine, e.g. MuJoCo)."""
    from comshift.envs.single import ComshiftEnv

    env = ComshiftEnv("push_map", "high", action_scale="physical", engine=engine, sets=SETS,
                      draws=DRAWS, periods=PERIODS, record=False)
    window = round(1.0 / (PERIODS / 250.0))
    shape = (len(schedules), len(seeds))
    best, reached = np.zeros(shape), np.full(shape, DP_TOP)
    outcome = np.full(shape, "complete", dtype=object)
    for i, sched in enumerate(schedules):
        for j, seed in enumerate(seeds):
            env.reset(seed=seed)
            forces: list[float] = []
            while True:
                dp = env.scheduled_action()[0]
                _, _, te, tr, info = env.step(np.array([dp, np.interp(dp, KNOTS_DP, sched)]))
                forces.append(info["f_n"])
                if len(forces) >= window and not te:
                    best[i, j] = max(best[i, j], float(np.mean(forces[-window:])))
                if te:
                    reached[i, j], outcome[i, j] = min(dp, DP_TOP), info["outcome"]
                if te or tr:
                    break
    return {"largest_push_N": best, "dp_reached_m": reached, "outcome": outcome}


def cem(seeds: list[int], *, generations: int, population: int, elite: int,
        rng: np.random.Generator) -> tuple[np.ndarray, list[dict]]:
    """The cross-entropy method over the 4 plate targets (Gaussian, clipped to the travel)."""
    mean, std = np.full(4, 0.09), np.full(4, 0.06)
    history = []
    for g in range(generations):
        cand = np.clip(rng.normal(mean, std, (population, 4)), 0.0, PLATE_MAX)
        cand[0] = np.clip(mean, 0.0, PLATE_MAX)  # keep the current mean in the population
        t0 = time.perf_counter()
        score = evaluate(cand, seeds)["largest_push_N"].mean(axis=1)
        top = cand[np.argsort(score)[-elite:]]
        mean, std = top.mean(axis=0), np.maximum(top.std(axis=0), 0.005)
        history.append({"generation": g, "best_N": float(score.max()),
                        "mean_N": float(score.mean()), "plate_mean_m": mean.round(4).tolist(),
                        "wall_s": time.perf_counter() - t0})
        print(f"gen {g}: best {score.max():.2f} N, mean {score.mean():.2f} N, "
              f"schedule {np.round(mean, 3)} ({history[-1]['wall_s']:.1f} s)", flush=True)
    return np.clip(mean, 0.0, PLATE_MAX), history


def summary(res: dict[str, np.ndarray], i: int, dps: tuple[float, ...]) -> dict:
    """Success rates at the push depths ``dps`` and the largest stable push of policy ``i``."""
    push = res["largest_push_N"][i]
    reached = res["dp_reached_m"][i]
    return {"largest_push_mean_N": float(push.mean()),
            "largest_push_min_N": float(push.min()),
            "success": {f"dp_{dp:g}": float(np.mean(reached >= dp)) for dp in dps},
            "outcomes": {o: int(np.sum(res["outcome"][i] == o))
                         for o in sorted(set(res["outcome"][i]))}}


def main() -> None:
    """Train, pick the best fixed plate, evaluate the policies on held-out draws, print JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small populations (a smoke test)")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--mujoco-test", type=int, default=0, metavar="N",
                    help="also evaluate the policies on the first N held-out draws on "
                         "MuJoCo (trained on the reference plant: a transfer test)")
    args = ap.parse_args()
    n_train, n_test = (4, 6) if args.quick else (12, 40)
    gens, pop, elite = (2, 6, 2) if args.quick else (8, 16, 4)
    train = list(range(1000, 1000 + n_train))
    test = list(range(5000, 5000 + n_test))  # held out: never seen in training
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    learned, history = cem(train, generations=gens, population=pop, elite=elite, rng=rng)
    fixed = np.linspace(0.0, PLATE_MAX, 7)
    train_fixed = evaluate(np.repeat(fixed[:, None], 4, axis=1), train)
    best_fixed = float(fixed[np.argmax(train_fixed["largest_push_N"].mean(axis=1))])
    policies = {"paper_fixed_0.18": np.full(4, 0.18), f"best_fixed_{best_fixed:g}":
                np.full(4, best_fixed), ROBUST_MAP_BEST[0]: np.full(4, ROBUST_MAP_BEST[1]),
                "learned": learned}
    res = evaluate(np.stack(list(policies.values())), test)
    dps = (1.0, 1.1, 1.2, 1.3)
    out = {"train_draws": n_train, "test_draws": n_test, "schedule_dp_m": KNOTS_DP.tolist(),
           "learned_plate_m": learned.round(4).tolist(), "best_fixed_plate_m": best_fixed,
           "train_fixed_largest_push_N": dict(zip([f"{v:g}" for v in fixed],
                                                   train_fixed["largest_push_N"].mean(axis=1)
                                                   .round(3).tolist(), strict=True)),
           "held_out": {name: summary(res, i, dps) for i, name in enumerate(policies)},
           "history": history, "wall_s": time.perf_counter() - t0}
    if args.mujoco_test:
        res_mj = evaluate_single(np.stack(list(policies.values())), test[:args.mujoco_test],
                                 "mujoco")
        out["held_out_mujoco"] = {name: summary(res_mj, i, dps)
                                  for i, name in enumerate(policies)}
        out["wall_s"] = time.perf_counter() - t0
    print(json.dumps({k: out[k] for k in ("held_out", "held_out_mujoco") if k in out}, indent=1))
    print(f"learned schedule {learned.round(3)} at dp {KNOTS_DP.round(3)}; best fixed "
          f"{best_fixed:g} m; {out['wall_s']:.0f} s")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
