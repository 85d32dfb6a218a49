"""Optuna tuning: outputs, resuming, shared storage, pruning of NaN trials, the Pareto front."""

import os
import signal
import subprocess
import sys
import time

import optuna
import pytest

from sb3_ecpp.cli import main
from sb3_ecpp.tuning import CONSTRAINT_KEY, TuningConfig, best_trials, is_feasible, run_study

TINY = dict(env_kwargs={"map": "map1", "max_steps": 80}, timesteps=200, eval_episodes=1, n_evaluations=2,
            algo_overrides={"learning_starts": 100, "batch_size": 16, "policy_kwargs": {"net_arch": [32]}})


def tiny_cli(out, *extra):
    overrides = '{"learning_starts": 100, "batch_size": 16, "policy_kwargs": {"net_arch": [32]}}'
    return ["tune", "--timesteps", "200", "--eval-episodes", "1", "--n-evaluations", "2", "--algo-overrides",
            overrides, "--out", str(out), *extra]


@pytest.mark.slow  # 16 s: three trials and every output (the other studies here keep the default run's cover)
def test_three_trial_study_writes_its_outputs(tmp_path):
    study = run_study("three", None, 3, TuningConfig(**TINY), out=tmp_path)
    assert len(study.trials) == 3
    # the median pruner waits for five finished trials, so all three run to the end
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.COMPLETE] * 3
    for name in ("study.db", "trials.csv", "best_params.yml", "optimization_history.png"):
        assert (tmp_path / name).exists(), name
    assert "reward_weights" in (tmp_path / "best_params.yml").read_text()
    assert len((tmp_path / "trials.csv").read_text().splitlines()) == 4


@pytest.mark.slow  # 30 s: a worker killed and a study resumed
def test_study_resumes_from_sqlite_after_a_kill(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    # create the schema before the worker starts: two processes creating it at once race on alembic_version
    optuna.storages.RDBStorage(storage)
    command = [sys.executable, "-m", "sb3_ecpp.cli", *tiny_cli(tmp_path, "--study-name", "resume", "--n-trials", "50")]
    worker = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 240
    complete = 0
    while time.time() < deadline and complete < 2:
        time.sleep(2)
        try:
            trials = optuna.load_study(study_name="resume", storage=storage).trials
            complete = sum(t.state == optuna.trial.TrialState.COMPLETE for t in trials)
        except KeyError:
            continue
    worker.send_signal(signal.SIGKILL)
    worker.wait()
    assert complete >= 2, "the worker did not finish two trials in time"
    before = optuna.load_study(study_name="resume", storage=storage)
    kept = sum(t.state == optuna.trial.TrialState.COMPLETE for t in before.trials)
    assert main(tiny_cli(tmp_path, "--study-name", "resume", "--n-trials", "1")) == 0
    after = optuna.load_study(study_name="resume", storage=storage)
    assert sum(t.state == optuna.trial.TrialState.COMPLETE for t in after.trials) == kept + 1


@pytest.mark.slow  # 35 s: two worker processes
def test_two_workers_share_a_journal_study(tmp_path):
    journal = str(tmp_path / "study.log")
    command = [sys.executable, "-m", "sb3_ecpp.cli",
               *tiny_cli(tmp_path, "--study-name", "shared", "--storage", journal, "--n-trials", "2")]
    workers = [subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    for worker in workers:
        _, err = worker.communicate(timeout=400)
        assert worker.returncode == 0, err[-2000:]
    from optuna.storages.journal import JournalFileBackend

    study = optuna.load_study(study_name="shared", storage=optuna.storages.JournalStorage(JournalFileBackend(journal)))
    assert len(study.trials) == 4
    assert len({t.number for t in study.trials}) == 4
    # each worker seeds its own sampler: no trial repeats another's parameters
    assert len({tuple(sorted(t.params.items())) for t in study.trials}) == 4
    assert len({t.user_attrs["sampler_seed"] for t in study.trials}) == 2


def test_the_trial_of_a_killed_worker_is_marked_failed_and_retried(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    optuna.storages.RDBStorage(storage)
    worker = _start_long_trial(tmp_path, "killed", storage)  # once its parameters are stored, not before
    worker.send_signal(signal.SIGKILL)
    worker.communicate()
    time.sleep(3)  # past the grace period below since the dead trial's last heartbeat
    study = run_study("killed", storage, 1, TuningConfig(**TINY), out=tmp_path, heartbeat=(1, 2))
    states = {t.number: t.state for t in study.trials}
    assert states[0] == optuna.trial.TrialState.FAIL
    retried = [t for t in study.trials if t.system_attrs.get("failed_trial") == 0]
    assert len(retried) == 1 and retried[0].state == optuna.trial.TrialState.COMPLETE
    assert retried[0].params == study.trials[0].params


@pytest.mark.parametrize("extra, message", [
    (["--timesteps", "500", "--algo-overrides", "{}"], "--timesteps 500 trains nothing: .*learning_starts=1000"),
    (["--storage", "foo://x"], "--storage foo://x: cannot open the study storage"),
    (["--algo-overrides", '{"nope": 1}'], "--algo-overrides: DiscreteSAC has no setting 'nope'"),
    (["--algo-overrides", '{"gamma": "abc", "learning_starts": 100}'], "--algo-overrides: gamma must be a finite number"),
    (["--storage", "sqlite:////proc/nope/study.db"], "--storage sqlite:////proc/nope/study.db: cannot open"),
    (["--storage", "TEXT"], "notes.db: cannot open the study storage"),
])
def test_bad_tuning_arguments_are_one_line_errors_before_any_trial(tmp_path, capsys, extra, message):
    import re

    if extra == ["--storage", "TEXT"]:
        (tmp_path / "notes.db").write_text("not a database")
        extra = ["--storage", f"sqlite:///{tmp_path / 'notes.db'}"]
    argv = tiny_cli(tmp_path, "--study-name", "bad", "--n-trials", "1")
    for flag, value in zip(extra[::2], extra[1::2]):
        if flag in argv:
            argv[argv.index(flag) + 1] = value
        else:
            argv += [flag, value]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and re.search(message, err) and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_a_single_objective_study_is_not_resumed_as_multi_objective(tmp_path, capsys):
    assert main(tiny_cli(tmp_path, "--study-name", "one", "--n-trials", "1")) == 0
    with pytest.raises(SystemExit) as exit_info:
        main(tiny_cli(tmp_path, "--study-name", "one", "--n-trials", "1", "--multi-objective"))
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "single-objective; --multi-objective needs another --study-name" in err


def test_a_diverging_trial_is_pruned(tmp_path):
    # a huge learning rate on every network makes the losses overflow
    config = TuningConfig(**{**TINY, "algo_overrides": {**TINY["algo_overrides"], "learning_rate": 1e12,
                                                       "critic_learning_rate": 1e12}})
    config.env_kwargs = {**config.env_kwargs, "stranded_penalty": 1e30}
    study = run_study("nan", None, 1, config, out=tmp_path)
    assert study.trials[0].state == optuna.trial.TrialState.PRUNED


@pytest.mark.slow  # 17 s: a three-trial two-objective study
def test_multi_objective_study_reports_a_pareto_set(tmp_path, capsys):
    assert main(tiny_cli(tmp_path, "--study-name", "pareto", "--n-trials", "2", "--multi-objective")) == 0
    assert "Pareto: trial" in capsys.readouterr().out
    study = optuna.load_study(study_name="pareto", storage=f"sqlite:///{tmp_path / 'study.db'}")
    assert len(study.directions) == 2 and len(study.best_trials) >= 1
    assert (tmp_path / "pareto_front.png").exists()


def _postgres_url():
    url = os.environ.get("ECPP_TEST_POSTGRES_URL")
    if not url:
        pytest.skip("no PostgreSQL server: set ECPP_TEST_POSTGRES_URL (.ci/run starts one with .ci/postgres.sh)")
    try:
        import sqlalchemy

        with sqlalchemy.create_engine(url).connect():
            pass
    except Exception as error:  # noqa: BLE001 - any failure to connect means: no server to test against
        pytest.skip(f"PostgreSQL at {url} is not reachable: {error}")
    return url


@pytest.mark.slow  # 30 s: two worker processes on PostgreSQL
def test_two_workers_share_a_postgresql_study(tmp_path):
    url = _postgres_url()
    name = f"shared-pg-{os.getpid()}-{int(time.time())}"
    command = [sys.executable, "-m", "sb3_ecpp.cli",
               *tiny_cli(tmp_path, "--study-name", name, "--storage", url, "--n-trials", "2")]
    workers = [subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for _ in range(2)]
    for worker in workers:
        _, err = worker.communicate(timeout=400)
        assert worker.returncode == 0, err[-2000:]
    study = optuna.load_study(study_name=name, storage=url)
    assert len(study.trials) == 4 and len({t.number for t in study.trials}) == 4
    optuna.delete_study(study_name=name, storage=url)


def test_best_trial_is_the_best_feasible_one():
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=0))

    def fake_objective(trial):
        x = trial.suggest_float("x", 0, 1)
        trial.set_constraint(CONSTRAINT_KEY, 1.0 if x > 0.5 else 0.0)  # the higher scores break the constraint
        return x

    study.optimize(fake_objective, n_trials=20)
    (best,) = best_trials(study, multi_objective=False)
    assert is_feasible(best) and best.value <= 0.5
    assert best.value == max(t.value for t in study.trials if t.value <= 0.5)
    assert max(t.value for t in study.trials) > 0.5  # a better but infeasible trial was there to pick


def _start_long_trial(tmp_path, name, storage):
    """A CLI worker on a trial long enough to be stopped in; returns it once its trial is RUNNING with its params."""
    long_trial = [a if a != "200" else "4000" for a in tiny_cli(tmp_path, "--study-name", name, "--n-trials", "1")]
    # SIGINT's default disposition, as a terminal gives it (a shell starting the tests in the background ignores it)
    worker = subprocess.Popen([sys.executable, "-m", "sb3_ecpp.cli", *long_trial, "--storage", storage],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 120
    while time.time() < deadline and worker.poll() is None:
        time.sleep(0.5)
        try:
            trials = optuna.load_study(study_name=name, storage=_open(storage)).trials
        except KeyError:
            continue
        if any(t.state == optuna.trial.TrialState.RUNNING and len(t.params) == 3 for t in trials):
            return worker
    worker.kill()
    raise AssertionError(f"the worker did not start its trial in time: {worker.communicate()[1][-2000:]}")


def _open(storage):
    if storage.endswith(".log"):
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(storage))
    return storage


@pytest.mark.slow
def test_a_killed_workers_trial_in_a_journal_file_is_marked_failed_and_retried(tmp_path):
    journal = str(tmp_path / "study.log")
    worker = _start_long_trial(tmp_path, "killed", journal)
    worker.send_signal(signal.SIGKILL)
    worker.communicate()
    time.sleep(3)  # past the grace period below since the dead trial's last heartbeat
    study = run_study("killed", journal, 1, TuningConfig(**TINY), out=tmp_path, heartbeat=(1, 2))
    assert study.trials[0].state == optuna.trial.TrialState.FAIL
    retried = [t for t in study.trials if t.user_attrs.get("retry_of") == 0]
    assert len(retried) == 1 and retried[0].state == optuna.trial.TrialState.COMPLETE
    assert retried[0].params == study.trials[0].params


@pytest.mark.slow
def test_ctrl_c_on_a_tune_worker_ends_its_trial_cleanly_and_it_runs_again(tmp_path):
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    optuna.storages.RDBStorage(storage)
    worker = _start_long_trial(tmp_path, "stopped", storage)
    worker.send_signal(signal.SIGINT)
    _, err = worker.communicate(timeout=120)
    assert worker.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "trial 0 of study 'stopped' was stopped" in err
    first = optuna.load_study(study_name="stopped", storage=storage).trials[0]
    assert first.user_attrs.get("interrupted") and first.state == optuna.trial.TrialState.PRUNED
    study = run_study("stopped", storage, 1, TuningConfig(**TINY), out=tmp_path)
    retried = [t for t in study.trials if t.user_attrs.get("retry_of") == 0]
    assert len(retried) == 1 and retried[0].state == optuna.trial.TrialState.COMPLETE
    assert retried[0].params == first.params
