"""Replay buffers that also store the action masks of each transition's state and next state."""

from __future__ import annotations

from typing import Any, Dict, List, NamedTuple, Optional

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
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


def _init_masks(buffer: Any, action_space: spaces.Discrete) -> None:
    n_actions = int(action_space.n)
    buffer.action_masks = np.ones((buffer.buffer_size, buffer.n_envs, n_actions), dtype=bool)
    buffer.next_action_masks = np.ones((buffer.buffer_size, buffer.n_envs, n_actions), dtype=bool)


#: The key of ``infos[i]`` that carries transition ``i``'s masks into ``add``: ``(state's mask, next state's mask)``.
MASKS_INFO_KEY = "sb3_ecpp.action_masks"


def with_masks(infos: List[Dict[str, Any]], action_masks: np.ndarray, next_action_masks: np.ndarray) -> List[Dict[str, Any]]:
    """Copies of ``infos`` carrying each env's masks to a masked buffer's ``add`` (the env's own dicts untouched)."""
    return [{**info, MASKS_INFO_KEY: (action_masks[i], next_action_masks[i])} for i, info in enumerate(infos)]


def _store_masks(buffer: Any, infos: List[Dict[str, Any]]) -> None:
    """Write the masks ``infos`` carry (:func:`with_masks`) at the slot the coming ``add`` fills; all True without."""
    for i, info in enumerate(infos):
        masks = info.get(MASKS_INFO_KEY)
        if masks is None:
            buffer.action_masks[buffer.pos, i] = buffer.next_action_masks[buffer.pos, i] = True
        else:
            buffer.action_masks[buffer.pos, i], buffer.next_action_masks[buffer.pos, i] = masks


class _MasksFromInfos:
    """The masks of both masked buffers arrive with the transition, in SB3's own ``add(..., infos)``."""

    def add(self, obs, next_obs, action, reward, done, infos: List[Dict[str, Any]]) -> None:  # type: ignore[override]
        _store_masks(self, infos)
        super().add(obs, next_obs, action, reward, done, infos)


class MaskableDictReplayBufferSamples(NamedTuple):
    observations: Dict[str, th.Tensor]
    actions: th.Tensor
    next_observations: Dict[str, th.Tensor]
    dones: th.Tensor
    rewards: th.Tensor
    discounts: Optional[th.Tensor]
    action_masks: th.Tensor
    next_action_masks: th.Tensor


class MaskableDictReplayBuffer(_MasksFromInfos, DictReplayBuffer):
    """
    SB3's ``DictReplayBuffer`` (``Dict`` observations) with the action masks of each state and next state, handed
    over in ``infos`` as in :class:`MaskableReplayBuffer`; one-step returns.

    :param n_steps: must be 1 (n-step returns with masks need ``Box`` observations)
    :param gamma: unused with one-step returns (the algorithm discounts)
    """

    def __init__(self, buffer_size: int, observation_space: spaces.Dict, action_space: spaces.Discrete,
                 device: Any = "auto", n_envs: int = 1, optimize_memory_usage: bool = False,
                 handle_timeout_termination: bool = True, n_steps: int = 1, gamma: float = 0.99):
        if n_steps != 1:
            raise ValueError(f"n_steps={n_steps}: n-step returns with action masks need Box observations; "
                             "use n_steps=1 with Dict observations")
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"action masks need a Discrete action space, got {action_space}")
        super().__init__(buffer_size, observation_space, action_space, device, n_envs, optimize_memory_usage,
                         handle_timeout_termination)
        _init_masks(self, action_space)


    def _get_samples(self, batch_inds: np.ndarray,  # type: ignore[override]
                     env: Optional[VecNormalize] = None) -> MaskableDictReplayBufferSamples:
        env_inds = np.random.randint(0, self.n_envs, size=len(batch_inds))
        obs = self._normalize_obs({k: v[batch_inds, env_inds] for k, v in self.observations.items()}, env)
        next_obs = self._normalize_obs({k: v[batch_inds, env_inds] for k, v in self.next_observations.items()}, env)
        dones = self.dones[batch_inds, env_inds] * (1 - self.timeouts[batch_inds, env_inds])
        return MaskableDictReplayBufferSamples(
            observations={k: self.to_torch(v) for k, v in obs.items()},  # type: ignore[union-attr]
            actions=self.to_torch(self.actions[batch_inds, env_inds]),
            next_observations={k: self.to_torch(v) for k, v in next_obs.items()},  # type: ignore[union-attr]
            dones=self.to_torch(dones.reshape(-1, 1)),
            rewards=self.to_torch(self._normalize_reward(self.rewards[batch_inds, env_inds].reshape(-1, 1), env)),
            discounts=None,
            action_masks=th.as_tensor(self.action_masks[batch_inds, env_inds], device=self.device),
            next_action_masks=th.as_tensor(self.next_action_masks[batch_inds, env_inds], device=self.device),
        )


class MaskableReplayBuffer(_MasksFromInfos, ReplayBuffer):
    """
    Replay buffer for ``Discrete`` actions that keeps, per transition, the valid actions of the state and of
    the next state, with optional n-step returns.

    The masks arrive with each transition in SB3's own ``add(obs, next_obs, action, reward, done, infos)``: the
    algorithm puts them in copies of ``infos`` under :data:`MASKS_INFO_KEY` (:func:`with_masks`); a transition
    without them (a model that learns with ``use_masking=False`` for a while) stores every action as valid.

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

    Why not a subclass of SB3's ``NStepReplayBuffer`` (2.7+): its ``_get_samples`` draws the env index of each
    sample and finds where each n-step stretch ends inside the method and returns neither, so the masks of the same
    transitions (the state's at the sampled index, the next state's at the stretch's end) cannot be gathered after
    calling it; and it hands the stored arrays to ``to_torch`` as they are, so float16 storage would reach the
    networks as float16. The n-step rule here is the same as SB3's: a stretch stops after the first termination
    or truncation and never runs past the newest transition.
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
        _init_masks(self, action_space)
        if compress_observations and self.observations.dtype == np.float32:
            self.observations = self.observations.astype(np.float16)
            self.next_observations = self.next_observations.astype(np.float16)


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


MASKED_BUFFERS = (MaskableReplayBuffer, MaskableDictReplayBuffer)
