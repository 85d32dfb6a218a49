"""Wrappers: a safety shield usable with any algorithm, and a frame history for the extractor's LSTM."""

from __future__ import annotations

from collections import deque
from typing import Any, Deque, Dict, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_ecpp.envs import world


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
        distance = world.grid_map.return_distance
        candidates = np.flatnonzero(mask)

        def preference(candidate: int) -> Tuple[int, int]:
            cell = world.next_position(int(candidate))
            return int(distance[cell]), int(world.is_covered(cell))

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


class EgocentricView(gym.ObservationWrapper):
    """
    Re-centre the planes on the robot: a ``(2 * radius + 1)`` square window with the robot in the middle.

    A convolution or an MLP then reads "what is next to me" at fixed input positions, which a global
    map only gives after the network has learned to find the position plane. Cells outside the grid
    read as obstacles. The position plane is dropped (the robot is always at the centre); the energy
    plane, when the env has one, is filled with the battery level everywhere. The frontier plane
    (``observation_mode="frontier"``) is shown relative to the robot: ``(d(robot) - d(cell)) / radius`` in
    ``[-1, 1]``, how many steps closer to the nearest uncovered cell a cell is, which a network reads far more
    easily than the small differences of ``1 / (1 + d)`` far from the work left. ``radius = N - 1`` keeps the
    whole field in view wherever the robot stands.

    :param env: An :class:`EnergyCoverageEnv` (possibly wrapped) with its channels-first planes.
    :param radius: Cells seen in each direction from the robot.
    """

    #: Plane indices of the env's observation (:mod:`sb3_ecpp.envs.world`).
    OBSTACLES, POSITION, ENERGY, FRONTIER = world.OBSTACLES, world.ROBOT, world.ENERGY, world.FRONTIER

    def __init__(self, env: gym.Env, radius: int = 4) -> None:
        super().__init__(env)
        if radius < 1:
            raise ValueError(f"radius must be >= 1, got {radius}")
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 3 or space.shape[0] < 4:
            raise ValueError(f"EgocentricView needs the env's (C, N, N) planes, got {space}")
        self.radius = int(radius)
        n_channels = space.shape[0]
        self._kept = [c for c in range(n_channels) if c != self.POSITION]
        self._has_energy = n_channels > self.ENERGY
        self._has_frontier = n_channels > self.FRONTIER
        side = 2 * self.radius + 1
        low = np.zeros((len(self._kept), side, side), dtype=np.float32)
        if self._has_frontier:
            low[self._kept.index(self.FRONTIER)] = -1.0
        self.observation_space = spaces.Box(low, np.ones_like(low), dtype=np.float32)
        self._padded: Optional[np.ndarray] = None

    def observation(self, observation: np.ndarray) -> np.ndarray:
        r = self.radius
        planes = observation[self._kept]
        n_channels, n_rows, n_cols = planes.shape
        if self._padded is None or self._padded.shape[1:] != (n_rows + 2 * r, n_cols + 2 * r):
            self._padded = np.zeros((n_channels, n_rows + 2 * r, n_cols + 2 * r), dtype=np.float32)
        padded = self._padded
        padded.fill(0.0)
        padded[0].fill(1.0)  # outside the grid is an obstacle
        padded[:, r : r + n_rows, r : r + n_cols] = planes
        row, col = self.env.unwrapped.position  # type: ignore[attr-defined]
        view = padded[:, row : row + 2 * r + 1, col : col + 2 * r + 1].copy()
        if self._has_energy:
            energy_index = self._kept.index(self.ENERGY)
            view[energy_index].fill(observation[self.ENERGY, 0, 0])
        if self._has_frontier:
            plane = view[self._kept.index(self.FRONTIER)]
            free = plane > 0
            distance = np.zeros_like(plane)
            distance[free] = np.rint(1.0 / plane[free]) - 1.0  # undo the env's 1 / (1 + d)
            plane[:] = np.where(free, np.clip((distance[r, r] - distance) / r, -1.0, 1.0), 0.0)
        return view
