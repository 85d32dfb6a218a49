"""DiscreteSAC against SB3's DQN and sb3-contrib's QR-DQN on CartPole-v1 with the RL Zoo's DQN budget.

Each algorithm trains for 50 000 steps per seed; the score is the mean return of 10 deterministic
evaluation episodes at the end of training. DQN and QR-DQN use the RL Zoo's tuned CartPole-v1
hyperparameters; DiscreteSAC uses the settings below (chosen on seed 100, not on the reported seeds).

Usage: python benchmarks/discrete_sac_cartpole.py [--seeds 0 1 2] [--algos discrete_sac dqn qrdqn]
       [--timesteps 50000] [--sac-kwargs '{"gamma": 0.99}']
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch as th
from sb3_contrib import QRDQN
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from _common import write_results
from sb3_ecpp import DiscreteSAC

ZOO_DQN = dict(
    learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1_000, gamma=0.99,
    target_update_interval=10, train_freq=256, gradient_steps=128, exploration_fraction=0.16,
    exploration_final_eps=0.04, policy_kwargs=dict(net_arch=[256, 256]),
)
ZOO_QRDQN = {**ZOO_DQN, "policy_kwargs": dict(net_arch=[256, 256], n_quantiles=10)}
DISCRETE_SAC = dict(
    learning_rate=1e-3, batch_size=64, buffer_size=100_000, learning_starts=1_000, gamma=0.99, tau=0.01,
    train_freq=1, gradient_steps=1, target_entropy_ratio=0.5, policy_kwargs=dict(net_arch=[256, 256]),
)
ALGOS = {"discrete_sac": (DiscreteSAC, DISCRETE_SAC), "dqn": (DQN, ZOO_DQN), "qrdqn": (QRDQN, ZOO_QRDQN)}


def run(name: str, seed: int, timesteps: int, overrides: dict) -> dict:
    algo, kwargs = ALGOS[name]
    kwargs = {**kwargs, **(overrides if name == "discrete_sac" else {})}
    env = make_vec_env("CartPole-v1", n_envs=1, seed=seed)
    start = time.time()
    model = algo("MlpPolicy", env, seed=seed, verbose=0, **kwargs)
    model.learn(timesteps)
    wall = time.time() - start
    eval_env = make_vec_env("CartPole-v1", n_envs=1, seed=10_000 + seed)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    return {"algo": name, "seed": seed, "final_return": float(mean_return), "wall_s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS))
    parser.add_argument("--timesteps", type=int, default=50_000)
    parser.add_argument("--sac-kwargs", type=json.loads, default={}, help="JSON overrides of DiscreteSAC's settings")
    parser.add_argument("--name", default="discrete_sac_cartpole", help="results file name")
    args = parser.parse_args()
    th.set_num_threads(1)
    runs = []
    for name in args.algos:
        for seed in args.seeds:
            runs.append(run(name, seed, args.timesteps, args.sac_kwargs))
            print(runs[-1], flush=True)
    rows = []
    for name in args.algos:
        scores = np.array([r["final_return"] for r in runs if r["algo"] == name])
        walls = np.array([r["wall_s"] for r in runs if r["algo"] == name])
        rows.append({
            "algo": name, "seeds": len(scores), "final_return_mean": f"{scores.mean():.1f}",
            "final_return_std": f"{scores.std():.1f}", "per_seed": " / ".join(f"{s:.0f}" for s in scores),
            "wall_s_mean": f"{walls.mean():.0f}",
        })
    settings = {**DISCRETE_SAC, **args.sac_kwargs}
    notes = (
        f"CartPole-v1, {args.timesteps} steps per run, one env, torch on 1 thread; score = mean return of 10 "
        "deterministic evaluation episodes after training (evaluation env seeded 10000 + seed).\n\n"
        f"DiscreteSAC settings: `{settings}`.\n\nDQN / QR-DQN: the RL Zoo's CartPole-v1 hyperparameters "
        f"`{ZOO_DQN}` (QR-DQN adds `n_quantiles=10`).\n\nTarget: DiscreteSAC >= 475."
    )
    columns = ["algo", "seeds", "final_return_mean", "final_return_std", "per_seed", "wall_s_mean"]
    print(write_results(args.name, "DiscreteSAC vs DQN vs QR-DQN on CartPole-v1", rows, columns, notes))


if __name__ == "__main__":
    main()
