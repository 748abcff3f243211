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

The comparison, on ``--test-draws`` held-out draws (other seeds, 40 by default): every fixed
plate of the grid 0, 0.03, ..., 0.18 m (among them the paper's 0.18 m, the most robust plate of
the robustness map, 0.15 m, the best fixed plate on the training draws and the best on the
held-out draws themselves) and the learned schedule, its knots rounded to the millimetre (what
is published is what is evaluated). With ``--mujoco-test N`` all of them again on the first N
held-out draws on MuJoCo (batched: one :class:`~comshift.envs.vector.ComshiftVectorEnv` per
chunk; a transfer test, trained on the reference plant). ``--knots`` skips the training and
evaluates the given knots as the learned schedule (to check a published table).

Paired tests of the learned schedule against the fixed plates, per engine, on the same draws:
the exact McNemar test on success to each push depth (two-sided binomial test on the discordant
draws) and, on the largest stable push, the exact sign test and the Wilcoxon signed-rank test.

    PYTHONPATH=src python examples/learn_plate_schedule.py [--quick] [--test-draws N]
        [--mujoco-test N] [--knots A,B,C,D] [--out F]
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


def evaluate(schedules: np.ndarray, seeds: list[int], engine: str = "reference",
             chunk: int = 0) -> dict[str, np.ndarray]:
    """Run every schedule on every draw: one vehicle each, in vector environments.

    Args:
        schedules: (P, 4) plate targets at :data:`KNOTS_DP` [m].
        seeds: the draws' seeds (the environment seeds of the vehicles).
        engine: ``reference`` or ``mujoco`` (both batched).
        chunk: at most this many schedules per vector environment (0: all in one).

    Returns:
        ``largest_push_N`` (P, D), ``dp_reached_m`` (P, D): the ramp's push depth at the
        first event (DP_TOP when none), ``outcome`` (P, D).
    """
    step = len(schedules) if chunk <= 0 else chunk
    parts = [_evaluate(schedules[i:i + step], seeds, engine)
             for i in range(0, len(schedules), step)]
    return {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}


def _evaluate(schedules: np.ndarray, seeds: list[int], engine: str) -> dict[str, np.ndarray]:
    """:func:`evaluate` in one vector environment of P x D vehicles."""
    p, d = len(schedules), len(seeds)
    n = p * d
    venv = ComshiftVectorEnv(n, "push_map", "high", action_scale="physical", sets=SETS,
                             draws=DRAWS, periods=PERIODS, engine=engine)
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
    venv.close()
    return {"largest_push_N": best.reshape(p, d), "dp_reached_m": dp_reached.reshape(p, d),
            "outcome": outcome.reshape(p, d)}


def mcnemar_exact(a_ok: np.ndarray, b_ok: np.ndarray) -> dict[str, float | int]:
    """Exact McNemar test of paired successes: two-sided binomial test on the discordant draws.

    Args:
        a_ok: (D,) bool, success of policy a on the draws.
        b_ok: (D,) bool, success of policy b on the same draws.

    Returns:
        ``a_only``, ``b_only`` (discordant counts) and ``p`` (1.0 without discordant draws).
    """
    from scipy.stats import binomtest

    a_only, b_only = int(np.sum(a_ok & ~b_ok)), int(np.sum(b_ok & ~a_ok))
    n = a_only + b_only
    return {"a_only": a_only, "b_only": b_only,
            "p": float(binomtest(a_only, n, 0.5).pvalue) if n else 1.0}


def paired_push_tests(a: np.ndarray, b: np.ndarray) -> dict[str, float | int | None]:
    """Paired tests on the largest stable push of two policies on the same draws [N].

    Returns:
        ``median_diff_N`` (median of a - b), ``a_higher``, ``b_higher`` (draws, ties
        excluded), ``sign_p`` (exact two-sided sign test) and ``wilcoxon_p`` (signed-rank,
        two-sided; None when every difference is zero).
    """
    from scipy.stats import binomtest, wilcoxon

    diff = np.asarray(a, float) - np.asarray(b, float)
    up, down = int(np.sum(diff > 0)), int(np.sum(diff < 0))
    nz = diff[diff != 0]
    return {"median_diff_N": float(np.median(diff)), "a_higher": up, "b_higher": down,
            "sign_p": float(binomtest(up, up + down, 0.5).pvalue) if up + down else 1.0,
            "wilcoxon_p": float(wilcoxon(nz).pvalue) if len(nz) else None}


def compare(res: dict[str, np.ndarray], names: list[str], learned: str,
            dps: tuple[float, ...]) -> dict[str, dict]:
    """The learned schedule against every other policy on the same draws.

    :func:`mcnemar_exact` on success to each depth of ``dps`` [m], :func:`paired_push_tests`
    on the largest push.
    """
    i = names.index(learned)
    out = {}
    for j, name in enumerate(names):
        if j == i:
            continue
        out[name] = {"largest_push": paired_push_tests(res["largest_push_N"][i],
                                                       res["largest_push_N"][j]),
                     "success": {f"dp_{dp:g}": mcnemar_exact(res["dp_reached_m"][i] >= dp,
                                                             res["dp_reached_m"][j] >= dp)
                                 for dp in dps}}
    return out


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


def parse_knots(text: str) -> np.ndarray:
    """``A,B,C,D``: four plate targets at :data:`KNOTS_DP` [m], within the plate's travel."""
    knots = np.array([float(v) for v in text.split(",")])
    if knots.shape != (4,) or np.any(knots < 0) or np.any(knots > PLATE_MAX):
        raise SystemExit(f"--knots: four plate targets in [0, {PLATE_MAX}] m, got {text!r}")
    return knots


def held_out(policies: dict[str, np.ndarray], seeds: list[int], engine: str,
             dps: tuple[float, ...]) -> dict:
    """Every policy on the held-out draws of one engine: summaries and the paired tests."""
    names = list(policies)
    t0 = time.perf_counter()
    res = evaluate(np.stack(list(policies.values())), seeds, engine,
                   chunk=0 if engine == "reference" else 2)
    summ = {name: summary(res, i, dps) for i, name in enumerate(names)}
    best = max((n for n in names if n.startswith("fixed_")),
               key=lambda n: (summ[n]["success"][f"dp_{dps[-2]:g}"],
                              summ[n]["largest_push_mean_N"]))
    return {"draws": len(seeds), "policies": summ, "best_fixed_held_out": best,
            "learned_vs": compare(res, names, "learned", dps),
            "per_draw": {name: {"largest_push_N": res["largest_push_N"][i].round(4).tolist(),
                                "dp_reached_m": res["dp_reached_m"][i].round(4).tolist(),
                                "outcome": res["outcome"][i].tolist()}
                         for i, name in enumerate(names)},
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    """Train (or take ``--knots``), evaluate the policies on held-out draws, print JSON."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small populations (a smoke test)")
    ap.add_argument("--out", help="write the results as JSON here")
    ap.add_argument("--test-draws", type=int, default=0, metavar="N",
                    help="held-out draws (seeds 5000 on; default 40, --quick 6)")
    ap.add_argument("--knots", help="A,B,C,D: evaluate these plate targets [m] at the knots as "
                                    "the learned schedule, without training")
    ap.add_argument("--mujoco-test", type=int, default=0, metavar="N",
                    help="also evaluate the policies on the first N held-out draws on "
                         "MuJoCo (trained on the reference plant: a transfer test)")
    args = ap.parse_args()
    n_train, n_test = (4, 6) if args.quick else (12, 40)
    n_test = args.test_draws or n_test
    gens, pop, elite = (2, 6, 2) if args.quick else (8, 16, 4)
    train = list(range(1000, 1000 + n_train))
    test = list(range(5000, 5000 + n_test))  # held out: never seen in training
    t0 = time.perf_counter()
    fixed = np.linspace(0.0, PLATE_MAX, 7)
    out: dict = {"train_draws": n_train, "test_draws": n_test,
                 "schedule_dp_m": KNOTS_DP.tolist()}
    if args.knots:
        learned, out["knots_given"] = parse_knots(args.knots), True
    else:
        learned, out["history"] = cem(train, generations=gens, population=pop, elite=elite,
                                      rng=np.random.default_rng(0))
        train_fixed = evaluate(np.repeat(fixed[:, None], 4, axis=1), train)
        out["best_fixed_plate_m"] = float(
            fixed[np.argmax(train_fixed["largest_push_N"].mean(axis=1))])
        out["train_fixed_largest_push_N"] = dict(zip(
            [f"{v:g}" for v in fixed],
            train_fixed["largest_push_N"].mean(axis=1).round(3).tolist(), strict=True))
    learned = np.round(learned, 3)  # the published knots are the evaluated ones
    out["learned_plate_m"] = learned.tolist()
    policies = {f"fixed_{v:.2f}": np.full(4, round(float(v), 3)) for v in fixed}
    policies["learned"] = learned
    dps = (1.0, 1.1, 1.2, 1.3)
    out["held_out"] = held_out(policies, test, "reference", dps)
    if args.mujoco_test:
        out["held_out_mujoco"] = held_out(policies, test[:args.mujoco_test], "mujoco", dps)
    out["wall_s"] = time.perf_counter() - t0
    print(json.dumps({k: {q: v for q, v in out[k].items() if q != "per_draw"}
                      for k in ("held_out", "held_out_mujoco") if k in out}, indent=1))
    print(f"learned schedule {learned} at dp {KNOTS_DP.round(3)}; {out['wall_s']:.0f} s")
    if args.out:
        write_json_atomic(args.out, out)


def write_json_atomic(path: str, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary file and a rename."""
    import os
    import tempfile

    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1)
        os.chmod(tmp, 0o644)  # mkstemp's 0600 is not what a results file needs
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


if __name__ == "__main__":
    main()
