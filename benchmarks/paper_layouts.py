"""Table 5 on this machine: the four charger layouts (strategic, random, path-constrained, sparse).

For each layout, 20 generated 15x15 maps (generator seeds 30000+, never seen in training) at the paper's E_max 100
and at a tight E_max 40 (maps whose cells the battery cannot reach are skipped and counted). Methods: the planners
and the random-map DiscreteSAC policy that ``generalization.py`` trains and saves (run it first; without it the
table has planners only).

Usage: python benchmarks/paper_layouts.py [--maps 20] [--max-energy 100 40]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from tqdm import tqdm

from sb3_ecpp.comparison import HEURISTIC_PLANNERS
from _common import fmt, write_results
from sb3_ecpp.planners import PLANNERS
from sb3_ecpp.envs import LAYOUTS, EnergyCoverageEnv, generate_map
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.paper import TABLE5

MODEL_DIR = Path(__file__).resolve().parent / "runs" / "generalization"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--maps", type=int, default=20, help="generated maps per layout (default 20)")
    parser.add_argument("--max-energy", type=float, nargs="+", default=[100.0, 40.0],
                        help="batteries E_max, in energy units of one per move, to plan at (default 100 40)")
    parser.add_argument("--model", default=str(MODEL_DIR), help="run folder of the random-map policy")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    policy = None
    if Path(args.model, "model.zip").exists():
        from sb3_ecpp.training import TrainedPolicy

        policy = TrainedPolicy.load(Path(args.model), device="cpu")
        policy.model.set_random_seed(0)
    rows = []
    for max_energy in args.max_energy:
        for layout in tqdm(LAYOUTS, desc=f"layouts, E_max {max_energy:g}"):
            maps, skipped = [], 0
            for i in range(args.maps):
                grid_map = generate_map(15, layout=layout, seed=30_000 + i)
                if grid_map.energy_infeasible_cells(max_energy, 1.0, 10.0):
                    skipped += 1
                else:
                    maps.append(grid_map)
            methods = {name: None for name in HEURISTIC_PLANNERS}
            if policy is not None:
                methods = {"discrete_sac (random-map policy)": policy, **methods}
            for name, trained in methods.items():
                episodes = []
                for i, grid_map in enumerate(maps):
                    kwargs = dict(map=grid_map, max_energy=max_energy)
                    if trained is None:
                        factory = lambda kwargs=kwargs: EnergyCoverageEnv(**kwargs)  # noqa: E731
                        method, deterministic = PLANNERS[name](factory(), seed=i), True
                    else:
                        factory, method, deterministic = trained.env_factory(kwargs), trained.model, trained.deterministic
                    episodes += evaluate(method, factory, n_episodes=1, seed=i, deterministic=deterministic).episodes
                get = lambda key: [e[key] for e in episodes]  # noqa: E731
                unsafe_steps = 100 * np.sum(get("violations")) / max(np.sum(get("length")), 1)
                paper = TABLE5[layout] if max_energy == 100 else ("", "", "")
                rows.append({"E_max": f"{max_energy:g}", "layout": layout, "method": name, "maps": len(maps),
                             "skipped": skipped, "coverage_pct": fmt(get("coverage_pct")),
                             "violations": fmt(get("violations")), "unsafe_steps_pct": f"{unsafe_steps:.2f}",
                             "stranded_pct": f"{100 * np.mean(get('stranded')):.0f}",
                             "mission_time": fmt(get("mission_time"), 0), "recharges": fmt(get("recharges")),
                             "path_ratio": fmt(get("path_ratio"), 2), "paper_coverage_pct": paper[0],
                             "paper_violation_rate_pct": paper[1], "paper_completion_min": paper[2]})
    columns = ["E_max", "layout", "method", "maps", "skipped", "coverage_pct", "violations", "unsafe_steps_pct",
               "stranded_pct", "mission_time", "recharges", "path_ratio", "paper_coverage_pct",
               "paper_violation_rate_pct", "paper_completion_min"]
    mode = "not run (no saved policy)" if policy is None else "greedy actions" if policy.deterministic else "sampled"
    notes = f"""
Maps: 15x15, 10-20 % obstacles, 4-6 chargers (sparse: a third of that, at least one), generator seeds 30000+.
`skipped`: maps with cells the battery cannot cover without breaking the 10-unit reserve. `unsafe_steps_pct`: steps
that ended unsafe / all steps. `mission_time`: steps plus charging time (5 units per step) -- the paper gives
completion time in minutes without saying how steps become minutes. The DiscreteSAC row is the random-map policy of
`generalization.py` (trained on strategic layouts at E_max 100 only), {mode}.
"""
    path = write_results("paper_layouts", "Table 5 reproduced: the four charger layouts", rows, columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
