"""How far the critics' estimates are from the returns the policy really collects: a callback for SB3's logger."""

from __future__ import annotations

from collections import deque
from typing import Any, Deque, Dict, List, Optional

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ecpp.discrete_sac.policies import masked_categorical


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = sum_k gamma^k r_{t+k}`` for every step of one episode (no bootstrap after its last step)."""
    returns = np.zeros(len(rewards), dtype=np.float64)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = float(rewards[t]) + gamma * running
        returns[t] = running
    return returns


class CriticBiasCallback(BaseCallback):
    """
    Compares, at the end of every training episode, the critics' estimate ``min_i Q_i(s_t, a_t)`` of the states and
    actions of that episode with the discounted soft return that followed them:
    ``G_t = sum_k gamma^k (r_{t+k} + alpha H(pi(.|s_{t+k+1})))``, the quantity soft Q-learning estimates, computed
    with the current temperature and policy. A critic whose bias grows while the returns do not is overestimating;
    one far below them, underestimating.

    A truncated episode's tail is unknown, so only the steps whose tail weight ``gamma^(T - t)`` is below
    ``max_tail_weight`` are compared; a terminated episode is compared at every step. Logged (means over the last
    ``window`` episodes): ``diagnostics/q_estimate``, ``diagnostics/mc_return``, ``diagnostics/q_bias`` (estimate -
    return) and ``diagnostics/q_bias_relative`` (bias / (mean |return| + 1)).

    Works with :class:`~sb3_ecpp.DiscreteSAC` (it reads ``model.critic``, ``model.actor``, the temperature and
    ``model.gamma``; with ``use_masking`` the masks of each step).

    :param window: episodes averaged in each logged value
    :param max_tail_weight: largest ``gamma^(T - t)`` of a truncated episode's step that is still compared
    :param verbose: verbosity
    """

    def __init__(self, window: int = 10, max_tail_weight: float = 0.05, verbose: int = 0):
        super().__init__(verbose)
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        if not 0.0 < max_tail_weight < 1.0:
            raise ValueError(f"max_tail_weight must lie in (0, 1), got {max_tail_weight}")
        self.window = int(window)
        self.max_tail_weight = float(max_tail_weight)
        self._traces: List[Dict[str, list]] = []
        self.history: Dict[str, Deque[float]] = {key: deque(maxlen=self.window)
                                                 for key in ("q_estimate", "mc_return", "q_bias")}

    def _init_callback(self) -> None:
        for attribute in ("critic", "actor"):
            if not hasattr(self.model, attribute):
                raise ValueError(f"CriticBiasCallback needs a model with an actor and critics (DiscreteSAC), "
                                 f"{type(self.model).__name__} has no {attribute!r}")
        self._traces = [dict(obs=[], actions=[], rewards=[], masks=[]) for _ in range(self.training_env.num_envs)]

    def _on_step(self) -> bool:
        last_obs = self.model._last_obs  # still the observation the actions were chosen on
        masks = getattr(self.model, "_last_action_masks", None) if getattr(self.model, "use_masking", False) else None
        actions = np.asarray(self.locals["actions"]).reshape(len(self._traces), -1)[:, 0]
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        for i, trace in enumerate(self._traces):
            trace["obs"].append({k: v[i] for k, v in last_obs.items()} if isinstance(last_obs, dict)
                                else np.array(last_obs[i]))
            trace["actions"].append(int(actions[i]))
            trace["rewards"].append(float(rewards[i]))
            trace["masks"].append(None if masks is None else np.array(masks[i], dtype=bool))
            if dones[i]:
                self._end_episode(trace, truncated=bool(infos[i].get("TimeLimit.truncated", False)))
                self._traces[i] = dict(obs=[], actions=[], rewards=[], masks=[])
        if self.history["q_bias"]:
            scale = float(np.mean(np.abs(self.history["mc_return"]))) + 1.0
            for key, values in self.history.items():
                self.logger.record(f"diagnostics/{key}", float(np.mean(values)))
            self.logger.record("diagnostics/q_bias_relative", float(np.mean(self.history["q_bias"])) / scale)
        return True

    def _temperature(self) -> float:
        log_ent_coef = getattr(self.model, "log_ent_coef", None)
        if log_ent_coef is not None:
            return float(th.exp(log_ent_coef.detach()).item())
        return float(getattr(self.model, "ent_coef_tensor", th.zeros(())).item())

    def _end_episode(self, trace: Dict[str, list], truncated: bool) -> None:
        n = len(trace["rewards"])
        if n == 0:
            return
        obs = self._batch(trace["obs"])
        masks: Optional[th.Tensor] = None
        if trace["masks"][0] is not None:
            masks = th.as_tensor(np.stack(trace["masks"]), device=self.model.device)
        gamma = float(self.model.gamma)
        with th.no_grad():
            q_all = th.min(th.stack(self.model.critic(obs)), dim=0).values
            actions = th.as_tensor(trace["actions"], device=self.model.device).reshape(-1, 1)
            q_taken = q_all.gather(1, actions).squeeze(1).cpu().numpy()
            probs, log_probs = masked_categorical(self.model.actor.logits(obs), masks)
            entropies = (-(probs * log_probs).sum(dim=1)).cpu().numpy()
        # the entropy bonus of s_{t+1} belongs to step t; the state after the last step is not known (0)
        critic_entropy = getattr(self.model, "critic_entropy", True)
        temperature = self._temperature() if critic_entropy else 0.0
        # "centred": the bonus less its mean (here over the episode, as the update takes it over a batch)
        next_entropies = entropies[1:] - (entropies.mean() if critic_entropy == "centred" else 0.0)
        bonus = temperature * np.append(next_entropies, 0.0)
        returns = discounted_returns(np.asarray(trace["rewards"]) + gamma * bonus, gamma)
        keep = np.ones(n, dtype=bool)
        if truncated:
            keep = gamma ** (n - np.arange(n)) <= self.max_tail_weight
        if not keep.any():
            return
        self.history["q_estimate"].append(float(q_taken[keep].mean()))
        self.history["mc_return"].append(float(returns[keep].mean()))
        self.history["q_bias"].append(float((q_taken[keep] - returns[keep]).mean()))

    def _batch(self, observations: List[Any]) -> Any:
        if isinstance(observations[0], dict):
            stacked: Any = {k: np.stack([o[k] for o in observations]) for k in observations[0]}
        else:
            stacked = np.stack(observations)
        tensor, _ = self.model.policy.obs_to_tensor(stacked)
        return tensor
