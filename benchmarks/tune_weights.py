"""A real Optuna study of the reward weights psi on Map 1, compared with the paper's choice (1.0, 0.5, 0.7).

Each trial trains DiscreteSAC (the command line's recipe, without demonstrations) for ``--timesteps`` steps with
sampled weights and scores the coverage of 5 sampled-policy episodes with a mission of ``--mission-factor`` x the
reachable cells (the default 1.5 leaves room for 50 % revisits; with the env's default 3x every recipe run covers the
whole map, and coverage could not tell weights apart). Violations are the study's constraint (none allowed). The
paper's weights are the first trial, so they are scored under the same conditions; afterwards the best weights and the
paper's are re-trained with ``--confirm-seeds`` new seeds, to see whether the study's winner is more than noise.

Usage: python benchmarks/tune_weights.py [--minutes 60] [--timesteps 4000] [--confirm-seeds 3]
"""

from __future__ import annotations

import argparse
import shutil
import time

import numpy as np

from _common import RESULTS, write_results
from sb3_ecpp.envs import builtin_map
from sb3_ecpp.tuning import TuningConfig, objective, run_study

PAPER_PSI = {"psi1": 1.0, "psi2": 0.5, "psi3": 0.7}


class FixedTrial:
    """Enough of ``optuna.Trial`` to score fixed weights with the study's own objective (no pruning)."""

    def __init__(self, params: dict):
        self.params, self.user_attrs = dict(params), {}

    def suggest_float(self, name, *args, **kwargs):
        return self.params[name]

    def report(self, *args) -> None:
        pass

    def should_prune(self) -> bool:
        return False

    def set_user_attr(self, key, value) -> None:
        self.user_attrs[key] = value

    def set_constraint(self, key, value) -> None:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--minutes", type=float, default=60.0, help="wall time of the study (default 60)")
    parser.add_argument("--timesteps", type=int, default=4_000, help="training steps per trial (default 4000)")
    parser.add_argument("--mission-factor", type=float, default=1.5,
                        help="max_steps = this x the reachable cells of Map 1 (default 1.5)")
    parser.add_argument("--confirm-seeds", type=int, default=3, help="new seeds for best and paper psi (default 3)")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    max_steps = int(args.mission_factor * builtin_map("map1").n_free)
    config = TuningConfig(env_kwargs={"map": "map1", "max_steps": max_steps}, timesteps=args.timesteps,
                          eval_episodes=5, n_evaluations=4, seed=0,
                          deterministic_eval=False)
    out = RESULTS / "tune_weights_study"
    shutil.rmtree(out, ignore_errors=True)
    start = time.time()
    study = run_study("tune-weights-map1", None, None, config, out=out, timeout=60 * args.minutes,
                      enqueue=[PAPER_PSI])
    study_minutes = (time.time() - start) / 60
    (out / "study.db").unlink(missing_ok=True)  # the CSV holds every trial; no binary database in the repository
    complete = [t for t in study.trials if t.state.name == "COMPLETE"]
    pruned = [t for t in study.trials if t.state.name == "PRUNED"]
    feasible = [t for t in complete if t.user_attrs.get("violations", 1) == 0]
    ranked = sorted(feasible, key=lambda t: (-t.value, t.user_attrs.get("path_length", 0)))
    best = ranked[0]
    paper_trial = study.trials[0]

    rows = []
    for rank, trial in enumerate(ranked[:10], 1):
        rows.append({"row": f"study rank {rank}", "trial": trial.number, "psi1": f"{trial.params['psi1']:.2f}",
                     "psi2": f"{trial.params['psi2']:.2f}", "psi3": f"{trial.params['psi3']:.2f}",
                     "seeds": 1, "coverage_pct": f"{trial.value:.1f}",
                     "violations": f"{trial.user_attrs['violations']:.1f}",
                     "path_length": f"{trial.user_attrs['path_length']:.0f}"})
    rows.append({"row": "paper's psi in the study", "trial": paper_trial.number, "psi1": "1.00", "psi2": "0.50",
                 "psi3": "0.70", "seeds": 1,
                 "coverage_pct": f"{paper_trial.value:.1f}" if paper_trial.value is not None else paper_trial.state.name,
                 "violations": f"{paper_trial.user_attrs.get('violations', float('nan')):.1f}",
                 "path_length": f"{paper_trial.user_attrs.get('path_length', float('nan')):.0f}",
                 "rank": next((i for i, t in enumerate(ranked, 1) if t.number == paper_trial.number),
                              "not feasible")})
    for label, params in (("best psi, new seeds", best.params), ("paper's psi, new seeds", PAPER_PSI)):
        scores = []
        for seed in range(1, 1 + args.confirm_seeds):
            trial = FixedTrial(params)
            seed_config = TuningConfig(**{**config.__dict__, "seed": seed})
            scores.append((objective(trial, seed_config), trial.user_attrs["violations"],
                           trial.user_attrs["path_length"]))
        coverage, violations, path = (np.array(column) for column in zip(*scores))
        rows.append({"row": label, "psi1": f"{params['psi1']:.2f}", "psi2": f"{params['psi2']:.2f}",
                     "psi3": f"{params['psi3']:.2f}", "seeds": args.confirm_seeds,
                     "coverage_pct": f"{coverage.mean():.1f} ± {coverage.std():.1f}",
                     "violations": f"{violations.mean():.1f}", "path_length": f"{path.mean():.0f} ± {path.std():.0f}"})
    columns = ["row", "trial", "psi1", "psi2", "psi3", "seeds", "coverage_pct", "violations", "path_length", "rank"]
    notes = f"""
Study: {len(study.trials)} trials in {study_minutes:.0f} min on one core ({len(complete)} complete, {len(pruned)} pruned by
the median pruner, {len(feasible)} feasible), TPE sampler, psi1 in [0.3, 1.5], psi2 in [0.1, 1.0], psi3 in [0.1, 1.5].
Trial: DiscreteSAC, the command line's recipe without demonstrations, {args.timesteps} steps, seed 0, evaluated {config.n_evaluations} times (the pruner judges from the
middle one on); score = mean coverage of 5 sampled episodes
(held-out seeds) with max_steps = {max_steps} ({args.mission_factor} x the 203 reachable cells). The paper's weights
were trial 0. `rank` is where they fall among the feasible trials. The "new seeds" rows retrain with seeds
1-{args.confirm_seeds}. Every trial: `tune_weights_study/trials.csv`; plots: `tune_weights_study/*.png`;
Zoo snippet of the best: `tune_weights_study/best_params.yml`.
"""
    path = write_results("tune_weights", "Optuna study of psi on Map 1 against the paper's (1.0, 0.5, 0.7)", rows,
                         columns, notes)
    print(path.read_text())


if __name__ == "__main__":
    main()
