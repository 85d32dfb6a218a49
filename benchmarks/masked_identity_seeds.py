"""sb3-contrib's current masked identity test on other seeds: MaskablePPO, the test's own algorithm, beside DiscreteSAC.

The test (sb3-contrib's ``test_identity`` since April 2026) trains on ``InvalidActionEnvDiscrete(dim=70,
n_invalid_actions=55)`` with gamma 0.1 and seed 32 for 2 048 steps and asks for a mean reward of 90 over 20 masked
evaluation episodes (100 steps each, 1 for the right action). Each state has one right action among 15 valid ones,
and 2 048 steps visit a state about 29 times; a learner whose data is drawn uniformly from the valid actions never
tries the right action in about exp(-29 / 15) = 14 % of the states. MaskablePPO's default ``n_steps`` is 2 048, so
its whole training is one rollout of its initial, nearly uniform policy and ten epochs on it.

This script runs the test's settings on ``--seeds`` for MaskablePPO and for DiscreteSAC (``--dsac-variant``, the
variants of `discrete_sac_classic.py`), and records per run the score and ``tried_pct``: the share of the 70 states
in whose collected data the right action appears at least once, beside ``uniform_pct``: the share a learner whose
actions are drawn uniformly from the valid ones would be expected to reach on the same visits to each state. One run
per process call at a time; every run is a row of the CSV as it ends, and a rerun skips the rows on disk.

Usage: python masked_identity_seeds.py                      # seeds 32 and 0-9, MaskablePPO and DiscreteSAC
       python masked_identity_seeds.py --algos maskable_ppo --seeds 32 0 1
       python masked_identity_seeds.py --summary-only
"""

from __future__ import annotations

import argparse
import time
from typing import Dict, List, Tuple

import numpy as np

from _common import RESULTS, append_row, read_rows, write_results
from discrete_sac_classic import VARIANTS

DIM, INVALID, GAMMA, STEPS, EPISODES, BAR = 70, 55, 0.1, 2_048, 20, 90.0
RUNS_CSV = RESULTS / "masked_identity_seeds_runs.csv"
FIELDS = ("algo", "variant", "seed", "score", "tried_pct", "uniform_pct", "seconds")
ALGOS = ("maskable_ppo", "discrete_sac")


def right_tried_pct(states: np.ndarray, actions: np.ndarray) -> float:
    """Share (%) of the env's states whose right action (the state itself) was taken at least once."""
    states, actions = np.asarray(states).reshape(-1).astype(int), np.asarray(actions).reshape(-1).astype(int)
    return 100.0 * len(np.unique(states[states == actions])) / DIM


def uniform_tried_pct(states: np.ndarray) -> float:
    """The share (%) of the env's states whose right action a learner drawing uniformly from the valid actions would
    be expected to try at least once in these visits: a state visited ``n`` times is missed with probability
    ``(1 - 1 / valid) ** n``."""
    visits = np.bincount(np.asarray(states).reshape(-1).astype(int), minlength=DIM)
    return 100.0 * float(np.mean(1.0 - (1.0 - 1.0 / (DIM - INVALID)) ** visits))


def run(algo: str, variant: str, seed: int) -> Tuple[float, float, float]:
    """The test's training and evaluation for one algorithm and seed: (score, tried_pct, uniform_pct)."""
    from sb3_contrib.common.envs import InvalidActionEnvDiscrete
    from sb3_contrib.common.maskable.evaluation import evaluate_policy

    env = InvalidActionEnvDiscrete(dim=DIM, n_invalid_actions=INVALID)
    if algo == "maskable_ppo":
        from sb3_contrib import MaskablePPO

        model = MaskablePPO("MlpPolicy", env, gamma=GAMMA, seed=seed)
        model.learn(STEPS)
        buffer = model.rollout_buffer
        tried = right_tried_pct(buffer.observations, buffer.actions)
        uniform = uniform_tried_pct(buffer.observations)
    else:
        from sb3_ecpp import DiscreteSAC

        model = DiscreteSAC("MlpPolicy", env, gamma=GAMMA, seed=seed, use_masking=True, **VARIANTS[variant])
        model.learn(STEPS)
        n = model.replay_buffer.buffer_size if model.replay_buffer.full else model.replay_buffer.pos
        tried = right_tried_pct(model.replay_buffer.observations[:n], model.replay_buffer.actions[:n])
        uniform = uniform_tried_pct(model.replay_buffer.observations[:n])
    score = float(evaluate_policy(model, env, n_eval_episodes=EPISODES, warn=False)[0])
    return score, tried, uniform


def done_runs() -> List[Dict[str, str]]:
    return read_rows(RUNS_CSV)


def append_run(row: Dict) -> None:
    """Append a run (a runs file written before ``uniform_pct`` existed gets the column, empty in its rows)."""
    append_row(RUNS_CSV, row, FIELDS)


def summarise() -> None:
    runs = done_runs()
    groups: Dict[Tuple[str, str], List[Dict[str, str]]] = {}
    for r in runs:
        groups.setdefault((r["algo"], r["variant"]), []).append(r)
    rows = []
    for (algo, variant), members in sorted(groups.items()):
        members.sort(key=lambda r: (int(r["seed"]) != 32, int(r["seed"])))
        scores = np.array([float(r["score"]) for r in members])
        others = [float(r["score"]) for r in members if int(r["seed"]) != 32]
        on_32 = [r["score"] for r in members if int(r["seed"]) == 32]
        rows.append(dict(algo=algo, variant=variant, seed_32=on_32[0] if on_32 else "",
                         other_seeds=len(others), other_mean=f"{np.mean(others):.1f}" if others else "",
                         reach_90=f"{int(np.sum(scores >= BAR))} of {len(scores)}",
                         per_seed=" / ".join(f"{float(r['score']):.1f}" for r in members),
                         tried_pct=" / ".join(f"{float(r['tried_pct']):.0f}" for r in members),
                         uniform_pct=" / ".join(f"{float(r['uniform_pct']):.1f}" if r.get("uniform_pct") else "?"
                                                for r in members)))
    notes = f"""
The test's settings: `InvalidActionEnvDiscrete(dim={DIM}, n_invalid_actions={INVALID})`, gamma {GAMMA}, {STEPS} steps,
{EPISODES} masked deterministic evaluation episodes, bar {BAR:g} (sb3-contrib asks it of MaskablePPO at seed 32).
`seed_32`: the test's seed; `other_mean`: the mean over the other seeds; `per_seed`: seed 32 first, then the others
in order; `tried_pct`: the share of the 70 states in whose collected data the right action appears (MaskablePPO's
rollout, DiscreteSAC's replay buffer), same order; `uniform_pct`: the share a learner drawing its actions uniformly
from the 15 valid ones would be expected to reach on the same visits (`?`: a run recorded before the column).
DiscreteSAC's `variant` is one of `discrete_sac_classic.py`'s (`default`: the constructor's defaults). MaskablePPO's other settings are its defaults (`n_steps` 2 048: one rollout).
Every run: `masked_identity_seeds_runs.csv`.
"""
    write_results("masked_identity_seeds", "sb3-contrib's current masked identity test, seed by seed", rows,
                  ["algo", "variant", "seed_32", "other_seeds", "other_mean", "reach_90", "per_seed", "tried_pct",
                   "uniform_pct"],
                  notes)
    print(f"wrote {RESULTS / 'masked_identity_seeds.md'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algos", nargs="+", choices=ALGOS, default=list(ALGOS),
                        help="the algorithms to run (default all: %(choices)s)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[32] + list(range(10)),
                        help="seeds to run (default 32, the test's, and 0-9)")
    parser.add_argument("--dsac-variant", choices=sorted(VARIANTS),
                        default="soft", metavar="VARIANT",
                        help="DiscreteSAC's variant, one of discrete_sac_classic.py's (default soft: its defaults)")
    parser.add_argument("--summary-only", action="store_true", help="only rewrite the table from the CSV")
    args = parser.parse_args()
    if not args.summary_only:
        import torch

        torch.set_num_threads(1)
        done = {(r["algo"], r["variant"], int(r["seed"])) for r in done_runs()}
        for algo in args.algos:
            variant = "default" if algo == "maskable_ppo" or args.dsac_variant == "soft" else args.dsac_variant
            for seed in args.seeds:
                if (algo, variant, seed) in done:
                    continue
                begin = time.perf_counter()
                score, tried, uniform = run(algo, args.dsac_variant, seed)
                append_run(dict(algo=algo, variant=variant, seed=seed, score=f"{score:.1f}", tried_pct=f"{tried:.1f}",
                                uniform_pct=f"{uniform:.1f}", seconds=f"{time.perf_counter() - begin:.1f}"))
                print(f"{algo} {variant} seed {seed}: {score:.1f} (right action tried in {tried:.0f} % of the states; "
                      f"uniform choices: {uniform:.0f} % expected)", flush=True)
    summarise()


if __name__ == "__main__":
    main()
