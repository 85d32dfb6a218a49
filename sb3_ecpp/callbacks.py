"""Callbacks that put the coverage metrics into SB3's logger (and so into TensorBoard)."""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any, Dict, Optional, Union

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback
from stable_baselines3.common.vec_env import VecEnv

from sb3_ecpp.evaluation import METRICS, evaluate
from sb3_ecpp.trust import write_signed

#: Episode metrics recorded from the training episodes' last ``info``.
ROLLOUT_KEYS = ("coverage", "violations", "stranded", "success", "collisions", "recharges", "path_length",
                "energy_used", "mission_time")


class CoverageEvalCallback(EvalCallback):
    """
    SB3's ``EvalCallback`` that evaluates with :func:`sb3_ecpp.evaluation.evaluate` and records every coverage
    metric under ``eval/`` (``eval/coverage_pct``, ``eval/violations``, ``eval/stranded``,
    ``eval/success_rate``, ``eval/energy_efficiency_pct``, ...), besides SB3's ``eval/mean_reward`` and
    ``eval/mean_ep_length``. Action masks are passed when the model's ``predict`` takes them. The best model
    (by mean coverage, then mean reward) is saved to ``best_model_save_path``, and its weights are kept in
    ``best_parameters`` (for ``model.set_parameters``) with the step it was reached at in ``best_timestep``.

    Takes the same arguments as ``EvalCallback``.
    """

    def __init__(self, eval_env: Union[gym.Env, VecEnv], *args: Any, **kwargs: Any):
        super().__init__(eval_env, *args, **kwargs)
        self.best_score = (-np.inf, -np.inf)
        self.last_summary: Optional[Dict[str, Any]] = None
        self.evaluations_coverage: list = []
        self.best_parameters: Optional[Dict[str, Any]] = None
        self.best_timestep: Optional[int] = None

    def _on_step(self) -> bool:
        if not (self.eval_freq > 0 and self.n_calls % self.eval_freq == 0):
            return True
        result = evaluate(self.model, self.eval_env, n_episodes=self.n_eval_episodes, seed=None,
                          deterministic=self.deterministic)
        self.last_summary = result.summary
        mean_reward = result.summary["return"].mean
        self.last_mean_reward = float(mean_reward)
        self.logger.record("eval/mean_reward", float(mean_reward))
        self.logger.record("eval/mean_ep_length", result.summary["length"].mean)
        for metric in METRICS:
            if metric not in ("return", "length", "success"):
                self.logger.record(f"eval/{metric}", result.summary[metric].mean)
        self.logger.record("eval/success_rate", result.summary["success"].mean)
        if self.log_path is not None:
            self.evaluations_timesteps.append(self.num_timesteps)
            self.evaluations_results.append([e["return"] for e in result.episodes])
            self.evaluations_length.append([e["length"] for e in result.episodes])
            self.evaluations_coverage.append([e["coverage_pct"] for e in result.episodes])
            np.savez(self.log_path, timesteps=self.evaluations_timesteps, results=self.evaluations_results,
                     ep_lengths=self.evaluations_length, coverage=self.evaluations_coverage)
        if self.verbose >= 1:
            print(f"Eval num_timesteps={self.num_timesteps}: coverage {result.summary['coverage_pct']} %, "
                  f"violations {result.summary['violations']}, return {result.summary['return']}")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        score = (result.summary["coverage_pct"].mean, float(mean_reward))
        continue_training = True
        if score > self.best_score:
            self.best_score = score
            self.best_mean_reward = float(mean_reward)
            self.best_timestep = self.num_timesteps
            self.best_parameters = copy.deepcopy(self.model.get_parameters())
            if self.best_model_save_path is not None:
                write_signed(Path(self.best_model_save_path) / "best_model.zip", self.model.save)
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training


class CoverageMetricsCallback(BaseCallback):
    """
    Record the coverage metrics of finished training episodes under ``rollout/`` (``rollout/coverage``,
    ``rollout/violations``, ``rollout/stranded``, ``rollout/success``, ...), averaged over the episodes
    since the last log dump, beside SB3's ``rollout/ep_rew_mean``, and ``rollout/episodes``, the number of
    finished training episodes (for curves against episodes).

    :param verbose: verbosity
    """

    def __init__(self, verbose: int = 0):
        super().__init__(verbose)
        self.episodes = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done and "coverage" in info:
                self.episodes += 1
                for key in ROLLOUT_KEYS:
                    self.logger.record_mean(f"rollout/{key}", float(info[key]))
                energy = info["energy_used"]
                if energy > 0:
                    self.logger.record_mean("rollout/energy_efficiency_pct", 100.0 * info["cells_covered"] / energy)
                # SB3 keeps time/episodes out of TensorBoard; curves against episodes need the count there
                self.logger.record("rollout/episodes", self.episodes)
        return True


class EpisodeLogCallback(BaseCallback):
    """
    Append every finished training episode to a CSV file as it ends (``timestep, episode, return, length`` and the
    coverage metrics), so the curves of a long run are on disk whatever stops it; a resumed run appends to the same
    file and numbers its episodes on from the last row. Return and length are SB3's ``Monitor``'s (``info["episode"]``;
    empty for envs without a ``Monitor``).

    :param path: the CSV file (created with a header when missing)
    """

    COLUMNS = ("timestep", "episode", "return", "length", *ROLLOUT_KEYS)

    def __init__(self, path: Union[str, os.PathLike], verbose: int = 0):
        super().__init__(verbose)
        self.path = Path(path)
        self.episodes = 0

    def _on_training_start(self) -> None:
        if self.path.exists():
            with open(self.path) as f:
                self.episodes = max(sum(1 for _ in f) - 1, 0)
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.path.write_text(",".join(self.COLUMNS) + "\n")

    def _on_step(self) -> bool:
        rows = []
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.episodes += 1
                monitor = info.get("episode", {})
                values = [self.num_timesteps, self.episodes, monitor.get("r", ""), monitor.get("l", "")]
                values += [float(info.get(key, float("nan"))) for key in ROLLOUT_KEYS]
                rows.append(",".join(str(v) for v in values))
        if rows:
            with open(self.path, "a") as f:
                f.write("\n".join(rows) + "\n")
        return True
