"""How the tour planner's sortie routing search is set: its start, PyVRP's late-acceptance history and neighbourhood.

On the ten 30x30 fields of `beat_greedy.py` (`generate_map(30, n_chargers=3, seed=20000 + i)` at `binding_battery`)
the sorties are routed (`sb3_ecpp.planners.sortie_routing.route_sorties`, link sorties on, seed 0) for a few seconds
from each start — `order`: the fast setting's covering order (LKH, 1 s) split into closed routes; `savings`: Clarke
and Wright's savings (`savings_routes`) — with each history length (PyVRP's default is 300), each granular
neighbourhood (`--neighbours`, PyVRP's default 50) and each search seed (`--seeds`, 0); the routes are then
chained and cut into sorties as the tour planner does, and the walk's moves are read against the routing walks of
the issue "Sorties as vehicle routes" (`x_reference`). One core; rows are appended to
`results/sortie_routing_search.csv` as they finish, and a row already there is skipped: the script resumes.

Usage: python benchmarks/sortie_routing_search.py [--fields 0 ... 9] [--seconds 2 4] [--history 300 30]
       [--starts order savings] [--neighbours 50] [--seeds 0] [--report] [--note TEXT]
"""

from __future__ import annotations

import argparse
import csv
import time

import numpy as np

from _common import RESULTS, ROUTING_WALKS, binding_battery, machine, write_results
from sb3_ecpp.envs import generate_map
from sb3_ecpp.planners.sortie_routing import (chain_routes, route_sorties, routes_length, savings_routes,
                                              split_into_closed_routes)
from sb3_ecpp.planners.tour import build_problem, covering_order, split_into_sorties
from sb3_ecpp.planners.walks import moves_per_charge

COLUMNS = ["field", "start", "history", "neighbours", "seed", "seconds", "start_cost", "path", "x_reference"]
STARTS = ("order", "savings")


def field_problem(i: int):
    grid_map = generate_map(30, n_chargers=3, seed=20_000 + i)
    moves = moves_per_charge(binding_battery(grid_map), 1.0, 10.0)
    covered = np.zeros_like(grid_map.free)
    covered[grid_map.base] = True
    return build_problem(grid_map.free, grid_map.chargers, grid_map.base, covered, moves, 0)


def row_key(row) -> tuple:
    """What tells one row from another."""
    return (int(row["field"]), row["start"], int(row["history"]), int(row["neighbours"]), int(row["seed"]),
            float(row["seconds"]))


def rows_for(i: int, seconds_list, histories, starts, neighbourhoods, seeds, done_keys):
    problem = field_problem(i)
    order = covering_order(problem, seconds=1.0)
    chargers = [int(n) for n in problem.charger_nodes]
    targets = list(range(1, problem.n_targets + 1))
    nodes = chargers + targets
    distance = problem.distance[np.ix_(nodes, nodes)]
    client_of = {node: k for k, node in enumerate(targets)}
    initial = {"savings": savings_routes(distance, len(chargers), int(problem.moves)),
               "order": split_into_closed_routes([client_of[n] for n in order if n in client_of], distance,
                                                 len(chargers), int(problem.moves))}
    for start in starts:
        cost = routes_length(initial[start], distance, len(chargers))
        for history in histories:
            for neighbours in neighbourhoods:
                for seed in seeds:
                    for seconds in seconds_list:
                        if (i, start, history, neighbours, seed, seconds) in done_keys:
                            continue
                        began = time.perf_counter()
                        routes = route_sorties(distance, len(chargers), int(problem.moves), seconds, seed=seed,
                                               first=chargers.index(0), initial=initial[start],
                                               history_length=None if history == 300 else history,
                                               neighbours=None if neighbours == 50 else neighbours)
                        walk = split_into_sorties(problem, chain_routes(
                            problem,
                            [(chargers[a], chargers[b], [targets[k] for k in visits]) for a, b, visits in routes]))
                        yield dict(field=i, start=start, history=history, neighbours=neighbours, seed=seed,
                                   seconds=f"{seconds:g}", start_cost=cost, path=walk.length,
                                   x_reference=f"{walk.length / ROUTING_WALKS[i]:.3f}",
                                   wall_s=f"{time.perf_counter() - began:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fields", type=int, nargs="+", default=list(range(10)), choices=range(10),
                        help="which of the ten 30x30 fields, 0-9 (default all)")
    parser.add_argument("--seconds", type=float, nargs="+", default=[2.0, 4.0], help="routing seconds per search")
    parser.add_argument("--history", type=int, nargs="+", default=[300, 30],
                        help="late-acceptance history lengths (300: PyVRP's default)")
    parser.add_argument("--starts", nargs="+", default=list(STARTS), choices=STARTS,
                        help="the search's starts to compare (default all: %(choices)s)")
    parser.add_argument("--neighbours", type=int, nargs="+", default=[50],
                        help="granular neighbourhood sizes of the local search (50: PyVRP's default)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="seeds of the search")
    parser.add_argument("--report", action="store_true", help="only write the table from the rows on disk")
    parser.add_argument("--note", default="", help="a line added to the table's notes (e.g. how the rows were run)")
    args = parser.parse_args()
    if any(s <= 0 for s in args.seconds) or any(h < 1 for h in args.history):
        parser.error("--seconds must be > 0 and --history >= 1")
    if any(k < 1 for k in args.neighbours) or any(s < 0 for s in args.seeds):
        parser.error("--neighbours must be >= 1 and --seeds >= 0")

    raw = RESULTS / "sortie_routing_search.csv"
    done = []
    if raw.exists():
        with open(raw, newline="") as f:
            done = list(csv.DictReader(f))
    for row in done:  # rows from before the neighbourhood and seed options: PyVRP's default 50, seed 0
        row["neighbours"], row["seed"] = row.get("neighbours") or 50, row.get("seed") or 0
    keys = {row_key(r) for r in done}
    for i in [] if args.report else args.fields:
        for row in rows_for(i, args.seconds, args.history, args.starts, args.neighbours, args.seeds, keys):
            print(row, flush=True)
            row.pop("wall_s")
            done.append(row)
            report(done, args.note)
    report(done, args.note)


def report(rows, note: str = "") -> None:
    rows = sorted(rows, key=lambda r: (int(r["field"]), r["start"], -int(r["history"]), int(r["neighbours"]),
                                       int(r["seed"]), float(r["seconds"])))
    write_results("sortie_routing_search", "The sortie routing's start, late-acceptance history and neighbourhood, "
                  "on ten 30x30 fields where the battery binds", rows, COLUMNS,
                  notes=summary(rows) + (f"\n\n{note}" if note else ""))


def summary(rows) -> str:
    lines = ["Mean walk / the routing walks of the issue, per start, history, neighbourhood and seconds (fields and "
             "seeds done so far):", "",
             "| start | history | neighbours | seconds | rows | mean x_reference | worst |", "|---|---|---|---|---|---|---|"]
    def key(r):
        return r["start"], int(r["history"]), int(r["neighbours"]), float(r["seconds"])

    for k in sorted({key(r) for r in rows}):
        ratios = [float(r["x_reference"]) for r in rows if key(r) == k]
        lines.append(f"| {k[0]} | {k[1]} | {k[2]} | {k[3]:g} | {len(ratios)} | {np.mean(ratios):.3f} | "
                     f"{max(ratios):.3f} |")
    lines += ["", f"`start_cost` is the start's routes in moves (before chaining). One search per row on one core of "
              f"the machine ({machine()}); seconds are PyVRP's wall-clock budget, so a busy machine gets fewer "
              "iterations in them."]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
