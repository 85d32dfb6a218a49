"""Demonstrations: a classical planner drives the training env and its transitions become training data.

The planner reads the full state of the world (:meth:`EnergyCoverageEnv.planner_observation`) while the
transitions record what the *policy* observes (the env's wrappers: egocentric window, frame history, ...), so
a policy can learn from a planner that sees more than it does. :meth:`DiscreteSAC.add_demonstrations` puts the
transitions in the replay buffer and keeps them for a behaviour-cloning term (``bc_coef``).
"""

from __future__ import annotations

from typing import Callable, Optional

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from sb3_ecpp.discrete_sac.demonstrations import DemonstrationRecorder, Demonstrations
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.planners.base import Planner


def collect_demonstrations(
    env_factory: Callable[[], gym.Env],
    n_episodes: int,
    planner: Optional[Planner] = None,
    seed: int = 0,
    progress_bar: bool = False,
) -> Demonstrations:
    """
    Let ``planner`` (default: the energy-aware :class:`GreedyPlanner`) drive ``n_episodes`` episodes.

    :param env_factory: makes the env exactly as the policy will be trained on it (an :class:`EnergyCoverageEnv`
        under any observation wrappers)
    :param n_episodes: episodes to record (on a fixed map a deterministic planner repeats the same one)
    :param planner: who acts, bound to the training env's energy parameters; it reads the five "energy" planes of
        the whole state, not the policy's observation
    :param seed: seed of the first episode's reset (``seed + i`` for episode ``i``)
    :param progress_bar: show a progress bar over the episodes
    :return: the transitions
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = env_factory()
    world = env.unwrapped
    if not hasattr(world, "planner_observation"):
        raise TypeError(f"demonstrations need an EnergyCoverageEnv underneath, got {type(world).__name__}")
    if planner is None:
        planner = GreedyPlanner(world, observation_mode="energy")
    else:
        planner.check_env(world)  # it must plan for this env's battery
    recorder = DemonstrationRecorder()
    for episode in tqdm(range(n_episodes), desc="demonstrations", disable=not progress_bar):
        obs, _ = env.reset(seed=seed + episode)
        planner.reset()
        start, done, info = True, False, {}
        mask = world.action_masks()
        while not done:
            action = int(planner.predict(world.planner_observation(), episode_start=np.array([start]))[0])
            start = False
            next_obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            next_mask = np.ones_like(mask) if terminated else world.action_masks()
            recorder.add(obs, next_obs, action, reward, terminated, truncated, mask, next_mask)
            obs, mask = next_obs, next_mask
        recorder.end_episode({key: float(info[key]) for key in ("coverage", "path_length", "violations", "stranded")})
    env.close()
    return recorder.build()
