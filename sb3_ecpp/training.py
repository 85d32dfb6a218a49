"""Training runs: an algorithm trained on the coverage env with the recipe of :mod:`sb3_ecpp.recipe`, saved as it goes."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import yaml
from sb3_contrib import MaskablePPO, QRDQN
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env

from sb3_ecpp.callbacks import CoverageEvalCallback, CoverageMetricsCallback
from sb3_ecpp.planners.demonstrator import collect_demonstrations
from sb3_ecpp.discrete_sac import DiscreteSAC
from sb3_ecpp.files import atomic_write_text, latest_checkpoint_set, write_checkpoint_set
from sb3_ecpp.trust import check_model_zip, check_trusted, sign, write_signed
from sb3_ecpp.recipe import OBSERVATION_KEYS, TrainConfig, make_env_factory, recipe_env_kwargs

ALGORITHMS = {
    "discrete_sac": DiscreteSAC,
    "dqn": DQN,
    "qrdqn": QRDQN,
    "ppo": PPO,
    "maskable_ppo": MaskablePPO,
}
def train_model(
    config: Union[str, TrainConfig],
    env_kwargs: Dict[str, Any],
    timesteps: int,
    out: Optional[Path] = None,
    *,
    seed: int = 0,
    tensorboard_log: Optional[str] = None,
    device: str = "auto",
    progress_bar: bool = False,
    verbose: int = 0,
    extra_callbacks: Optional[List[Any]] = None,
    _resume: bool = False,
    **choices: Any,
) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Train what ``config`` says on one env; save ``model.zip`` and ``config.yaml`` in ``out``.

    ``train_model(PRESETS["recipe"], {"map": "map1"}, 30_000, out="runs/x")`` is what ``sb3-ecpp train`` runs;
    ``train_model("dqn", ...)`` trains the bare algorithm with the recipe's settings for it (no demonstrations, no
    checkpoint selection) -- :class:`~sb3_ecpp.recipe.TrainConfig` says what each choice means.

    Nothing is lost when ``out`` is given: ``config.yaml`` is written first (``status: running`` and the arguments
    of this call), the best checkpoint goes to ``out/checkpoints/best_model.zip`` the moment it is found, and every
    ``eval_freq`` steps (2 000 without evaluations) the latest weights, the replay buffer and the selection state go
    to ``out/checkpoints/latest*``. Ctrl-C or SIGTERM saves them too and raises :class:`TrainingInterrupted`;
    :func:`resume_training` continues the run to its total steps.

    Algorithms that cannot read action masks (DQN, QR-DQN, PPO) train behind a :class:`SafetyShield`.
    With ``eval_freq > 0`` the policy is evaluated every ``eval_freq`` steps on a separate env
    (:class:`CoverageEvalCallback`, under ``eval/`` in TensorBoard) and the best checkpoint (coverage, then
    return) is the one returned and saved -- the final weights are saved as ``last_model.zip`` beside it.

    :param config: a :class:`~sb3_ecpp.recipe.TrainConfig` (e.g. ``PRESETS["recipe"]``) or an algorithm's name
        (:data:`~sb3_ecpp.recipe.ALGORITHM_NAMES`): ``TrainConfig(algo=name, demonstrations=0, pretrain_steps=0,
        bc_coef=0, eval_freq=0)``
    :param env_kwargs: the env (:class:`~sb3_ecpp.envs.EnergyCoverageEnv` keyword arguments)
    :param timesteps: env steps to train for
    :param out: the run's folder (None: nothing written)
    :param seed: seed of the model, the env and the demonstrations
    :param choices: :class:`~sb3_ecpp.recipe.TrainConfig` fields that replace the config's (``view="global"``,
        ``demonstrations=1``, ``overrides={...}``, ...). ``deterministic_eval`` left None samples DiscreteSAC's policy
        and takes the greedy action of the others: on the map it was trained and selected on, DiscreteSAC's greedy
        action did as well or better (benchmarks/results/training_budget.md); on maps it never saw it can cycle
        between covered cells, where the sampled policy moves on.
    :return: the model and its configuration (what ``config.yaml`` holds)
    """
    base = config if isinstance(config, TrainConfig) else TrainConfig(algo=config, demonstrations=0,
                                                                      pretrain_steps=0, bc_coef=0.0, eval_freq=0)
    unknown = sorted(set(choices) - {f.name for f in dataclasses.fields(TrainConfig)})
    if unknown:
        raise TypeError(f"train_model() got unknown choices {unknown}; TrainConfig has "
                        f"{', '.join(f.name for f in dataclasses.fields(TrainConfig))}")
    if choices.get("overrides") is None:
        choices.pop("overrides", None)
    chosen = base.replace(**choices)
    algo, view, extractor, history, paper = chosen.algo, chosen.view, chosen.extractor, chosen.history, chosen.paper
    eval_freq, eval_episodes, deterministic_eval = chosen.eval_freq, chosen.eval_episodes, chosen.deterministic_eval
    demonstrations, pretrain_steps = chosen.demonstrations, chosen.pretrain_steps
    overrides = dict(chosen.overrides)
    if demonstrations and chosen.bc_coef:
        overrides.setdefault("bc_coef", chosen.bc_coef)
    env_kwargs = chosen.env_kwargs(env_kwargs)
    if demonstrations < 0 or pretrain_steps < 0:
        raise ValueError(f"demonstrations and pretrain_steps must be >= 0, got {demonstrations} and {pretrain_steps}")
    if pretrain_steps > 0 and demonstrations < 1:
        raise ValueError("pretrain_steps > 0 needs demonstrations >= 1")
    if deterministic_eval is None:
        deterministic_eval = algo != "discrete_sac"
    arguments = dict(algo=algo, env_kwargs=_plain(env_kwargs), timesteps=timesteps, seed=seed, extractor=extractor,
                     history=history, paper=paper, overrides=_plain(overrides), view=view, eval_freq=eval_freq,
                     eval_episodes=eval_episodes, deterministic_eval=deterministic_eval,
                     demonstrations=demonstrations, pretrain_steps=pretrain_steps)
    checkpoint_dir = None if out is None else Path(out) / CHECKPOINTS
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        if not _resume:
            atomic_write_text(out / "config.yaml", yaml.safe_dump(dict(status="running", arguments=arguments),
                                                                  sort_keys=False))
    settings = chosen.hyperparameters()
    factory = make_env_factory(env_kwargs, history, chosen.shielded, view)
    env = make_vec_env(factory, n_envs=1, seed=seed)
    policy = settings.pop("policy")
    model = ALGORITHMS[algo](policy, env, seed=seed, tensorboard_log=tensorboard_log, device=device, verbose=verbose,
                             **settings)
    state: Dict[str, Any] = {}
    if _resume:
        assert checkpoint_dir is not None
        latest_set = latest_checkpoint_set(checkpoint_dir)
        assert latest_set is not None  # resume_training checked
        state = yaml.safe_load((latest_set / "state.yaml").read_text())
        model = ALGORITHMS[algo].load(latest_set / "model.zip", env=env, device=device,
                                      tensorboard_log=tensorboard_log)
        if hasattr(model, "load_replay_buffer") and (latest_set / "replay_buffer.pkl").exists():
            model.load_replay_buffer(latest_set / "replay_buffer.pkl")
    demo_summary = None
    if demonstrations > 0:
        assert isinstance(model, DiscreteSAC)
        demos = collect_demonstrations(factory, demonstrations, seed=seed + 20_000)
        # on resume they are in the saved replay buffer already; the cloning term needs them again
        model.add_demonstrations(demos, to_replay_buffer=not _resume)
        demo_summary = dict(episodes=demonstrations, transitions=len(demos), pretrain_steps=pretrain_steps,
                            coverage_pct=100.0 * float(np.mean([e["coverage"] for e in demos.episodes])),
                            path_length=float(np.mean([e["path_length"] for e in demos.episodes])))
        if pretrain_steps > 0 and not _resume:
            demo_summary["pretrain_loss"] = model.pretrain_actor(pretrain_steps)
        elif _resume:
            demo_summary["pretrain_loss"] = state.get("pretrain_loss")
    callbacks: List[Any] = [CoverageMetricsCallback(), *(extra_callbacks or [])]
    checkpoints = None
    if eval_freq > 0:
        eval_env = make_vec_env(factory, n_envs=1, seed=seed + 10_000)
        checkpoints = CoverageEvalCallback(eval_env, n_eval_episodes=eval_episodes, eval_freq=eval_freq,
                                           deterministic=deterministic_eval, verbose=0,
                                           best_model_save_path=None if checkpoint_dir is None else str(checkpoint_dir))
        if state.get("best_step") is not None:  # the selection goes on where it stopped
            checkpoints.best_score = (state["best_coverage_pct"], state["best_return"])
            checkpoints.best_timestep = state["best_step"]
            best = ALGORITHMS[algo].load(checkpoint_dir / "best_model.zip", device=device)  # type: ignore[operator]
            checkpoints.best_parameters = best.get_parameters()
        callbacks.append(checkpoints)
    latest = None
    if checkpoint_dir is not None:
        latest = LatestCheckpoint(checkpoint_dir, eval_freq or 2_000, checkpoints,
                                  pretrain_loss=demo_summary and demo_summary.get("pretrain_loss"))
        callbacks.append(latest)
    start = time.time() - float(state.get("train_seconds", 0.0))
    if latest is not None:
        latest.started = start
    try:
        with SigtermAsInterrupt():
            model.learn(timesteps - model.num_timesteps, callback=callbacks, progress_bar=progress_bar,
                        reset_num_timesteps=not _resume, tb_log_name=algo if algo != "discrete_sac" else "DiscreteSAC")
    except KeyboardInterrupt:
        if latest is None:
            raise
        latest.save(time.time() - start)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(dict(  # type: ignore[operator]
            status="interrupted", step=int(model.num_timesteps), arguments=arguments), sort_keys=False))
        raise TrainingInterrupted(out, int(model.num_timesteps), timesteps) from None
    train_seconds = round(time.time() - start, 1)
    if checkpoints is not None and checkpoints.best_parameters is not None:
        if out is not None:
            write_signed(out / "last_model.zip", model.save)  # the final weights, before the best checkpoint replaces them
        model.set_parameters(checkpoints.best_parameters, exact_match=True)
    config = dict(status="complete", arguments=arguments,
                  train_config=_plain(TrainConfig.from_arguments(arguments).to_dict()),
                  algo=algo, env_kwargs=_plain(env_kwargs), timesteps=timesteps, seed=seed, extractor=extractor,
                  history=history, paper=paper, shield=chosen.shielded, view=view, train_seconds=train_seconds,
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
        write_signed(out / "model.zip", model.save)
        atomic_write_text(out / "config.yaml", yaml.safe_dump(config, sort_keys=False))
    return model, config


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


class LatestCheckpoint(BaseCallback):
    """
    Every ``every`` steps: the latest weights, the replay buffer and the checkpoint selection state, on disk as one
    set that becomes current only once all of it is written; the previous set stays until then, so a run killed at
    any moment (``kill -9``, an OOM kill, a power loss) resumes from a complete checkpoint.
    """

    def __init__(self, folder: Path, every: int, selection: Optional[CoverageEvalCallback] = None,
                 pretrain_loss: Optional[float] = None):
        super().__init__()
        self.folder, self.every, self.selection, self.pretrain_loss = Path(folder), int(every), selection, pretrain_loss
        self.started = time.time()

    def _on_step(self) -> bool:
        if self.n_calls % self.every == 0:
            self.save(time.time() - self.started)
        return True

    def save(self, train_seconds: float) -> None:
        state: Dict[str, Any] = dict(step=int(self.model.num_timesteps), train_seconds=round(train_seconds, 1),
                                     pretrain_loss=self.pretrain_loss)
        if self.selection is not None and self.selection.best_timestep is not None:
            state.update(best_step=int(self.selection.best_timestep),
                         best_coverage_pct=float(self.selection.best_score[0]),
                         best_return=float(self.selection.best_score[1]))

        def write(folder: Path) -> None:
            self.model.save(folder / "model.zip")
            sign(folder / "model.zip")
            if hasattr(self.model, "save_replay_buffer"):
                self.model.save_replay_buffer(folder / "replay_buffer.pkl")
                sign(folder / "replay_buffer.pkl")
            (folder / "state.yaml").write_text(yaml.safe_dump(state, sort_keys=False))
            self.write_extra(folder)

        write_checkpoint_set(self.folder, state["step"], write)

    def write_extra(self, folder: Path) -> None:
        """Write what a subclass needs to resume into the new set's ``folder`` (nothing here)."""


class SigtermAsInterrupt:
    """
    Context manager: inside it, SIGTERM raises ``KeyboardInterrupt`` as Ctrl-C does, so that a run stopped by a job
    scheduler or ``kill`` is saved by the same ``except KeyboardInterrupt`` path; the previous handler comes back on
    exit. Outside the main thread (where Python cannot set signal handlers) it does nothing.
    """

    def __enter__(self):
        import signal
        import threading

        self._previous = None
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
        return self

    def __exit__(self, *exc):
        import signal

        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
        return False


def resume_training(out: Path, device: str = "auto", progress_bar: bool = False,
                    tensorboard_log: Optional[str] = None,
                    extra_callbacks: Optional[List[Any]] = None,
                    trusted: bool = True) -> Tuple[BaseAlgorithm, Dict[str, Any]]:
    """
    Continue an interrupted :func:`train_model` run in ``out`` to its total steps, from its latest checkpoint.

    The weights, optimisers, replay buffer, step count and best checkpoint so far are restored; the random
    generators' states are not (SB3 does not save them), so the continuation is not bit-identical to an
    uninterrupted run.

    :param trusted: False: unpickle the checkpoint only if this user's sb3-ecpp wrote it (:mod:`sb3_ecpp.trust`),
        else raise :class:`~sb3_ecpp.trust.UntrustedFileError`
    """
    out = Path(out)
    config_file = out / "config.yaml"
    if not config_file.exists():
        raise FileNotFoundError(f"--resume {out}: no config.yaml there; is it the --out of a train run?")
    try:
        config = yaml.safe_load(config_file.read_text()) or {}
    except yaml.YAMLError as error:
        raise ValueError(f"--resume {out}: config.yaml is not valid YAML ({error})") from None
    if not isinstance(config, dict) or "arguments" not in config:
        raise ValueError(f"--resume {out}: config.yaml holds no run arguments (written by an older version?)")
    if config.get("status") == "complete":
        raise ValueError(f"--resume {out}: that run is complete ({config['arguments']['timesteps']} steps)")
    latest = latest_checkpoint_set(out / CHECKPOINTS)
    if latest is None:
        raise FileNotFoundError(f"--resume {out}: no checkpoint yet (the run stopped before its first one); "
                                "start it again")
    for file in (latest / "model.zip", latest / "replay_buffer.pkl", out / CHECKPOINTS / "best_model.zip"):
        if file.exists():
            if file.suffix == ".zip":
                check_model_zip(file)
            check_trusted(file, trusted, "replay buffer" if file.suffix == ".pkl" else "checkpoint")
    arguments = dict(config["arguments"])
    algo, env_kwargs, timesteps, seed = (arguments.pop(k) for k in ("algo", "env_kwargs", "timesteps", "seed"))
    return train_model(algo, env_kwargs, timesteps, out, seed=seed, device=device, progress_bar=progress_bar,
                       tensorboard_log=tensorboard_log, extra_callbacks=extra_callbacks, _resume=True, **arguments)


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
