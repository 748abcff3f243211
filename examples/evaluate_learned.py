"""The PPO policy of ``examples/train_ppo.py`` on MuJoCo held-out draws against fixed plates.

Trained on the reference plant; tested here on the other engine (MuJoCo) on ``--draws``
held-out domain draws (seeds ``--seed0`` on, none seen in training: training seeds its vehicles
from 0 and draws its later episodes from their generators), paired: every policy meets the same
draws and the same sensor noise (the same environment seed).

The policies (``push_map``, ``high`` interface, the ``hold`` reward):

* ``ppo``: the trained policy, its mean action (deterministic);
* ``paper``: the scenario's own schedule, the paper's fixed plate 0.18 m and hold depth
  dp = 1.2 m;
* ``best_fixed``: the same schedule with the fixed plate l and hold depth dp (the ramp from
  the contact depth 0.4 m scaled to it) that score best on the reference plant over ``--select``
  training draws, grid l in {0, 0.06, 0.12, 0.18} m, dp in {1.0, 1.2, ..., 2.0} m.

The score of an episode is its ``hold`` return (the push force held while the tip is stuck,
friction carries at most 10 %, rotors keep margin, body level, in 10 N s; a termination costs
114, the return of 30 N held for the 38 s scenario). Paired comparison of ppo against each
fixed policy: mean difference with its 95 % t interval, the paired t-test's and the Wilcoxon
signed-rank test's two-sided p-values. Also per policy: outcomes, held impulse [N s], the
mean force in the last 10 s while held, the largest pitch [deg], the mean commanded dp and plate
in the last 10 s. Written as JSON to ``--out``.

    PYTHONPATH=src python examples/evaluate_learned.py --draws 100 --out runs/learn/eval.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter

import numpy as np
from scipy import stats

from comshift.envs import core
from comshift.envs.vector import ComshiftVectorEnv

DRAWS = ("friction=uniform:0.2:0.8", "thrust_max=uniform:6:9", "latency=uniform:0.005:0.04")
CONTACT_DP, PAPER_DP, PAPER_PLATE = 0.4, 1.2, 0.18
GRID_PLATE = (0.0, 0.06, 0.12, 0.18)
GRID_DP = (1.0, 1.2, 1.4, 1.6, 1.8, 2.0)


def fixed_actions(env: ComshiftVectorEnv, dp: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """(N, 2) unit actions: the schedule with hold depth ``dp`` and fixed plate ``plate``."""
    phys = np.stack([core.scheduled_action(env.vehs[i], env._table, env.task)
                     for i in range(env.num_envs)])
    d = phys[:, 0]
    deep = d > CONTACT_DP
    phys[deep, 0] = CONTACT_DP + (d[deep] - CONTACT_DP) * (dp[deep] - CONTACT_DP) / (
        PAPER_DP - CONTACT_DP)
    phys[:, 1] = np.where(phys[:, 1] > 0.0, plate, 0.0)
    return core.from_physical(env.task, phys).astype(np.float32)


def rollout(env: ComshiftVectorEnv, seeds: list[int], policy) -> dict[str, np.ndarray]:
    """One episode per slot (slot i seeded ``seeds[i]``); per-slot scores and diagnostics."""
    n = env.num_envs
    obs, _ = env.reset(seed=seeds)
    h = env.task.periods / 250.0
    alive = np.ones(n, bool)
    ret, impulse, pitch = np.zeros(n), np.zeros(n), np.zeros(n)
    late_f, late_held, late_dp, late_pl, late_n = (np.zeros(n) for _ in range(5))
    outcome = np.array(["running"] * n, dtype=object)
    t_end = 38.0
    steps = 0
    while alive.any():
        steps += 1
        if steps % 50 == 0:
            print(f"  step {steps}: {int(alive.sum())} of {n} episodes running", flush=True)
        a = policy(env, obs)
        obs, r, te, tr, info = env.step(a)
        ret[alive] += r[alive]
        held = info["push_held"]
        impulse[alive] += (h * info["f_n"] * held)[alive]
        R = info["R_WB"].reshape(n, 3, 3)
        pitch[alive] = np.maximum(pitch[alive], np.degrees(np.arcsin(
            np.clip(np.abs(R[:, 2, 0]), 0, 1)))[alive])
        late = alive & (info["t"] > t_end - 10.0)
        late_n[late] += 1
        late_f[late] += (info["f_n"] * held)[late]
        late_held[late] += held[late]
        late_dp[late] += info["action_physical"][late, 0]
        late_pl[late] += info["action_physical"][late, 1]
        ended = alive & (te | tr)
        outcome[ended] = info["outcome"][ended]
        alive &= ~ended
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"return": ret, "impulse_Ns": impulse, "max_pitch_deg": pitch,
                "late_force_held_N": late_f / np.maximum(late_held, 1),
                "late_held_share": late_held / np.maximum(late_n, 1),
                "late_dp_m": late_dp / np.maximum(late_n, 1),
                "late_plate_m": late_pl / np.maximum(late_n, 1), "outcome": outcome}


def select_best_fixed(n_draws: int) -> tuple[float, float, list[dict[str, float]]]:
    """The grid's (dp, plate) of the best mean hold return on reference training draws."""
    combos = [(d, p) for d in GRID_DP for p in GRID_PLATE]
    env = ComshiftVectorEnv(len(combos) * n_draws, "push_map", "high", draws=DRAWS)
    dp = np.repeat([c[0] for c in combos], n_draws)
    pl = np.repeat([c[1] for c in combos], n_draws)
    seeds = [s for _ in combos for s in range(n_draws)]
    res = rollout(env, seeds, lambda e, o: fixed_actions(e, dp, pl))
    means = res["return"].reshape(len(combos), n_draws).mean(axis=1)
    table = [{"dp_m": c[0], "plate_m": c[1], "mean_return": round(float(m), 2)}
             for c, m in zip(combos, means, strict=True)]
    best = combos[int(np.argmax(means))]
    return best[0], best[1], table


def main(argv: list[str] | None = None) -> int:
    """Select the best fixed plate, run the three policies on MuJoCo, compare them paired."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="runs/learn/sb3/model.zip")
    ap.add_argument("--draws", type=int, default=100)
    ap.add_argument("--select", type=int, default=16, help="training draws for best_fixed")
    ap.add_argument("--seed0", type=int, default=100_000)
    ap.add_argument("--engine", default="mujoco")
    ap.add_argument("--out", default="runs/learn/eval.json")
    ap.add_argument("--best-fixed", default=None, metavar="DP,PLATE",
                    help="skip the selection: this hold depth and plate [m] as best_fixed")
    args = ap.parse_args(argv)

    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    if args.best_fixed:
        best_dp, best_pl = (float(x) for x in args.best_fixed.split(","))
        table: list[dict[str, float]] = []
    else:
        best_dp, best_pl, table = select_best_fixed(args.select)
    print(f"best fixed on the reference plant: dp {best_dp} m, plate {best_pl} m "
          f"({time.perf_counter() - t0:.0f} s)", flush=True)
    model = PPO.load(args.model, device="cpu")
    d = args.draws
    names = ("ppo", "paper", "best_fixed")
    env = ComshiftVectorEnv(3 * d, "push_map", "high", engine=args.engine, draws=DRAWS)
    dp = np.r_[np.full(d, PAPER_DP), np.full(d, PAPER_DP), np.full(d, best_dp)]
    pl = np.r_[np.zeros(d), np.full(d, PAPER_PLATE), np.full(d, best_pl)]

    def policy(e: ComshiftVectorEnv, obs: np.ndarray) -> np.ndarray:
        a = fixed_actions(e, dp, pl)
        a[:d] = model.predict(obs[:d], deterministic=True)[0]
        return np.clip(a, -1.0, 1.0)

    seeds = [args.seed0 + j for _ in names for j in range(d)]
    res = rollout(env, seeds, policy)
    out: dict[str, object] = {"engine": args.engine, "draws": d, "draw_texts": list(DRAWS),
                              "seed0": args.seed0, "best_fixed": {"dp_m": best_dp,
                                                                  "plate_m": best_pl},
                              "grid_reference": table}
    per: dict[str, dict[str, object]] = {}
    for k, name in enumerate(names):
        sl = slice(k * d, (k + 1) * d)
        per[name] = {key: round(float(np.mean(v[sl])), 3) for key, v in res.items()
                     if key != "outcome"}
        per[name]["outcomes"] = dict(Counter(res["outcome"][sl].tolist()))
    out["policies"] = per
    ppo_r = res["return"][:d]
    cmp = {}
    for k, name in enumerate(names[1:], start=1):
        diff = ppo_r - res["return"][k * d:(k + 1) * d]
        half = stats.t.ppf(0.975, d - 1) * diff.std(ddof=1) / np.sqrt(d)
        w = stats.wilcoxon(diff) if np.any(diff != 0) else None
        cmp[f"ppo_minus_{name}"] = {
            "mean": round(float(diff.mean()), 3), "ci95": [round(float(diff.mean() - half), 3),
                                                          round(float(diff.mean() + half), 3)],
            "ppo_better_draws": int((diff > 0).sum()),
            "t_test_p": float(stats.ttest_rel(ppo_r, res["return"][k * d:(k + 1) * d]).pvalue),
            "wilcoxon_p": None if w is None else float(w.pvalue)}
    out["paired"] = cmp
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    out["load_1min"] = os.getloadavg()[0]
    text = json.dumps(out, indent=1)
    print(text)
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as f:
        f.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
