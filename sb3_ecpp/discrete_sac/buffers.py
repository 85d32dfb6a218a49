"""A replay buffer that also stores the action masks of each transition's state and next state."""

from __future__ import annotations

from typing import Any, Dict, List, NamedTuple, Optional

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.vec_env import VecNormalize


class MaskableReplayBufferSamples(NamedTuple):
    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: Optional[th.Tensor]
    action_masks: th.Tensor
    next_action_masks: th.Tensor


class MaskableReplayBuffer(ReplayBuffer):
    """
    Replay buffer for ``Discrete`` actions that keeps, per transition, the valid actions of the state and of
    the next state, with optional n-step returns.

    The algorithm hands the masks over with :meth:`set_masks` right before SB3 calls :meth:`add`
    (the base ``add`` signature has no place for them); an :meth:`add` without them (a model that learns with
    ``use_masking=False`` for a while) stores every action as valid.

    :param buffer_size: Max number of transitions per env
    :param observation_space: Observation space
    :param action_space: ``Discrete`` action space
    :param device: PyTorch device
    :param n_envs: Number of parallel environments
    :param optimize_memory_usage: Not supported
    :param handle_timeout_termination: Treat truncation as non-terminal (bootstrap from the next state)
    :param n_steps: Steps of reward summed into each return (1: one-step TD)
    :param gamma: Discount used for the n-step returns
    :param compress_observations: store float32 observations as float16 (half the memory; exact for 0/1 planes,
        about 3 significant digits for the energy plane); samples come back as float32
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        device: Any = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        n_steps: int = 1,
        gamma: float = 0.99,
        compress_observations: bool = False,
    ):
        if optimize_memory_usage:
            raise NotImplementedError("MaskableReplayBuffer does not support optimize_memory_usage=True")
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"action masks need a Discrete action space, got {action_space}")
        super().__init__(buffer_size, observation_space, action_space, device, n_envs, False, handle_timeout_termination)
        self.n_steps = n_steps
        self.gamma = gamma
        self.compress_observations = compress_observations
        if compress_observations and self.observations.dtype == np.float32:
            self.observations = self.observations.astype(np.float16)
            self.next_observations = self.next_observations.astype(np.float16)
        n_actions = int(action_space.n)
        self.action_masks = np.ones((self.buffer_size, self.n_envs, n_actions), dtype=bool)
        self.next_action_masks = np.ones((self.buffer_size, self.n_envs, n_actions), dtype=bool)
        self._pending_masks: Optional[tuple] = None

    def set_masks(self, action_masks: np.ndarray, next_action_masks: np.ndarray) -> None:
        """Masks of the next :meth:`add`: (n_envs, n_actions) for the states and for the next states."""
        self._pending_masks = (action_masks, next_action_masks)

    def add(self, obs, next_obs, action, reward, done, infos: List[Dict[str, Any]]) -> None:  # type: ignore[override]
        if self._pending_masks is None:  # no masks given: every action counts as valid
            self.action_masks[self.pos] = self.next_action_masks[self.pos] = True
        else:
            self.action_masks[self.pos], self.next_action_masks[self.pos] = self._pending_masks
        self._pending_masks = None
        super().add(obs, next_obs, action, reward, done, infos)

    @staticmethod
    def _float(array: np.ndarray) -> np.ndarray:
        return array.astype(np.float32) if array.dtype == np.float16 else array

    def _get_samples(self, batch_inds: np.ndarray, env: Optional[VecNormalize] = None) -> MaskableReplayBufferSamples:
        env_inds = np.random.randint(0, self.n_envs, size=len(batch_inds))
        # Follow each transition for up to n_steps, stopping after the first done or timeout, and never past
        # the newest transition (index pos - 1), which is where the stored history ends.
        offsets = np.arange(self.n_steps)
        steps = (batch_inds[:, None] + offsets) % self.buffer_size  # (batch, n_steps)
        ends = self.dones[steps, env_inds[:, None]].astype(bool) | self.timeouts[steps, env_inds[:, None]].astype(bool)
        ends |= steps == (self.pos - 1) % self.buffer_size
        last = np.where(ends.any(axis=1), ends.argmax(axis=1), self.n_steps - 1)  # (batch,)
        used = offsets[None, :] <= last[:, None]
        rewards = self._normalize_reward(self.rewards[steps, env_inds[:, None]], env)
        returns = (rewards * (self.gamma ** offsets)[None, :] * used).sum(axis=1, keepdims=True)
        last_inds = steps[np.arange(len(batch_inds)), last]
        dones = self.dones[last_inds, env_inds] * (1 - self.timeouts[last_inds, env_inds])
        discounts = self.gamma ** (last + 1).astype(np.float32)
        return MaskableReplayBufferSamples(
            observations=self.to_torch(self._normalize_obs(self._float(self.observations[batch_inds, env_inds]), env)),
            actions=self.to_torch(self.actions[batch_inds, env_inds]),
            next_observations=self.to_torch(
                self._normalize_obs(self._float(self.next_observations[last_inds, env_inds]), env)
            ),
            dones=self.to_torch(dones.reshape(-1, 1)),
            rewards=self.to_torch(returns.astype(np.float32)),
            discounts=self.to_torch(discounts.reshape(-1, 1)),
            action_masks=th.as_tensor(self.action_masks[batch_inds, env_inds], device=self.device),
            next_action_masks=th.as_tensor(self.next_action_masks[last_inds, env_inds], device=self.device),
        )
