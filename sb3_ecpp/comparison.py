"""Compare methods with one evaluation: tables (Markdown, CSV) and pictures (paths side by side, bar chart)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from sb3_ecpp.envs.render import draw_episode
from sb3_ecpp.evaluation import EvaluationResult
from sb3_ecpp.paper import paper_cell

#: The planners every comparison runs beside the learned policy, in table order.
COMPARED_PLANNERS = ("rrt", "aco", "pso", "greedy", "boustrophedon", "tour", "tour_quality")

TABLE_METRICS = ("coverage_pct", "violations", "stranded", "success", "path_length", "path_ratio", "recharges",
                 "energy_efficiency_pct", "mission_time", "return")


def comparison_rows(results: Dict[str, EvaluationResult], map_name: str,
                    bound: Optional[int] = None) -> List[Dict[str, Any]]:
    """
    One row per method: ``mean ± std`` of each metric, its mean and 95 % half-width, and the paper's cell.

    :param bound: a lower bound on the path (:func:`sb3_ecpp.planners.lower_bound`); adds ``gap_to_bound_pct``,
        how much longer than that bound the mean path is
    """
    rows = []
    for method, result in results.items():
        row: Dict[str, Any] = {"method": method, "episodes": len(result.episodes)}
        for metric in TABLE_METRICS:
            stat = result.summary[metric]
            row[metric] = f"{stat.mean:.2f} ± {stat.std:.2f}"
            row[f"{metric}_mean"] = stat.mean
            row[f"{metric}_ci95"] = stat.ci95
        row["lower_bound"] = bound if bound is not None else ""
        row["gap_to_bound_pct"] = f"{100 * (row['path_length_mean'] / bound - 1):.1f}" if bound else ""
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
             "gap_to_bound_pct", "recharges", "energy_efficiency_pct", "seconds_per_episode", "paper_coverage_violations"]
    lines = [f"# {title}", "", provenance, "", "| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    lines += ["| " + " | ".join(str(r[c]) for c in shown) + " |" for r in rows]
    bound = rows[0]["lower_bound"]
    lines += ["", "Values are mean ± std over the episodes; `comparison.csv` adds 95 % confidence half-widths. "
              f"`gap_to_bound_pct`: how much longer the mean path is than the proven lower bound ({bound} moves; "
              "`sb3_ecpp.planners.lower_bound`). `tour` and `tour_quality` are the tour planner's fast and quality "
              "settings. `paper_coverage_violations` is the paper's Table 3 (coverage % / violations, 20 runs)."]
    (out / "comparison.md").write_text("\n".join(lines) + "\n")


def plot_comparison(paths: Dict[str, Any], rows: List[Dict[str, Any]], filename: Path) -> None:
    """
    Paths side by side (one episode per method) above what differs between methods: the path against the lower
    bound (coverage and violations written on the bars), the recharges, and the mission time.
    """
    import matplotlib.pyplot as plt

    n = len(paths)
    figure = plt.figure(figsize=(max(3.0 * n, 12), 7.5))
    grid = figure.add_gridspec(2, 3 * n, height_ratios=[3, 2])
    for i, (method, (world, info)) in enumerate(paths.items()):
        axes = figure.add_subplot(grid[0, 3 * i : 3 * i + 3])
        draw_episode(axes, world.grid_map, world.trajectory, world.covered, world.recharge_points,
                     title=f"{method}\n{100 * info['coverage']:.0f}% cov, {info['path_length']} moves")
        axes.set_xticks([])
        axes.set_yticks([])
    names = [r["method"] for r in rows]
    x = np.arange(len(names))
    bound = rows[0]["lower_bound"] or None
    path = [r["path_length_mean"] / bound if bound else r["path_length_mean"] for r in rows]
    panels = [
        ("path / lower bound" if bound else "path length (moves)", path, "tab:blue"),
        ("recharges", [r["recharges_mean"] for r in rows], "tab:green"),
        ("mission time (steps + charging)", [r["mission_time_mean"] for r in rows], "tab:purple"),
    ]
    third = max(n, 1)
    for k, (label, values, colour) in enumerate(panels):
        axes = figure.add_subplot(grid[1, k * third : (k + 1) * third])
        axes.bar(x, values, 0.6, color=colour)
        axes.set_xticks(x, names, rotation=45, ha="right")
        axes.set_title(label)
        if k == 0:
            low = min(values)
            axes.set_ylim(0.95 * low if bound else 0, 1.05 * max(values))
            for xi, value, row in zip(x, values, rows):
                text = f"{row['coverage_pct_mean']:.0f}%"
                if row["violations_mean"] > 0:
                    text += f"\n{row['violations_mean']:.0f} viol."
                axes.text(xi, value, text, ha="center", va="bottom", fontsize=7,
                          color="tab:red" if row["violations_mean"] > 0 or row["coverage_pct_mean"] < 100 else "black")
    figure.tight_layout()
    figure.savefig(filename, dpi=110)
    plt.close(figure)
