"""The tour planner's settings against greedy, the learned planner, reference walks and the lower bound.

Fields: Maps 1-3 at E_max 100 and 40 (reference: the best verified walks of the issue that asked for the tour
planner), the ten 30x30 fields of `beat_greedy.py` (`generate_map(30, n_chargers=3, seed=20000 + i)`; reference: the
multi-trip routing walks of the issue "Sorties as vehicle routes", PyVRP with 90 s per field) and `beat_greedy.py`'s
50x50 fields (6 chargers, no reference known). Where the battery binds, E_max = 2 * (largest return distance) + 18.

Methods: greedy; the tour planner's fast setting, with and without its sorties routed (`routing_time`), and its
quality setting (routing within its time limit); the shipped learned planner with its sampling search. Each row is
one mission from the base planned and driven in the package's env (it counts only if it covers every cell with 0
violations), in a process of its own on one core, so `peak_rss_mb` is that row's. Rows are appended to
`results/tour_planner_runs.csv` as they finish, and a row already there is skipped: the script resumes (`--again`
runs such rows anew; the table shows each row's latest run).

Usage: python benchmarks/tour_planner.py [--sets maps 30 50] [--methods greedy "tour fast" ...] [--quality-seconds 60]
       [--fast-routing 3.3] [--again] [--report] [--note TEXT]
"""

from __future__ import annotations

import argparse
import os
import resource
from concurrent.futures import ProcessPoolExecutor
from typing import Dict, List, Optional, Tuple

import numpy as np

from _common import RESULTS, ROUTING_WALKS, append_row, binding_battery, machine, read_rows, write_results

#: The best verified walks of the issue that asked for the tour planner (LKH-3 + sorties + OR-Tools polishing).
BEST_KNOWN = {("map1", 100): 201, ("map2", 100): 182, ("map3", 100): 192,
              ("map1", 40): 209, ("map2", 40): 194, ("map3", 40): 200}
#: Search samples of the learned planner's rows (its walk plus this many sampled ones), as in that issue's table.
LEARNED_SAMPLES = 63
LARGE_FIELDS = 2  # beat_greedy.py's default 50x50 fields
METHODS = ("greedy", "tour fast", "tour fast + routing", "tour quality", "learned")
COLUMNS = ["set", "field", "cells", "E_max", "method", "path", "reference", "x_reference", "bound", "x_bound",
           "x_greedy", "plan_s", "peak_rss_mb"]
RUNS_FILE = RESULTS / "tour_planner_runs.csv"
SET_KEYS = {"Maps 1-3": "maps", "30x30": "30", "50x50": "50"}  # a field set's name -> its --sets value


def fields(sets: List[str], only: Optional[str] = None) -> List[Tuple[str, str, object, float, Optional[int]]]:
    """(set, label, grid_map, E_max, reference walk or None) of every field of the chosen sets (only the field
    labelled ``only``, when given: the others are not generated)."""
    from sb3_ecpp.envs import builtin_map, generate_map

    specs = []
    if "maps" in sets:
        for max_energy in (100.0, 40.0):
            for name in ("map1", "map2", "map3"):
                specs.append(("Maps 1-3", name, lambda n=name: builtin_map(n), max_energy,
                              BEST_KNOWN[(name, int(max_energy))]))
    if "30" in sets:
        for i in range(10):
            specs.append(("30x30", f"30x30 #{i}", lambda i=i: generate_map(30, n_chargers=3, seed=20_000 + i), None,
                          ROUTING_WALKS[i]))
    if "50" in sets:
        for i in range(LARGE_FIELDS):
            specs.append(("50x50", f"50x50 #{i}",
                          lambda i=i: generate_map(50, n_chargers=6, seed=30_000 + 100 * 50 + i), None, None))
    out = []
    for set_name, label, make, max_energy, reference in specs:
        if only is None or label == only:
            grid_map = make()
            out.append((set_name, label, grid_map, max_energy or binding_battery(grid_map), reference))
    return out


def make_planner(method: str, env, quality_seconds: float, fast_routing: float):
    from sb3_ecpp.planners import GreedyPlanner, LearnedPlanner, TourPlanner

    if method == "greedy":
        return GreedyPlanner(env)
    if method == "tour fast":
        return TourPlanner(env, setting="fast")
    if method == "tour fast + routing":
        return TourPlanner(env, setting="fast", routing_time=fast_routing)
    if method == "tour quality":
        return TourPlanner(env, setting="quality", time_limit=quality_seconds)  # routes within it by default
    if method == "learned":
        return LearnedPlanner("learned-planner-v1", env, samples=LEARNED_SAMPLES, seed=0)
    raise ValueError(f"unknown method {method!r}")


def run_row(set_name: str, label: str, e_max: float, method: str, quality_seconds: float,
            fast_routing: float) -> Dict:
    """One mission in this (child) process: the row, with this process's peak memory."""
    import torch

    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.planners import lower_bound
    from sb3_ecpp.planners.walks import moves_per_charge
    from sb3_ecpp.routes import plan_route

    torch.set_num_threads(1)
    # a warm-up mission on Map 1 first: the compiled kernels load (or compile) once per process, not in the timing
    warm = EnergyCoverageEnv(map="map1", max_energy=40.0)
    plan_route(make_planner(method, warm, min(quality_seconds, 1.0), min(fast_routing, 1.0)), warm)
    _, _, grid_map, max_energy, reference = next(f for f in fields([SET_KEYS[set_name]], label)
                                                 if f[3] == e_max)
    env = EnergyCoverageEnv(map=grid_map, max_energy=max_energy)
    route = plan_route(make_planner(method, env, quality_seconds, fast_routing), env)
    info = route.info
    if not info["success"] or info["violations"]:
        raise RuntimeError(f"{method} on {label}: success {info['success']}, {info['violations']} violations")
    bound = lower_bound(grid_map, moves_per_charge(max_energy, 1.0, 10.0))
    return dict(set=set_name, field=label, cells=grid_map.n_free, E_max=f"{max_energy:g}", method=method,
                path=route.moves, reference=reference or "",
                x_reference=f"{route.moves / reference:.3f}" if reference else "", bound=bound,
                x_bound=f"{route.moves / bound:.3f}", plan_s=f"{route.planning_seconds:.2f}",
                peak_rss_mb=f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f}")


def read_runs() -> List[Dict]:
    return read_rows(RUNS_FILE)


def append_run(row: Dict) -> None:
    append_row(RUNS_FILE, row, [c for c in COLUMNS if c != "x_greedy"])


def with_greedy(rows: List[Dict]) -> List[Dict]:
    """The rows with ``x_greedy`` (path / greedy's path on the same field), in field then method order."""
    greedy = {(r["field"], r["E_max"]): int(r["path"]) for r in rows if r["method"] == "greedy"}
    order = {m: i for i, m in enumerate(METHODS)}
    out = []
    for r in rows:
        g = greedy.get((r["field"], r["E_max"]))
        out.append({**r, "x_greedy": f"{int(r['path']) / g:.3f}" if g else ""})
    sets = list(SET_KEYS)
    return sorted(out, key=lambda r: (sets.index(r["set"]), -float(r["E_max"]) if r["set"] == "Maps 1-3" else 0,
                                      r["field"], order.get(r["method"], 99)))


def summary(rows: List[Dict]) -> str:
    lines = ["Means per field set and method (over the fields done so far):", "",
             "| set | method | fields | path / reference | worst | path / bound | path / greedy | plan_s mean | plan_s max |",
             "|---|---|---|---|---|---|---|---|---|"]
    for set_name in SET_KEYS:
        for method in METHODS:
            own = [r for r in rows if r["set"] == set_name and r["method"] == method]
            if not own:
                continue
            ref = [float(r["x_reference"]) for r in own if r["x_reference"]]
            grd = [float(r["x_greedy"]) for r in own if r["x_greedy"]]
            times = [float(r["plan_s"]) for r in own]
            lines.append(f"| {set_name} | {method} | {len(own)} | {f'{np.mean(ref):.3f}' if ref else ''} | "
                         f"{f'{max(ref):.3f}' if ref else ''} | {np.mean([float(r['x_bound']) for r in own]):.3f} | "
                         f"{f'{np.mean(grd):.3f}' if grd else ''} | {np.mean(times):.1f} | {max(times):.1f} |")
    return "\n".join(lines)


def report(rows: List[Dict], quality_seconds: float, fast_routing: float, note: str) -> None:
    rows = with_greedy(list({(r["field"], r["E_max"], r["method"]): r for r in rows}.values()))  # each row's latest
    notes = f"""
{summary(rows)}

`path`: moves of the mission, planned and driven in the package's env (every cell covered, 0 violations, back on a
charger). `reference`: a verified walk known on that field (Maps 1-3: the best walks of the issue that asked for
the tour planner; 30x30: the multi-trip routing walks of the issue "Sorties as vehicle routes", PyVRP with 90 s per
field); `x_reference` = path / reference. `bound`: `sb3_ecpp.planners.lower_bound` at the field's battery (it counts
the sorties' ways out and back); `x_greedy` = path / greedy's path. `plan_s`: the whole mission as `sb3-ecpp plan`
runs it (the planner's decisions and the env's steps), after a warm-up mission on Map 1 in the same process (so
that loading the compiled kernels is not counted); `peak_rss_mb`: that row's process (each row runs in its own).
Settings: tour quality with `time_limit` {quality_seconds:g} s and its routing within it, tour fast + routing with
`routing_time` {fast_routing:g} s, learned: `LearnedPlanner("learned-planner-v1", samples={LEARNED_SAMPLES})`.
Per-row file: `tour_planner_runs.csv`. Machine: {machine()}.{f'''

{note}''' if note else ''}
"""
    write_results("tour_planner", "Tour planner: its settings against greedy, the learned planner, reference walks "
                  "and the bound", rows, COLUMNS, notes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", nargs="+", default=["maps", "30", "50"], choices=["maps", "30", "50"],
                        help="field sets: Maps 1-3, the ten 30x30 fields, the 50x50 fields (default: all)")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS, metavar="METHOD",
                        help=f"methods (default: all of {', '.join(METHODS)})")
    parser.add_argument("--quality-seconds", type=float, default=60.0, help="the quality setting's time limit")
    parser.add_argument("--fast-routing", type=float, default=3.3, help="routing seconds of 'tour fast + routing'")
    parser.add_argument("--again", action="store_true",
                        help="run the rows asked for even where one is on record (the table shows each row's latest "
                             "run; the runs file keeps them all)")
    parser.add_argument("--report", action="store_true", help="only write the table from the rows on disk")
    parser.add_argument("--note", default="", help="a line added to the table's notes (e.g. how the rows were run)")
    args = parser.parse_args()
    os.environ.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", NUMBA_NUM_THREADS="1")  # the children's threads
    rows = read_runs()
    if not args.report:
        done = set() if args.again else {(r["field"], r["E_max"], r["method"]) for r in rows}
        for set_name, label, _, max_energy, _ in fields(args.sets):
            for method in args.methods:
                if (label, f"{max_energy:g}", method) in done:
                    continue
                # a process per row: its peak memory is its own, and nothing of one row's solvers leaks into the next
                with ProcessPoolExecutor(max_workers=1) as pool:
                    row = pool.submit(run_row, set_name, label, max_energy, method, args.quality_seconds,
                                      args.fast_routing).result()
                print(row, flush=True)
                append_run(row)
                rows.append(row)
                report(rows, args.quality_seconds, args.fast_routing, args.note)
    report(rows, args.quality_seconds, args.fast_routing, args.note)
    print(f"written {RESULTS / 'tour_planner.md'}")


if __name__ == "__main__":
    main()
