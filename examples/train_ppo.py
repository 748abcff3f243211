"""Train Stable-Baselines3 PPO on comshift/Push-v2, domain-randomised, on the reference plant.

The environment is :func:`comshift.envs.sb3_vec_env`: ``N`` vehicles of ``push_map`` with the
``high`` interface (each step 0.1 s: push depth dp and plate target, actions in [-1, 1]) in one
compiled kernel, the ``hold`` reward (the push force counted only while the tip is stuck, the
wall's friction carries little, the rotors keep thrust margin and the body is level; a flip or
a saturation costs a whole episode's worth). Every episode draws the wall friction, the
per-rotor thrust limit and the motion-capture latency (:data:`DRAWS`).

Training stops at ``--steps`` environment steps or after ``--minutes`` of wall time, whichever
comes first. Written under ``--out``: ``curve.csv`` (environment steps, wall time [s], mean
return of the episodes ended in the rollout, their count), ``model.zip`` (the policy),
``summary.json`` and the learning curve figure ``--figure``. Before and after training, the
deterministic policy (its mean action) is scored on ``--eval-episodes`` held-out draws (seeds
``--eval-seed0`` on; training seeds its slots from ``--seed``), beside the paper's own schedule
on the same draws (``eval_before``, ``eval_after``, ``eval_scheduled`` in the summary).

    PYTHONPATH=src python examples/train_ppo.py --minutes 12 --out runs/learn/sb3
    (needs pip install 'comshift[learn]')
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import numpy as np

#: Domain randomisation of every training episode (``comshift sweep --draw`` texts).
DRAWS = ("friction=uniform:0.2:0.8", "thrust_max=uniform:6:9", "latency=uniform:0.005:0.04")
SCENARIO = "push_map"


def make_env(n: int, seed: int = 0):
    """The SB3 VecEnv of ``n`` randomised vehicles, monitored (episode returns)."""
    from stable_baselines3.common.vec_env import VecMonitor

    import comshift.envs

    venv = comshift.envs.sb3_vec_env(n, SCENARIO, "high", draws=DRAWS)
    venv.seed(seed)
    return VecMonitor(venv)


def evaluate(predict, episodes: int, seed0: int) -> dict[str, float]:
    """The return's mean and standard error over ``episodes`` held-out draws, one episode each.

    Slot i is seeded ``seed0 + i`` (the training's draws); ``predict(env, obs) -> actions``.
    """
    from comshift.envs.vector import ComshiftVectorEnv

    env = ComshiftVectorEnv(episodes, SCENARIO, "high", draws=DRAWS)
    obs, _ = env.reset(seed=[seed0 + i for i in range(episodes)])
    alive = np.ones(episodes, bool)
    ret = np.zeros(episodes)
    while alive.any():
        obs, r, te, tr, _ = env.step(np.clip(predict(env, obs), -1.0, 1.0).astype(np.float32))
        ret[alive] += r[alive]
        alive &= ~(te | tr)
    env.close()
    return {"mean": round(float(ret.mean()), 3),
            "sem": round(float(ret.std(ddof=1) / np.sqrt(episodes)), 3), "episodes": episodes}


def plot_curve(rows: list[dict[str, float]], path: Path, title: str,
               evals: dict[str, object] | None = None) -> None:
    """The learning curve: mean episode return against environment steps.

    With ``evals`` (the summary): the held-out deterministic returns before and after training
    and the paper's schedule's on the same draws.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["env_steps"] for r in rows if r["episodes"] > 0]
    ret = [r["mean_return"] for r in rows if r["episodes"] > 0]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(steps, ret, marker=".", label="training episodes (stochastic policy)")
    if evals:
        end = evals["env_steps"]
        for key, x, style, label in (("eval_before", 0, "s", "held-out, mean action"),
                                     ("eval_after", end, "s", None),
                                     ("eval_scheduled", end, "x", "held-out, paper's schedule")):
            e = evals[key]
            ax.errorbar([x], [e["mean"]], yerr=[e["sem"]], fmt=style, color="C3" if
                        style == "s" else "k", capsize=3, label=label)
        ax.legend(fontsize=7, loc="lower right")
    ax.set_xlabel("environment steps (0.1 s each)")
    ax.set_ylabel("mean episode return (hold reward)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Train, write the curve, the model and the summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--steps", type=int, default=2_000_000, help="environment steps at most")
    ap.add_argument("--minutes", type=float, default=12.0, help="wall time at most")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log-std", type=float, default=-1.5,
                    help="initial log standard deviation of the unit actions (exploration)")
    ap.add_argument("--out", default="runs/learn/sb3")
    ap.add_argument("--figure", default="docs/figures/learn_sb3_ppo.png")
    ap.add_argument("--eval-episodes", type=int, default=32,
                    help="held-out draws for the deterministic return before and after")
    ap.add_argument("--eval-seed0", type=int, default=10_000)
    args = ap.parse_args(argv)

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)  # one core for the network; the kernel has its own threads
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    venv = make_env(args.n_envs, args.seed)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=512, n_epochs=5,
                learning_rate=3e-4, gamma=0.995, gae_lambda=0.95, ent_coef=0.0,
                policy_kwargs={"net_arch": [64, 64], "log_std_init": args.log_std},
                seed=args.seed, device="cpu", verbose=0)

    def policy(env, obs):
        return model.predict(obs, deterministic=True)[0]

    ev = (args.eval_episodes, args.eval_seed0)
    before = evaluate(policy, *ev)
    scheduled = evaluate(lambda env, obs: env.scheduled_actions(), *ev)
    print(f"held-out return before training {before}, the paper's schedule {scheduled}",
          flush=True)
    rows: list[dict[str, float]] = []
    t0 = time.perf_counter()

    class Curve(BaseCallback):
        """One row per rollout; stops at the wall-time budget."""

        def __init__(self) -> None:
            super().__init__()
            self.returns: list[float] = []

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
            return time.perf_counter() - t0 < 60.0 * args.minutes

        def _on_rollout_end(self) -> None:
            r = self.returns
            rows.append({"env_steps": self.num_timesteps,
                         "wall_s": round(time.perf_counter() - t0, 2),
                         "mean_return": float(np.mean(r)) if r else float("nan"),
                         "episodes": len(r)})
            print(f"{self.num_timesteps:>9d} steps {rows[-1]['wall_s']:>7.1f} s "
                  f"return {rows[-1]['mean_return']:7.2f} ({len(r)} episodes)", flush=True)
            self.returns = []

    model.learn(args.steps, callback=Curve())
    wall = time.perf_counter() - t0
    after = evaluate(policy, *ev)
    model.save(out / "model.zip")
    with open(out / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    done = [r for r in rows if r["episodes"] > 0]
    summary = {"env_steps": int(model.num_timesteps), "wall_s": round(wall, 1),
               "steps_per_s": round(model.num_timesteps / wall, 1), "n_envs": args.n_envs,
               "draws": list(DRAWS), "first_return": done[0]["mean_return"] if done else None,
               "last_return": done[-1]["mean_return"] if done else None,
               "best_return": max(r["mean_return"] for r in done) if done else None,
               "eval_before": before, "eval_after": after, "eval_scheduled": scheduled,
               "eval_seed0": args.eval_seed0, "load_1min": os.getloadavg()[0],
               "cpus": os.cpu_count()}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot_curve(rows, Path(args.figure),
               f"SB3 PPO, Push-v2 high, {args.n_envs} vehicles, domain-randomised "
               f"({wall / 60:.1f} min wall)", summary)
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
