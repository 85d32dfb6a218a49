"""Table 2 on this machine: DiscreteSAC with the paper's six reward-weight settings psi on Maps 1-3.

Each setting trains the command line's DiscreteSAC recipe for ``--timesteps`` steps per seed and evaluates 10
episodes (the paper: 10 trials), beside the paper's coverage and violations for the same weights.

Usage: python benchmarks/paper_weights.py [--timesteps 8000] [--seeds 1] [--workers 2]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import write_results
from _rl import run_all, seed_means
from sb3_ecpp.evaluation import summarize
from sb3_ecpp.paper import TABLE2

RECIPE = dict(view="egocentric", extractor="mlp", eval_freq=2_000, eval_episodes=3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["map1", "map2", "map3"], help="the paper's maps (default all three)")
    parser.add_argument("--timesteps", type=int, default=8_000, help="training steps per run (default 8000)")
    parser.add_argument("--seeds", type=int, default=1, help="training seeds per setting and map (default 1)")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per run (default 10)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time, one process each (default 2)")
    args = parser.parse_args()
    jobs = []
    for psi in TABLE2:
        for map_name in args.maps:
            env_kwargs = dict(map=map_name, reward_weights=psi)
            for seed in range(args.seeds):
                jobs.append(dict(algo="discrete_sac", psi=psi, map=map_name, seed=seed, env_kwargs=env_kwargs,
                                 timesteps=args.timesteps, train_kwargs=RECIPE,
                                 evaluations=[(map_name, env_kwargs, args.episodes)]))
    runs = run_all(jobs, args.workers)
    rows = []
    for psi, paper in TABLE2.items():
        for map_name in args.maps:
            mine = [r["evaluations"][map_name] for r in runs if r["psi"] == psi and r["map"] == map_name]
            episodes = [e for run in mine for e in run]
            coverage = seed_means(mine, "coverage_pct")
            paper_coverage, paper_violations = paper[map_name]
            rows.append({"psi": f"({psi[0]:g}, {psi[1]:g}, {psi[2]:g})", "map": map_name, "seeds": len(mine),
                         "coverage_pct": f"{np.mean(coverage):.1f}",
                         "coverage_std_episodes": f"{summarize([e['coverage_pct'] for e in episodes]).std:.1f}",
                         "violations": f"{np.mean([e['violations'] for e in episodes]):.1f}",
                         "stranded_pct": f"{100 * np.mean([e['stranded'] for e in episodes]):.0f}",
                         "path_length": f"{np.mean([e['path_length'] for e in episodes]):.0f}",
                         "return": f"{np.mean([e['return'] for e in episodes]):.1f}",
                         "paper_coverage_pct": paper_coverage, "paper_violations": paper_violations})
    columns = ["psi", "map", "seeds", "coverage_pct", "coverage_std_episodes", "violations", "stranded_pct",
               "path_length", "return", "paper_coverage_pct", "paper_violations"]
    mode = "greedy" if all(r["config"]["deterministic_eval"] for r in runs) else "sampled-policy"
    notes = f"""
DiscreteSAC, the command line's recipe without demonstrations (egocentric view of the frontier planes, MLP, masks,
best checkpoint by a 3-episode evaluation every 2 000 steps), {args.timesteps} steps, {args.seeds} seed(s) per cell,
{args.episodes} {mode} evaluation episodes, E_max 100. `return` is in each row's own weights, so returns are not
comparable across rows.
Paper: Table 2 (10 trials per cell).
"""
    path = write_results("paper_weights", "Table 2 reproduced: the six psi settings on Maps 1-3", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
