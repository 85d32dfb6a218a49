"""How the target-entropy ratio drives the temperature alpha: DiscreteSAC on SB3's IdentityEnv(4) and CartPole-v1.

`target_entropy="auto"` is `ratio * log(n valid actions)`. A ratio near 1 asks for a nearly uniform policy,
which a task with one right action cannot keep, so alpha keeps growing and the policy stays random.

Usage: python benchmarks/target_entropy.py [--ratios 0.3 0.5 0.7 0.98] [--seeds 0 1] [--steps 3000]
"""

from __future__ import annotations

import argparse

import torch as th
from stable_baselines3.common.envs import IdentityEnv
from stable_baselines3.common.evaluation import evaluate_policy

from _common import write_results
from sb3_ecpp import DiscreteSAC


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--ratios", type=float, nargs="+", default=[0.3, 0.5, 0.7, 0.98])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--steps", type=int, default=3_000)
    args = parser.parse_args()
    th.set_num_threads(1)
    rows = []
    for env_name in ("IdentityEnv(4)", "CartPole-v1"):
        for ratio in args.ratios:
            alphas, scores = [], []
            for seed in args.seeds:
                env = IdentityEnv(4) if env_name.startswith("Identity") else "CartPole-v1"
                model = DiscreteSAC("MlpPolicy", env, target_entropy_ratio=ratio, learning_rate=1e-3, seed=seed,
                                    learning_starts=100, policy_kwargs=dict(net_arch=[64, 64]))
                model.learn(args.steps)
                alphas.append(float(model.log_ent_coef.exp().item()))
                eval_env = IdentityEnv(4) if env_name.startswith("Identity") else model.get_env()
                scores.append(evaluate_policy(model, eval_env, n_eval_episodes=10, warn=False)[0])
            rows.append({"env": env_name, "ratio": ratio, "steps": args.steps, "seeds": len(args.seeds),
                         "final_alpha": " / ".join(f"{a:.3g}" for a in alphas),
                         "greedy_return": " / ".join(f"{s:.0f}" for s in scores)})
            print(rows[-1], flush=True)
    notes = ("DiscreteSAC, MlpPolicy [64, 64], all learning rates 1e-3, alpha learned from 1.0; `final_alpha` and the "
             "deterministic evaluation return (10 episodes) per seed after training.")
    print(write_results("target_entropy", "Target-entropy ratio and the temperature", rows,
                        ["env", "ratio", "steps", "seeds", "final_alpha", "greedy_return"], notes))


if __name__ == "__main__":
    main()
