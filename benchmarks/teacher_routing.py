"""Would the learned planner's teacher be better if it routed its sorties? The tour guide's episodes, four ways.

The learned planner clones :class:`sb3_ecpp.planners.learned.training.TourGuide`: in the target-choice env
(`make_target_env`: a choice among the K = 8 nearest uncovered cells or the nearest charger) it follows the tour
planner's fast walk and plans again wherever a decision leaves it. The tour planner's sortie routing (PyVRP,
`routing_time`) shortens the walk where the battery binds; this script measures whether a guide built on it records
shorter episodes, on fields of the learned planner's training distribution (random 15x15, the batteries given):

- `guide`: the guide without routing (`TourGuide(env)`, the teacher of `learned-planner-v1`);
- `guide + routing`: `TourGuide(env, routing_time=...)`: its plans route the sorties for `--routing` seconds (the
  tour planner routes only from a charger with a full battery: the first plan of an episode, and any plan made
  there), and where the wrapper reaches the walk's next cell (or charger) by another path of no more moves it goes
  on along the walk instead of planning again (the cells the walk passes on the way are all covered already);
- the two ablations: `guide + routing, replanning` (routing, planning again wherever the wrapper's path differs)
  and `guide, keeping its walk` (keeping the fast walk across the wrapper's other paths, no routing).

Beside them, `tour` and `tour + routing` are the two walks planned once from the base (no wrapper). Every episode
is checked: full coverage, no violation. One core; episodes of fields ``3_000_000 + i`` (no training seed).

Usage: python benchmarks/teacher_routing.py [--fields 20] [--batteries 40 60 100] [--routing 0.5]
"""

from __future__ import annotations

import argparse
import time
from typing import Callable, Dict, List

import numpy as np

from _common import fmt, write_results
from sb3_ecpp.planners.learned.training import TourGuide, make_target_env
from sb3_ecpp.planners.tour import plan_tour
from sb3_ecpp.planners.walks import moves_per_charge

FIELD_SEED = 3_000_000


def guide(env, routing_time: float, keeps_walk: bool) -> TourGuide:
    """The package's tour guide, routing for ``routing_time`` seconds, with or without keeping its walk across the
    wrapper's other paths (it keeps it exactly when it routes; the other two are the ablations)."""
    made = TourGuide(env, routing_time=routing_time)
    made.keeps_walk = keeps_walk
    return made


def episode(env, guide: TourGuide, seed: int) -> Dict:
    env.reset(seed=seed)
    guide.reset()
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(guide.act())
        done = terminated or truncated
    if not info["success"] or info["violations"]:
        raise AssertionError(f"field {seed}: the {type(guide).__name__} episode is not a safe covering walk: {info}")
    return info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fields", type=int, default=20, help="random 15x15 fields per battery (default 20)")
    parser.add_argument("--batteries", type=float, nargs="+", default=[40.0, 60.0, 100.0],
                        help="max_energy of the episodes (the training draws from 35-100)")
    parser.add_argument("--routing", type=float, default=0.5, help="seconds of sortie routing per plan (default 0.5)")
    args = parser.parse_args()
    if args.fields < 1 or args.routing <= 0 or any(b <= 10 for b in args.batteries):
        parser.error("--fields must be >= 1, --routing > 0 and every --batteries value above the reserve of 10")

    guides: Dict[str, Callable] = {
        "guide": lambda env: guide(env, 0.0, False),
        "guide + routing, replanning": lambda env: guide(env, args.routing, False),
        "guide, keeping its walk": lambda env: guide(env, 0.0, True),
        "guide + routing": lambda env: guide(env, args.routing, True),
    }
    rows: List[Dict] = []
    for battery in args.batteries:
        paths: Dict[str, List[int]] = {name: [] for name in ["tour", "tour + routing", *guides]}
        seconds: Dict[str, float] = {name: 0.0 for name in paths}
        for i in range(args.fields):
            seed = FIELD_SEED + i
            env = make_target_env({"max_energy": battery})
            env.reset(seed=seed)
            grid_map = env.unwrapped.grid_map
            covered = np.zeros_like(grid_map.free)
            covered[grid_map.base] = True
            moves = moves_per_charge(battery, 1.0, 10.0)
            for name, routing in (("tour", 0.0), ("tour + routing", args.routing)):
                began = time.perf_counter()
                paths[name].append(plan_tour(grid_map.free, grid_map.chargers, grid_map.base, covered, moves,
                                             routing_time=routing).length)
                seconds[name] += time.perf_counter() - began
            for name, make in guides.items():
                began = time.perf_counter()
                paths[name].append(int(episode(env, make(env), seed)["path_length"]))
                seconds[name] += time.perf_counter() - began
            print(battery, i, {name: values[-1] for name, values in paths.items()}, flush=True)
        base = np.array(paths["guide"], dtype=float)
        for name, values in paths.items():
            ratio = np.array(values) / base
            rows.append(dict(E_max=f"{battery:g}", method=name, fields=len(values), path=fmt(values),
                             x_guide=f"{ratio.mean():.3f}", shorter=int((ratio < 1).sum()),
                             longer=int((ratio > 1).sum()), s_per_field=f"{seconds[name] / len(values):.2f}"))
    notes = (f"`path`: mean ± std of the walk's moves over the fields; `x_guide`: the mean over fields of the path / "
             f"`guide`'s on the same field, `shorter` / `longer`: fields where it is shorter / longer than "
             f"that; `s_per_field`: wall seconds per field (plans and episode; other jobs may have shared the "
             f"machine). Routing: {args.routing:g} s per plan made from a charger with a full battery. Every guide "
             f"episode covered its field with 0 violations (the script stops otherwise).")
    write_results("teacher_routing", "The learned planner's teacher with routed sorties: tour-guide episodes on "
                  "random 15x15 fields", rows, ["E_max", "method", "fields", "path", "x_guide", "shorter", "longer",
                                                 "s_per_field"], notes)


if __name__ == "__main__":
    main()
