"""The paper's Table 3 on this machine: RRT, ACO, PSO and DiscreteSAC on Maps 1-3, plus Greedy, Boustrophedon,
MaskablePPO and DQN, with the paper's numbers in the same table.

RL methods train with the command line's recipe without demonstrations (egocentric 9x9 view of the frontier planes,
MLP, action masks;
DQN behind the safety shield) for ``--timesteps`` steps per seed, keep their best checkpoint by a 3-episode
evaluation every 2 000 steps, and are then evaluated on 20 episodes. Their mean ± std and 95 % CI are over seeds
(each seed's 20-episode mean); the planners' over 20 seeded runs. A tight-energy regime (E_max 40) runs beside
the paper's E_max 100.

Also written: ``paper_comparison_runs.csv`` (one row per training run: time, peak memory, predict latency, chosen
checkpoint) and ``paper_curves_data.csv`` (every training episode), and from them Figures 3-4 (``paper_curves.md``
and ``.png``: training reward and coverage against episodes) and Table 4 (``paper_compute.md``: training time, peak
memory and inference time beside the paper's GPUs); ``--figures`` writes only those two from the runs on disk.

Usage: python benchmarks/paper_comparison.py [--seeds 5] [--timesteps 12000] [--workers 2] [--maps map1 map2 map3]
       python benchmarks/paper_comparison.py --replot   # redraw paper_comparison.png from the CSV
       python benchmarks/paper_comparison.py --figures  # Figures 3-4 and Table 4 from the runs on disk
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict

import numpy as np

from sb3_ecpp.comparison import HEURISTIC_PLANNERS
from _common import fmt, machine, RESULTS, write_results
from _rl import CLI_RECIPE, run_all, seed_means
from sb3_ecpp.planners import PLANNERS
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate, summarize
from sb3_ecpp.paper import TABLE4, paper_cell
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


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(min(window, len(values))) / min(window, len(values))
    return np.convolve(values, kernel, mode="valid")


def first_reaching(curve: np.ndarray, level: float, window: int) -> str:
    hits = np.flatnonzero(curve >= level)
    return str(int(hits[0]) + window) if hits.size else "not reached"


def read_results_csv(name: str) -> list:
    """The rows of ``results/<name>.csv``, which this script's runs write (a one-line exit when they have not)."""
    source = RESULTS / f"{name}.csv"
    if not source.exists():
        raise SystemExit(f"{source} is missing: run python benchmarks/paper_comparison.py first")
    with open(source) as f:
        return list(csv.DictReader(f))


def write_curves(window: int = 10, e_max: str = "100") -> None:
    """Figures 3 and 4: training reward and coverage against training episodes on Maps 1-3, from
    ``paper_curves_data.csv`` (every training episode of this script's runs), as ``paper_curves.png`` (mean over
    seeds, shaded min-max, a ``window``-episode moving average) and a table of when each method's training coverage
    settled: the first episode whose moving average reaches 90 % and 97 %. The paper reports its curves converging
    after 400-600 episodes."""
    runs = defaultdict(list)
    for row in read_results_csv("paper_curves_data"):
        if row["E_max"] == e_max:
            runs[(row["map"], row["method"], row["seed"])].append(row)
    maps = sorted({key[0] for key in runs})
    methods = sorted({key[1] for key in runs}, key=lambda m: (m != "discrete_sac", m))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(maps), figsize=(5 * len(maps), 7), squeeze=False)
    rows = []
    for col, map_name in enumerate(maps):
        for method in methods:
            seeds = [runs[key] for key in sorted(runs) if key[0] == map_name and key[1] == method]
            if not seeds:
                continue
            length = min(len(s) for s in seeds)
            if length < window:
                continue
            for r, metric in enumerate(("reward", "coverage_pct")):
                curves = np.array([moving_average(np.array([float(e[metric]) for e in s[:length]]), window)
                                   for s in seeds])
                x = np.arange(window, length + 1)
                axes[r, col].plot(x, curves.mean(axis=0), label=f"{method} ({len(seeds)} seeds)")
                axes[r, col].fill_between(x, curves.min(axis=0), curves.max(axis=0), alpha=0.2)
                if metric == "coverage_pct":
                    mean_curve = curves.mean(axis=0)
                    rows.append({"map": map_name, "method": method, "seeds": len(seeds), "episodes": length,
                                 "steps_per_episode": f"{np.mean([int(s[-1]['timestep']) / len(s) for s in seeds]):.0f}",
                                 "first_episode_90pct": first_reaching(mean_curve, 90.0, window),
                                 "first_episode_97pct": first_reaching(mean_curve, 97.0, window),
                                 "final_coverage_pct": f"{mean_curve[-1]:.1f}",
                                 "final_reward": f"{np.mean([float(e['reward']) for s in seeds for e in s[-window:]]):.1f}"})
        axes[0, col].set_title(f"{map_name}, E_max {e_max}")
        axes[0, col].set_ylabel(f"training episode reward ({window}-ep. mean)")
        axes[1, col].set_ylabel("training episode coverage %")
        axes[1, col].set_xlabel("training episode")
        axes[1, col].set_ylim(0, 102)
        axes[0, col].legend(fontsize=8)
    fig.suptitle("Training curves (paper Figures 3 and 4); shaded: min-max over seeds")
    fig.tight_layout()
    fig.savefig(RESULTS / "paper_curves.png", dpi=90)
    columns = ["map", "method", "seeds", "episodes", "steps_per_episode", "first_episode_90pct", "first_episode_97pct",
               "final_coverage_pct", "final_reward"]
    notes = f"""
From `paper_curves_data.csv` (the training episodes of `paper_comparison.py`'s runs), E_max {e_max}. Training
episodes sample the policy, so they sit below the evaluated checkpoint; the first-episode columns use the seeds' mean
{window}-episode moving average. The paper's curves settle after 400-600 episodes. Picture: `paper_curves.png`.
"""
    path = write_results("paper_curves", "Training curves against episodes (Figures 3 and 4)", rows, columns, notes)
    print(path.read_text())


def write_compute() -> None:
    """Table 4 on this machine, from ``paper_comparison_runs.csv``: training time, peak memory and inference time of
    this script's runs. Training time is the wall time of one run (two runs shared the two cores, one torch thread
    each); peak memory is the run's process peak RSS; inference is the median ``predict()`` latency and the time of a
    whole evaluation episode's decisions. The paper's Table 4 (GPUs) stands beside."""
    groups = defaultdict(list)
    for row in read_results_csv("paper_comparison_runs"):
        groups[(row["method"], row["E_max"], row["timesteps"])].append(row)
    rows = []
    for (method, max_energy, timesteps), runs in sorted(groups.items()):
        seconds = [float(r["train_seconds"]) for r in runs]
        memory = [float(r["peak_memory_mb"]) for r in runs]
        predict = [float(r["predict_ms"]) for r in runs]
        path = [float(r["path_length"]) for r in runs]
        rows.append({"hardware": f"this CPU ({method}, E_max {max_energy})", "runs": len(runs),
                     "timesteps": timesteps, "training_h": f"{np.mean(seconds) / 3600:.3f}",
                     "training_min": f"{np.mean(seconds) / 60:.1f} ± {np.std(seconds) / 60:.1f}",
                     "memory_gb": f"{np.max(memory) / 1024:.2f}",
                     "predict_ms": f"{np.median(predict):.2f}",
                     "inference_s_per_episode": f"{np.median(predict) * np.mean(path) / 1000:.2f}"})
    for hardware, (hours, memory, inference) in TABLE4.items():
        rows.append({"hardware": f"paper: {hardware}", "training_h": f"{hours}", "memory_gb": f"{memory}",
                     "inference_s_per_episode": f"{inference} (paper's 'inference time')"})
    columns = ["hardware", "runs", "timesteps", "training_h", "training_min", "memory_gb", "predict_ms",
               "inference_s_per_episode"]
    notes = f"""
The machine of the runs (`paper_comparison.md`'s provenance; this one is {machine()}), no GPU. `memory_gb` is the largest peak RSS of the runs (the whole Python process:
interpreter, torch, replay buffer, envs). `inference_s_per_episode` = median predict latency x mean evaluation path
length (decisions only, no env time). The paper does not say what its inference time of 120-280 s measures.
"""
    path = write_results("paper_compute", "Compute cost (Table 4) on a 2-core CPU", rows, columns, notes)
    print(path.read_text())



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", nargs="+", default=["map1", "map2", "map3"], help="the paper's maps (default all three)")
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
    parser.add_argument("--figures", action="store_true",
                        help="only write Figures 3-4 (paper_curves.{md,png}) and Table 4 (paper_compute.md) from the "
                             "runs on disk")
    parser.add_argument("--window", type=int, default=10, help="the curves' moving-average window in episodes")
    parser.add_argument("--e-max", default="100", help="the battery regime the curves show (default 100)")
    args = parser.parse_args()
    if args.replot:
        with open(RESULTS / f"{args.name}.csv") as f:
            plot(list(csv.DictReader(f)), RESULTS / f"{args.name}.png")
        return
    if args.figures:
        write_curves(args.window, args.e_max)
        write_compute()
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
    curves = "; training curves: `paper_curves_data.csv` (plotted in `paper_curves.png`)" if len(tables) > 1 else ""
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
    if args.name == "paper_comparison":
        write_curves(args.window, args.e_max)
        write_compute()


if __name__ == "__main__":
    main()
