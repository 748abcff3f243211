"""The learning interfaces' speed: the SB3 VecEnv's cost over the raw vector env, and PPO's rate.

1. **VecEnv overhead**: the same fixed-policy rollouts (``push_map``, ``high``, a constant unit
   action that pushes and completes episodes, ``SAME_STEP`` autoreset) through
   :class:`comshift.envs.vector.ComshiftVectorEnv` and through
   :func:`comshift.envs.sb3_vec_env` at ``N`` vehicles, in alternating blocks of the same run
   (so that the machine's load falls on both alike); vehicle-steps per second of each, and
   the SB3 VecEnv's cost ``1 - rate_sb3 / rate_raw`` (the issue's budget: at most 20 %).
2. **PPO throughput**: Stable-Baselines3 PPO (MlpPolicy 64x64, 64 steps per slot per update,
   4 minibatches, 5 epochs, CPU, one torch thread) on the SB3 VecEnv at N = 16, 64, 256:
   environment steps per second of the whole training loop (rollouts and updates), after one
   warm-up update.

The load (``os.getloadavg``) and the core count are written beside the figures.

    PYTHONPATH=src python benchmarks/learn.py [--quick] [--json benchmarks/results/learn.json]
    (needs pip install 'comshift[learn]')
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from gymnasium.vector import AutoresetMode

import comshift.envs
from comshift.envs.vector import ComshiftVectorEnv

#: The fixed policy: dp = 1.0 m, plate 0.135 m (unit action [0.2, 0.5]).
ACTION = np.array([0.2, 0.5], np.float32)


def overhead(n: int, blocks: int, steps: int) -> dict[str, float]:
    """Vehicle-steps/s of the raw vector env and of the SB3 VecEnv, alternating blocks."""
    raw = ComshiftVectorEnv(n, "push_map", "high", autoreset_mode=AutoresetMode.SAME_STEP)
    sb3 = comshift.envs.sb3_vec_env(n, "push_map", "high")
    raw.reset(seed=0)
    sb3.seed(0)
    sb3.reset()
    a = np.tile(ACTION, (n, 1))
    for _ in range(5):  # warm-up (kernel loading)
        raw.step(a)
        sb3.step(a)
    t_raw = t_sb3 = 0.0
    for _ in range(blocks):
        t = time.perf_counter()
        for _ in range(steps):
            raw.step(a)
        t_raw += time.perf_counter() - t
        t = time.perf_counter()
        for _ in range(steps):
            sb3.step(a)
        t_sb3 += time.perf_counter() - t
    total = n * steps * blocks
    r_raw, r_sb3 = total / t_raw, total / t_sb3
    return {"n": n, "env_steps": total, "raw_steps_per_s": round(r_raw, 1),
            "sb3_steps_per_s": round(r_sb3, 1), "sb3_cost": round(1.0 - r_sb3 / r_raw, 4)}


def ppo_rate(n: int, updates: int) -> dict[str, float]:
    """Environment steps per second of SB3 PPO's training loop at ``n`` vehicles."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = comshift.envs.sb3_vec_env(n, "push_map", "high")
    n_steps = 64
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=n * n_steps // 4, n_epochs=5,
                policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu")
    model.learn(n * n_steps)  # warm-up update
    t = time.perf_counter()
    model.learn(n * n_steps * updates, reset_num_timesteps=False)
    wall = time.perf_counter() - t
    return {"n": n, "env_steps": n * n_steps * updates, "wall_s": round(wall, 2),
            "ppo_steps_per_s": round(n * n_steps * updates / wall, 1)}


def main(argv: list[str] | None = None) -> int:
    """Run both parts and print (and optionally write) the JSON."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer blocks and updates")
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--sizes", default="16,64,256", help="PPO's N values")
    args = ap.parse_args(argv)
    out: dict[str, object] = {"load_before": os.getloadavg(), "cpus": os.cpu_count()}
    out["overhead"] = overhead(64, 2 if args.quick else 6, 20 if args.quick else 50)
    print(json.dumps(out["overhead"]), flush=True)
    rates = []
    for n in (int(s) for s in args.sizes.split(",")):
        rates.append(ppo_rate(n, 1 if args.quick else 3))
        print(json.dumps(rates[-1]), flush=True)
    out["ppo"] = rates
    out["load_after"] = os.getloadavg()
    text = json.dumps(out, indent=1)
    if args.json:  # before printing: a closed stdout must not lose the file
        with open(args.json, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
