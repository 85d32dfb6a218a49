"""Why DiscreteSAC loses what it learns: its own diagnostics on the cases where it does, against env steps.

Each case is a run where DiscreteSAC was seen to fail (docs/discrete_sac.md):

- `her`: SB3's current `test_performance_her` (BitFlipping 10 bits, 2 envs, learning rate 2e-3, `learning_starts` 20,
  batch 32, 1 500 steps; success over the last 50 training episodes, SB3 asks DQN for > 0.9), seeds 0-2;
- `masked_identity`: sb3-contrib's current `test_identity` (`InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55)`,
  gamma 0.1, 2 048 steps, then 20 masked evaluation episodes; the bar is 90), seeds 0-2;
- `acrobot`: Acrobot-v1 seed 1 and `lunarlander`: LunarLander-v3 seeds 0 and 1, with the settings and budgets of
  `discrete_sac_classic.py` (the RL Zoo's DQN entry for what both algorithms have);
- `mountaincar`: MountainCar-v0 seed 0 with the same settings for the first 30 000 of its 120 000 steps (long enough
  to see whether the policy leaves the valley);
- `paper_map1`: the paper's system (`PRESETS["paper"]`) with the pooled ("fast") extractor on Map 1, 30 000 steps.

A `--variant` is a named set of DiscreteSAC constructor options (`VARIANTS` below), so a remedy is measured on the
same cases as the default. Every run logs SB3's logger keys to CSV: the update's `train/` diagnostics (entropy and
its target, temperature, the critics' estimate and target, their disagreement, gradient norms, the probability on
masked actions) and `diagnostics/q_bias` (the critics against the discounted soft return that really followed, from
:class:`sb3_ecpp.discrete_sac.diagnostics.CriticBiasCallback`).

Long runs save their model and replay buffer every 5 000 steps (and at Ctrl-C / SIGTERM) under
`runs/discrete_sac_stability/`, and a run started again goes on from there; finished runs are recorded in
`results/discrete_sac_stability_runs.csv` and skipped.

`--report` writes `results/discrete_sac_stability.{md,csv,png}` and `discrete_sac_stability_variants.png` from the
runs on disk: per case and variant the score and, for the curves, the logged keys against env steps.

Usage: python discrete_sac_stability.py [--cases her masked_identity acrobot lunarlander mountaincar paper_map1]
                                        [--variants default ...] [--threads 1]
       python discrete_sac_stability.py --report
"""

from __future__ import annotations

import argparse
import csv
import shutil
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure

from _common import RESULTS, append_row, legend_below, read_rows, require_box2d, write_results
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.discrete_sac.diagnostics import CriticBiasCallback
from sb3_ecpp.checkpoints import LatestCheckpoint, StopOnSignal, load_latest
from sb3_ecpp.files import atomic_write

#: A case's model, its budget in env steps and its score function.
Case = Tuple[DiscreteSAC, int, Callable[[DiscreteSAC], float]]
RUNS = Path(__file__).resolve().parent / "runs" / "discrete_sac_stability"
RUNS_FILE = RESULTS / "discrete_sac_stability_runs.csv"
CURVES_FILE = RESULTS / "discrete_sac_stability_curves.csv"
CHECKPOINT_EVERY = 5_000
#: The logged keys kept for the curves.
CURVE_KEYS = ("rollout/ep_rew_mean", "rollout/success_rate", "train/entropy", "train/target_entropy",
              "train/ent_coef", "train/q_values", "train/target_q_values", "train/critic_disagreement",
              "train/critic_loss", "train/actor_loss", "train/critic_grad_norm", "train/actor_grad_norm",
              "train/masked_action_prob", "train/reward", "train/entropy_bonus", "diagnostics/q_estimate",
              "diagnostics/mc_return", "diagnostics/q_bias")

#: Remedies, each a set of constructor options measured against the default on every case.
VARIANTS: Dict[str, Dict[str, Any]] = {
    "default": {},
    # the entropy bonus on the actor only: the critics learn the env's own return (no alpha * H(s') per step)
    "no_critic_entropy": dict(critic_entropy=False),
    # the critics' bonus less its batch mean: no reward per step on average, the preference for open states kept
    "centred_critic_entropy": dict(critic_entropy="centred"),
    # the centred bonus, and experience collected by acting on the critics (their Boltzmann policy), not the actor
    "centred_critics_exploration": dict(critic_entropy="centred", exploration="critics"),
    # and the temperature kept at or above 0.01, so that it does not have to climb back from 1e-24
    "centred_critics_exploration_min_alpha": dict(critic_entropy="centred", exploration="critics", min_ent_coef=0.01),
    # the Munchausen term (the actor's scaled log-probability of the replayed action) in the critics' target: an
    # implicit penalty on moving away from the previous policy, and wider gaps between the action values
    "munchausen": dict(munchausen_coef=0.9),
    "centred_munchausen": dict(critic_entropy="centred", munchausen_coef=0.9),
    # and experience collected by the critics' Boltzmann policy: DQN-like exploration, an actor that follows it
    "munchausen_critics_exploration": dict(munchausen_coef=0.9, exploration="critics"),
    # the centred bonus, and DQN's epsilon-greedy exploration on the critics (the actor still predicts)
    "centred_epsilon_greedy": dict(critic_entropy="centred", exploration="epsilon_greedy"),
    # faster learning everywhere (actor, and critics and temperature, which follow it by default)
    "learning_rate_1e-3": dict(learning_rate=1e-3),
    # the temperature starts at 0.1 instead of 1: a short run is not spent exploring uniformly
    "ent_coef_auto_0.1": dict(ent_coef="auto_0.1"),
    "ent_coef_auto_0.01": dict(ent_coef="auto_0.01"),
    # the temperature learns 10x faster than the actor
    "ent_coef_learning_rate_3e-3": dict(ent_coef_learning_rate=3e-3),
    # the critics on the env's return and a temperature starting at 0.1
    "no_critic_entropy_auto_0.1": dict(critic_entropy=False, ent_coef="auto_0.1"),
    # other entropy targets (the default's target_entropy_ratio is 0.1 of the valid actions' maximum entropy)
    "target_entropy_ratio_0.5": dict(target_entropy_ratio=0.5),
    "target_entropy_ratio_0.02": dict(target_entropy_ratio=0.02),
}


# ---------------------------------------------------------------- the cases
def her_case(seed: int, options: Dict[str, Any]) -> Case:
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.envs import BitFlippingEnv

    env = make_vec_env(lambda: BitFlippingEnv(n_bits=10, continuous=False), n_envs=2)
    test_settings = dict(replay_buffer_kwargs=dict(n_sampled_goal=5, goal_selection_strategy="future"),
                         learning_rate=2e-3, train_freq=1, gradient_steps=2, learning_starts=20, batch_size=32,
                         buffer_size=int(1e5), stats_window_size=50)
    model = DiscreteSAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer, seed=seed,
                        **{**test_settings, **options})
    return model, 1_500, lambda m: float(np.mean(m.ep_success_buffer))


def masked_identity_case(seed: int, options: Dict[str, Any]) -> Case:
    from sb3_contrib.common.envs import InvalidActionEnvDiscrete
    from sb3_contrib.common.maskable.evaluation import evaluate_policy

    np.random.seed(seed)  # the env draws its masks from numpy's global generator
    model = DiscreteSAC("MlpPolicy", InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55), seed=seed,
                        use_masking=True, **{"gamma": 0.1, **options})

    def score(m: DiscreteSAC) -> float:
        env = InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55)
        return float(evaluate_policy(m, env, n_eval_episodes=20, warn=False)[0])

    return model, 2_048, score


def classic_case(task: str, seed: int, options: Dict[str, Any], timesteps: Optional[int] = None) -> Case:
    from stable_baselines3.common.evaluation import evaluate_policy

    from discrete_sac_classic import settings

    kwargs = settings("discrete_sac", task, ratio=0.1)  # what discrete_sac_classic.py runs
    budget = int(kwargs.pop("n_timesteps"))
    timesteps = budget if timesteps is None else timesteps
    kwargs.pop("target_entropy_ratio")
    env = make_vec_env(task, n_envs=1, seed=seed)
    model = DiscreteSAC("MlpPolicy", env, seed=seed, **{**kwargs, **options})

    def score(m: DiscreteSAC) -> float:
        eval_env = make_vec_env(task, n_envs=1, seed=10_000 + seed)
        return float(evaluate_policy(m, eval_env, n_eval_episodes=10, deterministic=True)[0])

    return model, timesteps, score


def paper_case(seed: int, options: Dict[str, Any]) -> Case:
    from sb3_ecpp.evaluation import evaluate
    from sb3_ecpp.recipe import PRESETS
    from sb3_ecpp.recipe import make_env_factory

    config = PRESETS["paper"].replace(extractor="fast")
    factory = make_env_factory(config.env_kwargs({"map": "map1"}), view=config.view)
    model = DiscreteSAC(env=make_vec_env(factory, n_envs=1, seed=seed), seed=seed,
                        **{**config.hyperparameters(), **options})

    def score(m: DiscreteSAC) -> float:  # coverage % of 5 deterministic episodes
        return float(evaluate(m, factory(), n_episodes=5, seed=50_000).summary["coverage_pct"].mean)

    return model, 30_000, score


#: Each case's runs: a name and a builder taking the variant's options.
CASES: Dict[str, List[Tuple[str, Callable[[Dict[str, Any]], Case]]]] = {
    "her": [(f"her_seed{s}", partial(her_case, s)) for s in range(5)],
    "masked_identity": [(f"masked_identity_seed{s}", partial(masked_identity_case, s)) for s in range(5)],
    "acrobot": [("acrobot_seed1", partial(classic_case, "Acrobot-v1", 1))],
    "lunarlander": [(f"lunarlander_seed{s}", partial(classic_case, "LunarLander-v3", s)) for s in (0, 1)],
    "mountaincar": [("mountaincar_seed0", partial(classic_case, "MountainCar-v0", 0, timesteps=30_000))],
    "paper_map1": [("paper_map1_seed0", partial(paper_case, 0))],
}
RUN_COLUMNS = ["case", "run", "variant", "timesteps", "score", "wall_s"]


# ---------------------------------------------------------------- running, checkpoints and resume
def run_one(case: str, run: str, variant: str, build: Callable[[Dict[str, Any]], Case]) -> Dict:
    folder = RUNS / f"{run}_{variant}"
    folder.mkdir(parents=True, exist_ok=True)
    model, timesteps, score = build(VARIANTS[variant])
    loaded = load_latest(folder, DiscreteSAC, model.env)  # this benchmark's own checkpoint: trusted
    checkpoint = LatestCheckpoint(folder, CHECKPOINT_EVERY)
    if loaded is not None:
        model, state = loaded
        checkpoint.started -= float(state["train_seconds"])  # the run's wall time counts the time before the stop
        print(f"{run} {variant}: resuming at step {state['step']}")
    segment = int(model.num_timesteps)
    model.set_logger(configure(str(folder / f"log_from_{segment}"), ["csv"]))
    try:
        with StopOnSignal() as stop:  # a scheduler's or timeout's SIGTERM saves the run as Ctrl-C does
            model.learn(timesteps - segment, callback=CallbackList([CriticBiasCallback(), checkpoint, stop]),
                        log_interval=1 if timesteps > 10_000 else 4, reset_num_timesteps=segment == 0)
    except KeyboardInterrupt:
        if timesteps > CHECKPOINT_EVERY:
            checkpoint.save(time.time() - checkpoint.started)
            print(f"{run} {variant}: saved at step {model.num_timesteps}; run the same command to go on")
        raise
    result = dict(case=case, run=run, variant=variant, timesteps=int(model.num_timesteps), score=score(model),
                  wall_s=round(time.time() - checkpoint.started, 1))
    keep_curves(folder, run, variant)
    append_row(RUNS_FILE, result, RUN_COLUMNS)
    print(result)
    return result


def keep_curves(folder: Path, run: str, variant: str) -> None:
    """Add the run's logged curves (every segment, in step order) to the committed curves file, rewritten whole."""
    rows: List[Dict[str, str]] = []
    for log in sorted(folder.glob("log_from_*"), key=lambda p: int(p.name.split("_")[-1])):
        with open(log / "progress.csv") as handle:
            rows.extend(csv.DictReader(handle))
    columns = ["run", "variant", "step", *CURVE_KEYS]
    kept = [r for r in read_rows(CURVES_FILE) if (r["run"], r["variant"]) != (run, variant)]
    kept += [dict(run=run, variant=variant, step=row.get("time/total_timesteps", ""),
                  **{k: row.get(k, "") for k in CURVE_KEYS}) for row in rows]

    def write(path: Path) -> None:
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns)
            writer.writeheader()
            writer.writerows({k: r.get(k, "") for k in columns} for r in kept)

    atomic_write(CURVES_FILE, write)


def finished_runs() -> set:
    """The (run, variant) pairs the runs file records as finished."""
    return {(row["run"], row["variant"]) for row in read_rows(RUNS_FILE)}


# ---------------------------------------------------------------- the report
def number(value: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


PANELS = (("return", ("rollout/ep_rew_mean",)), ("reward and entropy bonus", ("train/reward", "train/entropy_bonus")), ("entropy and its target", ("train/entropy", "train/target_entropy")),
          ("temperature", ("train/ent_coef",)),
          ("critics vs. the soft return", ("diagnostics/q_estimate", "diagnostics/mc_return")),
          ("critics' estimate and target", ("train/q_values", "train/target_q_values")),
          ("gradient norms", ("train/critic_grad_norm", "train/actor_grad_norm")))


def series(rows: List[Dict[str, str]], key: str) -> Tuple[np.ndarray, np.ndarray]:
    """The logged values of ``key`` in ``rows`` against their steps, where logged."""
    steps = np.array([number(r["step"]) for r in rows])
    values = np.array([number(r[key]) for r in rows])
    ok = np.isfinite(values)
    return steps[ok], values[ok]


def plot_default_diagnostics(plt, curves: List[Dict[str, str]]) -> None:
    """``discrete_sac_stability.png``: every diagnostic of :data:`PANELS` for each run at the default setting, one
    row per run, so the cause is seen where the learner fails."""
    runs = sorted({r["run"] for r in curves})
    if not runs:
        return
    fig, axes = plt.subplots(len(runs), len(PANELS), figsize=(3.2 * len(PANELS), 2.3 * len(runs)), squeeze=False)
    for i, run in enumerate(runs):
        rows = [r for r in curves if r["run"] == run]
        for j, (title, panel_keys) in enumerate(PANELS):
            ax = axes[i][j]
            for key in panel_keys:
                ax.plot(*series(rows, key), label=key.split("/")[-1], lw=1)
            if title == "temperature":
                ax.set_yscale("log")
            ax.set_title(f"{run} (default)\n{title}" if j == 0 else title, fontsize=8)
            ax.tick_params(labelsize=7)
            if len(panel_keys) > 1:
                ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(RESULTS / "discrete_sac_stability.png", dpi=80)
    plt.close(fig)


#: The panels of the comparison of settings: one value each, a line per setting.
VARIANT_PANELS = (("return", "rollout/ep_rew_mean"), ("entropy", "train/entropy"), ("temperature", "train/ent_coef"),
                  ("critics' estimate", "diagnostics/q_estimate"))


def plot_variants(plt, curves: List[Dict[str, str]]) -> None:
    """``discrete_sac_stability_variants.png``: per case, its first seed that was run at more than one setting, a
    line per setting in each of :data:`VARIANT_PANELS`, one colour per setting in every row."""
    chosen = {}
    for run in sorted({r["run"] for r in curves}):
        case = run.rsplit("_seed", 1)[0]
        variants = {r["variant"] for r in curves if r["run"] == run}
        if case not in chosen and len(variants) > 1:
            chosen[case] = run
    if not chosen:
        return
    variants = sorted({r["variant"] for r in curves if r["run"] in chosen.values()}, key=lambda v: (v != "default", v))
    colours = {v: plt.get_cmap("tab20")(i % 20) for i, v in enumerate(variants)}
    fig, axes = plt.subplots(len(chosen), len(VARIANT_PANELS), squeeze=False,
                             figsize=(3.4 * len(VARIANT_PANELS), 2.4 * len(chosen)))
    for i, run in enumerate(chosen.values()):
        for variant in variants:
            rows = [r for r in curves if r["run"] == run and r["variant"] == variant]
            if not rows:  # a setting run on another case only
                continue
            for j, (_, key) in enumerate(VARIANT_PANELS):
                axes[i][j].plot(*series(rows, key), color=colours[variant], lw=1)
        for j, (title, key) in enumerate(VARIANT_PANELS):
            axes[i][j].set_title(f"{run}\n{title}" if j == 0 else title, fontsize=8)
            axes[i][j].tick_params(labelsize=7)
            if title == "temperature":
                axes[i][j].set_yscale("log")
        axes[i][0].set_xlabel("env step", fontsize=7)
    handles = [plt.Line2D([], [], color=colours[v], lw=2) for v in variants]
    legend_below(fig, handles, variants, columns=4)
    fig.savefig(RESULTS / "discrete_sac_stability_variants.png", dpi=80)
    plt.close(fig)


def report() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = read_rows(RUNS_FILE)
    curves = read_rows(CURVES_FILE)
    if curves:
        plot_default_diagnostics(plt, [r for r in curves if r["variant"] == "default"])
        plot_variants(plt, curves)
    table_rows = [dict(case=r["case"], run=r["run"], variant=r["variant"], timesteps=r["timesteps"],
                       score=f"{number(r['score']):.3g}", wall_s=r["wall_s"])
                  for r in sorted(runs, key=lambda r: (r["case"], r["run"], r["variant"] != "default", r["variant"]))]
    write_results("discrete_sac_stability", "Why DiscreteSAC loses what it learns: its diagnostics on the failing cases",
                  table_rows, ["case", "run", "variant", "timesteps", "score", "wall_s"], NOTES)


NOTES = """
`score`: `her` the success rate of the last 50 training episodes (SB3's criterion, bar 0.9); `masked_identity` the
mean reward of 20 masked evaluation episodes (bar 90); `acrobot` / `lunarlander` / `mountaincar` the mean return of
10 deterministic evaluation episodes; `paper_map1` the coverage % of 5 deterministic episodes. Curves (every logged
value in `discrete_sac_stability_curves.csv`): `discrete_sac_stability.png` draws the runs at the default setting,
per run the training return, the entropy against its target, the temperature, the critics' estimate against the
soft return that followed (`diagnostics/`), the critics' estimate and target of the replayed actions (`train/`),
and the gradient norms; `discrete_sac_stability_variants.png` draws, per case, the first seed run at several
settings: its return, entropy, temperature and critics' estimate, a line per setting. One core per run; `wall_s` is
not comparable between runs: the runs of 2026-12-18 shared the 2 cores with two to three other processes. A run
drawn in a png without a row in the table was stopped part-way (its curves so far were kept; the run itself starts
again when the script runs).
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), default=list(CASES),
                        help="the failing cases to run (default all: %(choices)s)")
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=["default"],
                        help="DiscreteSAC settings to run each case with (default: default)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads (1: robust on a busy machine)")
    parser.add_argument("--report", action="store_true", help="only write the results from the runs on disk")
    args = parser.parse_args()
    if "lunarlander" in args.cases and not args.report:
        require_box2d(parser, "--cases lunarlander")
    if not args.report:
        th.set_num_threads(args.threads)
        done = finished_runs()
        for case in args.cases:
            for run, build in CASES[case]:
                for variant in args.variants:
                    if (run, variant) in done:
                        print(f"{run} {variant}: done")
                        continue
                    run_one(case, run, variant, build)
                    shutil.rmtree(RUNS / f"{run}_{variant}", ignore_errors=True)  # its curves and score are kept
    report()


if __name__ == "__main__":
    main()
