import pytest
import yaml

from sb3_ecpp.cli import main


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
    assert "max_energy (E_max) must be > 0" in capsys.readouterr().err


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


def test_compare_writes_its_table_and_pictures(tmp_path, capsys):
    out = tmp_path / "compare"
    assert main(["compare", "--map", "paper_example", "--timesteps", "300", "--eval-freq", "0", "--episodes", "1",
                 "--sac-episodes", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    for method in ("discrete_sac", "rrt", "aco", "pso", "greedy", "boustrophedon"):
        assert method in printed
    assert (out / "comparison.md").read_text().count("|") > 20
    assert (out / "comparison.png").read_bytes()[:4] == b"\x89PNG"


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
