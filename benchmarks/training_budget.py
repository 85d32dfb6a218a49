"""What a longer training buys: DiscreteSAC (the command line's recipe, without demonstrations) on Map 1 at several
step budgets.

Each seed trains once per budget with the same checkpoint selection as the command line (best of a 3-episode
evaluation every 2 000 steps), and the chosen checkpoint is evaluated twice on the same 20 episode seeds: sampling
its policy (the recipe's default) and acting greedily. The table gives coverage, stranded episodes and the path
length against the greedy planner's, the number the 1.15x target is about.

Usage: python benchmarks/training_budget.py [--budgets 12000 24000 48000] [--seeds 2] [--workers 1]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import fmt, write_results
from _rl import CLI_RECIPE, run_all, seed_means
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate

MODES = {"sampled": False, "greedy": True}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--map", default="map1", help="built-in map (default map1)")
    parser.add_argument("--budgets", nargs="+", type=int, default=[12_000, 24_000, 48_000],
                        help="training steps per run (default 12000 24000 48000)")
    parser.add_argument("--seeds", type=int, default=2, help="training seeds per budget (default 2)")
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes per mode (default 20)")
    parser.add_argument("--workers", type=int, default=1, help="training processes at once (default 1)")
    args = parser.parse_args()
    env_kwargs = dict(map=args.map)
    jobs = [dict(algo="discrete_sac", budget=budget, seed=seed, env_kwargs=env_kwargs, timesteps=budget,
                 train_kwargs=CLI_RECIPE,
                 evaluations=[(mode, env_kwargs, args.episodes, deterministic) for mode, deterministic in MODES.items()])
            for budget in args.budgets for seed in range(args.seeds)]
    runs = run_all(sorted(jobs, key=lambda j: -j["budget"]), args.workers)  # longest first: less idle at the end
    greedy_path = evaluate(GreedyPlanner(EnergyCoverageEnv(**env_kwargs)), lambda: EnergyCoverageEnv(**env_kwargs),
                           n_episodes=1).summary["path_length"].mean
    rows = []
    for budget in args.budgets:
        mine = [r for r in runs if r["budget"] == budget]
        for mode in MODES:
            per_seed = [r["evaluations"][mode] for r in mine]
            path = seed_means(per_seed, "path_length")
            rows.append({"timesteps": budget, "evaluation": mode, "seeds": len(mine),
                         "coverage_pct": fmt(seed_means(per_seed, "coverage_pct")),
                         "stranded_pct": f"{100 * np.mean([e['stranded'] for s in per_seed for e in s]):.0f}",
                         "success_pct": f"{100 * np.mean([e['success'] for s in per_seed for e in s]):.0f}",
                         "path_length": fmt(path, 0), "path_vs_greedy": f"{np.mean(path) / greedy_path:.2f}",
                         "path_vs_greedy_per_seed": " / ".join(f"{p / greedy_path:.2f}" for p in path),
                         "best_step": " / ".join(str(r["config"]["checkpoint"]["best_step"]) for r in mine),
                         "train_min": fmt([r["train_seconds"] / 60 for r in mine])})
    columns = ["timesteps", "evaluation", "seeds", "coverage_pct", "stranded_pct", "success_pct", "path_length",
               "path_vs_greedy", "path_vs_greedy_per_seed", "best_step", "train_min"]
    notes = f"""
{args.map}, E_max 100, DiscreteSAC with the command line's recipe without demonstrations; {args.seeds} training seeds
per budget, each
checkpoint evaluated on the same {args.episodes} episode seeds by sampling its policy and by greedy actions.
Values are mean ± std over the seeds' means. `path_vs_greedy`: mean path / the greedy planner's {greedy_path:.0f}
moves (target 1.15). `train_min`: wall minutes per run with {args.workers} run(s) at once, one torch thread each.
"""
    path = write_results("training_budget", f"DiscreteSAC on {args.map}: coverage and path length against the training "
                         "budget", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
