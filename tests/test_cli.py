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
