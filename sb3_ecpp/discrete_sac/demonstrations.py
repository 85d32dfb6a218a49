"""The demonstrations DiscreteSAC can learn from: plain arrays, whoever recorded them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Dict, List, Union

import numpy as np


@dataclass
class Demonstrations:
    """
    Transitions of planner-driven episodes, as arrays with one row per step.

    ``next_observations`` of a finished episode's last step is its real final observation (no auto-reset);
    ``dones`` marks terminations, ``timeouts`` truncations. ``action_masks`` / ``next_action_masks`` are the
    env's valid actions before and after each step (all True after a termination, as in training).
    """

    observations: np.ndarray
    next_observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    dones: np.ndarray
    timeouts: np.ndarray
    action_masks: np.ndarray
    next_action_masks: np.ndarray
    #: the final ``info`` of every episode (coverage, path length, violations, ...)
    episodes: List[Dict[str, float]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.actions)

    def save(self, path: Union[str, Path]) -> None:
        """Write the arrays and episode summaries to one ``.npz`` file (read back with :meth:`load`)."""
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "episodes"}
        np.savez_compressed(path, episodes=np.array(json.dumps(self.episodes)), **arrays)

    @classmethod
    def load(cls, path: Union[str, Path]) -> "Demonstrations":
        """Read demonstrations written by :meth:`save`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {f.name: data[f.name] for f in fields(cls) if f.name != "episodes"}
                episodes = json.loads(str(data["episodes"]))
        except (OSError, KeyError, ValueError) as error:
            raise ValueError(f"{path}: not demonstrations written by Demonstrations.save ({error})") from None
        return cls(**arrays, episodes=episodes)


class DemonstrationRecorder:
    """Collects transitions one step at a time, whoever acts, and builds :class:`Demonstrations` from them."""

    _KEYS = ("obs", "next_obs", "action", "reward", "done", "timeout", "mask", "next_mask")

    def __init__(self) -> None:
        self._rows: Dict[str, List[np.ndarray]] = {key: [] for key in self._KEYS}
        self.episodes: List[Dict[str, float]] = []

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: int, reward: float, terminated: bool,
            truncated: bool, mask: np.ndarray, next_mask: np.ndarray) -> None:
        """One transition; ``next_mask`` is the next state's valid actions (all True after a termination)."""
        values = (obs, next_obs, action, reward, terminated or truncated, truncated and not terminated, mask,
                  next_mask)
        for key, value in zip(self._KEYS, values):
            self._rows[key].append(np.asarray(value))

    def end_episode(self, summary: Dict[str, float]) -> None:
        """Close an episode with what it achieved (kept in :attr:`Demonstrations.episodes`)."""
        self.episodes.append(dict(summary))

    def build(self) -> Demonstrations:
        rows = self._rows
        return Demonstrations(
            observations=np.stack(rows["obs"]).astype(np.float32),
            next_observations=np.stack(rows["next_obs"]).astype(np.float32),
            actions=np.array(rows["action"], dtype=np.int64),
            rewards=np.array(rows["reward"], dtype=np.float32),
            dones=np.array(rows["done"], dtype=bool),
            timeouts=np.array(rows["timeout"], dtype=bool),
            action_masks=np.stack(rows["mask"]).astype(bool),
            next_action_masks=np.stack(rows["next_mask"]).astype(bool),
            episodes=self.episodes,
        )
