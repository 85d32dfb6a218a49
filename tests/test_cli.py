import pytest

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
