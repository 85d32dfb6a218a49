"""One DiscreteSAC policy trained on random maps (``sb3_ecpp/EnergyCoverage-v0``), evaluated on 50 maps it never saw,
on Maps 1-3, and on larger 30x30 fields with 3 chargers (where the battery binds), beside the greedy planner and
random safe moves on the same maps.

The policy reads the egocentric 9x9 window, so one network runs on any field size.

Usage: python benchmarks/generalization.py [--timesteps 60000] [--maps 50] [--seed 0]
       python benchmarks/generalization.py --demonstrations 50 --name generalization_demonstrations
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from _common import fmt, write_results
from _rl import run_all
from sb3_ecpp.planners import PLANNERS
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.recipe import demonstration_kwargs

RECIPE = dict(view="egocentric", extractor="mlp", eval_freq=5_000, eval_episodes=5)
#: Where the trained policy is saved (not in git); paper_layouts.py evaluates it on the four charger layouts.
MODEL_DIR = Path(__file__).resolve().parent / "runs" / "generalization"


def test_sets(n_maps: int, n_large: int) -> dict:
    """label -> list of (env_kwargs, episodes): the unseen maps (generator seeds 10000+, never drawn in training)."""
    unseen = [(dict(map=generate_map(15, layout="strategic", seed=10_000 + i)), 1) for i in range(n_maps)]
    large, seed = [], 20_000
    while len(large) < n_large:  # keep the 30x30 maps whose every cell a 100-unit battery can cover
        grid_map = generate_map(30, n_chargers=3, layout="strategic", seed=seed)
        seed += 1
        if not grid_map.energy_infeasible_cells(100.0, 1.0, 10.0):
            large.append((dict(map=grid_map), 1))
    return {f"{n_maps} unseen 15x15 maps": unseen, "map1": [(dict(map="map1"), 5)], "map2": [(dict(map="map2"), 5)],
            "map3": [(dict(map="map3"), 5)], f"{n_large} unseen 30x30 maps, 3 chargers": large}


def summarize_set(label: str, method: str, episodes: list) -> dict:
    get = lambda key: [e[key] for e in episodes]  # noqa: E731
    return {"maps": label, "method": method, "episodes": len(episodes), "coverage_pct": fmt(get("coverage_pct")),
            "min_coverage_pct": f"{min(get('coverage_pct')):.1f}", "violations": fmt(get("violations")),
            "stranded_pct": f"{100 * np.mean(get('stranded')):.0f}", "success_pct": f"{100 * np.mean(get('success')):.0f}",
            "path_ratio": fmt(get("path_ratio"), 2), "recharges": fmt(get("recharges"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=60_000, help="training steps on random maps (default 60000)")
    parser.add_argument("--maps", type=int, default=50, help="unseen 15x15 test maps (default 50)")
    parser.add_argument("--large-maps", type=int, default=10, help="unseen 30x30 test maps (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    parser.add_argument("--demonstrations", type=int, default=0,
                        help="greedy-planner episodes on random training maps to start from (cloned for 2 000 steps, "
                             "bc_coef 1; default 0: none)")
    parser.add_argument("--name", default="generalization",
                        help="result file name; the policy is saved in benchmarks/runs/NAME (default generalization, "
                             "which paper_layouts.py evaluates)")
    args = parser.parse_args()
    train_kwargs = dict(RECIPE, out=MODEL_DIR.parent / args.name)
    if args.demonstrations:
        train_kwargs.update(demonstration_kwargs(args.demonstrations))
    sets = test_sets(args.maps, args.large_maps)
    evaluations = [(f"{label}#{i}", kwargs, n) for label, items in sets.items() for i, (kwargs, n) in enumerate(items)]
    # the same policy acting greedily: on maps its checkpoints were not chosen on it can cycle
    evaluations += [(f"greedy|{label}", kwargs, n, True) for label, kwargs, n in evaluations]
    job = dict(algo="discrete_sac", method="discrete_sac", seed=args.seed, env_kwargs=dict(map="random"),
               timesteps=args.timesteps, train_kwargs=train_kwargs, evaluations=evaluations)
    result = run_all([job], workers=1, desc="training on random maps")[0]

    rows = []
    for label, items in sets.items():
        sac = [e for i in range(len(items)) for e in result["evaluations"][f"{label}#{i}"]]
        rows.append(summarize_set(label, "discrete_sac (random-map policy)", sac))
        greedy_sac = [e for i in range(len(items)) for e in result["evaluations"][f"greedy|{label}#{i}"]]
        rows.append(summarize_set(label, "discrete_sac, greedy actions", greedy_sac))
        for planner in ("greedy", "random_safe"):
            episodes = []
            for i, (kwargs, n) in enumerate(items):
                factory = lambda kwargs=kwargs: EnergyCoverageEnv(**kwargs)  # noqa: E731
                episodes += evaluate(PLANNERS[planner](factory(), seed=i), factory, n_episodes=n, seed=i).episodes
            rows.append(summarize_set(label, planner, episodes))
    columns = ["maps", "method", "episodes", "coverage_pct", "min_coverage_pct", "violations", "stranded_pct",
               "success_pct", "path_ratio", "recharges"]
    checkpoint = result["config"].get("checkpoint", {})
    demos = result["config"].get("demonstrations")
    demo_note = (f" Before training it was given {demos['episodes']} episodes of the greedy planner on other random "
                 f"maps ({demos['transitions']} transitions, in the replay buffer), cloned them for "
                 f"{demos['pretrain_steps']} steps and kept a behaviour-cloning term (bc_coef "
                 f"{result['config']['hyperparameters']['bc_coef']:g}) in its actor loss." if demos else "")
    notes = f"""
One DiscreteSAC policy (the command line's recipe, without demonstrations unless said below: egocentric 9x9 window
of the frontier planes, MLP, masks), trained
{args.timesteps} steps on `map="random"` (a new 15x15 map per episode: 10-20 % obstacles, 4-6 strategic chargers,
E_max 100) in {result['train_seconds'] / 60:.1f} min; checkpoint chosen by 5 episodes on other random maps every
5 000 steps (best at step {checkpoint.get('best_step')}).{demo_note} Test maps come from generator seeds 10000+ (15x15) and
20000+ (30x30, 3 chargers) that training never draws. DiscreteSAC {"acts greedily" if result["config"]["deterministic_eval"] else "samples its policy"} (checkpoints chosen the same
way); the "greedy actions" rows evaluate the same policy with its most likely action. `random_safe` picks a uniformly
random allowed move. `path_ratio` = path length / (reachable cells - 1). Target: >= 90 % mean coverage and no stranded
episode on the unseen 15x15 maps. The policy is saved in `benchmarks/runs/{args.name}/` (not in git).
"""
    path = write_results(args.name, "One policy on maps it never saw", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
