"""The demonstrations DiscreteSAC can learn from: plain arrays, whoever recorded them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List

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
