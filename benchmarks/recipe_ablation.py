"""What each change of the DiscreteSAC recipe does on Map 1, from the paper's set-up to the command line's default.

Every variant trains ``--timesteps`` steps per seed with the same checkpoint selection (best of a 3-episode
evaluation every 1 000 steps) and is evaluated on 10 episodes: coverage, path length against the greedy planner's,
stranded episodes, and wall time.

Usage: python benchmarks/recipe_ablation.py [--timesteps 6000] [--seeds 2] [--workers 2]
"""

from __future__ import annotations

import argparse

import numpy as np

from _common import write_results
from _rl import run_all, seed_means
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate

TABLE1 = dict(gamma=0.98, critic_learning_rate=3e-3, target_entropy_ratio=0.5)
#: the env's potential-based term c * (gamma * phi(s') - phi(s)), phi = -(moves to the nearest uncovered cell)
SHAPING = dict(frontier_shaping=1.0, shaping_gamma=0.9)
#: the recipe as it was when most rows were measured: its policy was then evaluated by sampling
SAMPLED = dict(view="egocentric", extractor="mlp", deterministic_eval=False)
GREEDY = dict(SAMPLED, deterministic_eval=True)
PAPER = "the paper's system: global 4 planes, paper extractor, Table 1, no masks, 1-step"
#: name -> (train_model keyword arguments, env keyword arguments); rows not marked greedy sample the policy
VARIANTS = {
    "global view, fast extractor, masks, n-step 3 (last session's recipe)":
        (dict(SAMPLED, view="global", extractor="fast"), {}),
    "egocentric 9x9 + frontier plane, MLP, Table 1 gamma/critic lr/entropy 0.5": (dict(SAMPLED, overrides=TABLE1), {}),
    "  + gamma 0.9": (dict(SAMPLED, overrides=dict(TABLE1, gamma=0.9)), {}),
    "  + critic lr 3e-4": (dict(SAMPLED, overrides=dict(TABLE1, gamma=0.9, critic_learning_rate=3e-4)), {}),
    "  + entropy ratio 0.1 (the default recipe)": (SAMPLED, {}),
    "default recipe, greedy (deterministic) evaluation": (dict(SAMPLED, deterministic_eval=True), {}),
    "default recipe without the frontier plane (energy planes)": (SAMPLED, dict(observation_mode="energy")),
    "default recipe with the paper's extractor on the window": (dict(SAMPLED, extractor="paper"), {}),
    "default recipe + potential shaping towards the frontier (c = 1)": (SAMPLED, SHAPING),
    "default recipe + shaping, greedy evaluation": (dict(SAMPLED, deterministic_eval=True), SHAPING),
    "default recipe, entropy ratio 0.03": (dict(SAMPLED, overrides=dict(target_entropy_ratio=0.03)), {}),
    "default recipe + shaping c = 3": (SAMPLED, dict(SHAPING, frontier_shaping=3.0)),
    "default recipe + shaping c = 1, entropy ratio 0.03":
        (dict(SAMPLED, overrides=dict(target_entropy_ratio=0.03)), SHAPING),
    PAPER: (dict(view="global", extractor="paper", paper=True, deterministic_eval=False), dict(observation_mode="paper")),
    "greedy evaluation, 2 gradient steps per env step":
        (dict(SAMPLED, deterministic_eval=True, overrides=dict(gradient_steps=2)), {}),
    "greedy evaluation, 1 gradient step per 2 env steps":
        (dict(SAMPLED, deterministic_eval=True, overrides=dict(train_freq=2)), {}),
    "greedy evaluation, one greedy-planner episode in the replay buffer":
        (dict(GREEDY, demonstrations=1), {}),
    "  + behaviour-cloning warm start of the actor (2 000 steps)":
        (dict(GREEDY, demonstrations=1, pretrain_steps=2_000), {}),
    "  + behaviour-cloning term in the actor loss, bc_coef 0.1":
        (dict(GREEDY, demonstrations=1, pretrain_steps=2_000, overrides=dict(bc_coef=0.1)), {}),
    "  + behaviour-cloning term in the actor loss, bc_coef 1":
        (dict(GREEDY, demonstrations=1, pretrain_steps=2_000, overrides=dict(bc_coef=1.0)), {}),
    "greedy-planner episode, bc_coef 1, no warm start":
        (dict(GREEDY, demonstrations=1, overrides=dict(bc_coef=1.0)), {}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=int, default=6_000, help="training steps per run (default 6000)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds per variant (default 2)")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per run (default 10)")
    parser.add_argument("--workers", type=int, default=2, help="runs at a time, one process each (default 2)")
    parser.add_argument("--variants", nargs="+", type=int, default=[i for i, n in enumerate(VARIANTS) if n != PAPER],
                        help="indices of the variants to run, in the order of VARIANTS (default all but the paper's "
                             f"system, index {list(VARIANTS).index(PAPER)}, which needs about 3.5 minutes per 1 000 "
                             "steps here)")
    parser.add_argument("--name", default="recipe_ablation", help="result file name (default recipe_ablation)")
    args = parser.parse_args()
    names = [list(VARIANTS)[i] for i in args.variants]
    jobs = []
    for name in names:
        train_kwargs, env_extra = VARIANTS[name]
        env_kwargs = dict(map="map1", **env_extra)
        for seed in range(args.seeds):
            jobs.append(dict(algo="discrete_sac", variant=name, seed=seed, env_kwargs=env_kwargs,
                             timesteps=args.timesteps, train_kwargs=dict(train_kwargs, eval_freq=1_000, eval_episodes=3),
                             evaluations=[("map1", env_kwargs, args.episodes)]))
    runs = run_all(sorted(jobs, key=lambda j: j["train_kwargs"]["view"] != "global"), args.workers)
    greedy = evaluate(GreedyPlanner(EnergyCoverageEnv(map="map1")), lambda: EnergyCoverageEnv(map="map1"),
                      n_episodes=1).summary["path_length"].mean
    rows = []
    for name in names:
        mine = [r for r in runs if r["variant"] == name]
        per_seed = [r["evaluations"]["map1"] for r in mine]
        coverage = seed_means(per_seed, "coverage_pct")
        path = seed_means(per_seed, "path_length")
        rows.append({"variant": name, "seeds": len(mine),
                     "coverage_pct_per_seed": " / ".join(f"{c:.1f}" for c in coverage),
                     "coverage_pct": f"{np.mean(coverage):.1f}",
                     "path_vs_greedy": f"{np.mean(path) / greedy:.2f}",
                     "stranded_pct": f"{100 * np.mean([e['stranded'] for run in per_seed for e in run]):.0f}",
                     "violations": f"{np.mean(seed_means(per_seed, 'violations')):.1f}",
                     "best_step": " / ".join(str(r["config"]["checkpoint"]["best_step"]) for r in mine),
                     "train_min": f"{np.mean([r['train_seconds'] for r in mine]) / 60:.1f}"})
    columns = ["variant", "seeds", "coverage_pct_per_seed", "coverage_pct", "path_vs_greedy", "stranded_pct",
               "violations", "best_step", "train_min"]
    notes = f"""
Map 1, E_max 100, DiscreteSAC with action masks and 3-step returns in every row but the paper's system,
{args.timesteps} steps per run, best
checkpoint by a 3-episode evaluation every 1 000 steps, then {args.episodes} evaluation episodes (sampled policy unless
the row says greedy). `path_vs_greedy`: mean path / the greedy planner's {greedy:.0f}. `train_min`: wall minutes per run,
{args.workers} run(s) at once on the two cores, one torch thread each. A variant starting with "+" adds its
change to the row above it.
"""
    path = write_results(args.name, "DiscreteSAC recipe ablation on Map 1", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
