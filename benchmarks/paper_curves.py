"""Figures 3 and 4 on this machine: training reward and coverage against training episodes on Maps 1-3.

Reads ``results/paper_curves_data.csv``, every training episode of the runs ``paper_comparison.py`` made (run that
first), and writes ``paper_curves.png`` (mean over seeds, shaded min-max, a 10-episode moving average) and a table of
when each method's training coverage settled: the first episode whose 10-episode moving average reaches 90 % and
97 %. The paper reports its curves converging after 400-600 episodes.

Usage: python benchmarks/paper_curves.py [--window 10] [--e-max 100]
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict

import numpy as np

from _common import RESULTS, write_results


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    kernel = np.ones(min(window, len(values))) / min(window, len(values))
    return np.convolve(values, kernel, mode="valid")


def first_reaching(curve: np.ndarray, level: float, window: int) -> str:
    hits = np.flatnonzero(curve >= level)
    return str(int(hits[0]) + window) if hits.size else "not reached"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--window", type=int, default=10, help="moving-average window in episodes (default 10)")
    parser.add_argument("--e-max", default="100", help="which battery regime to plot (default 100)")
    args = parser.parse_args()
    source = RESULTS / "paper_curves_data.csv"
    if not source.exists():
        raise SystemExit(f"{source} is missing: run python benchmarks/paper_comparison.py first")
    runs = defaultdict(list)
    with open(source) as f:
        for row in csv.DictReader(f):
            if row["E_max"] == args.e_max:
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
            if length < args.window:
                continue
            for r, metric in enumerate(("reward", "coverage_pct")):
                curves = np.array([moving_average(np.array([float(e[metric]) for e in s[:length]]), args.window)
                                   for s in seeds])
                x = np.arange(args.window, length + 1)
                axes[r, col].plot(x, curves.mean(axis=0), label=f"{method} ({len(seeds)} seeds)")
                axes[r, col].fill_between(x, curves.min(axis=0), curves.max(axis=0), alpha=0.2)
                if metric == "coverage_pct":
                    mean_curve = curves.mean(axis=0)
                    rows.append({"map": map_name, "method": method, "seeds": len(seeds), "episodes": length,
                                 "steps_per_episode": f"{np.mean([int(s[-1]['timestep']) / len(s) for s in seeds]):.0f}",
                                 "first_episode_90pct": first_reaching(mean_curve, 90.0, args.window),
                                 "first_episode_97pct": first_reaching(mean_curve, 97.0, args.window),
                                 "final_coverage_pct": f"{mean_curve[-1]:.1f}",
                                 "final_reward": f"{np.mean([float(e['reward']) for s in seeds for e in s[-args.window:]]):.1f}"})
        axes[0, col].set_title(f"{map_name}, E_max {args.e_max}")
        axes[0, col].set_ylabel(f"training episode reward ({args.window}-ep. mean)")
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
From `paper_curves_data.csv` (the training episodes of `paper_comparison.py`'s runs), E_max {args.e_max}. Training
episodes sample the policy, so they sit below the evaluated checkpoint; the first-episode columns use the seeds' mean
{args.window}-episode moving average. The paper's curves settle after 400-600 episodes. Picture: `paper_curves.png`.
"""
    path = write_results("paper_curves", "Training curves against episodes (Figures 3 and 4)", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
