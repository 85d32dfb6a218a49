"""
The training recipe, in one place: what ``sb3-ecpp train`` and ``compare``, :func:`~sb3_ecpp.training.train_model`,
tuning, the benchmarks and the RL Zoo files (``zoo_configs/``, generated from here) run.

- :class:`TrainConfig`: every choice of a run besides the env and the budget; :data:`PRESETS` names two:
  ``"recipe"`` (the package's: an egocentric window read by an MLP, masks, 3-step returns, one greedy episode
  cloned at the start) and ``"paper"`` (the paper's system: the whole field in four planes, its extractor,
  Table 1's settings, no masks, no demonstrations).
- :func:`hyperparameters`: the algorithm's constructor settings for a view, an extractor and a history.
- :func:`make_env_factory` (and :meth:`TrainConfig.make_env`): the env a run trains and is evaluated on.
- :func:`zoo_hyperparameters`: the recipe as the RL Zoo's YAML reads it.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Union

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import LinearSchedule

from sb3_ecpp.envs import EgocentricView, EnergyCoverageEnv, FrameHistory, SafetyShield
from sb3_ecpp.extractors import CoverageAttentionLSTMExtractor
from sb3_ecpp.paper import PAPER_HYPERPARAMETERS

#: The algorithms a run may train (their classes: :data:`sb3_ecpp.training.ALGORITHMS`).
ALGORITHM_NAMES = ("discrete_sac", "dqn", "qrdqn", "ppo", "maskable_ppo")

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
#: The env settings of the paper's system (``paper=True``) where the env's defaults differ from the paper: its
#: reward is eq. 4 alone, with no penalty on the step that strands.
PAPER_ENV_DEFAULTS: Dict[str, Any] = {"stranded_penalty": 0.0}
#: Settings that must be the same at evaluation as at training (the observation the policy reads).
OBSERVATION_KEYS = ("observation_mode",)
#: How the command line's DiscreteSAC starts from the greedy planner (benchmarks/results/recipe_ablation_demonstrations.md):
#: one planner episode on the training map, cloned by the actor for 2 000 steps, kept in the actor loss with weight 1.
DEMONSTRATION_DEFAULTS: Dict[str, Any] = dict(demonstrations=1, pretrain_steps=2_000, bc_coef=1.0)
#: Planner episodes on ``map="random"``, one map each (benchmarks/results/generalization_demonstrations.md).
RANDOM_MAP_DEMONSTRATIONS = 50


def target_entropy_ratio_setting(spec: Union[str, float, Callable[[float], float]]) -> Union[float, Callable[[float], float]]:
    """
    A ``target_entropy_ratio`` as DiscreteSAC takes it, from a config, a YAML file or a command line: a number, a
    schedule, or ``"lin_START_END_FRACTION"`` for SB3's ``LinearSchedule(START, END, FRACTION)`` (START at the first
    step, END once FRACTION of the steps are done), the spelling that keeps a schedule in ``config.yaml``.

    :raises ValueError: naming the value, when it is a string of neither form
    """
    if not isinstance(spec, str):
        return spec
    try:
        if spec.startswith("lin_"):
            start, end, fraction = (float(v) for v in spec[4:].split("_"))
            return LinearSchedule(start, end, fraction)
        return float(spec)
    except ValueError:
        raise ValueError(f"target_entropy_ratio {spec!r} is neither a number nor lin_START_END_FRACTION "
                         "(e.g. lin_0.5_0.1_0.5)") from None


def demonstration_kwargs(demonstrations: int = DEMONSTRATION_DEFAULTS["demonstrations"],
                         pretrain_steps: int = DEMONSTRATION_DEFAULTS["pretrain_steps"],
                         bc_coef: float = DEMONSTRATION_DEFAULTS["bc_coef"]) -> Dict[str, Any]:
    """:func:`train_model` keyword arguments that start DiscreteSAC from ``demonstrations`` greedy-planner episodes."""
    return dict(demonstrations=demonstrations, pretrain_steps=pretrain_steps, overrides=dict(bc_coef=bc_coef))


def hyperparameters(algo: str, extractor: str = "mlp", history: int = 1, paper: bool = False,
                    view: str = "egocentric") -> Dict[str, Any]:
    """
    The recipe's settings of ``algo`` (constructor keyword arguments, ``policy`` included).

    :param algo: one of :data:`ALGORITHM_NAMES`
    :param extractor: ``"paper"`` (full attention), ``"fast"`` (pooled attention) or ``"mlp"`` (no extractor)
    :param history: frames the extractor's LSTM sees
    :param paper: DiscreteSAC exactly with the paper's Table 1 settings (no masks, no n-step returns)
    :param view: ``"global"`` (the whole field) or ``"egocentric"`` (a window centred on the robot)
    """
    if algo not in ALGORITHM_NAMES:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGORITHM_NAMES)}")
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
                                                                     net_arch=[] if paper else [128]),
            **PAPER_HYPERPARAMETERS,
        )
        if paper:
            # Table 1 gives no entropy target; the paper's system has always been run at this ratio here. The
            # paper's output layer is linear on the LSTM's features (net_arch=[] above).
            settings.update(target_entropy_ratio=0.5)
        else:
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


@dataclass
class TrainConfig:
    """
    Every choice of a training run (the package's recipe by default): what :func:`~sb3_ecpp.training.train_model`
    trains, on which env, for how long, from which seed. :data:`PRESETS` leave the env, the budget and the seed at
    their defaults; ``PRESETS["recipe"].replace(env={"map": "map2"}, timesteps=50_000)`` is a run of the recipe.

    :param algo: one of :data:`ALGORITHM_NAMES`
    :param view: ``"egocentric"`` (a window centred on the robot) or ``"global"`` (the whole field)
    :param extractor: ``"mlp"``, ``"paper"`` (the paper's conv + attention + conv + LSTM) or ``"fast"`` (pooled)
    :param history: frames the extractor's LSTM sees
    :param paper: DiscreteSAC with exactly the paper's Table 1 settings (no masks, no n-step returns)
    :param observation_mode: the env's observation planes (None: the view's default, :data:`VIEW_ENV_DEFAULTS`)
    :param demonstrations: greedy-planner episodes on the training env to start DiscreteSAC from (0: none)
    :param pretrain_steps: behaviour-cloning steps of the actor on them before learning
    :param bc_coef: weight of the cloning term kept in the actor loss
    :param eval_freq: steps between checkpoint evaluations (0: keep the final weights)
    :param eval_episodes: episodes per checkpoint evaluation
    :param deterministic_eval: select checkpoints with greedy actions (None: sample DiscreteSAC's policy)
    :param overrides: the algorithm's settings on top of :func:`hyperparameters`
    :param env: the env's keyword arguments (:class:`~sb3_ecpp.envs.EnergyCoverageEnv`; the view's defaults,
        :data:`VIEW_ENV_DEFAULTS`, fill in the rest)
    :param timesteps: env steps to train for
    :param seed: seed of the model, the env and the demonstrations
    """

    algo: str = "discrete_sac"
    view: str = "egocentric"
    extractor: str = "mlp"
    history: int = 1
    paper: bool = False
    observation_mode: Optional[str] = None
    demonstrations: int = DEMONSTRATION_DEFAULTS["demonstrations"]
    pretrain_steps: int = DEMONSTRATION_DEFAULTS["pretrain_steps"]
    bc_coef: float = DEMONSTRATION_DEFAULTS["bc_coef"]
    eval_freq: int = 2_000
    eval_episodes: int = 3
    deterministic_eval: Optional[bool] = None
    overrides: Dict[str, Any] = field(default_factory=dict)
    env: Dict[str, Any] = field(default_factory=dict)
    timesteps: int = 30_000
    seed: int = 0

    def __post_init__(self) -> None:
        hyperparameters(self.algo, self.extractor, self.history, self.paper, self.view)  # validates them
        if self.demonstrations and self.algo != "discrete_sac":
            raise ValueError(f"demonstrations are for discrete_sac only, not {self.algo}")
        if self.demonstrations < 0 or self.pretrain_steps < 0:
            raise ValueError(f"demonstrations and pretrain_steps must be >= 0, got {self.demonstrations} and "
                             f"{self.pretrain_steps}")
        if not isinstance(self.env, dict):
            raise TypeError(f"env must be a dict of the env's keyword arguments, got {self.env!r}")
        if int(self.timesteps) < 1:
            raise ValueError(f"timesteps must be >= 1, got {self.timesteps!r}")

    @classmethod
    def bare(cls, algo: str, **changes: Any) -> "TrainConfig":
        """The bare algorithm with the recipe's settings for it: no demonstrations, no checkpoint selection."""
        return cls(**{"algo": algo, "demonstrations": 0, "pretrain_steps": 0, "bc_coef": 0.0, "eval_freq": 0, **changes})

    def replace(self, **changes: Any) -> "TrainConfig":
        """A copy with ``changes``."""
        return dataclasses.replace(self, **changes)

    def hyperparameters(self) -> Dict[str, Any]:
        """
        The algorithm's constructor settings: :func:`hyperparameters`, the cloning weight (with demonstrations, unless
        0, DiscreteSAC's default), then the overrides.
        """
        settings = hyperparameters(self.algo, self.extractor, self.history, self.paper, self.view)
        if self.demonstrations and self.bc_coef:
            settings["bc_coef"] = self.bc_coef
        settings = {**settings, **self.overrides}
        if "target_entropy_ratio" in settings:  # "lin_..." in a config (and config.yaml) is a schedule
            settings["target_entropy_ratio"] = target_entropy_ratio_setting(settings["target_entropy_ratio"])
        return settings

    @property
    def shielded(self) -> bool:
        """Whether the run trains behind a SafetyShield: algorithms that cannot read masks, outside the paper's system."""
        return self.algo not in MASK_AWARE and not self.paper

    def env_kwargs(self, env_kwargs: Optional[Dict[str, Any]] = None) -> Dict[str, Any]:
        """The env settings a run on ``env_kwargs`` (None: :attr:`env`) uses: the view's defaults, the paper's
        reward for the paper's system (:data:`PAPER_ENV_DEFAULTS`, below the user's), the observation mode this
        config reads."""
        env_kwargs = {**(PAPER_ENV_DEFAULTS if self.paper else {}), **(self.env if env_kwargs is None else env_kwargs)}
        chosen = {**env_kwargs, **({"observation_mode": self.observation_mode} if self.observation_mode else {})}
        return recipe_env_kwargs(chosen, self.view)

    def make_env(self, env_kwargs: Optional[Dict[str, Any]] = None) -> Callable[[], gym.Env]:
        """A factory of this config's training env on ``env_kwargs`` (None: :attr:`env`): the view, the shield,
        the frame history."""
        return make_env_factory(self.env_kwargs(env_kwargs), self.history, self.shielded, self.view)

    def to_dict(self) -> Dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_arguments(cls, arguments: Dict[str, Any]) -> "TrainConfig":
        """
        The config of a run from the arguments :func:`~sb3_ecpp.training.train_model` records (``config.yaml``'s
        ``arguments``, where the cloning weight is one of the overrides).
        """
        overrides = dict(arguments.get("overrides") or {})
        demonstrations = int(arguments.get("demonstrations", 0))
        bc_coef = float(overrides.pop("bc_coef", DEMONSTRATION_DEFAULTS["bc_coef"]))
        return cls(algo=arguments.get("algo", "discrete_sac"), view=arguments.get("view", "egocentric"),
                   extractor=arguments.get("extractor", "mlp"), history=int(arguments.get("history", 1)),
                   paper=bool(arguments.get("paper", False)),
                   observation_mode=(arguments.get("env_kwargs") or {}).get("observation_mode"),
                   demonstrations=demonstrations, pretrain_steps=int(arguments.get("pretrain_steps", 0)),
                   bc_coef=bc_coef, eval_freq=int(arguments.get("eval_freq", 0)),
                   eval_episodes=int(arguments.get("eval_episodes", 3)),
                   deterministic_eval=arguments.get("deterministic_eval"), overrides=overrides,
                   env=dict(arguments.get("env_kwargs") or {}), timesteps=int(arguments.get("timesteps", 30_000)),
                   seed=int(arguments.get("seed", 0)))

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "TrainConfig":
        """A config from :meth:`to_dict`'s output (unknown keys are refused, naming them)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}; known: {', '.join(sorted(known))}")
        return cls(**data)


#: The named recipes: the package's and the paper's.
PRESETS: Dict[str, TrainConfig] = {
    "recipe": TrainConfig(),
    "paper": TrainConfig(view="global", extractor="paper", paper=True, observation_mode="paper", demonstrations=0,
                         pretrain_steps=0),
}

#: The env ids the Zoo file configures, with their budgets (a new map per reset needs more steps).
ZOO_BUDGETS: Dict[str, float] = {"sb3_ecpp/EnergyCoverage-Map1-v0": 3e4, "sb3_ecpp/EnergyCoverage-Map2-v0": 3e4,
                                 "sb3_ecpp/EnergyCoverage-Map3-v0": 3e4, "sb3_ecpp/EnergyCoverage-v0": 1e5}


#: Budgets of the Zoo files that read the whole field (a larger input, slower to learn from).
ZOO_GLOBAL_BUDGETS: Dict[str, float] = {"sb3_ecpp/EnergyCoverage-Map1-v0": 2e5, "sb3_ecpp/EnergyCoverage-Map2-v0": 3e5,
                                        "sb3_ecpp/EnergyCoverage-Map3-v0": 3e5, "sb3_ecpp/EnergyCoverage-v0": 1e6}


def zoo_value(value: Any) -> Any:
    """A setting as the Zoo's YAML holds it: dicts as the ``dict(...)`` strings the Zoo evaluates, classes by name
    (``sb3_ecpp.zoo`` puts the package's extractor in the Zoo's namespace)."""
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{k}={zoo_value(v) if isinstance(v, (dict, type)) else repr(v)}"
                                   for k, v in value.items()) + ")"
    if isinstance(value, type):
        return value.__name__
    return value


def zoo_hyperparameters(config: TrainConfig = PRESETS["recipe"], budgets: Optional[Dict[str, float]] = None,
                        policy: Optional[str] = None) -> Dict[str, Dict[str, Any]]:
    """
    ``config`` as the RL Zoo's hyperparameter file (``--conf-file``) for the env ids of ``budgets`` (default
    :data:`ZOO_BUDGETS`), each with its ``n_timesteps``: the algorithm's settings, the
    egocentric window and (for algorithms that cannot read masks) the SafetyShield as ``env_wrapper``, the
    observation mode as ``env_kwargs``. The Zoo cannot start from planner episodes, so the demonstrations and the
    cloning weight are left out.

    :param policy: another policy name (RecurrentPPO's ``CnnLstmPolicy`` on PPO's settings)
    """
    settings = config.replace(demonstrations=0).hyperparameters()
    entry: Dict[str, Any] = {"policy": settings.pop("policy")}
    if policy is not None:
        entry["policy"] = policy
    wrappers: List[Any] = ["sb3_ecpp.envs.wrappers.SafetyShield"] if config.shielded else []
    if config.view == "egocentric":
        wrappers.append({"sb3_ecpp.envs.wrappers.EgocentricView": {"radius": EGOCENTRIC_RADIUS}})
    if wrappers:
        entry["env_wrapper"] = wrappers
    observation = config.env_kwargs({}).get("observation_mode")
    if observation:
        entry["env_kwargs"] = {"observation_mode": observation}
    entry.update({k: zoo_value(v) for k, v in settings.items()})
    entry["monitor_kwargs"] = "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
    entry["callback"] = "sb3_ecpp.callbacks.CoverageMetricsCallback"
    return {env_id: {"n_timesteps": float(steps), **copy.deepcopy(entry)}
            for env_id, steps in (budgets or ZOO_BUDGETS).items()}


#: The Zoo files written from the recipe: file -> (what it is, its config, its budgets, the Zoo's algorithm, the
#: policy name if not the config's).
_GLOBAL_FAST = dict(view="global", extractor="fast", demonstrations=0)
ZOO_FILES: Dict[str, Any] = {
    "discrete_sac_egocentric.yml": ("the package's recipe (PRESETS['recipe']): the egocentric window read by an MLP",
                                    PRESETS["recipe"], ZOO_BUDGETS, "discrete_sac", None),
    "discrete_sac.yml": ("the whole field read by the pooled-attention extractor (fast on CPUs), with the recipe's "
                         "masks and 3-step returns", TrainConfig(**_GLOBAL_FAST), ZOO_GLOBAL_BUDGETS, "discrete_sac", None),
    "dqn.yml": ("the whole field read by the pooled-attention extractor, behind the SafetyShield (DQN cannot read "
                "masks)", TrainConfig(algo="dqn", **_GLOBAL_FAST), ZOO_GLOBAL_BUDGETS, "dqn", None),
    "qrdqn.yml": ("the whole field read by the pooled-attention extractor, behind the SafetyShield (QR-DQN cannot read "
                  "masks)", TrainConfig(algo="qrdqn", **_GLOBAL_FAST), ZOO_GLOBAL_BUDGETS, "qrdqn", None),
    "ppo.yml": ("the whole field read by the pooled-attention extractor, behind the SafetyShield (PPO cannot read "
                "masks)", TrainConfig(algo="ppo", **_GLOBAL_FAST), ZOO_GLOBAL_BUDGETS, "ppo", None),
    "ppo_lstm.yml": ("RecurrentPPO (sb3-contrib) with PPO's settings: its own LSTM on top of the pooled-attention "
                     "extractor, behind the SafetyShield", TrainConfig(algo="ppo", **_GLOBAL_FAST), ZOO_GLOBAL_BUDGETS,
                     "ppo_lstm", "CnnLstmPolicy"),
}


def write_zoo_files(folder: str = "zoo_configs") -> List[str]:
    """Write every file of :data:`ZOO_FILES` into ``folder``, each with a header saying what it is and how to run it."""
    import yaml

    written = []
    for name, (what, config, budgets, zoo_algo, policy) in ZOO_FILES.items():
        path = f"{folder}/{name}"
        header = (f"# RL Zoo hyperparameters for {zoo_algo}: {what}.\n"
                  "# Written from sb3_ecpp/recipe.py by `python -m sb3_ecpp.recipe`; a test fails if it drifts from it.\n"
                  + ("# The Zoo cannot start from planner episodes: the recipe's demonstrations are left out.\n"
                     if config.algo == "discrete_sac" else "")
                  + f"# Run: python -m sb3_ecpp.zoo train --algo {zoo_algo} --env sb3_ecpp/EnergyCoverage-Map1-v0 "
                  f"--conf-file {path}\n\n")
        with open(path, "w") as f:
            f.write(header + yaml.safe_dump(zoo_hyperparameters(config, budgets, policy), sort_keys=False, width=120))
        written.append(path)
    return written


if __name__ == "__main__":  # python -m sb3_ecpp.recipe: regenerate the Zoo files of the recipe
    print("wrote", ", ".join(write_zoo_files()))
