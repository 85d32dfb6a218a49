"""DiscreteSAC against SB3's DQN and sb3-contrib's QR-DQN on classic discrete tasks, at the RL Zoo's budgets.

Tasks: CartPole-v1, Acrobot-v1, MountainCar-v0, LunarLander-v3 (needs `pip install box2d pygame`; the wheel of
`box2d` installs here, `gymnasium[box2d]` would build it from source). DQN and QR-DQN use the RL Zoo's tuned
hyperparameters for each task, read from the installed `rl_zoo3` package. DiscreteSAC has no Zoo entry: it takes
the task's DQN entry for the settings the two algorithms share (learning rate, batch, buffer, learning starts, gamma,
update schedule, network; `--dsac-settings fixed`: one setting for every task instead), its own defaults for the
rest (the temperature included), and the same number of env steps as the Zoo.
The score is the mean return of 10 deterministic evaluation episodes after training (evaluation env seeded
10000 + seed). Every finished run is appended to `results/discrete_sac_classic_runs.csv` at once, and a run started
again skips the runs already there, so the benchmark can be stopped and continued (across sessions too). A run
in progress saves its model and replay buffer every 5 000 env steps and at Ctrl-C or SIGTERM under
`runs/discrete_sac_classic/`, and a stopped one goes on from there (a fresh episode, fresh random streams: not
bit-for-bit the uninterrupted run).

`--speed` measures instead the cost of one gradient step per env step: each algorithm with `train_freq=1,
gradient_steps=1`, a (64, 64) MLP and batch 64 on CartPole-v1 for 3 000 steps after 1 000 without updates.

Usage: python discrete_sac_classic.py [--tasks CartPole-v1 Acrobot-v1 ...] [--seeds 0 1 2] [--algos ...]
       python discrete_sac_classic.py --speed
       python discrete_sac_classic.py --summary-only     # the table from the runs finished so far
       python discrete_sac_classic.py --write-zoo-config # zoo_configs/discrete_sac_classic.yml from ZOO_CHOICES
"""

from __future__ import annotations

import argparse
import csv
import inspect
import os
import shutil
import time
from pathlib import Path
from typing import Any, Dict, List, Tuple

import numpy as np
import torch as th
import yaml
from sb3_contrib import QRDQN
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

from _common import RESULTS, parse_ratio, read_rows, require_box2d, widen_header, write_results
from sb3_ecpp import DiscreteSAC
from sb3_ecpp.checkpoints import LatestCheckpoint, StopOnSignal, load_latest
from sb3_ecpp.files import atomic_write_text, latest_checkpoint_set
from sb3_ecpp.recipe import zoo_value

TASKS = ("CartPole-v1", "Acrobot-v1", "MountainCar-v0", "LunarLander-v3")
#: Each task's score range for the target "DQN's score - 5 % of the range": from the worst return an episode can
#: have (or a random policy's, for LunarLander) to the env's reward threshold.
SCORE_RANGES = {"CartPole-v1": (0.0, 475.0), "Acrobot-v1": (-500.0, -100.0), "MountainCar-v0": (-200.0, -110.0),
                "LunarLander-v3": (-200.0, 200.0)}
#: DiscreteSAC's one setting for every task (the setting that solved CartPole in an earlier sweep).
DISCRETE_SAC = dict(learning_rate=1e-3, batch_size=64, buffer_size=100_000, learning_starts=1_000, tau=0.01,
                    train_freq=1, gradient_steps=1, policy_kwargs=dict(net_arch=[256, 256]))
#: DiscreteSAC's own default of ``target_entropy_ratio`` (the runs CSV records the ratio of each run).
DEFAULT_RATIO = inspect.signature(DiscreteSAC).parameters["target_entropy_ratio"].default
RUN_COLUMNS = ["task", "algo", "target_entropy_ratio", "settings", "seed", "timesteps", "final_return", "wall_s",
               "steps_per_s", "train_episodes", "best_train_return", "last100_train_return",
               "stochastic_return", "train_curve"]
#: What DiscreteSAC takes from the task's DQN entry of the Zoo under ``--dsac-settings zoo_dqn``: the settings both
#: algorithms have (DQN's exploration schedule and hard target updates have no DiscreteSAC counterpart).
SHARED_WITH_DQN = ("learning_rate", "batch_size", "buffer_size", "learning_starts", "gamma", "train_freq",
                   "gradient_steps", "policy_kwargs", "n_timesteps")


def zoo_file_entry(algo: str, task: str) -> Dict[str, Any]:
    """The RL Zoo's entry for ``algo`` on ``task`` as its YAML holds it (strings such as ``policy_kwargs`` kept)."""
    import rl_zoo3

    path = Path(rl_zoo3.__file__).parent / "hyperparams" / f"{algo}.yml"
    return dict(yaml.safe_load(path.read_text())[task])


def zoo_policy_kwargs(entry: Dict[str, Any]) -> Dict[str, Any]:
    """A Zoo entry's ``policy_kwargs`` string (the Zoo's own format) as a dict."""
    return eval(entry.get("policy_kwargs", "dict()"), {"dict": dict})


def zoo_settings(algo: str, task: str) -> Dict[str, Any]:
    """The RL Zoo's hyperparameters of ``algo`` on ``task``, as constructor arguments, and its budget."""
    entry = zoo_file_entry(algo, task)
    entry.pop("policy", None)
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = zoo_policy_kwargs(entry)
    rate = entry.get("learning_rate")
    if isinstance(rate, str) and rate.startswith("lin_"):
        start = float(rate[4:])
        entry["learning_rate"] = lambda progress: progress * start  # the Zoo's linear schedule
    return entry


def settings(algo: str, task: str, ratio: Any, dsac_settings: str = "zoo_dqn") -> Dict[str, Any]:
    zoo = zoo_settings("dqn", task)
    if algo == "discrete_sac" and dsac_settings == "zoo_dqn":
        return dict({k: v for k, v in zoo.items() if k in SHARED_WITH_DQN}, target_entropy_ratio=ratio)
    if algo == "discrete_sac":
        return dict(DISCRETE_SAC, target_entropy_ratio=ratio, gamma=zoo["gamma"], n_timesteps=zoo["n_timesteps"])
    return zoo_settings(algo, task)


ALGOS = {"discrete_sac": DiscreteSAC, "dqn": DQN, "qrdqn": QRDQN}
#: ``--dsac-variant``: DiscreteSAC's critic target (SAC's soft value with clipped double Q, or a variant of it),
#: and how it explores.
VARIANTS = {"soft": {}, "no_critic_entropy": dict(critic_entropy=False), "centred_critic_entropy":
            dict(critic_entropy="centred"), "mean_q": dict(target_q="mean"),
            "centred_critics_exploration": dict(critic_entropy="centred", exploration="critics"),
            "centred_critics_exploration_min_alpha": dict(critic_entropy="centred", exploration="critics",
                                                          min_ent_coef=0.01),
            "munchausen": dict(munchausen_coef=0.9),
            "centred_munchausen": dict(critic_entropy="centred", munchausen_coef=0.9),
            "munchausen_critics_exploration": dict(munchausen_coef=0.9, exploration="critics"),
            "low_start_temperature": dict(ent_coef="auto_0.01"),
            "munchausen_low_start_temperature": dict(munchausen_coef=0.9, ent_coef="auto_0.01"),
            "critic_layer_norm": dict(policy_kwargs=dict(critic_layer_norm=True)),
            "munchausen_critic_layer_norm": dict(munchausen_coef=0.9, policy_kwargs=dict(critic_layer_norm=True)),
            # and three-step returns: a reward reaches the critics' estimate of the states three steps before it in
            # one update (LunarLander's slow seeds hover for hundreds of steps before the landing pays)
            "munchausen_critic_layer_norm_3_step": dict(munchausen_coef=0.9, n_steps=3,
                                                        policy_kwargs=dict(critic_layer_norm=True)),
            # and DQN's exploration instead of the actor's: the critics' greedy action or, with DQN's falling
            # epsilon, a drawn one (the seeds these critics lose on LunarLander never land: they hover)
            "munchausen_critic_layer_norm_epsilon_greedy": dict(munchausen_coef=0.9, exploration="epsilon_greedy",
                                                                policy_kwargs=dict(critic_layer_norm=True)),
            "epsilon_greedy": dict(exploration="epsilon_greedy"),
            "munchausen_epsilon_greedy": dict(munchausen_coef=0.9, exploration="epsilon_greedy"),
            "centred_epsilon_greedy": dict(critic_entropy="centred", exploration="epsilon_greedy"),
            # and a replay buffer of 100 000 transitions (MountainCar's Zoo entry keeps 10 000): the episodes that
            # reached the goal stay in it for the rest of the run
            "centred_epsilon_greedy_buffer_100k": dict(critic_entropy="centred", exploration="epsilon_greedy",
                                                       buffer_size=100_000),
            # and the critics' mean in the target instead of their minimum: DQN's target is not pessimistic, and on
            # a task of -1 per step an optimistic estimate is what sends a greedy policy to states it has not tried
            "centred_epsilon_greedy_buffer_100k_mean_q": dict(critic_entropy="centred", exploration="epsilon_greedy",
                                                              buffer_size=100_000, target_q="mean"),
            "centred_munchausen_epsilon_greedy": dict(critic_entropy="centred", munchausen_coef=0.9,
                                                      exploration="epsilon_greedy")}
#: The network options of :data:`VARIANTS` that change only the critics: a script whose policy network is its own
#: (the paper's extractor, a cloned actor) can take a variant with them on top of that network.
CRITIC_ONLY = {"critic_layer_norm"}


def variants_on_own_network() -> Dict[str, Dict[str, Any]]:
    """The :data:`VARIANTS` a script whose policy network is its own can take: those whose network options (if any)
    are all :data:`CRITIC_ONLY`."""
    return {name: options for name, options in VARIANTS.items()
            if set(options.get("policy_kwargs", {})) <= CRITIC_ONLY}


def options_and_critic_options(variant: str) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """A variant of :func:`variants_on_own_network` as (its constructor options without ``policy_kwargs``, its critic
    options, which join the script's own ``policy_kwargs``)."""
    options = dict(variants_on_own_network()[variant])
    return options, options.pop("policy_kwargs", {})


#: What an ``exploration="epsilon_greedy"`` variant takes from the task's DQN entry of the Zoo: DQN's schedule.
DQN_EXPLORATION = ("exploration_fraction", "exploration_initial_eps", "exploration_final_eps")


#: Per task, the DiscreteSAC variant (of :data:`VARIANTS`, on the task's DQN entry) that the table at the end of
#: `results/discrete_sac_classic.md` puts closest to DQN's bars: what `--write-zoo-config` writes.
ZOO_CHOICES = {"CartPole-v1": "centred_epsilon_greedy_buffer_100k", "Acrobot-v1": "centred_epsilon_greedy_buffer_100k",
               "MountainCar-v0": "centred_epsilon_greedy_buffer_100k_mean_q",
               "LunarLander-v3": "munchausen_critic_layer_norm_epsilon_greedy"}
#: The per-task file `--write-zoo-config` writes, for `python -m sb3_ecpp.zoo train --algo discrete_sac`.
ZOO_CONFIG = Path(__file__).resolve().parent.parent / "zoo_configs" / "discrete_sac_classic.yml"


def zoo_entry(task: str, variant: str) -> Dict[str, Any]:
    """DiscreteSAC's settings on ``task`` in the RL Zoo's own format, as the runs of ``variant`` had them: the task's
    DQN entry for what both algorithms share (its exploration schedule too where the variant explores
    epsilon-greedily), the variant on top, the benchmark's entropy ratio."""
    dqn = zoo_file_entry("dqn", task)
    options = dict(VARIANTS[variant])
    network = options.pop("policy_kwargs", {})
    entry: Dict[str, Any] = {"n_timesteps": dqn["n_timesteps"], "policy": "MlpPolicy"}
    entry.update({k: dqn[k] for k in SHARED_WITH_DQN if k in dqn and k not in ("n_timesteps", "policy_kwargs")})
    if options.get("exploration") == "epsilon_greedy":
        entry.update({k: dqn[k] for k in DQN_EXPLORATION if k in dqn})
    entry.update(options)
    policy_kwargs = {**zoo_policy_kwargs(dqn), **network}
    if policy_kwargs:
        entry["policy_kwargs"] = zoo_value(policy_kwargs)
    entry["target_entropy_ratio"] = DEFAULT_RATIO
    return entry


def write_zoo_config(path: Path = ZOO_CONFIG) -> None:
    """:data:`ZOO_CHOICES` as an RL Zoo hyperparameter file, one entry per task (as the Zoo gives DQN its own)."""
    header = (
        "# RL Zoo hyperparameters for discrete_sac on the classic control tasks, one entry per task as the Zoo gives DQN\n"
        "# its own: the task's DQN entry for the settings both algorithms share, and the DiscreteSAC variant that came\n"
        "# closest to DQN on the task (benchmarks/results/discrete_sac_classic.md, its last table; per task:\n"
        + "".join(f"#   {task}: {variant}\n" for task, variant in ZOO_CHOICES.items())
        + "# ). Written by `python benchmarks/discrete_sac_classic.py --write-zoo-config`; a test fails if it drifts.\n"
        "# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env CartPole-v1 --conf-file "
        "zoo_configs/discrete_sac_classic.yml\n\n")
    entries = {task: zoo_entry(task, variant) for task, variant in ZOO_CHOICES.items()}
    atomic_write_text(path, header + yaml.safe_dump(entries, sort_keys=False))


#: In-progress runs keep their latest model and replay buffer here, so that a stopped run goes on where it was.
CHECKPOINTS = Path(__file__).resolve().parent / "runs" / "discrete_sac_classic"
#: Env steps between two checkpoints of a run.
CHECKPOINT_EVERY = 5_000


class RunCheckpoint(LatestCheckpoint):
    """The run's latest checkpoint, with its training episodes so far as ``[env step at the end, return]`` pairs (to
    tell a run that never reached a goal from one that reached it and then lost it)."""

    def __init__(self, folder: Path, every: int, episodes: List[List[float]]):
        super().__init__(folder, every)
        self.episodes = episodes

    def _on_step(self) -> bool:
        self.episodes.extend([int(self.num_timesteps), float(info["episode"]["r"])]
                             for info in self.locals["infos"] if "episode" in info)
        return super()._on_step()

    def write_extra(self, folder: Path) -> None:
        (folder / "train_episodes.yaml").write_text(yaml.safe_dump(self.episodes))


def training_curve(episodes: List[List[float]], timesteps: int, parts: int = 10) -> str:
    """Mean return of the training episodes that ended in each tenth of the steps (``-``: none ended there)."""
    means = []
    for part in range(parts):
        low, high = part * timesteps / parts, (part + 1) * timesteps / parts
        returns = [r for step, r in episodes if low < step <= high]
        means.append(f"{np.mean(returns):.0f}" if returns else "-")
    return " / ".join(means)


def training_columns(episodes: List[List[float]], timesteps: int) -> Dict[str, Any]:
    """The runs CSV's summary of the training episodes (empty where there are none on record)."""
    returns = [r for _, r in episodes]
    if not returns:
        return dict(train_episodes="", best_train_return="", last100_train_return="", train_curve="")
    return dict(train_episodes=len(returns), best_train_return=f"{max(returns):.1f}",
                last100_train_return=f"{np.mean(returns[-100:]):.1f}", train_curve=training_curve(episodes, timesteps))


def checkpoint_folder(task: str, algo: str, seed: int, ratio: str, dsac_settings: str) -> Path:
    """Where the run's latest checkpoint lives while it trains."""
    method = f"{algo}_{ratio}_{dsac_settings.replace('/', '-')}" if algo == "discrete_sac" else algo
    return CHECKPOINTS / f"{task}_{method}_seed{seed}"


def run(task: str, algo: str, seed: int, ratio: str, dsac_settings: str) -> Dict[str, Any]:
    """Train one (task, algorithm, seed) and evaluate it; continues from the run's checkpoint if there is one.

    Ctrl-C or SIGTERM saves the run at once. A resumed run starts a fresh episode and its random streams anew, so it
    is not bit-for-bit the run an uninterrupted one would have been, and one stopped inside a rollout of ``train_freq``
    steps may train up to ``train_freq - 1`` steps past its budget; its wall time adds the seconds before the stop.
    """
    base, _, variant = dsac_settings.partition("/")
    kwargs = settings(algo, task, parse_ratio(ratio), base)
    if algo == "discrete_sac":
        variant_kwargs = dict(VARIANTS[variant or "soft"])
        policy_kwargs = {**kwargs.get("policy_kwargs", {}), **variant_kwargs.pop("policy_kwargs", {})}
        kwargs.update(variant_kwargs)
        if policy_kwargs:  # the variant's network options on top of the task's (e.g. the Zoo's net_arch)
            kwargs["policy_kwargs"] = policy_kwargs
        if kwargs.get("exploration") == "epsilon_greedy":  # explores as DQN does on this task
            zoo = zoo_settings("dqn", task)
            kwargs.update({k: zoo[k] for k in DQN_EXPLORATION if k in zoo})
    timesteps = int(kwargs.pop("n_timesteps"))
    env = make_vec_env(task, n_envs=1, seed=seed)
    folder = checkpoint_folder(task, algo, seed, ratio, dsac_settings)
    done, spent, episodes, episodes_complete = 0, 0.0, [], True
    loaded = load_latest(folder, ALGOS[algo], env)  # this benchmark's own checkpoint: trusted
    if loaded is not None:
        model, state = loaded
        done, spent = int(state["step"]), float(state["train_seconds"])
        latest = latest_checkpoint_set(folder)
        # A checkpoint written before the benchmark recorded training episodes has none of those before the stop.
        episodes_complete = (latest / "train_episodes.yaml").exists()
        if episodes_complete:
            episodes = yaml.safe_load((latest / "train_episodes.yaml").read_text()) or []
        print(f"{task} {algo} seed {seed}: resuming at step {done} of {timesteps}", flush=True)
    else:
        model = ALGOS[algo]("MlpPolicy", env, seed=seed, verbose=0, **kwargs)
    checkpoint = RunCheckpoint(folder, CHECKPOINT_EVERY, episodes)
    checkpoint.started -= spent  # its clock counts the time before a stop too: the run's wall time
    try:
        with StopOnSignal() as stop:
            model.learn(timesteps - done, reset_num_timesteps=done == 0, callback=[checkpoint, stop])
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep every step done so far
        checkpoint.save(time.time() - checkpoint.started)
        print(f"{task} {algo} seed {seed}: stopped at step {model.num_timesteps} of {timesteps}, saved in {folder}; "
              f"the same command goes on from there", flush=True)
        raise
    wall = time.time() - checkpoint.started
    eval_env = make_vec_env(task, n_envs=1, seed=10_000 + seed)
    score, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    # The same policy acting stochastically (DiscreteSAC: sampled from pi; DQN, QR-DQN: epsilon-greedy at the final
    # exploration rate): tells a policy whose argmax fails from one that fails either way.
    stochastic, _ = evaluate_policy(model, make_vec_env(task, n_envs=1, seed=20_000 + seed), n_eval_episodes=10,
                                    deterministic=False)
    shutil.rmtree(folder, ignore_errors=True)
    dsac = algo == "discrete_sac"
    return dict(task=task, algo=algo, target_entropy_ratio=ratio if dsac else "",
                settings=dsac_settings if dsac else "zoo", seed=seed, timesteps=timesteps, final_return=f"{score:.1f}",
                wall_s=f"{wall:.0f}", steps_per_s=f"{timesteps / wall:.0f}", stochastic_return=f"{stochastic:.1f}",
                **training_columns(episodes if episodes_complete else [], timesteps))


def speed() -> None:
    """Env steps per second at one gradient step per env step, equal networks and batch."""
    rows = []
    common = dict(learning_starts=1_000, batch_size=64, train_freq=1, gradient_steps=1,
                  policy_kwargs=dict(net_arch=[64, 64]))
    for algo in ALGOS:
        env = make_vec_env("CartPole-v1", n_envs=1, seed=0)
        model = ALGOS[algo]("MlpPolicy", env, seed=0, verbose=0, **common)
        model.learn(1_000)  # no updates yet: fills the buffer
        begin = time.perf_counter()
        model.learn(3_000, reset_num_timesteps=False)
        seconds = time.perf_counter() - begin
        rows.append(dict(algo=algo, ms_per_step=f"{1000 * seconds / 3_000:.2f}", steps_per_s=f"{3_000 / seconds:.0f}"))
        print(rows[-1], flush=True)
    from stable_baselines3 import SAC

    env = make_vec_env("Pendulum-v1", n_envs=1, seed=0)
    model = SAC("MlpPolicy", env, seed=0, verbose=0, **common)
    model.learn(1_000)
    begin = time.perf_counter()
    model.learn(3_000, reset_num_timesteps=False)
    seconds = time.perf_counter() - begin
    rows.append(dict(algo="sac (SB3, Pendulum-v1)", ms_per_step=f"{1000 * seconds / 3_000:.2f}",
                     steps_per_s=f"{3_000 / seconds:.0f}"))
    write_results("discrete_sac_speed", "Cost of one gradient step per env step: DiscreteSAC, DQN, QR-DQN, SAC", rows,
                  ["algo", "ms_per_step", "steps_per_s"], notes="""
Each algorithm with `train_freq=1, gradient_steps=1`, batch 64, a (64, 64) MLP, torch on one thread: 3 000 env steps
timed after 1 000 steps without updates (CartPole-v1; SB3's SAC on Pendulum-v1, its continuous counterpart, for the
cost of a Soft Actor-Critic update in SB3 itself). DiscreteSAC and SAC update two critics and an actor per step, DQN
and QR-DQN one network.
""")


def method_label(run: Dict[str, str]) -> str:
    """The algorithm, with DiscreteSAC's entropy ratio and settings."""
    if run["algo"] != "discrete_sac":
        return run["algo"]
    ratio = run["target_entropy_ratio"]
    return f"discrete_sac (ratio {ratio if ratio.startswith('lin_') else format(float(ratio), 'g')}, {run['settings']})"


def per_seed(runs: List[Dict[str, str]], column: str) -> str:
    """The runs' values of ``column``, rounded, seed by seed (``-`` where a run has none)."""
    return " / ".join(f"{float(r[column]):.0f}" if r[column] else "-" for r in runs)


def summarize(raw: List[Dict[str, str]]) -> List[Dict[str, Any]]:
    rows = []
    for task in TASKS:
        dqn = [float(r["final_return"]) for r in raw if r["task"] == task and r["algo"] == "dqn"]
        labels = sorted({method_label(r) for r in raw if r["task"] == task}, key=lambda a: (a == "dqn", a))
        for label in labels:
            runs = sorted((r for r in raw if r["task"] == task and method_label(r) == label),
                          key=lambda r: int(r["seed"]))
            scores = np.array([float(r["final_return"]) for r in runs])
            low, high = SCORE_RANGES[task]
            row = dict(task=task, algo=label, seeds=len(runs), timesteps=runs[0]["timesteps"],
                       final_return=f"{scores.mean():.1f} ± {scores.std():.1f}",
                       per_seed=" / ".join(f"{s:.0f}" for s in scores),
                       stochastic_per_seed=per_seed(runs, "stochastic_return"),
                       best_train_per_seed=per_seed(runs, "best_train_return"),
                       wall_s=f"{np.mean([float(r['wall_s']) for r in runs]):.0f}",
                       steps_per_s=f"{np.mean([float(r['steps_per_s']) for r in runs]):.0f}")
            if label != "dqn" and dqn:
                bar = np.mean(dqn) - 0.05 * (high - low)
                floor = min(dqn) - 0.10 * (high - low)
                row["target"] = f">= {bar:.1f}: {'met' if scores.mean() >= bar else 'missed'}"
                row["no_collapse"] = f">= {floor:.1f}: {'met' if scores.min() >= floor else 'missed'}"
            rows.append(row)
    return rows


def targets_by_variant(rows: List[Dict[str, Any]], seeds: int = 5) -> str:
    """A Markdown table: per DiscreteSAC setting and task, whether both targets hold (``met``, with the seeds run;
    fewer than ``seeds`` seeds are marked as not yet a verdict) or which one misses."""
    labels = sorted({r["algo"] for r in rows if r["algo"].startswith("discrete_sac")})
    lines = ["| DiscreteSAC setting | " + " | ".join(TASKS) + " |", "|---|" + "---|" * len(TASKS)]
    for label in labels:
        cells = []
        for task in TASKS:
            row = next((r for r in rows if r["task"] == task and r["algo"] == label), None)
            if row is None or "target" not in row:
                cells.append("")
                continue
            missed = [name for name, key in (("mean", "target"), ("a seed collapses", "no_collapse"))
                      if row[key].endswith("missed")]
            verdict = "met" if not missed else "missed: " + ", ".join(missed)
            cells.append(f"{verdict} ({row['seeds']} seed{'s' if row['seeds'] > 1 else ''}"
                         f"{'' if row['seeds'] >= seeds else ', not yet ' + str(seeds)})")
        lines.append(f"| {label.replace('discrete_sac ', '')} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_training_curves(raw: List[Dict[str, str]], path: Path) -> Dict[str, List[str]]:
    """Per task, the training curve (``train_curve``: the mean return of the training episodes that ended in each
    tenth of the steps) of every seed of the task's :data:`ZOO_CHOICES` entry, and of DQN's seeds that have one;
    returns the runs drawn per task, as ``algo seed``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = list(ZOO_CHOICES)
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.0 * len(tasks), 3.2), squeeze=False)
    drawn: Dict[str, List[str]] = {task: [] for task in tasks}
    for ax, task in zip(axes[0], tasks):
        chosen = method_label(dict(algo="discrete_sac", target_entropy_ratio=str(DEFAULT_RATIO),
                                   settings=f"zoo_dqn/{ZOO_CHOICES[task]}"))  # the ratio zoo_entry writes
        for run in sorted((r for r in raw if r["task"] == task and r["train_curve"]), key=lambda r: int(r["seed"])):
            if method_label(run) == chosen:
                style, label = dict(color="C0", lw=1.2), "DiscreteSAC (the Zoo file's entry)"
            elif run["algo"] == "dqn":
                style, label = dict(color="C1", lw=1.2, ls="--"), "DQN (RL Zoo)"
            else:
                continue
            parts = run["train_curve"].split(" / ")
            steps = (np.arange(len(parts)) + 0.5) * int(run["timesteps"]) / len(parts)
            values = np.array([float(v) if v != "-" else np.nan for v in parts])
            ax.plot(steps, values, marker=".", ms=3, label=label, **style)
            drawn[task].append(f"{run['algo']} {run['seed']}")
            ax.annotate(f"s{run['seed']}", (steps[-1], values[-1]), fontsize=6, color=style["color"])
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles))
        ax.legend(unique.values(), unique.keys(), fontsize=7)
        ax.set_title(f"{task}\n{ZOO_CHOICES[task]}", fontsize=8)
        ax.set_xlabel("env steps", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("training episodes' return", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return drawn


def read_runs(runs_file: Path) -> List[Dict[str, str]]:
    """The finished runs; a file written before a column was added is rewritten with it (empty in the old rows)."""
    widen_header(runs_file, RUN_COLUMNS)
    return read_rows(runs_file)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS),
                        help="the tasks to run (default all: %(choices)s)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds (default 0 1 2)")
    parser.add_argument("--algos", nargs="+", default=list(ALGOS), choices=list(ALGOS),
                        help="the algorithms to run (default all: %(choices)s)")
    parser.add_argument("--target-entropy-ratio", nargs="+", default=[str(DEFAULT_RATIO)],
                        help=f"DiscreteSAC's target_entropy_ratio, one run per value: a number, or lin_0.9_0.1_0.2 "
                             f"for a linear schedule from 0.9 to 0.1 over the first 20 %% of steps "
                             f"(default {DEFAULT_RATIO})")
    parser.add_argument("--dsac-settings", choices=["zoo_dqn", "fixed"], default="zoo_dqn",
                        help="DiscreteSAC's settings: the task's DQN Zoo entry where the two share a setting "
                             "(default), or one fixed setting for every task")
    parser.add_argument("--dsac-variant", choices=list(VARIANTS), default="soft",
                        help="DiscreteSAC's critic target: SAC's soft value with clipped double Q (default), without "
                             "the entropy bonus (no_critic_entropy), with the bonus less its batch mean "
                             "(centred_critic_entropy), or with the critics' mean (mean_q); "
                             "centred_critics_exploration: the centred bonus, and experience collected by the "
                             "critics' Boltzmann policy instead of the actor (exploration='critics'; "
                             "_min_alpha: and the temperature kept at or above 0.01); munchausen: the Munchausen "
                             "term in the critics' target (munchausen_coef=0.9), centred_munchausen: with the "
                             "centred bonus, munchausen_critics_exploration: with the critics' exploration; "
                             "low_start_temperature: the temperature learned from 0.01 instead of 1 "
                             "(ent_coef='auto_0.01': the actor follows its critics almost from the first updates, "
                             "as DQN's greedy policy does), "
                             "munchausen_low_start_temperature: both; critic_layer_norm: a layer norm after "
                             "each hidden layer of the critics (policy_kwargs critic_layer_norm=True), "
                             "munchausen_critic_layer_norm: with the Munchausen term (_3_step: and n_steps=3, "
                             "_epsilon_greedy: and DQN's exploration); epsilon_greedy: DQN's "
                             "exploration on the critics (exploration='epsilon_greedy', the schedule of the task's "
                             "DQN Zoo entry), with the Munchausen term, the centred bonus or both; "
                             "centred_epsilon_greedy_buffer_100k: and a replay buffer of 100 000 (_mean_q: and "
                             "the critics' mean in the target); the runs' "
                             "settings column reads SETTINGS/VARIANT")
    parser.add_argument("--speed", action="store_true", help="measure the cost per gradient step instead")
    parser.add_argument("--summary-only", action="store_true", help="write the table from the runs so far, run nothing")
    parser.add_argument("--write-zoo-config", action="store_true",
                        help=f"write {ZOO_CONFIG.parent.name}/{ZOO_CONFIG.name}: the RL Zoo file with each task's "
                             "best-measured DiscreteSAC setting, run nothing")
    args = parser.parse_args()
    for spec in args.target_entropy_ratio:
        try:
            parse_ratio(spec)
        except argparse.ArgumentTypeError as error:
            parser.error(f"--target-entropy-ratio: {error}")
    if args.dsac_variant != "soft":
        args.dsac_settings = f"{args.dsac_settings}/{args.dsac_variant}"
    if "LunarLander-v3" in args.tasks and not (args.summary_only or args.speed):
        require_box2d(parser, "--tasks LunarLander-v3")
    if args.write_zoo_config:
        write_zoo_config()
        print(f"wrote {ZOO_CONFIG}")
        return
    th.set_num_threads(1)
    if args.speed:
        speed()
        return
    runs_file = RESULTS / "discrete_sac_classic_runs.csv"
    raw = read_runs(runs_file)
    done = {(r["task"], method_label(r), int(r["seed"])) for r in raw}
    if args.summary_only:
        args.seeds = []
    with open(runs_file, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=RUN_COLUMNS)
        if not raw:
            writer.writeheader()
        for seed in args.seeds:  # seed by seed: a stopped benchmark has every task at some seeds
            for task in args.tasks:
                for algo, ratio in [(a, r) for a in args.algos
                                    for r in (args.target_entropy_ratio if a == "discrete_sac" else [""])]:
                    key = {"algo": algo, "target_entropy_ratio": str(ratio), "settings": args.dsac_settings}
                    if (task, method_label(key), seed) in done:
                        continue
                    try:
                        row = run(task, algo, seed, ratio if ratio != "" else str(DEFAULT_RATIO),
                                  args.dsac_settings)
                    except KeyboardInterrupt:
                        raise SystemExit(130) from None
                    writer.writerow(row)
                    f.flush()
                    raw.append({k: str(v) for k, v in row.items()})
                    print(row, flush=True)
    columns = ["task", "algo", "seeds", "timesteps", "final_return", "per_seed", "stochastic_per_seed",
               "best_train_per_seed", "wall_s", "steps_per_s", "target", "no_collapse"]
    notes = f"""
Per (task, algorithm): mean ± std (the population std, ddof 0) over seeds of the final score (10 deterministic
evaluation episodes), the seeds' scores (seed 0 first), each seed's score with the policy acting stochastically
(DiscreteSAC sampling from its policy, DQN and QR-DQN epsilon-greedy at their final exploration rate; 10 episodes,
env seeded 20000 + seed), its best training-episode return (`-`: a run from before the benchmark recorded these
two; the runs CSV also has the number of training episodes, the mean of the last 100 and `train_curve`, the mean
return of the training episodes that ended in each tenth of the steps), wall seconds and env steps per second of
training on one core (torch on 1 thread; {os.cpu_count()} cores, other jobs may have run beside it). The machine
named above is the one this table was written on: rows run before 2026-12-21 ran on an Intel Xeon @ 2.00GHz,
later ones on an AMD EPYC, both with 2 cores.
DQN and QR-DQN: the RL Zoo's hyperparameters of each task (`rl_zoo3/hyperparams/`).
DiscreteSAC (`zoo_dqn`): the task's DQN Zoo entry for the settings both have, `{SHARED_WITH_DQN}`, its own defaults
otherwise; (`fixed`): `{DISCRETE_SAC}` with the Zoo's gamma; each with the `target_entropy_ratio` its row names.
`target`: DiscreteSAC's and QR-DQN's mean against DQN's mean - 5 % of the task's score range `{SCORE_RANGES}`;
`no_collapse`: their worst seed against DQN's worst seed - 10 % of that range.
Per-run rows: `discrete_sac_classic_runs.csv`. `discrete_sac_classic.png`: per task, the training curves of the
entry `zoo_configs/discrete_sac_classic.yml` gives DiscreteSAC (every seed) and of DQN (the seeds run since the
benchmark records them).
"""
    rows = summarize(raw)
    notes += f"""
Both targets per DiscreteSAC setting and task (the issue's bar is 5 seeds on every task with one setting):

{targets_by_variant(rows)}
"""
    plot_training_curves(raw, RESULTS / "discrete_sac_classic.png")
    print(write_results("discrete_sac_classic", "DiscreteSAC, DQN and QR-DQN on classic discrete tasks",
                        rows, columns, notes))


if __name__ == "__main__":
    main()
