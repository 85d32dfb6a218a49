"""Sizes and places the package refuses, before any work starts, in one line naming the flag or argument."""

import pytest

from sb3_ecpp.cli import main
from sb3_ecpp.envs import MapError
from sb3_ecpp.envs.grid import MAX_SIZE
from sb3_ecpp.envs.maps import parse_map


def one_line_error(capsys, argv):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("argv, words", [
    (["train", "--threads", "100000"], "--threads: must be at most"),
    (["train", "--demonstrations", "100000"], "--demonstrations: must be at most 2000"),
    (["compare", "--threads", "0"], "--threads: must be > 0"),
    (["evaluate", "--episodes", "1000000"], "--episodes: must be at most 10000"),
    (["train", "--timesteps", "1000000000"], "--timesteps: must be at most 1e+08"),
    (["tune", "--n-jobs", "1000"], "--n-jobs: must be at most"),
    (["tune", "--n-trials", "1000000"], "--n-trials: must be at most 10000"),
    (["plan", "--samples", "1000000"], "--samples: must be at most 10000"),
    (["train", "--history", "1000"], "--history: must be at most 64"),
])
def test_counts_above_their_limit_are_refused(capsys, argv, words):
    assert words in one_line_error(capsys, argv)


@pytest.mark.parametrize("out", ["/etc", "/usr/share", "/"])
def test_plan_refuses_system_folders(capsys, out):
    err = one_line_error(capsys, ["plan", "map1", "--planner", "greedy", "--out", out, "--overwrite"])
    assert f"--out {out}" in err


def test_plan_refuses_a_folder_it_did_not_write_even_with_overwrite(capsys, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    err = one_line_error(capsys, ["plan", "map1", "--planner", "greedy", "--out", str(tmp_path), "--overwrite"])
    assert "did not write" in err and (tmp_path / "notes.txt").read_text() == "mine"


def test_plan_refuses_a_folder_as_planner(capsys, tmp_path):
    err = one_line_error(capsys, ["plan", "map1", "--planner", str(tmp_path), "--out", str(tmp_path / "o")])
    assert "--planner" in err and "neither" in err


@pytest.mark.parametrize("text, words", [(None, "must be a str, got NoneType"), (b"B..", "decode it first"),
                                         ("B" + "." * MAX_SIZE, f"above the limit of {MAX_SIZE} a side"),
                                         ("B\n" + ".\n" * MAX_SIZE, f"above the limit of {MAX_SIZE} a side")])
def test_map_texts_of_the_wrong_type_or_size_are_map_errors(text, words):
    with pytest.raises(MapError, match=words):
        parse_map(text)


@pytest.mark.parametrize("planner", ["greedy", "learned", "boustrophedon", "tour"])
def test_every_planner_refuses_a_field_the_reserve_makes_infeasible_naming_the_cells(capsys, tmp_path, planner):
    err = one_line_error(capsys, ["plan", "map3", "--planner", planner, "--max-energy", "24", "--min-energy", "10",
                                  "--out", str(tmp_path / "o")])
    assert "4 cells cannot be covered safely with 14 moves per charge" in err and "(1, 14)" in err
    assert not (tmp_path / "o" / "waypoints.csv").exists()


def test_lower_bound_raises_on_an_infeasible_field_instead_of_a_number():
    from sb3_ecpp.envs import load_map
    from sb3_ecpp.planners import lower_bound
    from sb3_ecpp.planners.walks import InfeasibleMapError

    with pytest.raises(InfeasibleMapError, match="4 cells cannot be covered safely"):
        lower_bound(load_map("map3"), 14)
    assert lower_bound(load_map("map3"), 90) >= load_map("map3").n_free - 1


def test_plan_overwrite_never_writes_through_a_link_planted_in_the_folder(tmp_path):
    out = tmp_path / "plan"
    assert main(["plan", "map1", "--planner", "greedy", "--out", str(out)]) == 0
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (out / "waypoints.csv").unlink()
    (out / "waypoints.csv").symlink_to(victim)
    assert main(["plan", "map1", "--planner", "greedy", "--out", str(out), "--overwrite"]) == 0
    assert victim.read_text() == "keep me" and not (out / "waypoints.csv").is_symlink()


@pytest.mark.parametrize("argv, words", [
    (["tune", "--algo-overrides", '{"batch_size": -1}'], "--algo-overrides: batch_size must be a whole number >= 1"),
    (["tune", "--algo-overrides", '{"gamma": 5}'], "--algo-overrides: gamma must be a discount in (0, 1]"),
    (["demo", "--frontier-shaping", "1e308"], "frontier_shaping must lie in [0, 100]"),
])
def test_settings_out_of_range_are_refused_before_any_trial_or_episode(capsys, tmp_path, argv, words):
    assert words in one_line_error(capsys, argv + ["--out", str(tmp_path / "o")])


def test_output_paths_that_cannot_be_folders_are_refused_before_work(capsys, tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert "--out" in one_line_error(capsys, ["demo", "--out", str(a_file)])
    err = one_line_error(capsys, ["train", "--tensorboard-log", str(a_file / "tb"), "--out", str(tmp_path / "o")])
    assert f"--tensorboard-log {a_file / 'tb'} cannot be a folder" in err


def test_a_missing_optional_dependency_names_the_extra_that_installs_it(monkeypatch):
    import sys

    from sb3_ecpp.extras import MissingExtraError, require

    monkeypatch.setitem(sys.modules, "elkai", None)  # as if it were not installed: import elkai raises ImportError
    with pytest.raises(MissingExtraError, match=r'the tour planner needs elkai, which is not installed: '
                                                r'pip install "sb3-ecpp\[tour\]"'):
        require("elkai", "tour", "the tour planner")


@pytest.mark.parametrize("name", ["rrt", "pso", "aco", "greedy", "boustrophedon", "random_safe", "tour", "field", "learned"])
def test_every_energy_aware_planner_refuses_a_field_the_reserve_makes_infeasible(name):
    """Map 1 at E_max 24 (14 moves per charge with the 10-unit reserve): its 6 cells 8 moves from a charger cannot
    be visited and left."""
    from sb3_ecpp.envs import EnergyCoverageEnv
    from sb3_ecpp.planners import PLANNERS, InfeasibleMapError, LearnedPlanner
    from sb3_ecpp.planners.tour import lower_bound
    from sb3_ecpp.planners.walks import moves_per_charge

    env = EnergyCoverageEnv(map="map1", max_energy=24.0)
    planner = LearnedPlanner("learned-planner-v1", env) if name == "learned" else PLANNERS[name](env)
    obs, _ = env.reset(seed=0)
    with pytest.raises(InfeasibleMapError, match=r"^6 cells cannot be covered safely with 14 moves per charge") as refused:
        planner.predict(obs, episode_start=[True])
    assert "\n" not in str(refused.value)
    with pytest.raises(InfeasibleMapError, match="14 moves per charge"):
        lower_bound(env.grid_map, moves_per_charge(24.0, 1.0, 10.0))
    if name in ("rrt", "pso", "aco", "greedy", "boustrophedon"):  # the paper's unaware baselines still run there
        PLANNERS[name](env, energy_aware=False).predict(obs, episode_start=[True])
