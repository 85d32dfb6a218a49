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

from sb3_ecpp.callbacks import CoverageMetricsCallback
from sb3_ecpp.discrete_sac import PAPER_HYPERPARAMETERS, DiscreteSAC
from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory, SafetyShield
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


def map_kwargs(map_spec: str) -> Dict[str, Any]:
    """Env keyword arguments for a map name, a map file, or ``"random"``."""
    return {"map": map_spec}


def make_env_factory(env_kwargs: Dict[str, Any], history: int = 1, shield: bool = False):
    """A picklable-enough factory for one training or evaluation env."""

    def factory() -> gym.Env:
        env: gym.Env = EnergyCoverageEnv(**env_kwargs)
        if shield:
            env = SafetyShield(env)
        env = Monitor(env, info_keywords=("coverage", "violations", "stranded"))
        if history > 1:
            env = FrameHistory(env, history)
        return env

    return factory


def hyperparameters(algo: str, extractor: str = "fast", history: int = 1, paper: bool = False) -> Dict[str, Any]:
    """
    The recipe's settings of ``algo`` (constructor keyword arguments, ``policy`` included).

    :param algo: one of :data:`ALGORITHMS`
    :param extractor: ``"paper"`` (full attention) or ``"fast"`` (pooled attention)
    :param history: frames the extractor's LSTM sees
    :param paper: DiscreteSAC exactly with the paper's Table 1 settings (no masks, no n-step returns)
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHMS)}")
    if extractor not in ("paper", "fast"):
        raise ValueError(f"extractor must be 'paper' or 'fast', got {extractor!r}")
    extractor_kwargs = dict(attention="full" if extractor == "paper" else "pooled", history=history)
    if algo == "discrete_sac":
        settings: Dict[str, Any] = dict(
            policy="CnnPolicy",
            policy_kwargs=dict(features_extractor_kwargs=extractor_kwargs, net_arch=[128]),
            **PAPER_HYPERPARAMETERS,
        )
        if not paper:
            # float16 observations in the buffer: a 50 000-transition run stays well under 1 GB
            settings.update(use_masking=True, learning_starts=1_000, n_steps=3, target_entropy_ratio=0.5,
                            replay_buffer_kwargs=dict(compress_observations=True))
        return settings
    cnn = dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=extractor_kwargs,
               normalize_images=False)
    if algo in ("dqn", "qrdqn"):
        return dict(policy="CnnPolicy", policy_kwargs={**cnn, "net_arch": [128]}, learning_rate=3e-4, gamma=0.98,
                    buffer_size=50_000, batch_size=64, learning_starts=1_000, exploration_fraction=0.3,
                    target_update_interval=1_000)
    return dict(policy="CnnPolicy", policy_kwargs=cnn, learning_rate=3e-4, gamma=0.95, n_steps=512, batch_size=64,
                n_epochs=4, ent_coef=0.01)


def train_model(
    algo: str,
    env_kwargs: Dict[str, Any],
    timesteps: int,
    out: Optional[Path] = None,
    seed: int = 0,
    extractor: str = "fast",
    history: int = 1,
    paper: bool = False,
    tensorboard_log: Optional[str] = None,
    device: str = "auto",
    progress_bar: bool = False,
    overrides: Optional[Dict[str, Any]] = None,
    verbose: int = 0,
    extra_callbacks: Optional[List[Any]] = None,
) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Train ``algo`` on one env with the recipe's settings; save ``model.zip`` and ``config.yaml`` in ``out``.

    Algorithms that cannot read action masks (DQN, QR-DQN, PPO) train behind a :class:`SafetyShield`.

    :return: the model and its configuration (what ``config.yaml`` holds)
    """
    settings = hyperparameters(algo, extractor, history, paper)
    settings.update(overrides or {})
    shield = algo not in MASK_AWARE and not paper
    env = make_vec_env(make_env_factory(env_kwargs, history, shield), n_envs=1, seed=seed)
    policy = settings.pop("policy")
    model = ALGORITHMS[algo](policy, env, seed=seed, tensorboard_log=tensorboard_log, device=device, verbose=verbose,
                             **settings)
    start = time.time()
    model.learn(timesteps, callback=[CoverageMetricsCallback(), *(extra_callbacks or [])], progress_bar=progress_bar,
                tb_log_name=algo if algo != "discrete_sac" else "DiscreteSAC")
    config = dict(algo=algo, env_kwargs=_plain(env_kwargs), timesteps=timesteps, seed=seed, extractor=extractor,
                  history=history, paper=paper, shield=shield, train_seconds=round(time.time() - start, 1),
                  hyperparameters=_plain({"policy": policy, **settings}))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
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

    def env_factory(self, env_kwargs: Dict[str, Any]):
        return make_env_factory(env_kwargs, self.config.get("history", 1), self.config.get("shield", False))


def greedy_rollout(model: Any, env_factory, seed: int = 0) -> Tuple[EnergyCoverageEnv, Dict[str, Any]]:
    """Run one deterministic episode; return the unwrapped env (its trajectory) and the last info."""
    env = env_factory()
    obs, _ = env.reset(seed=seed)
    world: EnergyCoverageEnv = env.unwrapped  # type: ignore[assignment]
    takes_masks = takes_action_masks(model)
    done, info = False, {}
    start = True
    while not done:
        kwargs = {"action_masks": world.action_masks()} if takes_masks else {}
        try:
            action, _ = model.predict(obs, deterministic=True, episode_start=np.array([start]), **kwargs)
        except TypeError:
            action, _ = model.predict(obs, deterministic=True, **kwargs)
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
