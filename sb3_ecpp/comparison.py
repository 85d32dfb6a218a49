"""Compare methods with one evaluation: tables (Markdown, CSV) and pictures (paths side by side, bar chart)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from sb3_ecpp.envs.render import draw_episode
from sb3_ecpp.evaluation import EvaluationResult
from sb3_ecpp.paper import paper_cell

TABLE_METRICS = ("coverage_pct", "violations", "stranded", "success", "path_length", "path_ratio", "recharges",
                 "energy_efficiency_pct", "mission_time", "return")


def comparison_rows(results: Dict[str, EvaluationResult], map_name: str,
                    plan_seconds: Optional[Dict[str, float]] = None) -> List[Dict[str, Any]]:
    rows = []
    for method, result in results.items():
        row: Dict[str, Any] = {"method": method, "episodes": len(result.episodes)}
        for metric in TABLE_METRICS:
            stat = result.summary[metric]
            row[metric] = f"{stat.mean:.2f} ± {stat.std:.2f}"
            row[f"{metric}_mean"] = stat.mean
            row[f"{metric}_ci95"] = stat.ci95
        row["seconds_per_episode"] = f"{result.wall_time_s / max(len(result.episodes), 1):.2f}"
        row["paper_coverage_violations"] = paper_cell(map_name, method)
        rows.append(row)
    return rows


def write_comparison(rows: List[Dict[str, Any]], out: Path, title: str, provenance: str) -> None:
    """``comparison.csv`` (every column) and ``comparison.md`` (the readable ones)."""
    out.mkdir(parents=True, exist_ok=True)
    columns = list(rows[0])
    with open(out / "comparison.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    shown = ["method", "episodes", "coverage_pct", "violations", "stranded", "success", "path_length",
             "path_ratio", "recharges", "energy_efficiency_pct", "seconds_per_episode", "paper_coverage_violations"]
    lines = [f"# {title}", "", provenance, "", "| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    lines += ["| " + " | ".join(str(r[c]) for c in shown) + " |" for r in rows]
    lines += ["", "Values are mean ± std over the episodes; `comparison.csv` adds 95 % confidence half-widths. "
              "`paper_coverage_violations` is the paper's Table 3 (coverage % / violations, 20 runs)."]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")


def plot_comparison(paths: Dict[str, Any], rows: List[Dict[str, Any]], filename: Path) -> None:
    """Paths side by side (one episode per method) above a bar chart of coverage and violations."""
    import matplotlib.pyplot as plt

    n = len(paths)
    figure = plt.figure(figsize=(3.2 * n, 7))
    grid = figure.add_gridspec(2, n, height_ratios=[3, 2])
    for i, (method, (world, info)) in enumerate(paths.items()):
        axes = figure.add_subplot(grid[0, i])
        draw_episode(axes, world.grid_map, world.trajectory, world.covered, world.recharge_points,
                     title=f"{method}\n{100 * info['coverage']:.0f}% cov, {info['path_length']} moves")
        axes.set_xticks([])
        axes.set_yticks([])
    bars = figure.add_subplot(grid[1, :])
    names = [r["method"] for r in rows]
    x = np.arange(len(names))
    coverage = [r["coverage_pct_mean"] for r in rows]
    bars.bar(x - 0.2, coverage, 0.4, yerr=[r["coverage_pct_ci95"] if np.isfinite(r["coverage_pct_ci95"]) else 0
                                           for r in rows], label="coverage %", color="tab:green")
    twin = bars.twinx()
    twin.bar(x + 0.2, [r["violations_mean"] for r in rows], 0.4, label="violations", color="tab:red")
    bars.set_xticks(x, names)
    bars.set_ylabel("coverage %")
    twin.set_ylabel("violations per episode")
    twin.set_ylim(0, max([1.0] + [1.1 * r["violations_mean"] for r in rows]))
    bars.set_ylim(0, 105)
    bars.legend(loc="lower left")
    twin.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(filename, dpi=110)
    plt.close(figure)
