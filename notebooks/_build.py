"""Writes the notebooks from the cell sources below (run: python notebooks/_build.py). Outputs stay empty in git."""

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent


def notebook(cells):
    nb = new_notebook()
    for kind, source in cells:
        if kind == "md":
            nb.cells.append(new_markdown_cell(source.strip()))
        else:
            cell = new_code_cell(source.strip())
            if kind == "params":
                cell.metadata["tags"] = ["parameters"]
            nb.cells.append(cell)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


QUICKSTART = [
    ("md", """
# sb3-ecpp quick start

The energy-aware coverage world: the three maps, an episode stepped by hand, the greedy planner and a
random-but-safe policy, and a short DiscreteSAC run with a picture of the path it takes."""),
    ("params", """
TOTAL_TIMESTEPS = 3_000  # DiscreteSAC training steps; raise for a policy worth looking at
SEED = 0"""),
    ("code", """
%matplotlib inline
import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import sb3_ecpp
from sb3_ecpp.planners import GreedyPlanner, RandomSafePlanner
from sb3_ecpp.envs import builtin_map
from sb3_ecpp.envs.render import draw_episode
from sb3_ecpp.evaluation import evaluate"""),
    ("md", "## The three maps\n\nObstacles are black, chargers green, the base (where the robot starts) dark green."),
    ("code", """
fig, axes = plt.subplots(1, 3, figsize=(12, 4))
for ax, name in zip(axes, ["map1", "map2", "map3"]):
    grid_map = builtin_map(name)
    draw_episode(ax, grid_map, title=f"{name}: {grid_map.n_free} free cells, {grid_map.chargers.sum()} chargers")
plt.show()"""),
    ("md", "## An episode by hand\n\nActions: 0 up, 1 down, 2 left, 3 right. `action_masks()` says which moves are safe."),
    ("code", """
env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", render_mode="ansi")
obs, info = env.reset(seed=SEED)
for action in [3, 3, 1, 1]:
    obs, reward, terminated, truncated, info = env.step(action)
    print(f"action {action}: reward {reward:+.2f}, energy {info['energy']:g}, covered {info['cells_covered']}")
print(env.render())
print("safe moves now:", env.unwrapped.action_masks())"""),
    ("md", "## Two reference policies, evaluated with the same code"),
    ("code", """
# a planner is bound to the env it acts on: it reads the battery, move cost and reserve from it
env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0")
for name, method in [("greedy", GreedyPlanner(env)), ("random safe", RandomSafePlanner(env, seed=SEED))]:
    result = evaluate(method, env, n_episodes=3, seed=SEED)
    s = result.summary
    print(f"{name:12s} coverage {s['coverage_pct']} %, violations {s['violations']}, path {s['path_length']}")"""),
    ("md", """
## DiscreteSAC, briefly

The package's recipe (`train_model`, what `sb3-ecpp train` runs): the policy sees a 9 x 9 window centred on the
robot (`EgocentricView`) with a plane that points at the uncovered cells, action masks keep it safe, and the best
checkpoint of the run is kept. With action masks the robot never runs out of energy, even untrained."""),
    ("code", """
from sb3_ecpp.evaluation import record_episode
from sb3_ecpp.recipe import TrainConfig
from sb3_ecpp.training import TrainedPolicy, train_model

run = TrainConfig.bare("discrete_sac", env={"map": "map1"}, timesteps=TOTAL_TIMESTEPS, seed=SEED, eval_freq=1_000)
model, config = train_model(run, progress_bar=True)
trained = TrainedPolicy(model, config)
factory = trained.env_factory({"map": "map1"})
result = evaluate(model, factory, n_episodes=3, seed=SEED, deterministic=trained.deterministic)
print(result.summary["coverage_pct"], "% covered,", result.summary["violations"], "violations,",
      result.summary["path_length"], "moves")"""),
    ("code", """
episode = record_episode(model, factory, seed=SEED, deterministic=trained.deterministic)
fig, ax = plt.subplots(figsize=(5, 5))
draw_episode(ax, episode.grid_map, episode.trajectory, episode.covered, episode.recharge_points,
             title=f"DiscreteSAC after {TOTAL_TIMESTEPS} steps: {100 * episode.info['coverage']:.0f}% covered")
plt.show()"""),
]

COMPARE = [
    ("md", """
# Comparing methods

Every planner and a trained model go through the same `evaluate()`: the comparison table, the path against the
proven lower bound and the recharges, and the paths side by side."""),
    ("params", """
TOTAL_TIMESTEPS = 3_000  # DiscreteSAC training steps
EPISODES = 5             # evaluation episodes per planner
MAP = "map1"
SEED = 0
OUT = "runs/notebook_compare"  # the comparison's folder (tables, picture, each method's results)"""),
    ("code", """
%matplotlib inline
import matplotlib.pyplot as plt
import pandas as pd

from sb3_ecpp.comparison import compare_methods
from sb3_ecpp.envs.render import draw_episode"""),
    ("code", """
# what sb3-ecpp compare runs: DiscreteSAC trained on the map, then every planner, each through evaluate();
# results go to OUT as each method finishes (run the cell again to pick up where it stopped)
rows, episodes = compare_methods({"map": MAP}, OUT, TOTAL_TIMESTEPS, dict(seed=SEED, eval_freq=1_000),
                                 episodes=EPISODES, sac_episodes=EPISODES, seed=SEED, map_label=MAP)
table = pd.DataFrame(rows).set_index("method")
table[["coverage_pct", "violations", "stranded", "path_length", "gap_to_bound_pct", "recharges", "paper_coverage_violations"]]"""),
    ("code", """
# what differs between methods: the path against the lower bound, and the recharges
fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4))
left.bar(table.index, table["path_length_mean"] / table["lower_bound"], color="tab:blue")
left.set_ylabel("path / lower bound")
left.set_ylim(0.95, None)
right.bar(table.index, table["recharges_mean"], color="tab:green")
right.set_ylabel("recharges per episode")
for ax in (left, right):
    ax.tick_params(axis="x", rotation=45)
plt.show()"""),
    ("code", """
fig, axes = plt.subplots(1, len(episodes), figsize=(3 * len(episodes), 3.4))
for ax, (name, episode) in zip(axes, episodes.items()):
    draw_episode(ax, episode.grid_map, episode.trajectory, episode.covered, episode.recharge_points,
                 title=f"{name}: {100 * episode.info['coverage']:.0f}%")
    ax.set_xticks([]); ax.set_yticks([])
plt.show()"""),
]

CURVES = [
    ("md", """
# Training curves (the paper's Figures 3 and 4)

Reward and coverage against training episodes, read from a TensorBoard run. Point `RUN` at any folder that
`sb3-ecpp train --tensorboard-log ...` wrote; by default the notebook trains a short run itself."""),
    ("params", """
RUN = None               # a TensorBoard run folder; None trains a short run into runs/notebook
TOTAL_TIMESTEPS = 3_000
SEED = 0"""),
    ("code", """
%matplotlib inline
import glob
import os

import matplotlib.pyplot as plt
import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from sb3_ecpp.recipe import TrainConfig
from sb3_ecpp.training import train_model"""),
    ("code", """
if RUN is None:
    train_model(TrainConfig.bare("discrete_sac", env={"map": "map1", "max_steps": 200}, timesteps=TOTAL_TIMESTEPS,
                                 seed=SEED, overrides={"learning_starts": 500}), tensorboard_log="runs/notebook")
    RUN = sorted(glob.glob("runs/notebook/DiscreteSAC_*"), key=os.path.getmtime)[-1]
events = EventAccumulator(RUN)
events.Reload()
print("scalars:", sorted(events.Tags()["scalars"]))"""),
    ("code", """
def series(tag):
    points = events.Scalars(tag)
    return np.array([p.step for p in points]), np.array([p.value for p in points])

# x-axis in episodes, as in the paper: rollout/episodes maps each logged step to the episodes finished by then
episode_steps, episodes = series("rollout/episodes")
to_episodes = lambda steps: np.interp(steps, episode_steps, episodes)
fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4))
steps, reward = series("rollout/ep_rew_mean")
left.plot(to_episodes(steps), reward)
left.set(xlabel="training episodes", ylabel="mean episode reward", title="reward (paper Fig. 3)")
steps, coverage = series("rollout/coverage")
right.plot(to_episodes(steps), 100 * coverage, color="tab:green")
right.set(xlabel="training episodes", ylabel="coverage %", title="coverage (paper Fig. 4)")
plt.show()"""),
]

TUNE = [
    ("md", """
# Tuning the reward weights with Optuna

A small study over the weights (psi1, psi2, psi3) with the embedded SQLite storage, its plots, and how to point
the same study at PostgreSQL so that several machines share it."""),
    ("params", """
N_TRIALS = 3
TIMESTEPS = 600          # training steps per trial
STORAGE = "sqlite:///runs/tune_notebook.db"
SEED = 0"""),
    ("code", """
%matplotlib inline
import os

import matplotlib.pyplot as plt
import optuna

from sb3_ecpp.tuning import TuningConfig, run_study

os.makedirs("runs", exist_ok=True)
# DiscreteSAC learns only after learning_starts steps (1 000 in the recipe): start earlier on a small budget
config = TuningConfig(env_kwargs={"map": "map1", "max_steps": 150}, timesteps=TIMESTEPS, eval_episodes=1,
                      n_evaluations=2, seed=SEED, algo_overrides={"learning_starts": min(1_000, TIMESTEPS // 2)})
study = run_study("notebook-psi", STORAGE, N_TRIALS, config, out="runs/tune_notebook")
study.trials_dataframe()[["number", "value", "state", "params_psi1", "params_psi2", "params_psi3"]]"""),
    ("code", """
optuna.visualization.matplotlib.plot_optimization_history(study)
plt.show()"""),
    ("md", """
## Several workers, one study

Every `sb3-ecpp tune` worker that names the same study and storage joins it; with PostgreSQL the workers may run
on different machines:

```bash
sb3-ecpp tune --study-name psi --storage postgresql://user:password@db-host/optuna --n-trials 50   # on each machine
optuna-dashboard postgresql://user:password@db-host/optuna                                       # to watch
```"""),
]


def main() -> None:
    for name, cells in [("01_quickstart", QUICKSTART), ("02_compare_methods", COMPARE),
                        ("03_tune_weights", TUNE), ("04_training_curves", CURVES)]:
        nbformat.write(notebook(cells), HERE / f"{name}.ipynb")


if __name__ == "__main__":
    main()
