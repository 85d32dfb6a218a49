"""Can DiscreteSAC improve on the tour it was shown? Started from one greedy-planner episode, trained longer, with a
weaker or stronger behaviour-cloning term, on a map where the greedy tour is longer than the lower bound.

The lower bound of a tour is (reachable cells - 1) moves: every cell once, ignoring the way back to a charger. The
greedy planner is 1.00x that on Map 1 (nothing to gain there), 1.14x on Map 2 and 1.19x on Map 3. Each run keeps its
best checkpoint (coverage, then return: on a fully covered map a shorter tour has the higher return) and is also
judged by its final weights.

Usage: python benchmarks/beyond_the_planner.py [--map map3] [--timesteps 24000] [--bc-coefs 1 0.1 0.01] [--seeds 2]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import fmt, write_results
from _rl import CLI_RECIPE, run_all, seed_means
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.training import demonstration_kwargs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--map", default="map3", help="built-in map (default map3)")
    parser.add_argument("--timesteps", type=int, default=24_000, help="training steps per run (default 24000)")
    parser.add_argument("--bc-coefs", nargs="+", type=float, default=[1.0, 0.1, 0.01],
                        help="weights of the behaviour-cloning term (default 1 0.1 0.01)")
    parser.add_argument("--seeds", type=int, default=2, help="training seeds per weight (default 2)")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes (default 5)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    env_kwargs = dict(map=args.map)
    jobs = [dict(algo="discrete_sac", bc_coef=coef, seed=seed, env_kwargs=env_kwargs, timesteps=args.timesteps,
                 train_kwargs=dict(CLI_RECIPE, deterministic_eval=True, **demonstration_kwargs(1, bc_coef=coef)),
                 evaluations=[(args.map, env_kwargs, args.episodes)])
            for coef in args.bc_coefs for seed in range(args.seeds)]
    runs = run_all(jobs, args.workers)
    env = EnergyCoverageEnv(**env_kwargs)
    lower_bound = env.reachable_cells - 1
    greedy = evaluate(GreedyPlanner(env), lambda: EnergyCoverageEnv(**env_kwargs), n_episodes=1)
    greedy_path = greedy.summary["path_length"].mean
    rows = [{"method": "greedy planner", "runs": 1, "coverage_pct": fmt([greedy.summary["coverage_pct"].mean]),
             "path_vs_greedy": "1.00", "path_vs_lower_bound": f"{greedy_path / lower_bound:.2f}"}]
    for coef in args.bc_coefs:
        mine = [r for r in runs if r["bc_coef"] == coef]
        per_seed = [r["evaluations"][args.map] for r in mine]
        path = seed_means(per_seed, "path_length")
        checkpoints = [r["config"]["checkpoint"] for r in mine]
        rows.append({"method": f"DiscreteSAC from 1 greedy episode, bc_coef {coef:g}", "runs": len(mine),
                     "coverage_pct": fmt(seed_means(per_seed, "coverage_pct")),
                     "path_vs_greedy": f"{np.mean(path) / greedy_path:.2f}",
                     "path_vs_lower_bound": f"{np.mean(path) / lower_bound:.2f}",
                     "best_step": " / ".join(str(c["best_step"]) for c in checkpoints),
                     "final_coverage_pct": " / ".join(f"{c['last_coverage_pct']:.1f}" for c in checkpoints),
                     "final_path_vs_greedy": " / ".join(f"{c['last_path_length'] / greedy_path:.2f}" for c in checkpoints),
                     "violations": fmt(seed_means(per_seed, "violations")),
                     "train_min": fmt([r["train_seconds"] / 60 for r in mine])})
    columns = ["method", "runs", "coverage_pct", "path_vs_greedy", "path_vs_lower_bound", "best_step",
               "final_coverage_pct", "final_path_vs_greedy", "violations", "train_min"]
    notes = f"""
{args.map}, E_max 100. Each DiscreteSAC run (the command line's recipe, greedy actions for evaluation and checkpoint
selection) was given one greedy-planner episode, cloned it for 2 000 steps, then trained {args.timesteps} steps with
the behaviour-cloning term at the row's weight; best checkpoint by a 3-episode evaluation every 2 000 steps, then
{args.episodes} evaluation episodes. `path_vs_lower_bound`: path / (reachable cells - 1) = {lower_bound}. `final_*`:
the final weights' 3-episode evaluation, per seed. A path below 1.00x greedy would mean the agent found a shorter tour
than the one it was shown. `train_min`: wall minutes per run, {args.workers} run(s) at once, one torch thread each.
"""
    path = write_results(f"beyond_the_planner_{args.map}", f"DiscreteSAC against the tour it was shown ({args.map})", rows,
                         columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
