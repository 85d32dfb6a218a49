"""Training recipes: which algorithm, networks and settings the command line uses, and how a run is saved."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
import yaml
from sb3_contrib import MaskablePPO, QRDQN
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor

from sb3_ecpp.callbacks import CoverageEvalCallback, CoverageMetricsCallback
from sb3_ecpp.demonstrations import collect_demonstrations
from sb3_ecpp.discrete_sac import PAPER_HYPERPARAMETERS, DiscreteSAC
from sb3_ecpp.envs import EgocentricView, EnergyCoverageEnv, FrameHistory, SafetyShield
from sb3_ecpp.evaluation import takes_action_masks
from sb3_ecpp.extractors import CoverageAttentionLSTMExtractor

ALGORITHMS = {
    "discrete_sac": DiscreteSAC,
    "dqn": DQN,
    "qrdqn": QRDQN,
    "ppo": PPO,
    "maskable_ppo": MaskablePPO,
}
#: Algorithms that read the env's action masks themselves; the others run behind a SafetyShield.
MASK_AWARE = {"discrete_sac", "maskable_ppo"}
#: What the policy sees: the whole field (the paper) or a window centred on the robot (EgocentricView).
VIEWS = ("global", "egocentric")
#: Features extractors: the paper's (full attention), its pooled variant, or a plain MLP (egocentric view only).
EXTRACTORS = ("paper", "fast", "mlp")
#: Half-width of the egocentric window (9 x 9 cells).
EGOCENTRIC_RADIUS = 4
#: Env settings each view trains with unless the user sets them: the egocentric window reads the frontier plane.
VIEW_ENV_DEFAULTS: Dict[str, Dict[str, Any]] = {"global": {}, "egocentric": {"observation_mode": "frontier"}}
#: Settings that must be the same at evaluation as at training (the observation the policy reads).
OBSERVATION_KEYS = ("observation_mode",)
#: How the command line's DiscreteSAC starts from the greedy planner (benchmarks/results/recipe_ablation_demonstrations.md):
#: one planner episode on the training map, cloned by the actor for 2 000 steps, kept in the actor loss with weight 1.
DEMONSTRATION_DEFAULTS: Dict[str, Any] = dict(demonstrations=1, pretrain_steps=2_000, bc_coef=1.0)
#: Planner episodes on ``map="random"``, one map each (benchmarks/results/generalization_demonstrations.md).
RANDOM_MAP_DEMONSTRATIONS = 50


def demonstration_kwargs(demonstrations: int = DEMONSTRATION_DEFAULTS["demonstrations"],
                         pretrain_steps: int = DEMONSTRATION_DEFAULTS["pretrain_steps"],
                         bc_coef: float = DEMONSTRATION_DEFAULTS["bc_coef"]) -> Dict[str, Any]:
    """:func:`train_model` keyword arguments that start DiscreteSAC from ``demonstrations`` greedy-planner episodes."""
    return dict(demonstrations=demonstrations, pretrain_steps=pretrain_steps, overrides=dict(bc_coef=bc_coef))


def map_kwargs(map_spec: str) -> Dict[str, Any]:
    """Env keyword arguments for a map name, a map file, or ``"random"``."""
    return {"map": map_spec}


def make_env_factory(env_kwargs: Dict[str, Any], history: int = 1, shield: bool = False, view: str = "global",
                     radius: int = EGOCENTRIC_RADIUS):
    """A picklable-enough factory for one training or evaluation env."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")

    def factory() -> gym.Env:
        env: gym.Env = EnergyCoverageEnv(**env_kwargs)
        if shield:
            env = SafetyShield(env)
        if view == "egocentric":
            env = EgocentricView(env, radius)
        env = Monitor(env, info_keywords=("coverage", "violations", "stranded"))
        if history > 1:
            env = FrameHistory(env, history)
        return env

    return factory


def hyperparameters(algo: str, extractor: str = "mlp", history: int = 1, paper: bool = False,
                    view: str = "egocentric") -> Dict[str, Any]:
    """
    The recipe's settings of ``algo`` (constructor keyword arguments, ``policy`` included).

    :param algo: one of :data:`ALGORITHMS`
    :param extractor: ``"paper"`` (full attention), ``"fast"`` (pooled attention) or ``"mlp"`` (no extractor)
    :param history: frames the extractor's LSTM sees
    :param paper: DiscreteSAC exactly with the paper's Table 1 settings (no masks, no n-step returns)
    :param view: ``"global"`` (the whole field) or ``"egocentric"`` (a window centred on the robot)
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHMS)}")
    if extractor not in EXTRACTORS:
        raise ValueError(f"extractor must be one of {', '.join(EXTRACTORS)}, got {extractor!r}")
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    if extractor == "mlp" and history > 1:
        raise ValueError("history > 1 needs the extractor's LSTM; use extractor='paper' or 'fast'")
    extractor_kwargs = dict(attention="full" if extractor == "paper" else "pooled", history=history)
    if view == "egocentric":
        # The 9 x 9 window is small: a 3 x 3 kernel sees the neighbours, and attention over 81 cells is cheap.
        extractor_kwargs.update(kernel_size=3)
    mlp = extractor == "mlp"
    if algo == "discrete_sac":
        settings: Dict[str, Any] = dict(
            policy="MlpPolicy" if mlp else "CoveragePolicy",
            policy_kwargs=dict(net_arch=[256, 256]) if mlp else dict(features_extractor_kwargs=extractor_kwargs,
                                                                     net_arch=[128]),
            **PAPER_HYPERPARAMETERS,
        )
        if not paper:
            # float16 observations in the buffer: a 50 000-transition run stays well under 1 GB
            settings.update(use_masking=True, learning_starts=1_000, n_steps=3, target_entropy_ratio=0.5,
                            replay_buffer_kwargs=dict(compress_observations=True))
        if view == "egocentric" and not paper:
            # Measured on Map 1 (benchmarks/results/recipe_ablation.md): gamma 0.9 took coverage from 97.5 to 100 %;
            # the slower critic and the lower entropy target shortened the paths a little (2.18x -> 1.99x greedy's).
            settings.update(gamma=0.9, critic_learning_rate=3e-4, target_entropy_ratio=0.1)
        return settings
    cnn = dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=extractor_kwargs,
               normalize_images=False)
    policy, policy_kwargs = ("MlpPolicy", {}) if mlp else ("CnnPolicy", cnn)
    if algo in ("dqn", "qrdqn"):
        return dict(policy=policy, policy_kwargs={**policy_kwargs, "net_arch": [256, 256] if mlp else [128]},
                    learning_rate=3e-4, gamma=0.98, buffer_size=50_000, batch_size=64, learning_starts=1_000,
                    exploration_fraction=0.3, target_update_interval=1_000)
    return dict(policy=policy, policy_kwargs=policy_kwargs, learning_rate=3e-4, gamma=0.95, n_steps=512, batch_size=64,
                n_epochs=4, ent_coef=0.01)


def recipe_env_kwargs(env_kwargs: Dict[str, Any], view: str) -> Dict[str, Any]:
    """The env settings a run uses: the view's defaults (:data:`VIEW_ENV_DEFAULTS`), then the user's."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    return {**VIEW_ENV_DEFAULTS[view], **{k: v for k, v in env_kwargs.items() if v is not None}}


def train_model(
    algo: str,
    env_kwargs: Dict[str, Any],
    timesteps: int,
    out: Optional[Path] = None,
    seed: int = 0,
    extractor: str = "mlp",
    history: int = 1,
    paper: bool = False,
    tensorboard_log: Optional[str] = None,
    device: str = "auto",
    progress_bar: bool = False,
    overrides: Optional[Dict[str, Any]] = None,
    verbose: int = 0,
    extra_callbacks: Optional[List[Any]] = None,
    view: str = "egocentric",
    eval_freq: int = 0,
    eval_episodes: int = 3,
    deterministic_eval: Optional[bool] = None,
    demonstrations: int = 0,
    pretrain_steps: int = 0,
) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Train ``algo`` on one env with the recipe's settings; save ``model.zip`` and ``config.yaml`` in ``out``.

    Algorithms that cannot read action masks (DQN, QR-DQN, PPO) train behind a :class:`SafetyShield`.
    With ``eval_freq > 0`` the policy is evaluated every ``eval_freq`` steps on a separate env
    (:class:`CoverageEvalCallback`, under ``eval/`` in TensorBoard) and the best checkpoint (coverage, then
    return) is the one returned and saved -- the final weights are saved as ``last_model.zip`` beside it.

    :param view: ``"global"`` or ``"egocentric"`` (see :data:`VIEWS`)
    :param eval_freq: steps between checkpoint evaluations (0: keep the final weights)
    :param eval_episodes: episodes per checkpoint evaluation
    :param deterministic_eval: evaluate (and select checkpoints) with the greedy action; False samples the policy.
        Default: sample DiscreteSAC's policy, greedy actions for the others. On the map it was trained and selected
        on, DiscreteSAC's greedy action did as well or better (benchmarks/results/training_budget.md); on maps it
        never saw it can cycle between covered cells, where the sampled policy moves on.
    :param demonstrations: DiscreteSAC only: episodes of the energy-aware greedy planner on the training env to
        put in the replay buffer and keep for the ``bc_coef`` term (:mod:`sb3_ecpp.demonstrations`; 0: none)
    :param pretrain_steps: behaviour-cloning steps of the actor on the demonstrations before learning
    :return: the model and its configuration (what ``config.yaml`` holds)
    """
    env_kwargs = recipe_env_kwargs(env_kwargs, view)
    if demonstrations < 0 or pretrain_steps < 0:
        raise ValueError(f"demonstrations and pretrain_steps must be >= 0, got {demonstrations} and {pretrain_steps}")
    if (demonstrations > 0 or pretrain_steps > 0) and algo != "discrete_sac":
        raise ValueError(f"demonstrations are supported for discrete_sac only, not {algo}")
    if pretrain_steps > 0 and demonstrations < 1:
        raise ValueError("pretrain_steps > 0 needs demonstrations >= 1")
    if deterministic_eval is None:
        deterministic_eval = algo != "discrete_sac"
    settings = hyperparameters(algo, extractor, history, paper, view)
    settings.update(overrides or {})
    shield = algo not in MASK_AWARE and not paper
    factory = make_env_factory(env_kwargs, history, shield, view)
    env = make_vec_env(factory, n_envs=1, seed=seed)
    policy = settings.pop("policy")
    model = ALGORITHMS[algo](policy, env, seed=seed, tensorboard_log=tensorboard_log, device=device, verbose=verbose,
                             **settings)
    demo_summary = None
    if demonstrations > 0:
        assert isinstance(model, DiscreteSAC)
        demos = collect_demonstrations(factory, demonstrations, seed=seed + 20_000)
        model.add_demonstrations(demos)
        demo_summary = dict(episodes=demonstrations, transitions=len(demos), pretrain_steps=pretrain_steps,
                            coverage_pct=100.0 * float(np.mean([e["coverage"] for e in demos.episodes])),
                            path_length=float(np.mean([e["path_length"] for e in demos.episodes])))
        if pretrain_steps > 0:
            demo_summary["pretrain_loss"] = model.pretrain_actor(pretrain_steps)
    callbacks: List[Any] = [CoverageMetricsCallback(), *(extra_callbacks or [])]
    checkpoints = None
    if eval_freq > 0:
        eval_env = make_vec_env(factory, n_envs=1, seed=seed + 10_000)
        checkpoints = CoverageEvalCallback(eval_env, n_eval_episodes=eval_episodes, eval_freq=eval_freq,
                                           deterministic=deterministic_eval, verbose=0)
        callbacks.append(checkpoints)
    start = time.time()
    model.learn(timesteps, callback=callbacks, progress_bar=progress_bar,
                tb_log_name=algo if algo != "discrete_sac" else "DiscreteSAC")
    train_seconds = round(time.time() - start, 1)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    if checkpoints is not None and checkpoints.best_parameters is not None:
        if out is not None:
            model.save(out / "last_model.zip")  # the final weights, before the best checkpoint replaces them
        model.set_parameters(checkpoints.best_parameters, exact_match=True)
    config = dict(algo=algo, env_kwargs=_plain(env_kwargs), timesteps=timesteps, seed=seed, extractor=extractor,
                  history=history, paper=paper, shield=shield, view=view, train_seconds=train_seconds,
                  deterministic_eval=deterministic_eval, demonstrations=demo_summary,
                  hyperparameters=_plain({"policy": policy, **settings}))
    if checkpoints is not None:
        config["checkpoint"] = dict(eval_freq=eval_freq, eval_episodes=eval_episodes,
                                    best_step=checkpoints.best_timestep,
                                    best_coverage_pct=float(checkpoints.best_score[0]),
                                    best_return=float(checkpoints.best_score[1]))
        if checkpoints.last_summary is not None:  # the final weights' evaluation, beside the chosen one's
            config["checkpoint"].update(last_coverage_pct=float(checkpoints.last_summary["coverage_pct"].mean),
                                        last_path_length=float(checkpoints.last_summary["path_length"].mean))
    if out is not None:
        model.save(out / "model.zip")
        (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    return model, config


class TrainedPolicy:
    """A trained SB3 model with the env wrapping it was trained with (frame history, shield) for evaluation."""

    def __init__(self, model: BaseAlgorithm, config: Dict[str, Any]):
        self.model = model
        self.config = config

    @classmethod
    def load(cls, path: Path, device: str = "auto") -> "TrainedPolicy":
        path = Path(path)
        folder = path if path.is_dir() else path.parent
        config_file = folder / "config.yaml"
        config = yaml.safe_load(config_file.read_text()) if config_file.exists() else {"algo": "discrete_sac"}
        model_file = folder / "model.zip" if path.is_dir() else path
        if not model_file.exists():
            raise FileNotFoundError(f"no model at {model_file}")
        algo = ALGORITHMS[config.get("algo", "discrete_sac")]
        return cls(algo.load(model_file, device=device), config)

    @property
    def deterministic(self) -> bool:
        """Whether the policy is evaluated with its greedy action (the run's ``deterministic_eval``)."""
        return bool(self.config.get("deterministic_eval", True))

    def env_factory(self, env_kwargs: Dict[str, Any]):
        """Envs on ``env_kwargs`` (any map) wrapped and observed as at training."""
        trained_with = self.config.get("env_kwargs", {})
        kwargs = {**env_kwargs, **{k: trained_with[k] for k in OBSERVATION_KEYS if k in trained_with}}
        kwargs = recipe_env_kwargs(kwargs, self.config.get("view", "global"))
        return make_env_factory(kwargs, self.config.get("history", 1), self.config.get("shield", False),
                                self.config.get("view", "global"))


def greedy_rollout(model: Any, env_factory, seed: int = 0,
                   deterministic: bool = True) -> Tuple[EnergyCoverageEnv, Dict[str, Any]]:
    """Run one episode (greedy actions unless ``deterministic=False``); return the unwrapped env and the last info."""
    env = env_factory()
    obs, _ = env.reset(seed=seed)
    world: EnergyCoverageEnv = env.unwrapped  # type: ignore[assignment]
    takes_masks = takes_action_masks(model)
    done, info = False, {}
    start = True
    while not done:
        kwargs = {"action_masks": world.action_masks()} if takes_masks else {}
        try:
            action, _ = model.predict(obs, deterministic=deterministic, episode_start=np.array([start]), **kwargs)
        except TypeError:
            action, _ = model.predict(obs, deterministic=deterministic, **kwargs)
        start = False
        obs, _, terminated, truncated, info = env.step(int(np.asarray(action).reshape(-1)[0]))
        done = terminated or truncated
    return world, info


def _plain(value: Any) -> Any:
    """YAML-friendly copy (classes and callables as their names)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    if isinstance(value, np.generic):
        return value.item()
    return getattr(value, "__name__", json.dumps(str(value)))
