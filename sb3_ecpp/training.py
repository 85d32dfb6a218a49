"""Training runs: an algorithm trained on the coverage env with the recipe of :mod:`sb3_ecpp.recipe`, saved as it goes."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np
import yaml
from sb3_contrib import MaskablePPO, QRDQN
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_ecpp.callbacks import CoverageEvalCallback, CoverageMetricsCallback
from sb3_ecpp.checkpoints import LatestCheckpoint, StopOnSignal, checkpoint_state, load_latest
from sb3_ecpp.planners.demonstrator import collect_demonstrations
from sb3_ecpp.discrete_sac import DiscreteSAC
from sb3_ecpp.files import atomic_write_text, latest_checkpoint_set
from sb3_ecpp.trust import check_model_zip, check_trusted, write_signed
from sb3_ecpp.recipe import OBSERVATION_KEYS, TrainConfig, make_env_factory, recipe_env_kwargs

ALGORITHMS = {
    "discrete_sac": DiscreteSAC,
    "dqn": DQN,
    "qrdqn": QRDQN,
    "ppo": PPO,
    "maskable_ppo": MaskablePPO,
}
#: The keyword arguments of :func:`train_model` that say how a run is carried out, not what it trains.
RUN_OPTIONS = ("tensorboard_log", "device", "progress_bar", "verbose")


def bare_run(algo: str, env_kwargs: Dict[str, Any], timesteps: int,
             training_kwargs: Dict[str, Any]) -> Tuple[TrainConfig, Dict[str, Any]]:
    """
    A run of ``TrainConfig.bare(algo)`` from one dict that mixes its choices and how to carry it out (what
    ``sb3-ecpp train`` builds from its flags and ``compare.yaml`` keeps): the config, and the options of
    :func:`train_model` (:data:`RUN_OPTIONS`).
    """
    choices = {k: v for k, v in training_kwargs.items() if k not in RUN_OPTIONS}
    options = {k: v for k, v in training_kwargs.items() if k in RUN_OPTIONS}
    return TrainConfig.bare(algo, env=env_kwargs, timesteps=timesteps, **choices), options


def train_model(
    config: TrainConfig,
    out: Optional[Path] = None,
    *,
    callbacks: Optional[List[BaseCallback]] = None,
    tensorboard_log: Optional[str] = None,
    device: str = "auto",
    progress_bar: bool = False,
    verbose: int = 0,
) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Train the run ``config`` describes; save ``model.zip`` and ``config.yaml`` in ``out``.

    ``train_model(PRESETS["recipe"].replace(env={"map": "map1"}, timesteps=30_000), out="runs/x")`` is what
    ``sb3-ecpp train`` runs; ``train_model(TrainConfig.bare("dqn", env=...))`` trains the bare algorithm with the
    recipe's settings for it (no demonstrations, no checkpoint selection) -- :class:`~sb3_ecpp.recipe.TrainConfig`
    says what each choice means.

    Nothing is lost when ``out`` is given: ``config.yaml`` is written first (``status: running`` and the run's
    config), the best checkpoint goes to ``out/checkpoints/best_model.zip`` the moment it is found, and every
    ``eval_freq`` steps (2 000 without evaluations) the latest weights, the replay buffer and the selection state go
    to ``out/checkpoints/latest*``. Ctrl-C or SIGTERM saves them too and raises :class:`TrainingInterrupted`;
    :func:`resume_training` continues the run to its total steps.

    Algorithms that cannot read action masks (DQN, QR-DQN, PPO) train behind a :class:`SafetyShield`.
    With ``eval_freq > 0`` the policy is evaluated every ``eval_freq`` steps on a separate env
    (:class:`CoverageEvalCallback`, under ``eval/`` in TensorBoard) and the best checkpoint (coverage, then
    return) is the one returned and saved -- the final weights are saved as ``last_model.zip`` beside it.
    ``deterministic_eval`` left None samples DiscreteSAC's policy and takes the greedy action of the others.

    :param config: the run (e.g. ``PRESETS["recipe"].replace(env=..., timesteps=...)``)
    :param out: the run's folder (None: nothing written)
    :param callbacks: SB3 callbacks run beside the package's own
    :return: the model and its configuration (what ``config.yaml`` holds)
    """
    if not isinstance(config, TrainConfig):
        raise TypeError(f"config must be a TrainConfig (PRESETS['recipe'].replace(...) or TrainConfig.bare(algo, "
                        f"...)), got {type(config).__name__}")
    if config.pretrain_steps > 0 and config.demonstrations < 1:
        raise ValueError("pretrain_steps > 0 needs demonstrations >= 1")
    config = config.replace(env=config.env_kwargs(), deterministic_eval=_deterministic_eval(config))
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(_record(config, "running"), sort_keys=False))
    factory = config.make_env()
    settings = config.hyperparameters()
    model = ALGORITHMS[config.algo](settings.pop("policy"), make_vec_env(factory, n_envs=1, seed=config.seed),
                                    seed=config.seed, tensorboard_log=tensorboard_log, device=device,
                                    verbose=verbose, **settings)
    return _run(model, config, factory, out, None, callbacks, progress_bar, device)


def _deterministic_eval(config: TrainConfig) -> bool:
    """Checkpoints of DiscreteSAC are selected on its sampled policy, the others' on their greedy action."""
    return config.algo != "discrete_sac" if config.deterministic_eval is None else bool(config.deterministic_eval)


def _record(config: TrainConfig, status: str, **more: Any) -> Dict[str, Any]:
    """What ``config.yaml`` holds of a run at ``status``: the arguments, the config, and ``more``."""
    return dict(status=status, arguments=_arguments(config), train_config=_plain(config.to_dict()), **more)


def _arguments(config: TrainConfig) -> Dict[str, Any]:
    """The run as ``config.yaml``'s ``arguments`` record it (read by :meth:`TrainConfig.from_arguments`)."""
    overrides = dict(config.overrides)
    if config.demonstrations and config.bc_coef:
        overrides.setdefault("bc_coef", config.bc_coef)
    return dict(algo=config.algo, env_kwargs=_plain(config.env), timesteps=config.timesteps, seed=config.seed,
                extractor=config.extractor, history=config.history, paper=config.paper, overrides=_plain(overrides),
                view=config.view, eval_freq=config.eval_freq, eval_episodes=config.eval_episodes,
                deterministic_eval=config.deterministic_eval, demonstrations=config.demonstrations,
                pretrain_steps=config.pretrain_steps)


def _run(model: BaseAlgorithm, config: TrainConfig, factory: Callable[[], Any], out: Optional[Path],
         state: Optional[Dict[str, Any]], callbacks: Optional[List[BaseCallback]], progress_bar: bool,
         device: str) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """Train ``model`` (new, or restored from a checkpoint whose ``state.yaml`` is ``state``) to
    ``config.timesteps``; save the run."""
    resumed = state is not None
    state = state or {}
    checkpoint_dir = None if out is None else out / CHECKPOINTS
    demo_summary = _add_demonstrations(model, config, factory, resumed, state)
    run_callbacks: List[BaseCallback] = [CoverageMetricsCallback(), *(callbacks or [])]
    selection = None
    if config.eval_freq > 0:
        selection = CoverageEvalCallback(make_vec_env(factory, n_envs=1, seed=config.seed + 10_000),
                                         n_eval_episodes=config.eval_episodes, eval_freq=config.eval_freq,
                                         deterministic=bool(config.deterministic_eval), verbose=0,
                                         best_model_save_path=None if checkpoint_dir is None else str(checkpoint_dir))
        if state.get("best_step") is not None:  # the selection goes on where it stopped
            assert checkpoint_dir is not None
            selection.best_score = (state["best_coverage_pct"], state["best_return"])
            selection.best_timestep = state["best_step"]
            best = ALGORITHMS[config.algo].load(checkpoint_dir / "best_model.zip", device=device)
            selection.best_parameters = best.get_parameters()
        run_callbacks.append(selection)
    latest = None
    if checkpoint_dir is not None:
        latest = LatestCheckpoint(checkpoint_dir, config.eval_freq or 2_000, selection,
                                  pretrain_loss=demo_summary and demo_summary.get("pretrain_loss"))
        run_callbacks.append(latest)
    start = time.time() - float(state.get("train_seconds", 0.0))
    if latest is not None:
        latest.started = start
    try:
        with StopOnSignal() as stop:
            model.learn(config.timesteps - model.num_timesteps, callback=[*run_callbacks, stop],
                        progress_bar=progress_bar,
                        reset_num_timesteps=not resumed,
                        tb_log_name="DiscreteSAC" if config.algo == "discrete_sac" else config.algo)
    except KeyboardInterrupt:
        if latest is None or out is None:
            raise
        latest.save(time.time() - start)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(
            _record(config, "interrupted", step=int(model.num_timesteps)), sort_keys=False))
        raise TrainingInterrupted(out, int(model.num_timesteps), config.timesteps) from None
    train_seconds = round(time.time() - start, 1)
    if selection is not None and selection.best_parameters is not None:
        if out is not None:
            write_signed(out / "last_model.zip", model.save)  # the final weights, before the best checkpoint replaces them
        model.set_parameters(selection.best_parameters, exact_match=True)
    settings = config.hyperparameters()
    summary = _record(config, "complete", algo=config.algo, env_kwargs=_plain(config.env), timesteps=config.timesteps,
                      seed=config.seed, extractor=config.extractor, history=config.history, paper=config.paper,
                      shield=config.shielded, view=config.view, train_seconds=train_seconds,
                      deterministic_eval=config.deterministic_eval, demonstrations=demo_summary,
                      hyperparameters=_plain(settings))
    if selection is not None:
        summary["checkpoint"] = dict(eval_freq=config.eval_freq, eval_episodes=config.eval_episodes,
                                     best_step=selection.best_timestep,
                                     best_coverage_pct=float(selection.best_score[0]),
                                     best_return=float(selection.best_score[1]))
        if selection.last_summary is not None:  # the final weights' evaluation, beside the chosen one's
            summary["checkpoint"].update(last_coverage_pct=float(selection.last_summary["coverage_pct"].mean),
                                         last_path_length=float(selection.last_summary["path_length"].mean))
    if out is not None:
        write_signed(out / "model.zip", model.save)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(summary, sort_keys=False))
    return model, summary


def _add_demonstrations(model: BaseAlgorithm, config: TrainConfig, factory: Callable[[], Any], resumed: bool,
                        state: Dict[str, Any]) -> Optional[Dict[str, Any]]:
    """Give DiscreteSAC the config's planner episodes (and clone them before a new run); what they were."""
    if config.demonstrations < 1:
        return None
    assert isinstance(model, DiscreteSAC)
    demos = collect_demonstrations(factory, config.demonstrations, seed=config.seed + 20_000)
    # on resume they are in the saved replay buffer already; the cloning term needs them again
    model.add_demonstrations(demos, to_replay_buffer=not resumed)
    summary = dict(episodes=config.demonstrations, transitions=len(demos), pretrain_steps=config.pretrain_steps,
                   coverage_pct=100.0 * float(np.mean([e["coverage"] for e in demos.episodes])),
                   path_length=float(np.mean([e["path_length"] for e in demos.episodes])))
    if resumed:
        summary["pretrain_loss"] = state.get("pretrain_loss")
    elif config.pretrain_steps > 0:
        summary["pretrain_loss"] = model.pretrain_actor(config.pretrain_steps)
    return summary


#: Where a run keeps its checkpoints: ``best_model.zip`` and the latest set (``model.zip``, ``replay_buffer.pkl``,
#: ``state.yaml``) in a folder named by the pointer file ``LATEST`` (:func:`sb3_ecpp.files.write_checkpoint_set`).
CHECKPOINTS = "checkpoints"


class TrainingInterrupted(Exception):
    """Training stopped by Ctrl-C or SIGTERM; the latest checkpoint is on disk and :func:`resume_training` goes on."""

    def __init__(self, out: Path, step: int, timesteps: int, resume_command: Optional[str] = None):
        self.out, self.step, self.timesteps = out, step, timesteps
        self.resume_command = resume_command or f"sb3-ecpp train --resume {out}"
        super().__init__(f"training interrupted at step {step} of {timesteps}; everything is saved in {out}. "
                         f"Resume with: {self.resume_command}")


def resume_training(out: Path, *, callbacks: Optional[List[BaseCallback]] = None,
                    tensorboard_log: Optional[str] = None, device: str = "auto", progress_bar: bool = False,
                    trusted: bool = True, timesteps: Optional[int] = None) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Continue an interrupted :func:`train_model` run in ``out`` to its total steps, from its latest checkpoint; or,
    with ``timesteps``, any run (a complete one too) to that many steps in all, as SB3's
    ``learn(reset_num_timesteps=False)`` goes on.

    The weights, optimisers, replay buffer, step count and best checkpoint so far are restored; the random
    generators' states are not (SB3 does not save them), so the continuation is not bit-identical to an
    uninterrupted run.

    :param trusted: False: unpickle the checkpoint only if this user's sb3-ecpp wrote it (:mod:`sb3_ecpp.trust`),
        else raise :class:`~sb3_ecpp.trust.UntrustedFileError`
    :param timesteps: the run's new total of env steps (None: the recorded one); the training goes on from the
        latest checkpoint set, whose step must be below it
    """
    out = Path(out)
    config_file = out / "config.yaml"
    if not config_file.exists():
        raise FileNotFoundError(f"--resume {out}: no config.yaml there; is it the --out of a train run?")
    try:
        recorded = yaml.safe_load(config_file.read_text()) or {}
    except yaml.YAMLError as error:
        raise ValueError(f"--resume {out}: config.yaml is not valid YAML ({error})") from None
    if not isinstance(recorded, dict) or "arguments" not in recorded:
        raise ValueError(f"--resume {out}: config.yaml holds no run arguments (written by an older version?)")
    if recorded.get("status") == "complete" and timesteps is None:
        raise ValueError(f"--resume {out}: that run is complete ({recorded['arguments']['timesteps']} steps); "
                         "give a larger total (--timesteps N, timesteps=N) to go on")
    latest = latest_checkpoint_set(out / CHECKPOINTS)
    if latest is None:
        raise FileNotFoundError(f"--resume {out}: no checkpoint yet (the run stopped before its first one); "
                                "start it again")
    if timesteps is not None:
        done = int(checkpoint_state(latest).get("step", 0))
        if int(timesteps) <= done:
            raise ValueError(f"--timesteps {timesteps}: the run in {out} has done {done} steps already; give more")
    for file in (latest / "model.zip", latest / "replay_buffer.pkl", out / CHECKPOINTS / "best_model.zip"):
        if file.exists():
            if file.suffix == ".zip":
                check_model_zip(file)
            check_trusted(file, trusted, "replay buffer" if file.suffix == ".pkl" else "checkpoint")
    config = TrainConfig.from_arguments(recorded["arguments"])
    if timesteps is not None:
        config = config.replace(timesteps=int(timesteps))
    factory = config.make_env()
    loaded = load_latest(out / CHECKPOINTS, ALGORITHMS[config.algo], make_vec_env(factory, n_envs=1, seed=config.seed),
                         device=device, tensorboard_log=tensorboard_log)
    assert loaded is not None  # the latest set was found above
    model, state = loaded
    return _run(model, config, factory, out, state, callbacks, progress_bar, device)


class TrainedPolicy:
    """A trained SB3 model with the env wrapping it was trained with (frame history, shield) for evaluation."""

    def __init__(self, model: BaseAlgorithm, config: Dict[str, Any]):
        self.model = model
        self.config = config

    @classmethod
    def load(cls, path: Path, device: str = "auto", trusted: bool = True) -> "TrainedPolicy":
        """
        A model saved by :func:`train_model`: a run folder (``model.zip`` and ``config.yaml``) or a model zip.

        :param trusted: False: load the zip (a pickle) only if this user's sb3-ecpp wrote it (:mod:`sb3_ecpp.trust`)
        :raises ValueError: naming the file, when the config is not a run's config or the zip is not a model of
            the algorithm the config names, is over the size caps, or (``trusted=False``) was not written here
        """
        path = Path(path)
        folder = path if path.is_dir() else path.parent
        config_file = folder / "config.yaml"
        config: Any = {"algo": "discrete_sac"}
        if config_file.exists():
            try:
                config = yaml.safe_load(config_file.read_text())
            except (yaml.YAMLError, UnicodeDecodeError) as error:
                raise ValueError(f"{config_file} is not valid YAML ({type(error).__name__})") from None
            if not isinstance(config, dict):
                raise ValueError(f"{config_file} does not hold a run's settings (got {type(config).__name__})")
        algo = config.get("algo", "discrete_sac")
        if algo not in ALGORITHMS:
            raise ValueError(f"{config_file}: unknown algo {algo!r}; known: {', '.join(ALGORITHMS)}")
        model_file = folder / "model.zip" if path.is_dir() else path
        if not model_file.exists():
            raise FileNotFoundError(f"no model at {model_file}")
        check_model_zip(model_file)
        check_trusted(model_file, trusted)
        try:
            model = ALGORITHMS[algo].load(model_file, device=device)
        except Exception as error:  # noqa: BLE001 - SB3 raises whatever the zip's broken part gives
            raise ValueError(f"{model_file} is not a {algo} model saved by SB3 ({type(error).__name__}: "
                             f"{str(error).splitlines()[0] if str(error) else 'unreadable'})") from None
        return cls(model, config)

    @property
    def train_config(self) -> TrainConfig:
        """The run's choices as a :class:`~sb3_ecpp.recipe.TrainConfig` (from ``config.yaml``)."""
        if "train_config" in self.config:
            return TrainConfig.from_dict(self.config["train_config"])
        return TrainConfig.from_arguments(self.config.get("arguments") or self.config)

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
