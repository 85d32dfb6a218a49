"""What the fast extractor costs in learning: DiscreteSAC with the paper's extractor ("full" attention over every
cell) and the fast one ("pooled" attention) at equal env steps, on the same map and seeds.

Usage: python benchmarks/extractor_learning.py [--map paper_example] [--max-energy 40] [--timesteps 6000] [--seeds 0 1]
"""

from __future__ import annotations

import argparse
import time

import torch as th

from _common import write_results
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--map", default="paper_example")
    parser.add_argument("--max-energy", type=float, default=40.0)
    parser.add_argument("--timesteps", type=int, default=6_000)
    parser.add_argument("--checkpoints", type=int, default=4)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    th.set_num_threads(args.threads)
    env_kwargs = dict(map=args.map, max_energy=args.max_energy)
    rows = []
    for attention in ("full", "pooled"):
        for seed in args.seeds:
            model = DiscreteSAC("CnnPolicy", EnergyCoverageEnv(**env_kwargs), use_masking=True, learning_starts=500,
                                learning_rate=1e-3, critic_learning_rate=1e-3, ent_coef_learning_rate=1e-3, seed=seed,
                                policy_kwargs=dict(features_extractor_kwargs=dict(attention=attention)))
            start, curve = time.time(), []
            for _ in range(args.checkpoints):
                model.learn(args.timesteps // args.checkpoints, reset_num_timesteps=False)
                result = evaluate(model, lambda: EnergyCoverageEnv(**env_kwargs), n_episodes=1, seed=seed)
                curve.append(f"{result.summary['coverage_pct'].mean:.0f}")
            rows.append({"attention": attention, "seed": seed, "timesteps": model.num_timesteps,
                         "coverage_pct_at_checkpoints": " / ".join(curve),
                         "final_path_length": f"{result.summary['path_length'].mean:.0f}",
                         "reachable_minus_1": result.episodes[0]["path_length"] and
                         int(round(result.episodes[0]["path_length"] / result.episodes[0]["path_ratio"])),
                         "train_s": f"{time.time() - start:.0f}"})
            print(rows[-1], flush=True)
    notes = (f"DiscreteSAC CnnPolicy with masks on `{args.map}` (E_max {args.max_energy:g}), all learning rates 1e-3, "
             f"{args.timesteps} env steps with one update each, torch on {args.threads} thread(s); greedy coverage of "
             "one deterministic episode at each checkpoint. Small maps make the two variants cheap to compare at equal "
             "steps; on 15x15 the full variant is 3.5x slower per update (see train_speed.md).")
    print(write_results("extractor_learning", "Paper vs fast extractor at equal steps", rows,
                        ["attention", "seed", "timesteps", "coverage_pct_at_checkpoints", "final_path_length",
                         "reachable_minus_1", "train_s"], notes))


if __name__ == "__main__":
    main()
