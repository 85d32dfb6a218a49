"""Every planner on the paper's three maps (20 seeded runs each) and on 50 generated maps, energy-aware on and off.

The paper's Table 3 numbers stand beside ours. Run with the paper's battery (E_max 100) and, where energy
binds, a tight one (--max-energy 40).

Usage: python benchmarks/baselines.py [--runs 20] [--maps 50] [--max-energy 100 40] [--planners rrt aco pso greedy boustrophedon]
"""

from __future__ import annotations

import argparse

import numpy as np
from tqdm import tqdm

from sb3_ecpp.comparison import HEURISTIC_PLANNERS
from _common import fmt, write_results
from sb3_ecpp.planners import PLANNERS
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.paper import paper_cell


def run_planner(name: str, env_kwargs: dict, energy_aware: bool, seed: int) -> dict:
    planner = PLANNERS[name](EnergyCoverageEnv(**env_kwargs), energy_aware=energy_aware, seed=seed)
    result = evaluate(planner, lambda: EnergyCoverageEnv(**env_kwargs), n_episodes=1, seed=seed)
    return {**result.episodes[0], "seconds": result.wall_time_s}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20, help="seeded runs per planner and map (default 20)")
    parser.add_argument("--maps", type=int, default=50, help="generated 15x15 maps (default 50)")
    parser.add_argument("--max-energy", type=float, nargs="+", default=[100.0, 40.0],
                        help="batteries E_max, in energy units of one per move, to run every planner at (default 100 40)")
    parser.add_argument("--planners", nargs="+", default=list(HEURISTIC_PLANNERS),
                        help="the heuristic planners to run (default all)")
    args = parser.parse_args()
    generated = [generate_map(15, layout="strategic", seed=10_000 + i) for i in range(args.maps)]
    rows = []
    jobs = [(p, aware, e) for e in args.max_energy for aware in (True, False) for p in args.planners]
    for planner, aware, max_energy in tqdm(jobs, desc="planner settings"):
        for label, maps in [("map1", ["map1"] * args.runs), ("map2", ["map2"] * args.runs),
                            ("map3", ["map3"] * args.runs), (f"{args.maps} generated", generated)]:
            episodes = []
            for seed, grid_map in enumerate(maps):
                env_kwargs = dict(map=grid_map, max_energy=max_energy)
                try:
                    episodes.append(run_planner(planner, env_kwargs, aware, seed))
                except ValueError:
                    continue  # a generated map whose cells the tight battery cannot reach
            get = lambda key: [e[key] for e in episodes]  # noqa: E731
            rows.append({
                "planner": planner, "energy_aware": aware, "E_max": f"{max_energy:g}", "maps": label,
                "runs": len(episodes), "coverage_pct": fmt(get("coverage_pct")), "violations": fmt(get("violations")),
                "stranded_pct": f"{100 * np.mean(get('stranded')):.0f}", "success_pct": f"{100 * np.mean(get('success')):.0f}",
                "path_ratio": fmt(get("path_ratio"), 2), "recharges": fmt(get("recharges")),
                "plan_s_per_episode": f"{np.mean(get('seconds')):.2f}",
                "paper_cov_viol": paper_cell(label, planner) if max_energy == 100 else "",
            })
    columns = ["planner", "energy_aware", "E_max", "maps", "runs", "coverage_pct", "violations", "stranded_pct",
               "success_pct", "path_ratio", "recharges", "plan_s_per_episode", "paper_cov_viol"]
    notes = (
        "One episode per seeded run (RRT, PSO and ACO are randomised; greedy and boustrophedon are deterministic, "
        "so their 20 runs on a fixed map are identical). Generated maps: 15x15, strategic chargers, seeds 10000+. "
        "`violations` counts steps that ended in an unsafe state (energy below the return distance plus the 10-unit "
        "reserve); `path_ratio` is path length / (reachable cells - 1). `plan_s_per_episode` is the wall time of "
        "a whole episode of predict() and env steps. `paper_cov_viol` is the paper's Table 3 (coverage % / violations).\n\n"
        "Energy-aware planners retreat to a charger before the reserve is broken; with `energy_aware=False` they "
        "ignore the battery, which is the behaviour the paper reports for its baselines."
    )
    path = write_results("baselines", "Classical planners on Maps 1-3 and generated maps", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
