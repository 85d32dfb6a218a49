"""Networks of DiscreteSAC: a categorical actor, critics with one Q-value per action, and the policy."""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple, Type, Union

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, BasePolicy
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
    create_mlp,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn


#: Logit given to masked-out actions: their probability underflows to exactly 0 without producing NaNs.
MASKED_LOGIT = -1e8


def masked_categorical(logits: th.Tensor, action_masks: Optional[th.Tensor] = None) -> Tuple[th.Tensor, th.Tensor]:
    """
    Probabilities and log-probabilities of a categorical over the valid actions.

    :param logits: (batch, n_actions)
    :param action_masks: Optional boolean (batch, n_actions), True where the action is allowed.
    :return: ``probs`` and ``log_probs``, both (batch, n_actions); masked actions have probability 0 and a
        log-probability of 0, so that ``probs * log_probs`` and ``probs * Q`` vanish there.
    """
    if action_masks is not None:
        logits = th.where(action_masks, logits, th.full_like(logits, MASKED_LOGIT))
    log_probs = th.log_softmax(logits, dim=1)
    probs = log_probs.exp()
    if action_masks is not None:
        log_probs = th.where(action_masks, log_probs, th.zeros_like(log_probs))
    return probs, log_probs


class DiscreteActor(BasePolicy):
    """
    Categorical actor: features extractor, MLP, one logit per action.

    :param observation_space: Observation space
    :param action_space: ``Discrete`` action space
    :param net_arch: Hidden layer sizes
    :param features_extractor: Network that turns observations into features
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to divide images by 255
    """

    action_space: spaces.Discrete

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        net_arch: List[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: Type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
            squash_output=False,
        )
        self.net_arch = net_arch
        self.features_dim = features_dim
        self.activation_fn = activation_fn
        self.logits_net = nn.Sequential(*create_mlp(features_dim, int(action_space.n), net_arch, activation_fn))

    def _get_constructor_parameters(self) -> Dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                features_dim=self.features_dim,
                activation_fn=self.activation_fn,
                features_extractor=self.features_extractor,
            )
        )
        return data

    def logits(self, obs: PyTorchObs) -> th.Tensor:
        return self.logits_net(self.extract_features(obs, self.features_extractor))

    def action_probs(
        self, obs: PyTorchObs, action_masks: Optional[th.Tensor] = None
    ) -> Tuple[th.Tensor, th.Tensor]:
        """``(probs, log_probs)`` of every action, (batch, n_actions), restricted to ``action_masks``."""
        return masked_categorical(self.logits(obs), action_masks)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic)

    def _predict(
        self, observation: PyTorchObs, deterministic: bool = False, action_masks: Optional[th.Tensor] = None
    ) -> th.Tensor:
        probs, _ = self.action_probs(observation, action_masks)
        if deterministic:
            return probs.argmax(dim=1)  # per sample
        return th.multinomial(probs, num_samples=1).squeeze(1)


class DiscreteCritic(BaseModel):
    """
    ``n_critics`` Q-networks, each mapping features to one Q-value per action.

    :param observation_space: Observation space
    :param action_space: ``Discrete`` action space
    :param net_arch: Hidden layer sizes of each Q-network
    :param features_extractor: Network that turns observations into features
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to divide images by 255
    :param n_critics: Number of Q-networks (2 for clipped double-Q)
    :param share_features_extractor: Whether the features extractor is the actor's (then the critic
        loss does not train it, as in SB3's SAC)
    :param layer_norm: a ``nn.LayerNorm`` after each hidden linear layer of each Q-network, before its activation
        (SB3's ``create_mlp(post_linear_modules=...)``): it bounds what the last layer sees, which keeps the
        Q-values from running away (Ball et al. 2023, "Efficient Online Reinforcement Learning with Offline Data")
    """

    action_space: spaces.Discrete

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        net_arch: List[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: Type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        layer_norm: bool = False,
    ):
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        self.q_networks: List[nn.Module] = []
        for idx in range(n_critics):
            q_net = nn.Sequential(*create_mlp(features_dim, int(action_space.n), net_arch, activation_fn,
                                              post_linear_modules=[nn.LayerNorm] if layer_norm else None))
            self.add_module(f"qf{idx}", q_net)
            self.q_networks.append(q_net)

    def forward(self, obs: PyTorchObs) -> Tuple[th.Tensor, ...]:
        """One (batch, n_actions) tensor of Q-values per critic."""
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return tuple(q_net(features) for q_net in self.q_networks)


class DiscreteSACPolicy(BasePolicy):
    """
    Policy class (actor and critics) for DiscreteSAC.

    :param observation_space: Observation space
    :param action_space: ``Discrete`` action space
    :param lr_schedule: Learning rate schedule of the actor (the algorithm sets the critic's own)
    :param net_arch: Hidden layers, a list (shared by actor and critics) or
        ``dict(pi=[...], qf=[...])``
    :param activation_fn: Activation function
    :param features_extractor_class: Features extractor to use
    :param features_extractor_kwargs: Keyword arguments to pass to the features extractor
    :param normalize_images: Whether to divide images by 255
    :param optimizer_class: The optimizer to use, ``th.optim.Adam`` by default
    :param optimizer_kwargs: Additional keyword arguments, excluding the learning rate, to pass to the optimizer
    :param n_critics: Number of critic networks
    :param share_features_extractor: Whether actor and critics share one features extractor
    :param critic_layer_norm: a layer norm after each hidden layer of the critics (not the actor's), which keeps
        their Q-values from running away; default False (today's networks)
    """

    actor: DiscreteActor
    critic: DiscreteCritic
    critic_target: DiscreteCritic
    action_space: spaces.Discrete

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: Optional[Union[List[int], Dict[str, List[int]]]] = None,
        activation_fn: Type[nn.Module] = nn.ReLU,
        features_extractor_class: Type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: Optional[Dict[str, Any]] = None,
        normalize_images: bool = True,
        optimizer_class: Type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: Optional[Dict[str, Any]] = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
    ):
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"DiscreteSAC needs a Discrete action space, got {action_space}")
        super().__init__(
            observation_space,
            action_space,
            features_extractor_class,
            features_extractor_kwargs,
            optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs,
            squash_output=False,
            normalize_images=normalize_images,
        )
        if net_arch is None:
            net_arch = [256, 256]
        if isinstance(net_arch, dict):
            actor_arch, critic_arch = net_arch.get("pi", []), net_arch.get("qf", [])
        else:
            actor_arch, critic_arch = net_arch, net_arch
        self.net_arch = net_arch
        self.activation_fn = activation_fn
        self.n_critics = n_critics
        self.share_features_extractor = share_features_extractor
        self.critic_layer_norm = bool(critic_layer_norm)
        self.net_args = {
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "activation_fn": self.activation_fn,
            "normalize_images": normalize_images,
        }
        self.actor_kwargs = {**self.net_args, "net_arch": actor_arch}
        self.critic_kwargs = {**self.net_args, "net_arch": critic_arch, "n_critics": n_critics,
                              "share_features_extractor": share_features_extractor,
                              "layer_norm": self.critic_layer_norm}
        self._build(lr_schedule)

    def _build(self, lr_schedule: Schedule) -> None:
        self.actor = self.make_actor()
        self.actor.optimizer = self.optimizer_class(self.actor.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)
        if self.share_features_extractor:
            self.critic = self.make_critic(features_extractor=self.actor.features_extractor)
            critic_parameters = [p for name, p in self.critic.named_parameters() if "features_extractor" not in name]
        else:
            self.critic = self.make_critic(features_extractor=None)
            critic_parameters = list(self.critic.parameters())
        # The target never shares the features extractor: it has a frozen copy of everything.
        self.critic_target = self.make_critic(features_extractor=None)
        self.critic_target.load_state_dict(self.critic.state_dict())
        self.critic.optimizer = self.optimizer_class(critic_parameters, lr=lr_schedule(1), **self.optimizer_kwargs)
        self.critic_target.set_training_mode(False)

    def _get_constructor_parameters(self) -> Dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            dict(
                net_arch=self.net_arch,
                activation_fn=self.net_args["activation_fn"],
                lr_schedule=self._dummy_schedule,  # dummy lr schedule, not needed for loading policy alone
                optimizer_class=self.optimizer_class,
                optimizer_kwargs=self.optimizer_kwargs,
                features_extractor_class=self.features_extractor_class,
                features_extractor_kwargs=self.features_extractor_kwargs,
                n_critics=self.n_critics,
                share_features_extractor=self.share_features_extractor,
                critic_layer_norm=self.critic_layer_norm,
            )
        )
        return data

    def make_actor(self, features_extractor: Optional[BaseFeaturesExtractor] = None) -> DiscreteActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return DiscreteActor(**actor_kwargs).to(self.device)

    def make_critic(self, features_extractor: Optional[BaseFeaturesExtractor] = None) -> DiscreteCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return DiscreteCritic(**critic_kwargs).to(self.device)

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(
        self, observation: PyTorchObs, deterministic: bool = False, action_masks: Optional[th.Tensor] = None
    ) -> th.Tensor:
        return self.actor._predict(observation, deterministic, action_masks)

    def predict(
        self,
        observation: Union[np.ndarray, Dict[str, np.ndarray]],
        state: Optional[Tuple[np.ndarray, ...]] = None,
        episode_start: Optional[np.ndarray] = None,
        deterministic: bool = False,
        action_masks: Optional[np.ndarray] = None,
    ) -> Tuple[np.ndarray, Optional[Tuple[np.ndarray, ...]]]:
        """
        Get the policy action from an observation, as SB3's ``predict``, optionally restricted to valid actions.

        :param observation: the input observation (single or batched)
        :param state: unused (no recurrent state)
        :param episode_start: unused
        :param deterministic: take the most probable action instead of sampling
        :param action_masks: boolean array (n_actions,) or (n_envs, n_actions), True where allowed
        :return: the actions and ``None``
        """
        if isinstance(observation, tuple) and len(observation) == 2 and isinstance(observation[1], dict):
            raise ValueError(
                "You have passed a tuple (observation, info) to predict() instead of a Numpy array or a Dict. You "
                "are probably mixing Gym API with SB3 VecEnv API: `obs, info = env.reset()` (Gym) vs "
                "`obs = vec_env.reset()` (SB3 VecEnv). Pass the observation: model.predict(obs)"
            )
        self.set_training_mode(False)
        obs_tensor, vectorized_env = self.obs_to_tensor(observation)
        for tensor in (obs_tensor.values() if isinstance(obs_tensor, dict) else [obs_tensor]):
            if not th.isfinite(tensor).all():
                raise ValueError("predict() got an observation with NaN or infinite values")
        masks = None
        if action_masks is not None:
            n_actions = int(self.action_space.n)
            array = np.asarray(action_masks, dtype=bool)
            if array.size % n_actions or array.shape[-1] != n_actions:
                raise ValueError(f"action_masks must have shape (n_actions,) or (n_envs, n_actions) with "
                                 f"n_actions = {n_actions}, got {array.shape}")
            if not array.reshape(-1, n_actions).any(axis=1).all():
                raise ValueError("action_masks allow no action for some observation: every mask needs a True entry")
            masks = th.as_tensor(array, device=self.device).reshape(-1, n_actions)
        with th.no_grad():
            actions = self._predict(obs_tensor, deterministic=deterministic, action_masks=masks)
        actions = actions.cpu().numpy().reshape((-1, *self.action_space.shape))
        if not vectorized_env:
            actions = actions.squeeze(axis=0)
        return actions, state

    def set_training_mode(self, mode: bool) -> None:
        self.actor.set_training_mode(mode)
        self.critic.set_training_mode(mode)
        self.training = mode


MlpPolicy = DiscreteSACPolicy


class CnnPolicy(DiscreteSACPolicy):
    """
    DiscreteSAC policy for images, as SB3's ``CnnPolicy``: :class:`~stable_baselines3.common.torch_layers.NatureCNN`
    (images of at least 36x36) with pixels divided by 255. For coverage grids use ``CoveragePolicy``
    (:mod:`sb3_ecpp.extractors`).
    See :class:`DiscreteSACPolicy` for the parameters.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: Optional[Union[List[int], Dict[str, List[int]]]] = None,
        activation_fn: Type[nn.Module] = nn.ReLU,
        features_extractor_class: Type[BaseFeaturesExtractor] = NatureCNN,
        features_extractor_kwargs: Optional[Dict[str, Any]] = None,
        normalize_images: bool = True,
        optimizer_class: Type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: Optional[Dict[str, Any]] = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
    ):
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class,
            features_extractor_kwargs, normalize_images, optimizer_class, optimizer_kwargs, n_critics,
            share_features_extractor, critic_layer_norm,
        )


class MultiInputPolicy(DiscreteSACPolicy):
    """DiscreteSAC policy for ``Dict`` observations (SB3's ``CombinedExtractor``). See :class:`DiscreteSACPolicy`."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Discrete,
        lr_schedule: Schedule,
        net_arch: Optional[Union[List[int], Dict[str, List[int]]]] = None,
        activation_fn: Type[nn.Module] = nn.ReLU,
        features_extractor_class: Type[BaseFeaturesExtractor] = CombinedExtractor,
        features_extractor_kwargs: Optional[Dict[str, Any]] = None,
        normalize_images: bool = True,
        optimizer_class: Type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: Optional[Dict[str, Any]] = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        critic_layer_norm: bool = False,
    ):
        super().__init__(
            observation_space, action_space, lr_schedule, net_arch, activation_fn, features_extractor_class,
            features_extractor_kwargs, normalize_images, optimizer_class, optimizer_kwargs, n_critics,
            share_features_extractor, critic_layer_norm,
        )
