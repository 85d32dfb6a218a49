"""Which part of the learned planner does the work? The same choice space driven by different choosers.

Every row acts in the same `TargetChoice` env (the K = 8 nearest cells the battery can reach and return from, or a
charger; every choice safe by construction) on the same unseen 15x15 fields (generator seeds 10000+, as
`beat_greedy.py`) and batteries:

- `first candidate`: always the nearest candidate (this *is* the greedy planner);
- `random candidate`: a uniformly random allowed choice (the choice space alone, no intelligence);
- `tour guide`: the demonstrator, following the tour planner's walk and replanning where a choice leaves it (what
  imitation could reach);
- each learned model given with `--models NAME=PATH` (default: the shipped `learned-planner-v1`).

Usage: python learned_planner_ablation.py [--maps 30] [--e-max 40 100] [--models shipped=learned-planner-v1 ...]
"""

from __future__ import annotations

import argparse
import time
from typing import Dict, List

import numpy as np
import torch
from tqdm import tqdm

from _common import write_results
from sb3_ecpp.envs import EnergyCoverageEnv, generate_map
from sb3_ecpp.planners.learned.choice import TargetChoice
from sb3_ecpp.planners.learned.training import TourGuide
from sb3_ecpp.planners import LearnedPlanner


def fields(n_maps: int, max_energy: float) -> list:
    maps, seed = [], 10_000
    while len(maps) < n_maps:
        grid_map = generate_map(15, seed=seed)
        seed += 1
        if not grid_map.energy_infeasible_cells(max_energy, 1.0, 10.0):
            maps.append(grid_map)
    return maps


def episode(grid_map, max_energy: float, chooser: str, models: Dict, seed: int) -> Dict[str, float]:
    env = TargetChoice(EnergyCoverageEnv(map=grid_map, max_energy=max_energy))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(seed)
    guide = TourGuide(env) if chooser == "tour guide" else None
    model = models.get(chooser)
    begin = time.perf_counter()
    done, info = False, {}
    while not done:
        mask = env.action_masks()
        if chooser == "first candidate":
            action = int(np.flatnonzero(mask)[0])
        elif chooser == "random candidate":
            action = int(rng.choice(np.flatnonzero(mask)))
        elif guide is not None:
            action = guide.act()
        else:
            action = int(model.predict(obs[None], deterministic=True, action_masks=mask[None])[0][0])
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return dict(path=float(info["path_length"]), coverage=100 * float(info["coverage"]),
                success=float(info["success"]), stranded=float(info["stranded"]), seconds=time.perf_counter() - begin)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", type=int, default=30)
    parser.add_argument("--e-max", type=float, nargs="+", default=[40.0, 100.0])
    parser.add_argument("--models", nargs="*", default=["shipped=learned-planner-v1"],
                        help="NAME=PATH of learned planners (a model.zip or a shipped name)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    models = {}
    for item in args.models:
        name, _, path = item.partition("=")
        probe = EnergyCoverageEnv(map="map1")
        models[f"learned: {name}"] = LearnedPlanner(path, probe).model
    choosers = ["first candidate", "random candidate", *models, "tour guide"]
    rows: List[Dict] = []
    for max_energy in args.e_max:
        maps = fields(args.maps, max_energy)
        results = {c: [episode(g, max_energy, c, models, i) for i, g in enumerate(tqdm(maps, desc=c))] for c in choosers}
        greedy = np.array([r["path"] for r in results["first candidate"]])
        for chooser in choosers:
            runs = results[chooser]
            path = np.array([r["path"] for r in runs])
            rows.append(dict(E_max=f"{max_energy:g}", chooser=chooser, fields=len(runs),
                             coverage_pct=f"{np.mean([r['coverage'] for r in runs]):.2f}",
                             success_pct=f"{100 * np.mean([r['success'] for r in runs]):.0f}",
                             stranded=f"{sum(r['stranded'] for r in runs):.0f}", path=f"{path.mean():.1f}",
                             vs_greedy=f"{np.mean(path / greedy):.3f}",
                             seconds=f"{np.mean([r['seconds'] for r in runs]):.3f}"))
            print(rows[-1], flush=True)
    notes = f"""
{args.maps} unseen 15x15 fields per battery (generator seeds 10000+, skipping fields the battery cannot cover), one
episode each in `TargetChoice` (K = 8). `vs_greedy`: mean over fields of the path divided by the first candidate's
(the greedy planner's walk); `seconds`: one episode on one core. Models: {args.models}.
"""
    write_results("learned_planner_ablation", "Which part of the learned planner does the work", rows,
                  ["E_max", "chooser", "fields", "coverage_pct", "success_pct", "stranded", "path", "vs_greedy",
                   "seconds"], notes)


if __name__ == "__main__":
    main()
