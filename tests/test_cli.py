import pytest
import yaml

from sb3_ecpp.cli import main
from sb3_ecpp.files import latest_checkpoint_set


def test_demo_runs_with_defaults(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "coverage" in out and "violations         0" in out
    assert (tmp_path / "demo_map1.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_explains_bad_input(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "--map", "nowhere", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "neither a built-in map" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["demo", "--max-energy", "0", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert "argument --max-energy: must be > 0, got '0'" in err and len(err.strip().splitlines()) == 1


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    assert "demo" in capsys.readouterr().out


def test_train_then_evaluate_a_saved_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--map", "paper_example", "--timesteps", "400", "--eval-freq", "200", "--eval-episodes",
                 "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "coverage_pct" in printed and "saved to" in printed
    for name in ("model.zip", "last_model.zip", "config.yaml", "path.png"):
        assert (out / name).exists(), name
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert config["demonstrations"]["episodes"] == 1 and config["demonstrations"]["coverage_pct"] == 100.0
    assert main(["evaluate", "--method", str(out), "--map", "paper_example", "--episodes", "2"]) == 0
    assert "coverage_pct" in capsys.readouterr().out


@pytest.mark.slow  # 50 s: a whole compare
def test_compare_writes_its_table_and_pictures(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "--map", "paper_example", "--timesteps", "300", "--eval-freq", "0", "--episodes", "1",
                 "--sac-episodes", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for method in ("discrete_sac", "rrt", "aco", "pso", "greedy", "boustrophedon"):
        assert method in printed
    assert (out / "comparison.md").read_text().count("|") > 20
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow  # 45 s: a compare stopped and resumed
def test_compare_interrupted_keeps_what_finished_and_resumes_there(tmp_path, capsys, monkeypatch):
    import sb3_ecpp.comparison as comparison

    out = tmp_path / "compare"
    real_evaluate = comparison.evaluate

    def evaluate_until_pso(method, *args, **kwargs):
        if type(method).__name__ == "PSOPlanner":
            raise KeyboardInterrupt
        return real_evaluate(method, *args, **kwargs)

    monkeypatch.setattr(comparison, "evaluate", evaluate_until_pso)
    argv = ["compare", "--map", "paper_example", "--timesteps", "300", "--eval-freq", "0", "--episodes", "1",
            "--sac-episodes", "1", "--out", str(out)]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 130
    assert sorted(p.stem for p in (out / "methods").iterdir()) == ["aco", "discrete_sac", "rrt"]
    assert not (out / "comparison.md").exists()
    with pytest.raises(SystemExit) as exit_info:  # the folder holds a run: not silently replaced
        main(argv)
    assert exit_info.value.code == 2 and "--overwrite" in capsys.readouterr().err
    monkeypatch.setattr(comparison, "evaluate", real_evaluate)
    aco = out / "methods" / "aco.json"
    aco.write_text(aco.read_text()[:40])  # a file cut short: named, and that method evaluated again
    assert main(["compare", "--resume", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "the finished run in" in printed and "rrt: evaluated already" in printed
    assert "Evaluating pso" in printed and "Evaluating rrt" not in printed
    assert f"aco: {aco} is damaged" in printed and "Evaluating aco" in printed
    table = (out / "comparison.md").read_text()
    assert all(f"| {name} |" in table for name in ("discrete_sac", "rrt", "aco", "pso", "greedy", "tour"))


def test_compare_stopped_while_training_names_the_compare_resume(tmp_path, capsys, monkeypatch):
    from sb3_ecpp import DiscreteSAC

    calls = []

    def train_then_stop(self, *args, **kwargs):
        calls.append(1)
        raise KeyboardInterrupt

    monkeypatch.setattr(DiscreteSAC, "train", train_then_stop)
    out = tmp_path / "compare"
    with pytest.raises(SystemExit) as exit_info:
        main(["compare", "--map", "paper_example", "--timesteps", "3000", "--eval-freq", "0", "--demonstrations", "0",
              "--out", str(out)])
    assert exit_info.value.code == 130 and calls
    assert f"Resume with: sb3-ecpp compare --resume {out}" in capsys.readouterr().err


def test_paper_settings_select_the_papers_system():
    from sb3_ecpp.cli import _resolve_paper_settings, build_parser

    args = build_parser().parse_args(["train", "--paper-settings"])
    _resolve_paper_settings(args)
    assert (args.view, args.extractor, args.observation_mode) == ("global", "paper", "paper")
    args = build_parser().parse_args(["train"])
    _resolve_paper_settings(args)
    assert (args.view, args.extractor, args.observation_mode) == ("egocentric", "mlp", None)


def test_discrete_sac_starts_from_a_greedy_episode_unless_told_otherwise():
    from sb3_ecpp.cli import _resolve_paper_settings, _training_kwargs, build_parser

    def resolved(argv):
        args = build_parser().parse_args(argv)
        _resolve_paper_settings(args)
        return args

    args = resolved(["compare"])
    assert args.demonstrations == 1
    kwargs = _training_kwargs(args)
    assert (kwargs["demonstrations"], kwargs["pretrain_steps"], kwargs["overrides"]) == (1, 2_000, {"bc_coef": 1.0})
    assert resolved(["train", "--map", "random"]).demonstrations == 50
    assert resolved(["train", "--paper-settings"]).demonstrations == 0
    assert resolved(["train", "--algo", "maskable_ppo"]).demonstrations == 0
    args = resolved(["train", "--demonstrations", "0"])
    assert "demonstrations" not in _training_kwargs(args) and "overrides" not in _training_kwargs(args)
    assert resolved(["train", "--demonstrations", "5", "--bc-coef", "0.1"]).bc_coef == 0.1


def test_demonstrations_for_an_algorithm_without_them_are_explained(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "--algo", "dqn", "--demonstrations", "1", "--timesteps", "10", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "discrete_sac only" in capsys.readouterr().err


BAD_VALUES = [
    (["train", "--timesteps", "-5"], "argument --timesteps: must be > 0"),
    (["train", "--timesteps", "10", "--demonstrations", "0"], "--timesteps 10 trains nothing: discrete_sac learns only"),
    (["train", "--device", "meta"], "--device 'meta' cannot train"),
    (["plan", "map1", "--angle", "1e308"], "argument --angle: must be at most 360 degrees"),
    (["train", "--history", "0"], "argument --history: must be > 0"),
    (["train", "--eval-freq", "-1"], "argument --eval-freq: must be >= 0"),
    (["train", "--max-energy", "inf"], "argument --max-energy: must be finite"),
    (["train", "--bc-coef", "nan"], "argument --bc-coef: must be finite"),
    (["compare", "--episodes", "0"], "argument --episodes: must be > 0"),
    (["tune", "--n-trials", "-1"], "argument --n-trials: must be > 0"),
    (["tune", "--timeout", "-1"], "argument --timeout: must be > 0"),
    (["evaluate", "--episodes", "two"], "argument --episodes: expected an integer, got 'two'"),
]


@pytest.mark.parametrize("argv, message", BAD_VALUES, ids=[" ".join(a) for a, _ in BAD_VALUES])
def test_bad_values_are_refused_before_any_work_naming_the_flag(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_an_out_folder_is_checked_before_training_and_never_overwritten_silently(tmp_path, capsys):
    a_file = tmp_path / "file.txt"
    a_file.write_text("not a folder")
    cases = [
        (["train", "--out", str(a_file)], "is a file, not a folder"),
        (["train", "--out", str(a_file / "run")], "cannot be written"),
        (["train", "--device", "nope", "--out", str(tmp_path / "d")], "--device 'nope' is not a torch device"),
    ]
    full = tmp_path / "full"
    full.mkdir()
    (full / "model.zip").write_text("an earlier run")
    cases.append((["compare", "--out", str(full)], "already holds results; pass --overwrite"))
    for argv, message in cases:
        with pytest.raises(SystemExit) as exit_info:
            main(argv + ["--timesteps", "10"])
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert (full / "model.zip").read_text() == "an earlier run"


def test_a_foreign_model_file_is_one_line_and_debug_shows_the_traceback(tmp_path, capsys):
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"not a zip at all")
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--method", str(bad), "--episodes", "1"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "Traceback" not in err and "--debug" in err
    with pytest.raises(Exception):
        main(["evaluate", "--method", str(bad), "--episodes", "1", "--debug"])


@pytest.mark.parametrize("config, message", [
    ("algo: [unclosed", "config.yaml is not valid YAML"),
    ("", "config.yaml does not hold a run's settings"),
    ("algo: nope", "config.yaml: unknown algo 'nope'"),
])
def test_a_broken_run_folder_is_one_line_naming_the_file(tmp_path, capsys, config, message):
    import zipfile

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text(config)
    with zipfile.ZipFile(run / "model.zip", "w") as archive:
        archive.writestr("data", "{}")
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--method", str(run), "--episodes", "1"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and len(err.strip().splitlines()) == 1, err
    (run / "config.yaml").write_text("algo: discrete_sac")  # a good config, a truncated model
    with pytest.raises(SystemExit):
        main(["evaluate", "--method", str(run), "--episodes", "1"])
    assert "model.zip is a model this sb3-ecpp did not write" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", "--method", str(run), "--episodes", "1", "--trust-model"])
    assert "model.zip is not a discrete_sac model saved by SB3" in capsys.readouterr().err


@pytest.mark.parametrize("planner", ["tour", "learned", "learned --samples 3", "learned --samples 50 --time-limit 0.05"])
def test_plan_writes_waypoints_a_route_picture_and_a_summary(tmp_path, capsys, planner):
    import csv

    from sb3_ecpp.envs import builtin_map

    out = tmp_path / planner.replace(" ", "_")
    assert main(["plan", "map2", "--planner", *planner.split(), "--max-energy", "40", "--cell-size", "2", "--out",
                 str(out)]) == 0
    assert "coverage       100.0 %" in capsys.readouterr().out
    assert (out / "route.png").read_bytes()[:4] == b"\x89PNG" and (out / "summary.txt").exists()
    rows = list(csv.DictReader(open(out / "waypoints.csv")))
    grid_map = builtin_map("map2")
    cells = [(int(r["row"]), int(r["col"])) for r in rows]
    assert rows[0]["event"] == "start" and rows[-1]["event"] == "end" and grid_map.chargers[cells[-1]]
    assert all(abs(a[0] - b[0]) + abs(a[1] - b[1]) == 1 for a, b in zip(cells, cells[1:]))  # one cell apart
    assert all(grid_map.chargers[c] for c, r in zip(cells, rows) if r["event"] == "recharge")
    assert all(grid_map.free[c] for c in cells)
    assert float(rows[1]["x_m"]) - float(rows[0]["x_m"]) in (0.0, 2.0, -2.0)  # cells of 2 m


@pytest.mark.parametrize("flag", [["--samples", "3"], ["--time-limit", "0.5"]])
def test_plan_samples_only_for_the_learned_planner(tmp_path, capsys, flag):
    with pytest.raises(SystemExit):
        main(["plan", "map2", "--planner", "greedy", *flag, "--out", str(tmp_path / "p")])
    assert f"{flag[0]} is for the learned planner" in capsys.readouterr().err


@pytest.mark.slow
def test_train_interrupted_after_its_first_checkpoint_keeps_it_and_resumes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "run"
    command = [sys.executable, "-m", "sb3_ecpp.cli", "train", "--map", "paper_example", "--timesteps", "3000",
               "--eval-freq", "300", "--eval-episodes", "1", "--out", str(out)]
    # a shell that starts the tests in the background ignores SIGINT, and Python then has no Ctrl-C handler: give
    # the worker the default disposition a terminal gives
    worker = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              env={**os.environ, "OMP_NUM_THREADS": "1"},
                              preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    latest = out / "checkpoints" / "LATEST"
    deadline = time.time() + 240
    while not latest.exists() and worker.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    assert latest.exists(), worker.communicate()[1][-2000:]
    worker.send_signal(signal.SIGINT)
    _, err = worker.communicate(timeout=300)  # the save and exit, on a busy machine too
    assert worker.returncode == 130, err[-2000:]
    assert "Resume with: sb3-ecpp train --resume" in err and "Traceback" not in err
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert config["status"] == "interrupted" and 300 <= config["step"] < 3000
    assert (out / "checkpoints" / "best_model.zip").exists()
    assert (latest_checkpoint_set(out / "checkpoints") / "model.zip").exists()
    done = subprocess.run([sys.executable, "-m", "sb3_ecpp.cli", "train", "--resume", str(out)],
                          capture_output=True, text=True, timeout=400)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Trained discrete_sac for 3000 steps" in done.stdout
    config = yaml.safe_load((out / "config.yaml").read_text())
    assert config["status"] == "complete" and (out / "model.zip").exists()
    again = subprocess.run([sys.executable, "-m", "sb3_ecpp.cli", "train", "--resume", str(out)],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "that run is complete" in again.stderr and "--timesteps N" in again.stderr
    longer = subprocess.run([sys.executable, "-m", "sb3_ecpp.cli", "train", "--resume", str(out), "--timesteps", "3500"],
                            capture_output=True, text=True, timeout=400)
    assert longer.returncode == 0, longer.stderr[-2000:]
    assert "Trained discrete_sac for 3500 steps" in longer.stdout
    assert yaml.safe_load((out / "config.yaml").read_text())["arguments"]["timesteps"] == 3500


def test_tune_checks_the_map_and_the_overrides_before_any_trial(tmp_path, capsys):
    for argv, message in ((["--map", "nope"], "neither a built-in map"),
                          (["--algo-overrides", "{nope"], "--algo-overrides is not JSON"),
                          (["--algo-overrides", "[1]"], "must be a JSON object")):
        with pytest.raises(SystemExit) as exit_info:
            main(["tune", "--n-trials", "1", "--timesteps", "200", "--out", str(tmp_path / "t")] + argv)
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and message in err and "Traceback" not in err
    assert not (tmp_path / "t" / "study.db").exists()  # refused before a study was made


def test_train_planner_trains_a_model_that_plan_takes(tmp_path, capsys):
    out = tmp_path / "planner"
    assert main(["train-planner", "--demonstrations", "2", "--pretrain-steps", "20", "--dagger-rounds", "0",
                 "--out", str(out)]) == 0
    assert f"Plan with it: sb3-ecpp plan --planner {out / 'model.zip'}" in capsys.readouterr().out
    assert (out / "model.zip").exists() and (out / "config.yaml").exists()
    # its own model is signed: plan loads it without --trust-model
    assert main(["plan", "map2", "--planner", str(out / "model.zip"), "--max-energy", "40",
                 "--out", str(tmp_path / "plan")]) == 0
    assert "violations     0" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # a second run into the same folder needs --overwrite
        main(["train-planner", "--demonstrations", "2", "--out", str(out)])
    assert "--overwrite" in capsys.readouterr().err
