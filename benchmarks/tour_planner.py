"""The tour planner's two settings against greedy and the lower bound: Maps 1-3 at E_max 100 and 40, and larger fields.

Each row plans one walk from the base (the walk is replayed under the env's rules before it counts), on one core.
Larger fields are generated with 3 chargers (30x30) or 6 (50x50) and a battery scaled so that it binds:
E_max = 2 * (largest return distance) + 10 + 8.

Usage: python benchmarks/tour_planner.py [--quality-seconds 60] [--sizes 30 50] [--fields 3]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from _common import write_results
from sb3_ecpp.envs import EnergyCoverageEnv, builtin_map, generate_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners import GreedyPlanner, lower_bound
from sb3_ecpp.planners.tour import plan_tour
from sb3_ecpp.planners.walks import moves_per_charge

#: The issue's best verified walks (LKH-3 + sorties + OR-Tools polishing), for the 2 % / 8 % targets.
BEST_KNOWN = {("map1", 100): 201, ("map2", 100): 182, ("map3", 100): 192,
              ("map1", 40): 209, ("map2", 40): 194, ("map3", 40): 200}
CHARGERS = {30: 3, 50: 6, 100: 12}


def greedy_length(grid_map, max_energy: float):
    factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
    result = evaluate(GreedyPlanner(factory()), factory, n_episodes=1)
    return result.episodes[0]["path_length"], result.wall_time_s


def tour_row(label: str, grid_map, max_energy: float, setting: str, seconds: float) -> dict:
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    begin = time.perf_counter()
    plan = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered,
                     moves_per_charge(max_energy, 1.0, 10.0), setting=setting, time_limit=seconds)
    wall = time.perf_counter() - begin
    greedy, greedy_s = greedy_length(grid_map, max_energy)
    bound = lower_bound(grid_map)
    best = BEST_KNOWN.get((label, int(max_energy)))
    return {
        "field": label, "cells": grid_map.n_free, "E_max": f"{max_energy:g}", "setting": setting,
        "path": plan.length, "lower_bound": bound, "gap_to_bound_pct": f"{100 * (plan.length / bound - 1):.1f}",
        "best_known": best or "", "vs_best_known": f"{plan.length / best:.3f}" if best else "",
        "greedy": int(greedy), "vs_greedy": f"{plan.length / greedy:.3f}", "plan_s": f"{wall:.2f}",
        "greedy_s": f"{greedy_s:.2f}", "restarts": plan.restarts,
        "peak_rss_gb": f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f}",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quality-seconds", type=float, default=60.0, help="time limit of the quality setting")
    parser.add_argument("--sizes", type=int, nargs="*", default=[30, 50], help="larger generated fields")
    parser.add_argument("--fields", type=int, default=3, help="generated fields per size")
    args = parser.parse_args()
    rows = []
    for max_energy in (100.0, 40.0):
        for name in ("map1", "map2", "map3"):
            for setting in ("fast", "quality"):
                rows.append(tour_row(name, builtin_map(name), max_energy, setting, args.quality_seconds))
                print(rows[-1], flush=True)
    for size in args.sizes:
        for i in range(args.fields):
            grid_map = generate_map(size, n_chargers=CHARGERS.get(size, 3), seed=20_000 + i)
            max_energy = float(2 * grid_map.return_distance.max() + 10 + 8)
            rows.append(tour_row(f"{size}x{size} #{i}", grid_map, max_energy, "fast", args.quality_seconds))
            print(rows[-1], flush=True)
    columns = list(rows[0])
    notes = f"""
`path`: moves of the planned walk, replayed under the env's rules (0 violations, every cell covered, ends on a
charger). `lower_bound`: `sb3_ecpp.planners.lower_bound` (cells - 1, chessboard parity, dead ends); it ignores the
battery, so where the battery binds the gap is partly the bound's. `best_known`: the best verified walks of the
issue that asked for this planner. `plan_s`: wall time of one plan on one core; `greedy_s`: the greedy planner's
whole episode. `peak_rss_gb`: the process's peak memory so far (cumulative over the rows above it). Quality
setting: LKH restarts on relabelled cells for at most {args.quality_seconds:g} s, or until the lower bound.
Not run on 100x100 fields (about 8 000 free cells): the all-pairs distances alone hold 64 million entries and
LKH reads them as a text matrix; at 50x50 one fast plan already takes 0.5-1 minute.
"""
    path = write_results("tour_planner", "Tour planner: fast and quality settings against greedy and the bound",
                         rows, columns, notes)
    print(f"written {path}")


if __name__ == "__main__":
    main()
