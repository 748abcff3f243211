"""A single-file PPO in PyTorch (CleanRL's layout) on comshift's Gymnasium vector env.

Everything is in this file: the actor-critic, the rollout buffer, generalised advantage
estimation and the clipped-surrogate update. The environment is
:class:`comshift.envs.vector.ComshiftVectorEnv` (``push_map``, ``high`` interface, the ``hold``
reward, actions in [-1, 1], the reference plant; the same domain randomisation as
``examples/train_ppo.py``) in Gymnasium's ``SAME_STEP`` autoreset: the step that ends an
episode returns the next one's first observation and the last in ``info["final_obs"]``; a
truncated episode (the scenario's end) is bootstrapped from the value of that last observation,
a terminated one (flip, saturation, contact lost) is not.

Training stops at ``--steps`` environment steps or after ``--minutes`` of wall time. Written under
``--out``: ``curve.csv`` (environment steps, wall time [s], mean return of the episodes ended in
the rollout, their count), ``agent.pt`` (the state dict), ``summary.json``, and the learning
curve figure ``--figure``. Before and after training the deterministic policy (its mean action)
is scored on ``--eval-episodes`` held-out draws (seeds ``--eval-seed0`` on; ``eval_before``,
``eval_after`` in the summary).

    PYTHONPATH=src python examples/cleanrl_ppo.py --minutes 8 --out runs/learn/cleanrl
    (needs torch: pip install 'comshift[learn]')
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from torch import nn

from comshift.envs.vector import ComshiftVectorEnv

DRAWS = ("friction=uniform:0.2:0.8", "thrust_max=uniform:6:9", "latency=uniform:0.005:0.04")


def layer(n_in: int, n_out: int, gain: float = float(np.sqrt(2.0))) -> nn.Linear:
    """A linear layer with orthogonal weights and zero bias (PPO's usual start)."""
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, gain)
    nn.init.zeros_(lin.bias)
    return lin


class Agent(nn.Module):
    """Separate tanh MLPs for the value and the Gaussian policy's mean; a learned log-std."""

    def __init__(self, n_obs: int, n_act: int, hidden: int = 64, log_std: float = -1.5):
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden),
                                    nn.Tanh(), layer(hidden, 1, 1.0))
        self.mean = nn.Sequential(layer(n_obs, hidden), nn.Tanh(), layer(hidden, hidden),
                                  nn.Tanh(), layer(hidden, n_act, 0.01))
        self.log_std = nn.Parameter(torch.full((n_act,), log_std))

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(obs), shape (B,)."""
        return self.critic(obs).squeeze(-1)

    def act(self, obs: torch.Tensor, action: torch.Tensor | None = None
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(action, log-prob, entropy, value); samples an action when none is given."""
        mu = self.mean(obs)
        dist = torch.distributions.Normal(mu, self.log_std.exp().expand_as(mu))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(obs)


def held_out_return(agent: Agent, episodes: int, seed0: int) -> dict[str, float]:
    """The deterministic policy's (its mean action) return on ``episodes`` held-out draws.

    One episode each, slot i seeded ``seed0 + i``; mean and standard error.
    """
    env = ComshiftVectorEnv(episodes, "push_map", "high", draws=DRAWS)
    obs, _ = env.reset(seed=[seed0 + i for i in range(episodes)])
    alive, ret = np.ones(episodes, bool), np.zeros(episodes)
    while alive.any():
        with torch.no_grad():
            a = agent.mean(torch.as_tensor(obs)).numpy()
        obs, r, term, trunc, _ = env.step(np.clip(a, -1.0, 1.0))
        ret[alive] += r[alive]
        alive &= ~(term | trunc)
    env.close()
    return {"mean": round(float(ret.mean()), 3),
            "sem": round(float(ret.std(ddof=1) / np.sqrt(episodes)), 3), "episodes": episodes}


def plot_curve(rows: list[dict[str, float]], path: Path, title: str) -> None:
    """The learning curve: mean episode return against environment steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = [(r["env_steps"], r["mean_return"]) for r in rows if r["episodes"] > 0]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if pts:
        ax.plot(*zip(*pts, strict=True), marker=".")
    ax.set_xlabel("environment steps (0.1 s each)")
    ax.set_ylabel("mean episode return (hold reward)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Train, write the curve, the agent and the summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument("--rollout", type=int, default=128, help="steps per slot per update")
    ap.add_argument("--steps", type=int, default=2_000_000, help="environment steps at most")
    ap.add_argument("--minutes", type=float, default=8.0, help="wall time at most")
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--gamma", type=float, default=0.995)
    ap.add_argument("--lam", type=float, default=0.95)
    ap.add_argument("--clip", type=float, default=0.2)
    ap.add_argument("--epochs", type=int, default=5)
    ap.add_argument("--minibatches", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--log-std", type=float, default=-1.5,
                    help="initial log standard deviation of the unit actions (exploration)")
    ap.add_argument("--out", default="runs/learn/cleanrl")
    ap.add_argument("--figure", default="docs/figures/learn_cleanrl_ppo.png")
    ap.add_argument("--eval-episodes", type=int, default=32,
                    help="held-out draws for the deterministic return before and after")
    ap.add_argument("--eval-seed0", type=int, default=10_000)
    args = ap.parse_args(argv)

    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n, t_len = args.n_envs, args.rollout
    env = ComshiftVectorEnv(n, "push_map", "high", draws=DRAWS,
                            autoreset_mode=AutoresetMode.SAME_STEP)
    n_obs = env.single_observation_space.shape[0]
    n_act = env.single_action_space.shape[0]
    agent = Agent(n_obs, n_act, log_std=args.log_std)
    opt = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    before = held_out_return(agent, args.eval_episodes, args.eval_seed0)
    print(f"held-out return before training {before}", flush=True)

    obs_buf = torch.zeros((t_len, n, n_obs))
    act_buf = torch.zeros((t_len, n, n_act))
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros((t_len, n)) for _ in range(4))
    obs_np, _ = env.reset(seed=args.seed)
    obs = torch.as_tensor(obs_np)
    ep_ret = np.zeros(n)
    rows: list[dict[str, float]] = []
    steps, t0 = 0, time.perf_counter()
    while steps < args.steps and time.perf_counter() - t0 < 60.0 * args.minutes:
        frac = 1.0 - steps / args.steps
        opt.param_groups[0]["lr"] = frac * args.lr
        ended_returns: list[float] = []
        for t in range(t_len):
            with torch.no_grad():
                a, logp, _, v = agent.act(obs)
            obs_buf[t], act_buf[t], logp_buf[t], val_buf[t] = obs, a, logp, v
            o, r, term, trunc, info = env.step(np.clip(a.numpy(), -1.0, 1.0))
            ep_ret += r
            r = r.astype(np.float32)
            if trunc.any():  # bootstrap the cut episodes from their last observation
                last = np.stack([info["final_obs"][i] for i in np.flatnonzero(trunc)])
                with torch.no_grad():
                    r[trunc] += args.gamma * agent.value(torch.as_tensor(last)).numpy()
            done = term | trunc
            ended_returns.extend(ep_ret[done].tolist())
            ep_ret[done] = 0.0
            rew_buf[t] = torch.as_tensor(r)
            done_buf[t] = torch.as_tensor(done, dtype=torch.float32)
            obs = torch.as_tensor(o)
        steps += n * t_len
        with torch.no_grad():  # GAE: done_buf[t] marks that step t ended its episode
            nxt = agent.value(obs)
            adv = torch.zeros_like(rew_buf)
            gae = torch.zeros(n)
            for t in reversed(range(t_len)):
                v_next = nxt if t == t_len - 1 else val_buf[t + 1]
                keep = 1.0 - done_buf[t]
                delta = rew_buf[t] + args.gamma * v_next * keep - val_buf[t]
                gae = delta + args.gamma * args.lam * keep * gae
                adv[t] = gae
            ret = adv + val_buf
        b_obs, b_act = obs_buf.reshape(-1, n_obs), act_buf.reshape(-1, n_act)
        b_logp, b_adv, b_ret = logp_buf.reshape(-1), adv.reshape(-1), ret.reshape(-1)
        size = b_obs.shape[0]
        mb = size // args.minibatches
        for _ in range(args.epochs):
            perm = torch.randperm(size)
            for k in range(0, size, mb):
                idx = perm[k:k + mb]
                _, logp, _, v = agent.act(b_obs[idx], b_act[idx])
                ratio = (logp - b_logp[idx]).exp()
                a_mb = b_adv[idx]
                a_mb = (a_mb - a_mb.mean()) / (a_mb.std() + 1e-8)
                pg = torch.max(-a_mb * ratio,
                               -a_mb * ratio.clamp(1 - args.clip, 1 + args.clip)).mean()
                vf = 0.5 * ((v - b_ret[idx]) ** 2).mean()
                loss = pg + 0.5 * vf
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), 0.5)
                opt.step()
        rows.append({"env_steps": steps, "wall_s": round(time.perf_counter() - t0, 2),
                     "mean_return": float(np.mean(ended_returns)) if ended_returns
                     else float("nan"), "episodes": len(ended_returns)})
        print(f"{steps:>9d} steps {rows[-1]['wall_s']:>7.1f} s return "
              f"{rows[-1]['mean_return']:7.2f} ({len(ended_returns)} episodes)", flush=True)
    wall = time.perf_counter() - t0
    after = held_out_return(agent, args.eval_episodes, args.eval_seed0)
    torch.save(agent.state_dict(), out / "agent.pt")
    with open(out / "curve.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    done_rows = [r for r in rows if r["episodes"] > 0]
    summary = {"env_steps": steps, "wall_s": round(wall, 1), "steps_per_s": round(steps / wall, 1),
               "n_envs": n, "draws": list(DRAWS),
               "first_return": done_rows[0]["mean_return"] if done_rows else None,
               "last_return": done_rows[-1]["mean_return"] if done_rows else None,
               "best_return": max(r["mean_return"] for r in done_rows) if done_rows else None,
               "eval_before": before, "eval_after": after, "eval_seed0": args.eval_seed0,
               "load_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot_curve(rows, Path(args.figure), f"CleanRL-style PPO, Push-v2 high, {n} vehicles, "
               f"domain-randomised ({wall / 60:.1f} min wall)")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
