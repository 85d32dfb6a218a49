"""The tour planner with and without its sorties routed (PyVRP), where the battery binds hard.

The ten 30x30 fields of `beat_greedy.py` (`generate_map(30, n_chargers=3, seed=20000 + i)`, E_max = 2 * (largest
return distance) + 18), against the multi-trip routing walks an earlier study found on the same fields (PyVRP,
90 s per field, link sorties; issue "Sorties as vehicle routes") and the package's `lower_bound`. Each walk is planned
from the base on one core and replayed under the env's rules (`simulate_walk`) before it counts. Rows are appended to
`results/sortie_routing.csv` as each field finishes, and a field already there is skipped: the script resumes.

Usage: python benchmarks/sortie_routing.py [--fields 0 1 ... 9] [--fast-routing 5] [--quality-seconds 60]
       [--quality-routing 60]
"""

from __future__ import annotations

import argparse
import csv
import resource
import time

import numpy as np

from _common import RESULTS, ROUTING_WALKS, binding_battery, machine, write_results
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.planners import GreedyPlanner, lower_bound
from sb3_ecpp.planners.tour import plan_tour
from sb3_ecpp.planners.walks import moves_per_charge, simulate_walk

COLUMNS = ["field", "E_max", "method", "path", "x_reference", "x_bound", "seconds", "peak_rss_mb"]


def field(i: int):
    grid_map = generate_map(30, n_chargers=3, seed=20_000 + i)
    return grid_map, binding_battery(grid_map)


def rows_for(i: int, fast_routing: float, quality_seconds: float, quality_routing: float):
    grid_map, max_energy = field(i)
    moves = moves_per_charge(max_energy, 1.0, 10.0)
    bound = lower_bound(grid_map, moves)
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    factory = lambda: EnergyCoverageEnv(map=grid_map, max_energy=max_energy)  # noqa: E731
    begin = time.perf_counter()
    greedy = evaluate(GreedyPlanner(factory()), factory, n_episodes=1).episodes[0]["path_length"]
    measured = [("greedy", int(greedy), time.perf_counter() - begin)]
    for method, kwargs in (("tour fast", dict(setting="fast")),
                           (f"tour fast + routing {fast_routing:g} s", dict(setting="fast", routing_time=fast_routing)),
                           (f"tour quality {quality_seconds:g} s + routing {quality_routing:g} s",
                            dict(setting="quality", time_limit=quality_seconds, routing_time=quality_routing))):
        begin = time.perf_counter()
        plan = plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, **kwargs)
        seconds = time.perf_counter() - begin
        check = simulate_walk(plan.walk, grid_map.free, grid_map.chargers, covered, moves)
        assert check["violations"] == 0 and check["complete"] and check["ends_on_charger"], (method, check)
        measured.append((method, plan.length, seconds))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return [dict(field=i, E_max=f"{max_energy:g}", method=method, path=length,
                 x_reference=f"{length / ROUTING_WALKS[i]:.3f}", x_bound=f"{length / bound:.3f}",
                 seconds=f"{seconds:.1f}", peak_rss_mb=f"{peak:.0f}") for method, length, seconds in measured]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fields", type=int, nargs="+", default=list(range(10)), choices=range(10),
                        help="which of the ten 30x30 fields, 0-9 (default all)")
    parser.add_argument("--fast-routing", type=float, default=5.0, help="routing seconds of the fast setting")
    parser.add_argument("--quality-seconds", type=float, default=60.0, help="time limit of the quality setting")
    parser.add_argument("--quality-routing", type=float, default=60.0,
                        help="most routing seconds within it (the routing gets at most what is left of the limit)")
    parser.add_argument("--report", action="store_true", help="only write the table from the rows on disk")
    parser.add_argument("--note", default="", help="a line added to the table's notes (e.g. how the rows were run)")
    args = parser.parse_args()

    raw = RESULTS / "sortie_routing.csv"
    done = []
    if raw.exists():
        with open(raw, newline="") as f:
            done = list(csv.DictReader(f))
    for i in [] if args.report else args.fields:
        if any(int(row["field"]) == i for row in done):
            continue
        rows = rows_for(i, args.fast_routing, args.quality_seconds, args.quality_routing)
        done += rows
        for row in rows:
            print(row, flush=True)
        report(done, args.note)
    if args.report:
        report(done, args.note)


def report(rows, note: str = "") -> None:
    write_results("sortie_routing", "The tour planner with its sorties routed, on ten 30x30 fields where the "
                  "battery binds", sorted(rows, key=lambda r: (int(r["field"]), r["method"])), COLUMNS,
                  notes=summary(rows) + (f"\n\n{note}" if note else ""))


def summary(rows) -> str:
    lines = ["Mean path / the routing walks of the earlier study, per method (fields done so far):", ""]
    for method in sorted({r["method"] for r in rows}):
        ratios = [float(r["x_reference"]) for r in rows if r["method"] == method]
        times = [float(r["seconds"]) for r in rows if r["method"] == method]
        lines.append(f"- {method}: {np.mean(ratios):.3f}x (worst {max(ratios):.3f}x) over {len(ratios)} fields, "
                     f"{np.mean(times):.1f} s mean, {max(times):.1f} s max")
    lines += ["", f"One core per plan; the machine ({machine()}) ran a training job on its second core and, at times, "
              "tests and other benchmarks besides: the times are upper bounds. The routing's search starts from the "
              "covering walk's sorties (split into closed routes) as well as from random ones."]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
