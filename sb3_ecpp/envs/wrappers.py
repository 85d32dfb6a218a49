"""Wrappers: a safety shield usable with any algorithm, and a frame history for the extractor's LSTM."""

from __future__ import annotations

from collections import deque
from typing import Any, Deque, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class SafetyShield(gym.Wrapper):
    """
    Replace an unsafe chosen action by a safe one, whatever algorithm chose it.

    An action is unsafe when :meth:`EnergyCoverageEnv.action_masks` rejects it (off the grid, into an
    obstacle, or leaving too little energy to return). The replacement is the allowed move that
    brings the robot closest to a charger, preferring moves onto uncovered cells at equal distance.
    ``info["shielded"]`` counts the replacements of the episode, ``info["shield_active"]`` says whether
    this step's action was replaced.

    :param env: An :class:`EnergyCoverageEnv` (possibly wrapped).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._shielded = 0

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        self._shielded = 0
        obs, info = self.env.reset(**kwargs)
        info["shielded"] = 0
        info["shield_active"] = False
        return obs, info

    def safe_action(self, action: int) -> int:
        """The action the shield lets through for ``action``."""
        mask = self.env.get_wrapper_attr("action_masks")()
        if mask[action]:
            return action
        world = self.env.unwrapped
        n_cols = world.grid_map.shape[1]
        distance = world.grid_map.return_distance
        candidates = np.flatnonzero(mask)

        def preference(candidate: int) -> Tuple[int, int]:
            cell = divmod(world._next_cell[4 * world._pos + int(candidate)], n_cols)
            return int(distance[cell]), int(world._covered[cell[0] * n_cols + cell[1]])

        return int(min(candidates, key=preference))

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        chosen = int(action)
        allowed = self.safe_action(chosen)
        if allowed != chosen:
            self._shielded += 1
        obs, reward, terminated, truncated, info = self.env.step(allowed)
        info["shielded"] = self._shielded
        info["shield_active"] = allowed != chosen
        return obs, reward, terminated, truncated, info


class FrameHistory(gym.ObservationWrapper):
    """
    Stack the last ``history`` observations along the channel axis (oldest first).

    At reset the history is filled with copies of the first observation. This is the single-env
    equivalent of SB3's ``VecFrameStack(venv, history, channels_order="first")``; either gives the
    features extractor's LSTM a sequence to run over (pass ``history`` to the extractor too).

    :param env: Env with a channels-first ``Box`` observation space.
    :param history: Number of frames kept.
    """

    def __init__(self, env: gym.Env, history: int = 4) -> None:
        super().__init__(env)
        if history < 1:
            raise ValueError(f"history must be >= 1, got {history}")
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 3:
            raise ValueError(f"FrameHistory needs a (C, H, W) Box observation space, got {space}")
        self.history = history
        self._frames: Deque[np.ndarray] = deque(maxlen=history)
        low = np.concatenate([space.low] * history, axis=0)
        high = np.concatenate([space.high] * history, axis=0)
        self.observation_space = spaces.Box(low=low, high=high, dtype=space.dtype)  # type: ignore[arg-type]

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[Any, Dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._frames.clear()
        for _ in range(self.history):
            self._frames.append(obs)
        return np.concatenate(self._frames, axis=0), info

    def observation(self, observation: np.ndarray) -> np.ndarray:
        self._frames.append(observation)
        return np.concatenate(self._frames, axis=0)
