"""The shipped learned planner and greedy on large fields: 50x50 and 100x100 cells with a battery that binds.

Fields: generated with seeds 40000+ (never drawn in training), 6 chargers on 50x50 and 12 on 100x100, E_max =
2 * (largest return distance) + 18 so that every sortie is short against the field. One mission per field and
method through `sb3_ecpp.routes.plan_route` (what `sb3-ecpp plan` runs), on one core; `plan_s` is the whole mission,
planning and stepping the env. Each field's rows are appended to `results/large_fields_runs.csv` as they finish, and a
run started again skips the fields already there.

Usage: python large_fields.py [--fields 10] [--sizes 50 100] [--model learned-planner-v1]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import Dict, List

import numpy as np
import torch
from tqdm import tqdm

from _common import RESULTS, write_results
from beat_greedy import binding_battery
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.planners import GreedyPlanner, LearnedPlanner, lower_bound
from sb3_ecpp.routes import plan_route

CHARGERS = {50: 6, 100: 12}
RUN_COLUMNS = ["size", "field", "cells", "E_max", "method", "lower_bound", "coverage_pct", "violations", "stranded",
               "success", "path_length", "recharges", "plan_s"]


def mission(method: str, grid_map, max_energy: float, model: str) -> Dict:
    env = EnergyCoverageEnv(map=grid_map, max_energy=max_energy)
    planner = LearnedPlanner(model, env) if method == "learned" else GreedyPlanner(env)
    route = plan_route(planner, env)
    info = route.info
    return dict(coverage_pct=f"{100 * info['coverage']:.2f}", violations=info["violations"],
                stranded=int(info["stranded"]), success=int(info["success"]), path_length=route.moves,
                recharges=info["recharges"], plan_s=f"{route.planning_seconds:.2f}")


def summarize(raw: List[Dict]) -> List[Dict]:
    rows = []
    for size in sorted({int(r["size"]) for r in raw}):
        by_field = {}
        for r in raw:
            if int(r["size"]) == size:
                by_field.setdefault(r["field"], {})[r["method"]] = r
        for method in ("learned", "greedy"):
            runs = [f[method] for f in by_field.values() if method in f]
            get = lambda key: np.array([float(r[key]) for r in runs])  # noqa: E731
            pairs = [(float(f[method]["path_length"]), float(f["greedy"]["path_length"])) for f in by_field.values()
                     if method in f and "greedy" in f]
            rows.append(dict(size=f"{size}x{size}", method=method, fields=len(runs),
                             coverage_pct=f"{get('coverage_pct').mean():.2f}",
                             min_coverage_pct=f"{get('coverage_pct').min():.2f}",
                             violations=f"{get('violations').sum():.0f}", stranded=f"{get('stranded').sum():.0f}",
                             success_pct=f"{100 * get('success').mean():.0f}", path=f"{get('path_length').mean():.0f}",
                             vs_greedy=f"{np.mean([a / b for a, b in pairs]):.3f}",
                             gap_to_bound_pct=f"{100 * np.mean(get('path_length') / get('lower_bound') - 1):.1f}",
                             plan_s=f"{get('plan_s').mean():.1f}", max_plan_s=f"{get('plan_s').max():.1f}"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fields", type=int, default=10, help="fields per size (default 10)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100])
    parser.add_argument("--model", default="learned-planner-v1",
                        help="the learned planner: a shipped name or a model.zip (default learned-planner-v1)")
    parser.add_argument("--name", default="large_fields")
    args = parser.parse_args()
    torch.set_num_threads(1)
    runs_file = RESULTS / f"{args.name}_runs.csv"
    raw: List[Dict] = list(csv.DictReader(open(runs_file))) if runs_file.exists() else []
    done = {(int(r["size"]), int(r["field"])) for r in raw}
    jobs = [(size, i) for size in args.sizes for i in range(args.fields) if (size, i) not in done]
    with open(runs_file, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RUN_COLUMNS)
        if not raw:
            writer.writeheader()
        for size, index in tqdm(jobs, desc="fields"):
            grid_map = generate_map(size, n_chargers=CHARGERS.get(size, 6), seed=40_000 + 100 * size + index)
            max_energy = binding_battery(grid_map)
            bound = lower_bound(grid_map)
            for method in ("learned", "greedy"):
                row = dict(size=size, field=index, cells=grid_map.n_free, E_max=max_energy, method=method,
                           lower_bound=bound, **mission(method, grid_map, max_energy, args.model))
                writer.writerow(row)
                f.flush()
                raw.append({k: str(v) for k, v in row.items()})
    columns = ["size", "method", "fields", "coverage_pct", "min_coverage_pct", "violations", "stranded", "success_pct",
               "path", "vs_greedy", "gap_to_bound_pct", "plan_s", "max_plan_s"]
    notes = f"""
The learned planner is `{args.model}`; greedy is `sb3_ecpp.planners.GreedyPlanner`. `coverage_pct`: mean over
fields (`min_coverage_pct` the worst field); `violations`, `stranded`: totals over fields; `vs_greedy`: mean over
fields of the path divided by greedy's on the same field; `gap_to_bound_pct`: mean of path / `lower_bound` - 1 (the
bound ignores the battery, so with a binding battery every method is far above it); `plan_s`, `max_plan_s`: mean and
largest wall time of one mission on one core. Per-field rows: `{runs_file.name}`.
"""
    path = write_results(args.name, "Learned planner and greedy on 50x50 and 100x100 fields", summarize(raw),
                         columns, notes)
    print(Path(path).read_text())


if __name__ == "__main__":
    main()
