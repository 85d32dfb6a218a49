"""The paper's Table 3 on this machine: RRT, ACO, PSO and DiscreteSAC on Maps 1-3, plus Greedy, Boustrophedon,
MaskablePPO and DQN, with the paper's numbers in the same table.

RL methods train with the command line's recipe without demonstrations (egocentric 9x9 view of the frontier planes,
MLP, action masks;
DQN behind the safety shield) for ``--timesteps`` steps per seed, keep their best checkpoint by a 3-episode
evaluation every 2 000 steps, and are then evaluated on 20 episodes. Their mean ± std and 95 % CI are over seeds
(each seed's 20-episode mean); the planners' over 20 seeded runs. A tight-energy regime (E_max 40) runs beside
the paper's E_max 100.

Also written, for paper_curves.py and paper_compute.py: ``paper_comparison_runs.csv`` (one row per training run:
time, peak memory, predict latency, chosen checkpoint) and ``paper_curves_data.csv`` (every training episode).

Usage: python benchmarks/paper_comparison.py [--seeds 5] [--timesteps 12000] [--workers 2] [--maps map1 map2 map3]
       python benchmarks/paper_comparison.py --replot   # redraw paper_comparison.png from the CSV
"""

from __future__ import annotations

import argparse
import csv

import numpy as np

from sb3_ecpp.comparison import HEURISTIC_PLANNERS
from _common import fmt, RESULTS, write_results
from _rl import CLI_RECIPE, run_all, seed_means
from sb3_ecpp.planners import PLANNERS
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate, summarize
from sb3_ecpp.paper import paper_cell
from sb3_ecpp.recipe import demonstration_kwargs

#: every policy is evaluated on the map it was trained on, where greedy actions did at least as well as sampled
#: ones on Map 1 (training_budget.md), so all RL rows act greedily, for checkpoint selection too. On Map 3 one
#: DiscreteSAC seed of five then cycled (91.3 %); the previous, sampled run of this table had none (README).
RECIPE = dict(CLI_RECIPE, deterministic_eval=True)
#: the same, warm-started from one greedy-planner episode on the training map (sb3_ecpp.planners.demonstrator)
DEMO_RECIPE = dict(RECIPE, **demonstration_kwargs(1))
RL_METHODS = ("discrete_sac", "discrete_sac_demos", "maskable_ppo", "dqn")


def planner_episodes(name: str, env_kwargs: dict, runs: int) -> list:
    episodes = []
    for seed in range(runs):
        planner = PLANNERS[name](EnergyCoverageEnv(**env_kwargs), seed=seed)
        episodes += evaluate(planner, lambda: EnergyCoverageEnv(**env_kwargs), n_episodes=1, seed=seed).episodes
    return episodes


def ci(values, digits=1) -> str:
    return f"± {summarize(values).ci95:.{digits}f}"


def row_for(method, map_name, max_energy, per_run_episodes, greedy_path, train_minutes="") -> dict:
    """A table row; ``per_run_episodes`` holds one list of episodes per run (seed)."""
    everything = [e for episodes in per_run_episodes for e in episodes]
    coverage = seed_means(per_run_episodes, "coverage_pct")
    violations = seed_means(per_run_episodes, "violations")
    path = seed_means(per_run_episodes, "path_length")
    return {
        "E_max": f"{max_energy:g}", "map": map_name, "method": method, "runs": len(per_run_episodes),
        "episodes": len(everything), "coverage_pct": fmt(coverage), "coverage_ci95": ci(coverage),
        "violations": fmt(violations), "stranded_pct": f"{100 * np.mean([e['stranded'] for e in everything]):.0f}",
        "success_pct": f"{100 * np.mean([e['success'] for e in everything]):.0f}", "path_length": fmt(path, 0),
        "path_vs_greedy": f"{np.mean(path) / greedy_path:.2f}", "train_min": train_minutes,
        # the paper's DiscreteSAC is the reference of both of our DiscreteSAC rows
        "paper_cov_viol": paper_cell(map_name, method.replace("_demos", "")) if max_energy == 100 else "",
    }


def plot(rows: list, path) -> None:
    """Coverage and path length against the greedy planner's, per map and battery, one bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({(r["E_max"], r["map"]) for r in rows}, key=lambda g: (-float(g[0]), g[1]))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(2, 1, figsize=(14, 7), sharex=True)
    width = 0.8 / len(methods)
    for i, method in enumerate(methods):
        cells = {(r["E_max"], r["map"]): r for r in rows if r["method"] == method}
        x = [j + i * width for j, g in enumerate(groups) if g in cells]
        coverage = [float(cells[g]["coverage_pct"].split(" ± ")[0]) for g in groups if g in cells]
        ratio = [float(cells[g]["path_vs_greedy"]) for g in groups if g in cells]
        axes[0].bar(x, coverage, width, label=method)
        axes[1].bar(x, ratio, width, label=method)
    axes[0].set_ylabel("coverage % (mean over runs)")
    axes[0].set_ylim(80, 101)
    axes[1].set_ylabel("path length / greedy's")
    axes[1].axhline(1.15, color="black", linestyle="--", linewidth=1, label="target 1.15")
    axes[1].set_xticks([j + 0.4 - width / 2 for j in range(len(groups))])
    axes[1].set_xticklabels([f"{m}, E_max {e}" for e, m in groups])
    axes[0].legend(fontsize=8, bbox_to_anchor=(1.01, 1.0), loc="upper left")
    axes[1].legend(fontsize=8, bbox_to_anchor=(1.01, 1.0), loc="upper left")
    fig.suptitle(f"Table 3 reproduced: coverage and path length ({path.stem}.md)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["map1", "map2", "map3"])
    parser.add_argument("--seeds", type=int, default=5, help="DiscreteSAC training seeds per map (default 5)")
    parser.add_argument("--timesteps", type=int, default=12_000, help="DiscreteSAC steps per run (default 12000)")
    parser.add_argument("--other-seeds", type=int, default=5, help="MaskablePPO and DQN seeds per map (default 5)")
    parser.add_argument("--other-timesteps", type=int, default=30_000, help="MaskablePPO/DQN steps (default 30000)")
    parser.add_argument("--tight-energy", type=float, default=40.0, help="E_max of the tight regime (0: skip)")
    parser.add_argument("--tight-seeds", type=int, default=5, help="DiscreteSAC seeds in the tight regime (default 5)")
    parser.add_argument("--planner-runs", type=int, default=20, help="seeded runs per planner (default 20)")
    parser.add_argument("--eval-episodes", type=int, default=20, help="evaluation episodes per RL run (default 20)")
    parser.add_argument("--workers", type=int, default=2, help="training processes at once (default 2)")
    parser.add_argument("--methods", nargs="+", choices=RL_METHODS, default=list(RL_METHODS),
                        help="RL rows to train (default all); discrete_sac_demos is DiscreteSAC warm-started from one "
                             "greedy-planner episode (behaviour cloning, bc_coef 1)")
    parser.add_argument("--name", default="paper_comparison",
                        help="result file name; its runs and curves go to NAME_runs.csv and, for the default name, "
                             "paper_curves_data.csv (default paper_comparison)")
    parser.add_argument("--replot", action="store_true", help="only redraw the PNG from NAME.csv")
    args = parser.parse_args()
    if args.replot:
        with open(RESULTS / f"{args.name}.csv") as f:
            plot(list(csv.DictReader(f)), RESULTS / f"{args.name}.png")
        return

    energies = [100.0] + ([args.tight_energy] if args.tight_energy > 0 else [])
    jobs = []
    for max_energy in energies:
        for map_name in args.maps:
            env_kwargs = dict(map=map_name, max_energy=max_energy)
            evaluations = [(map_name, env_kwargs, args.eval_episodes)]
            sac_seeds = args.seeds if max_energy == 100 else args.tight_seeds
            for method, recipe in (("discrete_sac", RECIPE), ("discrete_sac_demos", DEMO_RECIPE)):
                if method not in args.methods:
                    continue
                for seed in range(sac_seeds):
                    jobs.append(dict(algo="discrete_sac", method=method, map=map_name, E_max=max_energy, seed=seed,
                                     env_kwargs=env_kwargs, timesteps=args.timesteps, train_kwargs=recipe,
                                     evaluations=evaluations))
            if max_energy == 100:
                for algo in [m for m in ("maskable_ppo", "dqn") if m in args.methods]:
                    for seed in range(args.other_seeds):
                        jobs.append(dict(algo=algo, method=algo, map=map_name, E_max=max_energy, seed=seed,
                                         env_kwargs=env_kwargs, timesteps=args.other_timesteps, evaluations=evaluations,
                                         train_kwargs=dict(RECIPE, eval_freq=5_000)))
    runs = run_all(jobs, args.workers)

    rows, run_rows, curve_rows = [], [], []
    for max_energy in energies:
        for map_name in args.maps:
            env_kwargs = dict(map=map_name, max_energy=max_energy)
            planner_rows = {name: planner_episodes(name, env_kwargs, args.planner_runs) for name in HEURISTIC_PLANNERS}
            greedy_path = float(np.mean([e["path_length"] for e in planner_rows["greedy"]]))
            for method in RL_METHODS:
                mine = [r for r in runs if r["method"] == method and r["map"] == map_name and r["E_max"] == max_energy]
                if mine:
                    minutes = fmt([r["train_seconds"] / 60 for r in mine])
                    rows.append(row_for(method, map_name, max_energy, [r["evaluations"][map_name] for r in mine],
                                        greedy_path, minutes))
            for name, episodes in planner_rows.items():
                rows.append(row_for(name, map_name, max_energy, [[e] for e in episodes], greedy_path))
    for r in runs:
        episodes = r["evaluations"][r["map"]]
        checkpoint = r["config"].get("checkpoint", {})
        run_rows.append(dict(method=r["method"], map=r["map"], E_max=f"{r['E_max']:g}", seed=r["seed"],
                             timesteps=r["timesteps"], train_seconds=f"{r['train_seconds']:.1f}",
                             peak_memory_mb=f"{r['peak_memory_mb']:.0f}", predict_ms=f"{r['predict_ms']:.2f}",
                             best_step=checkpoint.get("best_step", ""),
                             last_checkpoint_coverage_pct=f"{checkpoint.get('last_coverage_pct', float('nan')):.1f}",
                             last_checkpoint_path_length=f"{checkpoint.get('last_path_length', float('nan')):.1f}",
                             coverage_pct=f"{np.mean([e['coverage_pct'] for e in episodes]):.1f}",
                             violations=f"{np.mean([e['violations'] for e in episodes]):.2f}",
                             stranded=f"{np.mean([e['stranded'] for e in episodes]):.2f}",
                             path_length=f"{np.mean([e['path_length'] for e in episodes]):.1f}",
                             deterministic_eval=r["config"]["deterministic_eval"]))
        for c in r["curve"]:
            curve_rows.append(dict(method=r["method"], map=r["map"], E_max=f"{r['E_max']:g}", seed=r["seed"], **c))
    tables = [(f"{args.name}_runs", run_rows)]
    if args.name == "paper_comparison":
        tables.append(("paper_curves_data", curve_rows))
    for name, table in tables:
        with open(RESULTS / f"{name}.csv", "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)

    columns = ["E_max", "map", "method", "runs", "episodes", "coverage_pct", "coverage_ci95", "violations",
               "stranded_pct", "success_pct", "path_length", "path_vs_greedy", "train_min", "paper_cov_viol"]
    modes = {"greedy actions" if r["config"]["deterministic_eval"] else "sampling its policy" for r in runs}
    curves = "; training curves: `paper_curves_data.csv` (plotted by `paper_curves.py`)" if len(tables) > 1 else ""
    tight = f"{args.tight_seeds} at E_max {args.tight_energy:g}" if args.tight_energy > 0 else "no tight regime"
    notes = f"""
RL rows ({", ".join(args.methods)}): {args.seeds} DiscreteSAC training seeds per map at E_max 100 ({tight}),
{args.other_seeds} for MaskablePPO and DQN; each trained {args.timesteps} (DiscreteSAC) or {args.other_timesteps} steps with
the command line's recipe (`view="egocentric"`, `extractor="mlp"`, masks; DQN behind the SafetyShield;
`discrete_sac_demos`: the same DiscreteSAC, before training given one episode of the greedy planner on its map, put
in the replay buffer, cloned by the actor for 2 000 steps and kept in its loss with `bc_coef=1`), kept its best
checkpoint by a 3-episode evaluation during training, then ran {args.eval_episodes} evaluation episodes
(every policy evaluated by {" / ".join(sorted(modes))}, as its checkpoints were chosen). `runs` are seeds for RL (mean ± std and the 95 % CI
half-width over the seeds' means) and seeded runs for the planners (one episode each; greedy and boustrophedon are
deterministic). `path_vs_greedy` = mean path length / the greedy planner's on the same map and battery. `train_min`:
wall minutes per run, {args.workers} run(s) at once on the two cores, one torch thread each. `paper_cov_viol`: the paper's Table 3
(coverage % / violations, 20 runs). Per-run details: `{args.name}_runs.csv`{curves}. Picture: `{args.name}.png`.
"""
    path = write_results(args.name, "Table 3 reproduced: planners and RL on Maps 1-3", rows, columns, notes)
    plot(rows, RESULTS / f"{args.name}.png")
    print(path.read_text())


if __name__ == "__main__":
    main()
