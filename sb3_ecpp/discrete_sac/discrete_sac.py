"""Soft Actor-Critic for discrete actions in SB3's off-policy framework."""

from __future__ import annotations

from typing import Any, ClassVar, Dict, List, Optional, Tuple, Type, TypeVar, Union

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import FloatSchedule, get_parameters_by_name, polyak_update
from torch.nn import functional as F

from sb3_ecpp.discrete_sac.buffers import MASKED_BUFFERS, MaskableDictReplayBuffer, MaskableReplayBuffer, with_masks
from sb3_ecpp.discrete_sac.demonstrations import Demonstrations
from sb3_ecpp.discrete_sac.policies import (CnnPolicy, DiscreteSACPolicy, MlpPolicy, MultiInputPolicy,
                                            masked_categorical)

SelfDiscreteSAC = TypeVar("SelfDiscreteSAC", bound="DiscreteSAC")

#: How :class:`DiscreteSAC` may draw actions while collecting experience (its ``exploration`` argument).
EXPLORATIONS = ("actor", "critics", "epsilon_greedy")

#: Keys the update logs under ``train/`` beside the losses, to show how it behaves: the critics' estimate of the
#: replayed actions and their target (over- or underestimation that feeds itself shows as a drift of both), the
#: gap between the twin critics, the entropy target, the gradient norms before clipping, the probability the
#: actor puts on actions the masks forbid (with masks), and the replayed reward beside the entropy bonus the
#: critics' target adds per step (``alpha * H(s')``; 0 with ``critic_entropy=False``). With ``munchausen_coef``
#: the update logs ``train/munchausen_term`` too, the mean of what that term adds to the target.
DIAGNOSTIC_KEYS = ("q_values", "target_q_values", "critic_disagreement", "target_entropy", "critic_grad_norm",
                   "actor_grad_norm", "masked_action_prob", "reward", "entropy_bonus")


def soft_state_value(probs: th.Tensor, log_probs: th.Tensor, q_values: th.Tensor, ent_coef: th.Tensor) -> th.Tensor:
    """
    Exact soft value ``V(s) = sum_a pi(a|s) * (Q(s, a) - alpha * log pi(a|s))``.

    :param probs: (batch, n_actions)
    :param log_probs: (batch, n_actions), 0 where an action is masked
    :param q_values: (batch, n_actions)
    :param ent_coef: the temperature alpha (scalar tensor)
    :return: (batch, 1)
    """
    return (probs * (q_values - ent_coef * log_probs)).sum(dim=1, keepdim=True)


def soft_td_target(
    rewards: th.Tensor, dones: th.Tensor, discounts: Union[th.Tensor, float], next_value: th.Tensor
) -> th.Tensor:
    """Soft (n-step) TD target ``y = r + (1 - done) * gamma^n * V(s')``, all (batch, 1)."""
    return rewards + (1 - dones) * discounts * next_value


def entropy(probs: th.Tensor, log_probs: th.Tensor) -> th.Tensor:
    """Entropy of each row, (batch, 1); masked actions (probability 0, log-probability 0) add nothing."""
    return -(probs * log_probs).sum(dim=1, keepdim=True)


def check_settings(**settings: Any) -> None:
    """
    Refuse settings outside their range, naming them (what the constructor checks before building anything).

    :raises ValueError: ``"<name> must ..., got <value>"``
    """
    ranges = {"gamma": (0.0, 1.0, "a discount in (0, 1]"), "tau": (0.0, 1.0, "in (0, 1]")}
    for name, (low, high, what) in ranges.items():
        if name in settings and not low < settings[name] <= high:
            raise ValueError(f"{name} must be {what}, got {settings[name]!r}")
    for name, low in (("batch_size", 1), ("buffer_size", 1), ("learning_starts", 0), ("n_steps", 1),
                      ("target_update_interval", 1)):
        value = settings.get(name)
        if value is not None and (isinstance(value, bool) or int(value) != value or value < low):
            raise ValueError(f"{name} must be a whole number >= {low}, got {value!r}")
    for name in ("learning_rate", "critic_learning_rate", "ent_coef_learning_rate"):
        value = settings.get(name)
        if value is not None and not callable(value) and not value > 0:
            raise ValueError(f"{name} must be > 0 (or a schedule), got {value!r}")
    if "target_entropy_ratio" in settings:
        ratio = settings["target_entropy_ratio"]
        ratios = [ratio(p) for p in (1.0, 0.5, 0.0)] if callable(ratio) else [ratio]
        if not all(isinstance(r, (int, float)) and 0.0 < r <= 1.0 for r in ratios):
            raise ValueError(f"target_entropy_ratio must lie in (0, 1] (a schedule: at every progress), got "
                             f"{ratio!r}" + (f" giving {ratios}" if callable(ratio) else ""))


class DiscreteSAC(OffPolicyAlgorithm):
    """
    Soft Actor-Critic for discrete action spaces (DiscreteSAC).

    Paper: Christodoulou, *Soft Actor-Critic for Discrete Action Settings* (2019), https://arxiv.org/abs/1910.07207
    on top of Haarnoja et al., *Soft Actor-Critic Algorithms and Applications* (2018), https://arxiv.org/abs/1812.05905

    The actor is a categorical distribution, the ``n_critics`` critics output one Q-value per action, and the
    soft target, the actor loss and the temperature loss use the exact expectation over actions rather than
    a sampled action. With ``use_masking=True`` the env's ``action_masks()`` restrict the policy, its
    entropy, the entropy target and the soft target to the valid actions.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy (SB3's NatureCNN), MultiInputPolicy, or
        CoveragePolicy, the paper's extractor for coverage grids, registered by :mod:`sb3_ecpp.extractors`)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param learning_rate: learning rate of the actor, a constant or a function of the remaining progress
        (from 1 to 0)
    :param critic_learning_rate: learning rate of the critics (constant or schedule); default: ``learning_rate``
    :param ent_coef_learning_rate: learning rate of the temperature (constant or schedule); default: ``learning_rate``
    :param buffer_size: size of the replay buffer
    :param learning_starts: how many steps of the model to collect transitions for before learning starts
    :param batch_size: Minibatch size for each gradient update
    :param tau: the soft update coefficient ("Polyak update", between 0 and 1)
    :param gamma: the discount factor
    :param train_freq: Update the model every ``train_freq`` steps. Alternatively pass a tuple of frequency and
        unit like ``(5, "step")`` or ``(2, "episode")``.
    :param gradient_steps: How many gradient steps to do after each rollout (-1: as many as env steps)
    :param n_steps: When n_steps > 1, uses n-step returns (with SB3's ``NStepReplayBuffer``, or ours with masks)
    :param replay_buffer_class: Replay buffer class to use (default: chosen from the observation space,
        ``n_steps`` and ``use_masking``)
    :param replay_buffer_kwargs: Keyword arguments to pass to the replay buffer on creation
    :param optimize_memory_usage: Enable a memory efficient variant of the replay buffer
        at a cost of more complexity (not with masks or n-step returns)
    :param ent_coef: Entropy regularization coefficient (the temperature alpha). ``"auto"`` learns it,
        ``"auto_0.1"`` learns it starting from 0.1, a float fixes it.
    :param target_update_interval: update the target networks every ``target_update_interval`` gradient steps
        (counted across calls to ``train()``)
    :param target_entropy: target entropy when learning ``ent_coef``; ``"auto"`` is
        ``target_entropy_ratio * log(n valid actions)``
    :param target_entropy_ratio: fraction of the maximum entropy used by ``target_entropy="auto"`` (0.1 suits
        tasks where one action is right; tasks that need exploring, such as LunarLander, want about 0.5: see
        ``docs/discrete_sac.md``), or a schedule of the
        remaining progress (1 -> 0) like SB3's learning rates: ``LinearSchedule(0.9, 0.1, 0.2)`` from
        ``stable_baselines3.common.utils`` explores widely first and settles by 20 % of training, as DQN's
        epsilon does
    :param max_ent_coef: upper bound of the learned temperature. Once the actor's probabilities saturate (a
        policy that is deterministic to float precision gets no entropy gradient), the temperature loss raises
        alpha without end until ``exp(log alpha)`` overflows and the targets turn to NaN; the bound stops that
        and does not bind while the policy can follow its entropy target
    :param min_ent_coef: lower bound of the learned temperature (0: none). While the actor's entropy stays above
        its target (an actor that cannot follow its critics) the temperature loss lowers alpha without end, and
        once the entropy falls below the target, ``log alpha`` must climb back as far before the bonus acts again
    :param critic_entropy: whether the critics' target includes the entropy bonus (the soft value
        ``E_pi[Q - alpha log pi]``, as in SAC); False: ``E_pi[Q]``, the entropy acting on the actor alone (the
        decoupled variant studied for Atari in "Dissecting Discrete Soft Actor-Critic", 2025); ``"centred"``: the
        bonus less its mean over the batch, ``alpha * (H(s') - mean H)``, so the critics keep the preference for
        states with more options open but the bonus adds no reward per step on average, and an episode that goes on
        is not worth more than one that reaches its goal (reward centring applied to the entropy reward)
    :param target_q: how the target critics' estimates are combined: ``"min"`` (clipped double Q, as in SAC) or
        ``"mean"`` (their average: less underestimation, as in "Revisiting Discrete Soft Actor-Critic", 2022)
    :param exploration: how actions are drawn while collecting experience (after ``learning_starts``):
        ``"actor"`` (SAC: sampled from the actor) or ``"critics"`` (sampled from the critics' own Boltzmann policy
        ``softmax(min_k Q_k(s, .) / alpha)`` at the current temperature, the policy the actor is trained towards).
        Where the critics' action values differ by little (a reward of -1 per step until a goal no one has reached
        yet) the actor stays near uniform even at a temperature near 0, while acting on the critics keeps the
        same action over many steps, as DQN's greedy policy does; or ``"epsilon_greedy"`` (DQN's exploration: the
        critics' greedy action ``argmax min_k Q_k(s, .)``, a uniformly drawn valid action with probability epsilon,
        which falls linearly from ``exploration_initial_eps`` to ``exploration_final_eps`` over the first
        ``exploration_fraction`` of training). A greedy policy keeps one action as long as its values rank it first,
        and the values of what was tried fall below those of what was not while every reward is negative: DQN's way
        through MountainCar. ``predict`` always uses the actor
    :param exploration_fraction: with ``exploration="epsilon_greedy"``: the fraction of the training over which
        epsilon falls (of each ``learn`` call's ``total_timesteps``, as in DQN)
    :param exploration_initial_eps: with ``exploration="epsilon_greedy"``: epsilon at the start
    :param exploration_final_eps: with ``exploration="epsilon_greedy"``: epsilon from ``exploration_fraction`` on
    :param munchausen_coef: weight of the Munchausen term (Vieillard et al., "Munchausen Reinforcement Learning",
        2020; 0: none): the critics' target adds ``munchausen_coef * max(alpha * log pi(a|s), munchausen_clip)`` for
        the replayed action ``a``, the actor's own log-probability of what it did. It keeps the new policy near the
        previous one (an implicit KL penalty, so one bad batch cannot undo what was learned) and widens the gaps
        between the critics' action values, which the actor follows. With ``n_steps > 1`` it is added for the first
        action of the n-step stretch only. 0.9 is M-DQN's value
    :param munchausen_clip: lower clip of ``alpha * log pi(a|s)`` in the Munchausen term (< 0; M-DQN's -1): an
        action the policy all but excludes would otherwise give a target near minus infinity
    :param max_grad_norm: clip the gradient norm of every network to this value (None: no clipping)
    :param bc_coef: weight of a behaviour-cloning term ``-log pi(a_demo | s_demo)`` added to the actor loss, on a
        batch of the demonstrations given to :meth:`add_demonstrations` (0: none)
    :param actor_learning_starts: how many steps of the model (counted as ``learning_starts`` is) before the actor
        and the temperature learn; until then the updates train the critics alone, on the policy as it is (a
        critic warm-up). For a policy that starts from demonstrations (:meth:`pretrain_actor`): untrained critics
        would otherwise pull it away from what it was taught before they can tell better from worse (0: none)
    :param stats_window_size: Window size for the rollout logging, specifying the number of episodes to average
        the reported success rate, mean episode length, and mean reward over
    :param tensorboard_log: the log location for tensorboard (if None, no logging)
    :param policy_kwargs: additional arguments to be passed to the policy on creation (``net_arch``,
        ``n_critics``, ``share_features_extractor``, ``features_extractor_class``, ...)
    :param verbose: Verbosity level: 0 for no output, 1 for info messages, 2 for debug messages
    :param seed: Seed for the pseudo random generators
    :param device: Device (cpu, cuda, ...) on which the code should be run.
        Setting it to auto, the code will be run on the GPU if possible.
    :param _init_setup_model: Whether or not to build the network at the creation of the instance
    """

    policy_aliases: ClassVar[Dict[str, Type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: DiscreteSACPolicy
    action_space: spaces.Discrete

    def _get_policy_from_name(self, policy_name: str) -> Type[BasePolicy]:
        if policy_name not in self.policy_aliases:
            raise ValueError(f"Policy {policy_name} unknown: DiscreteSAC knows {sorted(self.policy_aliases)} "
                             f"(a package adds its own on import: CoveragePolicy comes with `import sb3_ecpp`)")
        return self.policy_aliases[policy_name]

    def __init__(
        self,
        policy: Union[str, Type[DiscreteSACPolicy]],
        env: Union[GymEnv, str],
        learning_rate: Union[float, Schedule] = 3e-4,
        critic_learning_rate: Optional[Union[float, Schedule]] = None,
        ent_coef_learning_rate: Optional[Union[float, Schedule]] = None,
        buffer_size: int = 50_000,
        learning_starts: int = 100,
        batch_size: int = 64,
        tau: float = 0.005,
        gamma: float = 0.98,
        train_freq: Union[int, Tuple[int, str]] = 1,
        gradient_steps: int = 1,
        n_steps: int = 1,
        replay_buffer_class: Optional[Type[ReplayBuffer]] = None,
        replay_buffer_kwargs: Optional[Dict[str, Any]] = None,
        optimize_memory_usage: bool = False,
        ent_coef: Union[str, float] = "auto",
        target_update_interval: int = 1,
        target_entropy: Union[str, float] = "auto",
        target_entropy_ratio: Union[float, Schedule] = 0.1,
        max_ent_coef: float = 1e3,
        min_ent_coef: float = 0.0,
        critic_entropy: Union[bool, str] = True,
        target_q: str = "min",
        exploration: str = "actor",
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        munchausen_coef: float = 0.0,
        munchausen_clip: float = -1.0,
        use_masking: bool = False,
        max_grad_norm: Optional[float] = None,
        bc_coef: float = 0.0,
        actor_learning_starts: int = 0,
        stats_window_size: int = 100,
        tensorboard_log: Optional[str] = None,
        policy_kwargs: Optional[Dict[str, Any]] = None,
        verbose: int = 0,
        seed: Optional[int] = None,
        device: Union[th.device, str] = "auto",
        _init_setup_model: bool = True,
    ):
        check_settings(gamma=gamma, tau=tau, batch_size=batch_size, buffer_size=buffer_size,
                       learning_starts=learning_starts, n_steps=n_steps, target_update_interval=target_update_interval,
                       learning_rate=learning_rate, critic_learning_rate=critic_learning_rate,
                       ent_coef_learning_rate=ent_coef_learning_rate, target_entropy_ratio=target_entropy_ratio)
        super().__init__(
            policy,
            env,
            learning_rate,
            buffer_size,
            learning_starts,
            batch_size,
            tau,
            gamma,
            train_freq,
            gradient_steps,
            action_noise=None,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            n_steps=n_steps,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device=device,
            seed=seed,
            sde_support=False,
            supported_action_spaces=(spaces.Discrete,),
            support_multi_env=True,
        )
        if not (np.isfinite(max_ent_coef) and max_ent_coef > 0):
            raise ValueError(f"max_ent_coef must be a finite number > 0, got {max_ent_coef}")
        if not (np.isfinite(min_ent_coef) and 0 <= min_ent_coef < max_ent_coef):
            raise ValueError(f"min_ent_coef must be >= 0 and below max_ent_coef ({max_ent_coef}), got {min_ent_coef}")
        if target_q not in ("min", "mean"):
            raise ValueError(f"target_q must be 'min' or 'mean', got {target_q!r}")
        # None: follow learning_rate, also when it is changed later (load(..., learning_rate=x), a new lr_schedule)
        self.critic_learning_rate = critic_learning_rate
        self.ent_coef_learning_rate = ent_coef_learning_rate
        self.ent_coef = ent_coef
        self.target_entropy = target_entropy
        self.target_entropy_ratio = target_entropy_ratio
        self.max_ent_coef = max_ent_coef
        self.min_ent_coef = min_ent_coef
        if critic_entropy not in (True, False, "centred"):
            raise ValueError(f"critic_entropy must be True, False or 'centred', got {critic_entropy!r}")
        self.critic_entropy = critic_entropy
        self.target_q = target_q
        if exploration not in EXPLORATIONS:
            raise ValueError(f"exploration must be one of {EXPLORATIONS}, got {exploration!r}")
        if not (0.0 <= exploration_fraction <= 1.0):
            raise ValueError(f"exploration_fraction must lie in [0, 1], got {exploration_fraction}")
        for name, eps in (("exploration_initial_eps", exploration_initial_eps),
                          ("exploration_final_eps", exploration_final_eps)):
            if not (0.0 <= eps <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {eps}")
        self.exploration = exploration
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.exploration_rate = exploration_initial_eps if exploration == "epsilon_greedy" else 0.0
        if not (np.isfinite(munchausen_coef) and 0 <= munchausen_coef <= 1):
            raise ValueError(f"munchausen_coef must lie in [0, 1], got {munchausen_coef}")
        if not (np.isfinite(munchausen_clip) and munchausen_clip < 0):
            raise ValueError(f"munchausen_clip must be a finite number < 0, got {munchausen_clip}")
        self.munchausen_coef = munchausen_coef
        self.munchausen_clip = munchausen_clip
        self.target_update_interval = target_update_interval
        self.use_masking = use_masking
        self.max_grad_norm = max_grad_norm
        if bc_coef < 0:
            raise ValueError(f"bc_coef must be >= 0, got {bc_coef}")
        start = int(getattr(getattr(self, "action_space", None), "start", 0))
        if start != 0:
            raise ValueError(f"DiscreteSAC needs a Discrete action space that starts at 0, this one starts at {start} "
                             f"(Discrete({self.action_space.n}, start={start})): wrap the env so that its actions are "
                             f"0 .. n - 1")
        if use_masking and replay_buffer_class is not None and not issubclass(replay_buffer_class, MASKED_BUFFERS):
            raise ValueError(f"use_masking=True needs a replay buffer that stores the action masks "
                             f"({', '.join(b.__name__ for b in MASKED_BUFFERS)}); {replay_buffer_class.__name__} "
                             f"stores none, so the update would run over every action")
        self.bc_coef = bc_coef
        if not (isinstance(actor_learning_starts, (int, np.integer)) and actor_learning_starts >= 0):
            raise ValueError(f"actor_learning_starts must be an integer >= 0, got {actor_learning_starts!r}")
        self.actor_learning_starts = int(actor_learning_starts)
        self.demonstrations: Optional[Demonstrations] = None
        self.log_ent_coef: Optional[th.Tensor] = None
        self.ent_coef_optimizer: Optional[th.optim.Adam] = None
        self._last_action_masks: Optional[np.ndarray] = None
        # gradient steps since the last target update, counted across train() calls and kept by save/load
        self._n_target_updates_due = 0
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        if self.use_masking and self.replay_buffer_class is None:
            dict_obs = isinstance(self.observation_space, spaces.Dict)
            self.replay_buffer_class = MaskableDictReplayBuffer if dict_obs else MaskableReplayBuffer
        if self.replay_buffer_class is not None and issubclass(self.replay_buffer_class, MASKED_BUFFERS):
            # our buffer computes the n-step returns, with the algorithm's n_steps and gamma
            self.replay_buffer_kwargs = {"n_steps": self.n_steps, "gamma": self.gamma, **self.replay_buffer_kwargs}
        # Our buffer computes n-step returns itself; hide n_steps from SB3, which would warn and ignore it
        n_steps = self.n_steps
        if self.replay_buffer_class is not None and issubclass(self.replay_buffer_class, MASKED_BUFFERS):
            self.n_steps = 1
        super()._setup_model()
        self.n_steps = n_steps
        self._create_aliases()
        self.critic.optimizer.param_groups[0]["lr"] = self.critic_lr_schedule(1)
        # Running mean and running var of batch norm layers are copied, not averaged
        self.batch_norm_stats = get_parameters_by_name(self.critic, ["running_"])
        self.batch_norm_stats_target = get_parameters_by_name(self.critic_target, ["running_"])

        n_actions = int(self.action_space.n)
        # "auto": computed per state from the number of valid actions (all of them without masks)
        self._fixed_target_entropy = None if self.target_entropy == "auto" else float(self.target_entropy)
        self._log_n_actions = float(np.log(n_actions))
        if isinstance(self.ent_coef, str) and self.ent_coef.startswith("auto"):
            init_value = 1.0
            if "_" in self.ent_coef:
                init_value = float(self.ent_coef.split("_")[1])
                if init_value <= 0.0:
                    raise ValueError(f"the initial value of ent_coef must be greater than 0, got {init_value}")
            self.log_ent_coef = th.log(th.ones(1, device=self.device) * init_value).requires_grad_(True)
            self.ent_coef_optimizer = th.optim.Adam([self.log_ent_coef], lr=self.ent_coef_lr_schedule(1))
        else:
            # A fixed temperature, kept as a tensor (saved, never optimised)
            self.ent_coef_tensor = th.tensor(float(self.ent_coef), device=self.device)

    def _create_aliases(self) -> None:
        self.actor = self.policy.actor
        self.critic = self.policy.critic
        self.critic_target = self.policy.critic_target

    # ------------------------------------------------------------------ learning rates
    @property
    def critic_lr_schedule(self) -> Schedule:
        """The critics' schedule: ``critic_learning_rate``, or the actor's ``lr_schedule`` when that is None."""
        return self.lr_schedule if self.critic_learning_rate is None else FloatSchedule(self.critic_learning_rate)

    @property
    def ent_coef_lr_schedule(self) -> Schedule:
        """The temperature's schedule: ``ent_coef_learning_rate``, or ``lr_schedule`` when that is None."""
        return self.lr_schedule if self.ent_coef_learning_rate is None else FloatSchedule(self.ent_coef_learning_rate)

    def _update_learning_rate(self, optimizers: Any) -> None:
        """Set each optimizer's learning rate from its own schedule at the current progress."""
        progress = self._current_progress_remaining
        pairs = [(self.actor.optimizer, self.lr_schedule), (self.critic.optimizer, self.critic_lr_schedule)]
        if self.ent_coef_optimizer is not None:
            pairs.append((self.ent_coef_optimizer, self.ent_coef_lr_schedule))
        for optimizer, schedule in pairs:
            for group in optimizer.param_groups:
                group["lr"] = schedule(progress)
        self.logger.record("train/learning_rate", self.lr_schedule(progress))
        self.logger.record("train/critic_learning_rate", self.critic_lr_schedule(progress))

    def _target_entropy(self, action_masks: Optional[th.Tensor], batch_size: int) -> th.Tensor:
        """(batch, 1) entropy targets: a fixed value, or the ratio of the log of the number of valid actions."""
        if self._fixed_target_entropy is not None:
            return th.full((batch_size, 1), self._fixed_target_entropy, device=self.device)
        ratio = self.current_target_entropy_ratio
        if action_masks is None:
            return th.full((batch_size, 1), ratio * self._log_n_actions, device=self.device)
        n_valid = action_masks.sum(dim=1, keepdim=True).clamp(min=1).float()
        return ratio * th.log(n_valid)

    @property
    def current_target_entropy_ratio(self) -> float:
        """``target_entropy_ratio`` now: the value, or the schedule at the current remaining progress."""
        ratio = self.target_entropy_ratio
        return float(ratio(self._current_progress_remaining) if callable(ratio) else ratio)

    def _next_state_value(self, next_observations: Any, next_masks: Optional[th.Tensor],
                          ent_coef: th.Tensor) -> Tuple[th.Tensor, th.Tensor]:
        """(batch, 1) value of the next states for the critics' target: the exact expectation over the next
        actions of the target critics' estimate (``target_q``), with the entropy bonus if ``critic_entropy``; and
        the (batch, 1) entropies of the policy there."""
        next_probs, next_log_probs = self.actor.action_probs(next_observations, next_masks)
        next_qs = th.stack(self.critic_target(next_observations))
        next_q = next_qs.mean(dim=0) if self.target_q == "mean" else th.min(next_qs, dim=0).values
        next_entropy = entropy(next_probs, next_log_probs)
        if self.critic_entropy == "centred":
            value = (next_probs * next_q).sum(dim=1, keepdim=True) + ent_coef * (next_entropy - next_entropy.mean())
        else:
            value = soft_state_value(next_probs, next_log_probs, next_q,
                                     ent_coef if self.critic_entropy else th.zeros_like(ent_coef))
        return value, next_entropy

    def _clip(self, parameters: Any) -> float:
        """Clip the gradient norm to ``max_grad_norm`` (if set); return the norm before clipping."""
        max_norm = float("inf") if self.max_grad_norm is None else self.max_grad_norm
        return float(th.nn.utils.clip_grad_norm_(parameters, max_norm))

    # ------------------------------------------------------------------ the update
    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        self.policy.set_training_mode(True)
        self._update_learning_rate(None)
        actor_losses, critic_losses, ent_coef_losses, ent_coefs, entropies, bc_losses = [], [], [], [], [], []
        # What the update does to itself, to see instability rather than guess it (docs/discrete_sac.md)
        diagnostics: Dict[str, List[float]] = {key: [] for key in DIAGNOSTIC_KEYS}
        # the critics' warm-up: the actor and the temperature wait (models saved before it: no warm-up)
        actor_learns = self.num_timesteps >= getattr(self, "actor_learning_starts", 0)

        for _ in range(gradient_steps):
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            masks = getattr(replay_data, "action_masks", None)
            next_masks = getattr(replay_data, "next_action_masks", None)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            logits = self.actor.logits(replay_data.observations)
            probs, log_probs = masked_categorical(logits, masks)
            policy_entropy = entropy(probs, log_probs)
            target = self._target_entropy(masks, batch_size)
            diagnostics["target_entropy"].append(target.mean().item())
            if masks is not None:
                # how much of the unmasked policy sits on actions the masks forbid (the masks hide it from the env)
                raw = th.softmax(logits.detach(), dim=1)
                diagnostics["masked_action_prob"].append((raw * (~masks.bool()).float()).sum(dim=1).mean().item())

            # Temperature: the exact expectation E_a[-log pi(a|s)] is the entropy of the state
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                if actor_learns:  # it waits with the actor during the critics' warm-up
                    ent_coef_loss = (self.log_ent_coef * (policy_entropy - target).detach()).mean()
                    ent_coef_losses.append(ent_coef_loss.item())
                    self.ent_coef_optimizer.zero_grad()
                    ent_coef_loss.backward()
                    self.ent_coef_optimizer.step()
                    with th.no_grad():
                        low = getattr(self, "min_ent_coef", 0.0)  # models saved before it: no lower bound
                        self.log_ent_coef.clamp_(min=float(np.log(low)) if low > 0 else None,
                                                 max=float(np.log(self.max_ent_coef)))
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())
            entropies.append(policy_entropy.mean().item())

            # the replayed actions, as (batch, 1) indices: for the Munchausen term and the critics' estimates
            actions = replay_data.actions.long().reshape(-1, 1)
            with th.no_grad():
                # Soft target with the exact expectation over the next actions (see _next_state_value)
                next_value, next_entropy = self._next_state_value(replay_data.next_observations, next_masks,
                                                                  ent_coef)
                target_q = soft_td_target(replay_data.rewards, replay_data.dones, discounts, next_value)
                if getattr(self, "munchausen_coef", 0.0) > 0:  # models saved before it: none
                    taken = log_probs.detach().gather(1, actions)
                    term = self.munchausen_coef * (ent_coef * taken).clamp(min=self.munchausen_clip)
                    target_q = target_q + term
                    diagnostics.setdefault("munchausen_term", []).append(term.mean().item())
                # The entropy bonus acts as a reward of alpha * H(s') per step: once it outweighs the env's reward,
                # ending an episode (reaching a goal) loses value, and the learner turns away from the goal
                diagnostics["reward"].append(replay_data.rewards.mean().item())
                diagnostics["entropy_bonus"].append((ent_coef * next_entropy).mean().item()
                                                    if self.critic_entropy is True else 0.0)

            # Q(s, a) of the action taken, for every critic
            current_q = [q.gather(1, actions) for q in self.critic(replay_data.observations)]
            critic_loss = 0.5 * sum(F.mse_loss(q, target_q) for q in current_q)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            diagnostics["critic_grad_norm"].append(self._clip(self.critic.parameters()))
            self.critic.optimizer.step()
            with th.no_grad():
                diagnostics["q_values"].append(th.cat(current_q, dim=1).mean().item())
                diagnostics["target_q_values"].append(target_q.mean().item())
                diagnostics["critic_disagreement"].append(
                    (current_q[0] - current_q[-1]).abs().mean().item() if len(current_q) > 1 else 0.0)

            if not actor_learns:
                self._step_targets()
                continue
            # Actor: E_a~pi [alpha * log pi(a|s) - Q(s, a)], with Q detached
            with th.no_grad():
                q_values = self._min_q(replay_data.observations)
            actor_loss = (probs * (ent_coef * log_probs - q_values)).sum(dim=1).mean()
            if self.bc_coef > 0 and self.demonstrations is not None:
                bc_loss = self._behaviour_cloning_loss(batch_size)
                bc_losses.append(bc_loss.item())
                actor_loss = actor_loss + self.bc_coef * bc_loss
            actor_losses.append(actor_loss.item())
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            diagnostics["actor_grad_norm"].append(self._clip(self.actor.parameters()))
            self.actor.optimizer.step()

            self._step_targets()

        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", float(np.mean(ent_coefs)))
        if actor_losses:
            self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
        self.logger.record("train/entropy", float(np.mean(entropies)))
        if callable(self.target_entropy_ratio) and self._fixed_target_entropy is None:
            self.logger.record("train/target_entropy_ratio", self.current_target_entropy_ratio)
        if ent_coef_losses:
            self.logger.record("train/ent_coef_loss", float(np.mean(ent_coef_losses)))
        if bc_losses:
            self.logger.record("train/bc_loss", float(np.mean(bc_losses)))
        for key, values in diagnostics.items():
            if values:
                self.logger.record(f"train/{key}", float(np.mean(values)))

    def _step_targets(self) -> None:
        """Count one gradient step towards the next target update; every ``target_update_interval`` of them,
        move the target critics towards the critics."""
        self._n_target_updates_due += 1
        if self._n_target_updates_due % self.target_update_interval == 0:
            polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
            polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

    # ------------------------------------------------------------------ demonstrations
    def add_demonstrations(self, demonstrations: Demonstrations, to_replay_buffer: bool = True) -> None:
        """
        Learn from a planner's transitions (:func:`sb3_ecpp.planners.demonstrator.collect_demonstrations`).

        They are kept for :meth:`pretrain_actor` and the ``bc_coef`` term, and (``to_replay_buffer``) written to the
        replay buffer like collected experience, where the critics learn from them until newer transitions push
        them out. Recorded on the env the model trains on: the observations must match its observation space.

        :param demonstrations: the transitions
        :param to_replay_buffer: also add them to the replay buffer (needs a single training env)
        """
        shape = tuple(self.observation_space.shape or ())
        if demonstrations.observations.shape[1:] != shape:
            raise ValueError(f"demonstrations hold observations of shape {demonstrations.observations.shape[1:]}, "
                             f"the model observes {shape}: record them on the env the model trains on")
        if len(demonstrations) == 0:
            raise ValueError("no demonstrations to add")
        self.demonstrations = demonstrations
        if not to_replay_buffer:
            return
        assert self.replay_buffer is not None
        if self.replay_buffer.n_envs != 1:
            raise ValueError("demonstrations can be added to the replay buffer of a single training env only")
        masked = isinstance(self.replay_buffer, MASKED_BUFFERS)
        demo = demonstrations
        for i in range(len(demo)):
            infos = [{"TimeLimit.truncated": bool(demo.timeouts[i])}]
            if masked:
                infos = with_masks(infos, demo.action_masks[i : i + 1], demo.next_action_masks[i : i + 1])
            self.replay_buffer.add(demo.observations[i : i + 1], demo.next_observations[i : i + 1],
                                   demo.actions[i : i + 1, None], demo.rewards[i : i + 1], demo.dones[i : i + 1],
                                   infos)

    def _behaviour_cloning_loss(self, batch_size: int) -> th.Tensor:
        """Mean ``-log pi(a | s)`` of a random batch of demonstrated ``(s, a)``, with the recorded masks."""
        assert self.demonstrations is not None
        demo = self.demonstrations
        index = np.random.randint(0, len(demo), size=batch_size)
        obs = th.as_tensor(demo.observations[index], device=self.device)
        masks = th.as_tensor(demo.action_masks[index], device=self.device) if self.use_masking else None
        _, log_probs = self.actor.action_probs(obs, masks)
        actions = th.as_tensor(demo.actions[index], device=self.device).reshape(-1, 1)
        return -log_probs.gather(1, actions).mean()

    def pretrain_actor(self, gradient_steps: int, batch_size: Optional[int] = None) -> float:
        """
        Behaviour cloning: fit the actor to the demonstrated actions for ``gradient_steps`` steps.

        :param gradient_steps: optimiser steps of the actor on the cross-entropy of the demonstrations
        :param batch_size: demonstrations per step (default: the model's ``batch_size``)
        :return: the cross-entropy of the last step
        """
        if self.demonstrations is None:
            raise ValueError("pretrain_actor() needs demonstrations: call add_demonstrations() first")
        self.policy.set_training_mode(True)
        loss = th.zeros(())
        for _ in range(gradient_steps):
            loss = self._behaviour_cloning_loss(batch_size or self.batch_size)
            self.actor.optimizer.zero_grad()
            loss.backward()
            self._clip(self.actor.parameters())
            self.actor.optimizer.step()
        self.policy.set_training_mode(False)
        return float(loss.item())

    # ------------------------------------------------------------------ action masks during collection
    def _env_action_masks(self) -> np.ndarray:
        assert self.env is not None
        try:
            masks = self.env.env_method("action_masks")
        except AttributeError as error:
            raise ValueError(
                "use_masking=True needs an env with an action_masks() method (e.g. EnergyCoverageEnv)"
            ) from error
        return np.stack(masks).astype(bool).reshape(self.env.num_envs, int(self.action_space.n))

    def _sample_action(
        self, learning_starts: int, action_noise: Optional[ActionNoise] = None, n_envs: int = 1
    ) -> Tuple[np.ndarray, np.ndarray]:
        # a model saved before ``exploration`` existed explores with its actor
        exploration = getattr(self, "exploration", "actor")
        on_critics = exploration != "actor" and self.num_timesteps >= learning_starts
        if not self.use_masking and not on_critics:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        masks = None
        if self.use_masking:
            if self._last_action_masks is None:
                self._last_action_masks = self._env_action_masks()
            masks = self._last_action_masks
        if on_critics and exploration == "epsilon_greedy":
            actions = self._epsilon_greedy_actions(self._last_obs, masks)  # type: ignore[arg-type]
        elif on_critics:
            actions = self._critics_boltzmann_actions(self._last_obs, masks)  # type: ignore[arg-type]
        elif self.num_timesteps < learning_starts:
            # Warm-up: uniform over the valid actions
            actions = np.array([self.action_space.np_random.choice(np.flatnonzero(m)) for m in masks])
        else:
            actions, _ = self.predict(self._last_obs, deterministic=False, action_masks=masks)  # type: ignore[arg-type]
        return actions, actions

    def _min_q(self, observations: th.Tensor) -> th.Tensor:
        """``min_k Q_k(s, .)`` of the online critics: what the actor is trained on and the critics' exploration acts on."""
        return th.min(th.stack(self.critic(observations)), dim=0).values

    def _critics_boltzmann_actions(self, observation: np.ndarray, masks: Optional[np.ndarray]) -> np.ndarray:
        """Actions sampled from ``softmax(min_k Q_k(s, .) / alpha)`` over the valid actions (``exploration="critics"``)."""
        self.policy.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor(observation)
        with th.no_grad():
            q_values = self._min_q(obs_tensor)
            alpha = th.exp(self.log_ent_coef) if self.log_ent_coef is not None else self.ent_coef_tensor
            mask_tensor = None if masks is None else th.as_tensor(masks, device=self.device).bool()
            # a temperature of (nearly) 0 is the critics' greedy action: keep the division finite
            probs, _ = masked_categorical(q_values / alpha.clamp(min=1e-8), mask_tensor)
            actions = th.multinomial(probs, 1).reshape(-1)
        return actions.cpu().numpy()

    def _epsilon_greedy_actions(self, observation: np.ndarray, masks: Optional[np.ndarray]) -> np.ndarray:
        """The critics' greedy action among the valid ones, or with probability ``exploration_rate`` a uniformly
        drawn valid action (``exploration="epsilon_greedy"``)."""
        self.policy.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor(observation)
        with th.no_grad():
            q_values = self._min_q(obs_tensor)
            if masks is not None:
                q_values = q_values.masked_fill(~th.as_tensor(masks, device=self.device).bool(), -th.inf)
            actions = q_values.argmax(dim=1).cpu().numpy()
        rng = self.action_space.np_random
        for i in range(len(actions)):
            if rng.random() < self.exploration_rate:
                valid = np.arange(int(self.action_space.n)) if masks is None else np.flatnonzero(masks[i])
                actions[i] = rng.choice(valid)
        return actions

    def exploration_schedule(self, progress_remaining: float) -> float:
        """Epsilon of ``exploration="epsilon_greedy"`` at ``progress_remaining`` (1 at the start of ``learn``, 0 at
        its end): SB3's linear schedule, as DQN's."""
        progress = 1.0 - progress_remaining
        if progress >= self.exploration_fraction:
            return self.exploration_final_eps
        share = progress / self.exploration_fraction
        return self.exploration_initial_eps + share * (self.exploration_final_eps - self.exploration_initial_eps)

    def _on_step(self) -> None:
        """After each env step: epsilon of the next one, logged as DQN logs it (``exploration="epsilon_greedy"``)."""
        super()._on_step()
        if getattr(self, "exploration", "actor") == "epsilon_greedy":
            self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
            self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos) -> None:  # type: ignore[override]
        if self.use_masking:
            new_masks = self._env_action_masks()
            # After an auto-reset the env reports the masks of the new episode's first state. The next state of a
            # finished episode is bootstrapped only after a truncation: over the valid actions the env reports in
            # info["action_masks"], else over every action.
            next_masks = new_masks.copy()
            n_actions = int(self.action_space.n)
            for i in np.flatnonzero(np.asarray(dones, dtype=bool)):
                final = infos[i].get("action_masks")
                final = None if final is None else np.asarray(final, dtype=bool).reshape(-1)
                next_masks[i] = final if final is not None and final.shape == (n_actions,) and final.any() else True
            assert self._last_action_masks is not None
            infos = with_masks(infos, self._last_action_masks, next_masks)  # they reach the buffer's add()
            self._last_action_masks = new_masks
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)

    def _setup_learn(self, *args: Any, **kwargs: Any) -> Tuple[int, BaseCallback]:
        # ask before stepping: a SubprocVecEnv worker asked for a method it lacks dies instead of raising
        if self.use_masking and self.env is not None and not self.env.has_attr("action_masks"):
            raise ValueError(
                "use_masking=True needs envs with an action_masks() method (e.g. EnergyCoverageEnv); "
                "these have none: construct the model with use_masking=False"
            )
        result = super()._setup_learn(*args, **kwargs)
        self._last_action_masks = None  # the env may have been reset
        return result

    def predict(
        self,
        observation: Union[np.ndarray, Dict[str, np.ndarray]],
        state: Optional[Tuple[np.ndarray, ...]] = None,
        episode_start: Optional[np.ndarray] = None,
        deterministic: bool = False,
        action_masks: Optional[np.ndarray] = None,
    ) -> Tuple[np.ndarray, Optional[Tuple[np.ndarray, ...]]]:
        """
        Get the policy action from an observation (and optional hidden state).

        :param observation: the input observation
        :param state: unused, the policy has no recurrent state
        :param episode_start: unused
        :param deterministic: Whether or not to return deterministic actions (the most probable one).
        :param action_masks: optional boolean masks, True where an action is allowed
        :return: the model's action and the next state (used in recurrent policies)
        """
        return self.policy.predict(observation, state, episode_start, deterministic, action_masks)

    def learn(
        self: SelfDiscreteSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DiscreteSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
        use_masking: Optional[bool] = None,
    ) -> SelfDiscreteSAC:
        """
        Return a trained model.

        :param total_timesteps: The total number of samples (env steps) to train on
        :param callback: callback(s) called at every step with state of the algorithm.
        :param log_interval: log every ``log_interval`` episodes
        :param tb_log_name: the name of the run for TensorBoard logging
        :param reset_num_timesteps: whether or not to reset the current timestep number (used in logging)
        :param progress_bar: Display a progress bar using tqdm and rich.
        :param use_masking: switch action masking on or off for this and later calls (default: as constructed);
            switching it on needs a replay buffer that stores masks (construct with ``use_masking=True``)
        :return: the trained model
        """
        if use_masking is not None and use_masking != self.use_masking:
            if use_masking and not isinstance(self.replay_buffer, MASKED_BUFFERS):
                raise ValueError("learn(use_masking=True) needs a model constructed with use_masking=True, "
                                 "whose replay buffer stores the action masks")
            self.use_masking = use_masking
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    # ------------------------------------------------------------------ persistence
    def _excluded_save_params(self) -> List[str]:
        return super()._excluded_save_params() + ["actor", "critic", "critic_target", "_last_action_masks",
                                                  "demonstrations"]

    def _get_torch_save_params(self) -> Tuple[List[str], List[str]]:
        state_dicts = ["policy", "actor.optimizer", "critic.optimizer"]
        if self.ent_coef_optimizer is not None:
            saved_pytorch_variables = ["log_ent_coef"]
            state_dicts.append("ent_coef_optimizer")
        else:
            saved_pytorch_variables = ["ent_coef_tensor"]
        return state_dicts, saved_pytorch_variables
