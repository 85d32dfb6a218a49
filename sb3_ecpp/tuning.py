"""Optuna tuning of the reward weights psi (and optionally DiscreteSAC's settings).

Each trial trains DiscreteSAC with sampled weights and scores it on held-out evaluation seeds with
:func:`sb3_ecpp.evaluation.evaluate`. The objective is coverage; violations are a constraint (``trial.set_constraint``:
feasible when the mean violations per episode are at most ``max_violations``), or,
with ``multi_objective=True``, a second objective to minimise (the study then has a Pareto front).
Intermediate evaluations feed a median pruner, which starts judging at the middle evaluation of a trial and after
five finished trials; a trial whose losses go NaN is pruned.

Several workers may share one study (the same name and storage): each seeds its sampler differently (the seed is in
every trial's ``sampler_seed`` attribute; the parameters themselves are in the study), and on SQLite or PostgreSQL
each trial sends a heartbeat, so the trial of a worker that was killed is marked failed and tried once more by the
next worker that starts.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import yaml
from stable_baselines3.common.callbacks import BaseCallback

from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.extras import require
from sb3_ecpp.files import atomic_write, atomic_write_text
from sb3_ecpp.recipe import PRESETS, TrainConfig, hyperparameters, make_env_factory, recipe_env_kwargs
from sb3_ecpp.training import train_model

optuna = require("optuna", "tune", "tuning (sb3_ecpp.tuning, sb3-ecpp tune)")

#: Seconds between a running trial's heartbeats, and after how many without one a trial counts as dead.
HEARTBEAT_INTERVAL, HEARTBEAT_GRACE = 30, 120

CONSTRAINT_KEY = "violations"


@dataclass
class TuningConfig:
    """
    What a trial trains and how it is scored.

    :param env_kwargs: env arguments (the map, the battery, ...); ``reward_weights`` is what the study samples
    :param timesteps: training steps per trial
    :param eval_episodes: evaluation episodes at each evaluation
    :param n_evaluations: evaluations during training (for pruning); the last one is the score
    :param seed: training seed; evaluation uses ``seed + 1000`` onward (held out)
    :param tune_algorithm: also sample learning rates, gamma, tau and the target-entropy ratio
    :param max_violations: feasibility bound on mean violations per episode
    :param algo_overrides: fixed DiscreteSAC settings on top of the recipe
    :param view: what the policy sees, as in :func:`sb3_ecpp.training.train_model`
    :param extractor: the features extractor, as in :func:`sb3_ecpp.training.train_model`
    :param deterministic_eval: score with greedy actions (default: sample the policy, as the recipe evaluates)
    """

    env_kwargs: Dict[str, Any] = field(default_factory=lambda: {"map": "map1"})
    timesteps: int = 20_000
    eval_episodes: int = 3
    n_evaluations: int = 4
    seed: int = 0
    tune_algorithm: bool = False
    max_violations: float = 0.0
    algo_overrides: Dict[str, Any] = field(default_factory=dict)
    view: str = PRESETS["recipe"].view
    extractor: str = PRESETS["recipe"].extractor
    deterministic_eval: bool = False


def sample_parameters(trial: optuna.Trial, tune_algorithm: bool) -> Dict[str, Any]:
    params: Dict[str, Any] = {
        "psi1": trial.suggest_float("psi1", 0.3, 1.5),
        "psi2": trial.suggest_float("psi2", 0.1, 1.0),
        "psi3": trial.suggest_float("psi3", 0.1, 1.5),
    }
    if tune_algorithm:
        params.update(
            learning_rate=trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True),
            critic_learning_rate=trial.suggest_float("critic_learning_rate", 1e-4, 1e-2, log=True),
            gamma=trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
            tau=trial.suggest_float("tau", 0.001, 0.05, log=True),
            target_entropy_ratio=trial.suggest_float("target_entropy_ratio", 0.1, 0.9),
        )
    return params


class TrialEvalCallback(BaseCallback):
    """Evaluate every ``eval_freq`` steps, report the coverage to the trial and stop when it should be pruned."""

    def __init__(self, trial: optuna.Trial, eval_freq: int, evaluate_fn, multi_objective: bool):
        super().__init__()
        self.trial = trial
        self.eval_freq = eval_freq
        self.evaluate_fn = evaluate_fn
        self.multi_objective = multi_objective
        self.n_reports = 0
        self.is_pruned = False
        self.diverged = False

    def _on_step(self) -> bool:
        losses = [v for k, v in self.model.logger.name_to_value.items() if k.endswith("_loss")]
        if any(not math.isfinite(v) for v in losses):
            self.diverged = True
            return False
        if self.n_calls % self.eval_freq == 0:
            coverage, _ = self.evaluate_fn(self.model)
            self.n_reports += 1
            if not self.multi_objective:  # Optuna prunes single-objective studies only
                self.trial.report(coverage, self.n_reports)
                if self.trial.should_prune():
                    self.is_pruned = True
                    return False
        return True


def check_overrides(overrides: Dict[str, Any]) -> None:
    """Refuse ``algo_overrides`` that DiscreteSAC does not take, or numbers that are not numbers, naming the key."""
    import inspect
    import numbers

    from sb3_ecpp.discrete_sac import DiscreteSAC
    from sb3_ecpp.discrete_sac.discrete_sac import check_settings

    parameters = inspect.signature(DiscreteSAC.__init__).parameters
    for key, value in overrides.items():
        if key not in parameters or key in ("self", "policy", "env"):
            raise ValueError(f"--algo-overrides: DiscreteSAC has no setting {key!r}")
        default = parameters[key].default
        numeric = isinstance(default, numbers.Real) and not isinstance(default, bool)
        if numeric and (isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value)):
            raise ValueError(f"--algo-overrides: {key} must be a finite number, got {value!r}")
    try:
        check_settings(**overrides)  # the ranges the constructor checks, before any trial starts
    except ValueError as error:
        raise ValueError(f"--algo-overrides: {error}") from None


def check_budget(config: TuningConfig) -> None:
    """Refuse a trial budget that would train nothing: DiscreteSAC learns only after ``learning_starts`` steps."""
    check_overrides(config.algo_overrides)
    settings = {**hyperparameters("discrete_sac", config.extractor, view=config.view), **config.algo_overrides}
    starts = int(settings.get("learning_starts", 0))
    if config.timesteps <= starts:
        raise ValueError(f"--timesteps {config.timesteps} trains nothing: DiscreteSAC learns only after "
                         f"learning_starts={starts} steps; give more timesteps or a smaller learning_starts in "
                         "--algo-overrides")


def objective(trial: optuna.Trial, config: TuningConfig, multi_objective: bool = False):
    params = sample_parameters(trial, config.tune_algorithm)
    env_kwargs = {**config.env_kwargs, "reward_weights": (params["psi1"], params["psi2"], params["psi3"])}
    algo = {k: v for k, v in params.items() if not k.startswith("psi")}
    eval_factory = make_env_factory(recipe_env_kwargs(env_kwargs, config.view), view=config.view)
    last_summary: Dict[str, Any] = {}

    def score(model) -> tuple:
        result = evaluate(model, eval_factory, n_episodes=config.eval_episodes, seed=config.seed + 1000,
                          deterministic=config.deterministic_eval)
        last_summary.update(result.summary)
        return result.summary["coverage_pct"].mean, result.summary["violations"].mean

    eval_freq = max(1, config.timesteps // max(config.n_evaluations, 1))
    callback = TrialEvalCallback(trial, eval_freq, score, multi_objective)
    overrides = {**config.algo_overrides, **algo}
    try:
        run = TrainConfig.bare("discrete_sac", env=env_kwargs, timesteps=config.timesteps, seed=config.seed,
                               overrides=overrides, view=config.view, extractor=config.extractor,
                               deterministic_eval=config.deterministic_eval)
        model, _ = train_model(run, callbacks=[callback])
    except (RuntimeError, ValueError) as error:
        # a diverged network shows up as NaN probabilities inside torch before any loss is logged
        if "nan" in str(error).lower() or "inf" in str(error).lower():
            raise optuna.TrialPruned(f"training diverged: {error}") from error
        raise
    if callback.diverged:
        raise optuna.TrialPruned("training diverged (a loss became NaN)")
    if callback.is_pruned:
        raise optuna.TrialPruned()
    coverage, violations = score(model)
    if not (math.isfinite(coverage) and math.isfinite(violations)):
        raise optuna.TrialPruned("the evaluation returned NaN")
    if not multi_objective:
        trial.set_constraint(CONSTRAINT_KEY, violations - config.max_violations)
    trial.set_user_attr("violations", violations)
    trial.set_user_attr("path_length", float(last_summary["path_length"].mean))
    trial.set_user_attr("stranded", float(last_summary["stranded"].mean))
    return (coverage, violations) if multi_objective else coverage


def is_feasible(trial: optuna.trial.FrozenTrial) -> bool:
    """Whether a finished trial met the violations constraint (a trial without a constraint value did not)."""
    return CONSTRAINT_KEY in trial.constraints and trial.constraints[CONSTRAINT_KEY] <= 0


def storage_for(storage: Optional[str], out: Path,
                heartbeat: Tuple[int, int] = (HEARTBEAT_INTERVAL, HEARTBEAT_GRACE)) -> optuna.storages.BaseStorage:
    """
    ``None``: a SQLite file in ``out``; a ``*.log`` / ``*.journal`` path: a journal file; else an RDB URL (SQLite,
    PostgreSQL, ...). RDB storages get heartbeats (``heartbeat``: seconds between beats, and without one before a
    trial counts as dead) and one retry of the trials of killed workers.

    :raises ValueError: naming ``--storage`` when the storage cannot be opened
    """
    if storage is None:
        out.mkdir(parents=True, exist_ok=True)
        url = f"sqlite:///{(out / 'study.db').resolve()}"
    elif storage.endswith((".log", ".journal")) and "://" not in storage:
        from optuna.storages.journal import JournalFileBackend

        try:
            return optuna.storages.JournalStorage(JournalFileBackend(storage))
        except OSError as error:
            raise ValueError(f"--storage {storage}: cannot open the journal file ({error})") from None
    else:
        url = storage
    try:
        import inspect

        # Optuna 4.9 renamed the callback that handles the trials of dead workers, and its retry class
        if "heartbeat_stale_trial_callback" in inspect.signature(optuna.storages.RDBStorage).parameters:
            retry = {"heartbeat_stale_trial_callback": optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)}
        else:
            retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}
        return optuna.storages.RDBStorage(url, heartbeat_interval=heartbeat[0], grace_period=heartbeat[1], **retry)
    except Exception as error:  # noqa: BLE001 - SQLAlchemy's errors depend on the URL's driver
        message = str(error).splitlines()[0] if str(error) else ""
        raise ValueError(f"--storage {url}: cannot open the study storage ({type(error).__name__}: {message}); "
                         "give a SQLite file URL (sqlite:///study.db), a PostgreSQL URL or a journal file "
                         "(study.log)") from None


def _create_or_load(storage: Optional[str], out: Path, heartbeat: Tuple[int, int],
                    **kwargs: Any) -> Tuple[optuna.Study, Any]:
    """``optuna.create_study(load_if_exists=True)`` on :func:`storage_for`, and that storage; retried: workers
    started together on a fresh database race to create its tables and the study, and the loser sees an integrity
    error."""
    for attempt in range(5):
        try:
            opened = storage_for(storage, out, heartbeat)
            return optuna.create_study(storage=opened, **kwargs), opened
        except Exception as error:  # noqa: BLE001 - SQLAlchemy's errors depend on the database driver
            text = f"{type(error).__name__} {error}".lower()
            if attempt == 4 or "integrity" not in text and "exists" not in text:
                raise
            time.sleep(0.5 + attempt)
    raise AssertionError("unreachable")


def run_study(
    study_name: str,
    storage: Optional[str],
    n_trials: Optional[int],
    config: TuningConfig,
    out: Union[str, Path] = "ecpp_output/tune",
    multi_objective: bool = False,
    n_jobs: int = 1,
    write_outputs: bool = True,
    timeout: Optional[float] = None,
    enqueue: Sequence[Dict[str, Any]] = (),
    heartbeat: Tuple[int, int] = (HEARTBEAT_INTERVAL, HEARTBEAT_GRACE),
) -> optuna.Study:
    """
    Create or resume (by name) a study, run ``n_trials`` more trials, and write its outputs to ``out``.

    :param timeout: stop starting trials after this many seconds (``n_trials`` may then be ``None``)
    :param enqueue: parameter sets to try first (e.g. the paper's weights, to compare under equal conditions)
    :param heartbeat: RDB storages: seconds between a trial's heartbeats, and without one before it counts as dead

    :return: the study
    """
    out = Path(out)
    check_budget(config)
    # Workers sharing a study each draw their own parameters: the seed mixes the config's with this process and
    # the time, and each trial records it. The TPE sampler reads the constraint each trial sets.
    sampler_seed = (config.seed * 1_000_003 + os.getpid() * 7_919 + time.time_ns()) % 2**32
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, multivariate=False)
    # The median is taken over finished trials only, i.e. over survivors, so a long study stops most trials
    # (230 of 246 in benchmarks/results/tune_weights.md); five finished trials and the middle evaluation at least
    # keep the first judgements from resting on one or two trials and on barely trained policies.
    pruner = optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=max(1, (config.n_evaluations + 1) // 2))
    study, opened = _create_or_load(
        storage,
        out,
        heartbeat,
        study_name=study_name,
        load_if_exists=True,
        sampler=sampler,
        pruner=pruner,
        directions=["maximize", "minimize"] if multi_objective else ["maximize"],
    )
    expected = 2 if multi_objective else 1
    if len(study.directions) != expected:
        kinds = {1: "single-objective", 2: "multi-objective (coverage, violations)"}
        raise ValueError(f"study {study_name!r} in that storage is {kinds.get(len(study.directions), 'different')}; "
                         f"{'--multi-objective needs' if multi_objective else 'without --multi-objective use'} "
                         "another --study-name")
    for params in enqueue:
        study.enqueue_trial(dict(params), skip_if_exists=True)
    journal = isinstance(opened, optuna.storages.JournalStorage)
    if journal:  # journal files have no heartbeat of Optuna's: the package gives them one
        retry_stale_journal_trials(study, opened, grace=heartbeat[1])
    interrupted: List[int] = []

    def run_trial(trial: optuna.Trial):
        trial.set_user_attr("sampler_seed", sampler_seed)
        beat = JournalHeartbeat(opened, trial, heartbeat[0]) if journal else None
        try:
            return objective(trial, config, multi_objective)
        except KeyboardInterrupt:
            # Ctrl-C: end this trial cleanly (no traceback), run its parameters first next time, stop the study
            trial.set_user_attr("interrupted", True)
            study.enqueue_trial(trial.params, user_attrs={"retry_of": trial.number})
            interrupted.append(trial.number)
            study.stop()
            raise optuna.TrialPruned("interrupted by Ctrl-C; its parameters run again first next time") from None
        finally:
            if beat is not None:
                beat.stop()

    study.optimize(run_trial, n_trials=n_trials, n_jobs=n_jobs, timeout=timeout, catch=(ValueError,))
    if write_outputs:
        write_study_outputs(study, out, multi_objective)
    if interrupted:
        raise TuningInterrupted(f"trial {interrupted[0]} of study {study_name!r} was stopped; the next "
                                f"`sb3-ecpp tune` of this study runs its parameters again first")
    return study


class TuningInterrupted(KeyboardInterrupt):
    """A tuning worker stopped by Ctrl-C: its trial ended as pruned (``interrupted``) and is queued again."""


class JournalHeartbeat:
    """
    A running trial's heartbeat in a journal storage: its ``heartbeat`` system attribute set to the time every
    ``interval`` seconds from a thread, so that :func:`retry_stale_journal_trials` can tell a dead worker's trial
    (killed with -9, a lost machine) from a live one, as Optuna's heartbeat does for RDB storages.
    """

    def __init__(self, storage: optuna.storages.BaseStorage, trial: optuna.Trial, interval: float):
        import threading

        self._storage, self._trial_id, self._interval = storage, trial._trial_id, float(interval)
        self._stopped = threading.Event()
        self._beat()
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"heartbeat-trial-{trial.number}")
        self._thread.start()

    def _beat(self) -> None:
        self._storage.set_trial_system_attr(self._trial_id, "heartbeat", time.time())

    def _run(self) -> None:
        while not self._stopped.wait(self._interval):
            try:
                self._beat()
            except Exception:  # noqa: BLE001 - the trial finished meanwhile: nothing left to beat for
                return

    def stop(self) -> None:
        self._stopped.set()
        self._thread.join()


def retry_stale_journal_trials(study: optuna.Study, storage: optuna.storages.BaseStorage, grace: float) -> List[int]:
    """
    Mark failed the running trials of a journal study whose last heartbeat (or start) is older than ``grace``
    seconds, and queue their parameters again (``retry_of``): what Optuna's heartbeat does for RDB storages.

    :return: the numbers of the trials marked failed
    """
    now = time.time()
    failed = []
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        start = trial.datetime_start.timestamp() if trial.datetime_start else now
        if now - float(trial.system_attrs.get("heartbeat", start)) <= grace:
            continue
        try:
            storage.set_trial_state_values(trial._trial_id, optuna.trial.TrialState.FAIL)
        except Exception:  # noqa: BLE001 - another worker marked it first
            continue
        study.enqueue_trial(trial.params, user_attrs={"retry_of": trial.number})
        failed.append(trial.number)
    return failed


def best_trials(study: optuna.Study, multi_objective: bool) -> List[optuna.trial.FrozenTrial]:
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        return []
    if multi_objective:
        return study.best_trials
    feasible = [t for t in complete if is_feasible(t)]
    return [max(feasible or complete, key=lambda t: t.value)]


def write_study_outputs(study: optuna.Study, out: Path, multi_objective: bool) -> None:
    """``trials.csv``, ``best_params.yml`` (a Zoo snippet) and PNG plots."""
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    atomic_write(out / "trials.csv", lambda path: study.trials_dataframe().to_csv(path, index=False))
    best = best_trials(study, multi_objective)
    if best:
        params = dict(best[0].params)
        weights = [params.pop(k) for k in ("psi1", "psi2", "psi3")]
        snippet = {
            "sb3_ecpp/EnergyCoverage-Map1-v0": {
                "env_kwargs": f"dict(reward_weights=({weights[0]:.3f}, {weights[1]:.3f}, {weights[2]:.3f}))",
                **{k: v for k, v in params.items()},
            }
        }
        atomic_write_text(out / "best_params.yml",
                          f"# best trial {best[0].number} of study {study.study_name!r}: values {best[0].values}\n"
                          + yaml.safe_dump(snippet, sort_keys=False))
    plots = {"optimization_history": optuna.visualization.matplotlib.plot_optimization_history}
    if multi_objective:
        plots = {"pareto_front": optuna.visualization.matplotlib.plot_pareto_front}
    elif len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]) >= 2:
        plots["param_importances"] = optuna.visualization.matplotlib.plot_param_importances
    for name, plot in plots.items():
        try:
            plot(study)
            plt.gcf().set_size_inches(7, 4.5)
            plt.tight_layout()
            plt.savefig(out / f"{name}.png", dpi=100)
        except (ValueError, RuntimeError) as error:  # e.g. importances with too few distinct values
            (out / f"{name}.txt").write_text(f"plot not drawn: {error}\n")
        finally:
            plt.close("all")
