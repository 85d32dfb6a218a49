import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import sb3_ecpp  # noqa: F401  (registers the envs)
from sb3_ecpp.envs import ENV_IDS, EnergyCoverageEnv, MapError, builtin_map, format_map

UP, DOWN, LEFT, RIGHT = range(4)
INFO_KEYS = {
    "coverage", "cells_covered", "reachable_cells", "energy", "violations", "stranded", "success",
    "is_success", "collisions", "recharges", "path_length", "turns", "energy_used", "mission_time", "safe",
}


@pytest.mark.parametrize("env_id", list(ENV_IDS))
@pytest.mark.parametrize("mode", ["paper", "energy", "frontier"])
def test_check_env_passes(env_id, mode):
    env = gym.make(env_id, observation_mode=mode)
    gym_check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    assert env.observation_space.shape == ({"paper": 4, "energy": 5, "frontier": 6}[mode], 15, 15)


def test_paper_worked_example_reward_is_085():
    env = EnergyCoverageEnv(map="paper_example", max_energy=20)
    env.reset(seed=0)
    # the paper's (x, y) path (0,0) -> (1,0) -> (1,1) -> (2,1) is (row, col) (0,0) -> (0,1) -> (1,1) -> (1,2)
    for action in (RIGHT, DOWN, RIGHT):
        env.step(action)
    assert env.position == (1, 2)
    assert env.covered.sum() == 4
    obs, reward, terminated, truncated, info = env.step(RIGHT)  # to (x, y) = (3, 1)
    assert env.position == (1, 3)
    assert reward == pytest.approx(1.0 * 1 - 0.5 * 1 + 0.7 * 0.5, abs=1e-12)
    assert reward == pytest.approx(0.85, abs=1e-12)
    assert info["safe"] and not terminated and not truncated


def test_blocked_move_costs_energy_and_counts_a_collision():
    env = EnergyCoverageEnv(map="paper_example", max_energy=20)
    env.reset(seed=0)
    env.step(RIGHT)  # (0, 1)
    _, reward, _, _, info = env.step(UP)  # off the grid
    assert env.position == (0, 1)
    assert info["collisions"] == 1 and info["energy"] == 18 and info["path_length"] == 1
    assert reward == pytest.approx(-1.0 - 0.5 + 0.35)
    env.step(LEFT)  # back on the base: recharge
    env.step(DOWN)  # (1, 0)
    env.step(DOWN)  # (2, 0)
    _, _, _, _, info = env.step(RIGHT)  # obstacle at (2, 1)
    assert env.position == (2, 0) and info["collisions"] == 2


def test_charging_refills_and_adds_mission_time():
    env = EnergyCoverageEnv(map="paper_example", max_energy=20, charge_rate=5)
    env.reset(seed=0)
    for action in (RIGHT, RIGHT, RIGHT):
        env.step(action)
    _, _, _, _, info = env.step(LEFT)
    assert info["energy"] == 16 and info["mission_time"] == 4
    for action in (LEFT, LEFT):
        _, _, _, _, info = env.step(action)
    # arrives with 14 on the base: refilled to 20, ceil(6 / 5) = 2 extra steps of mission time
    assert env.position == (0, 0)
    assert info["energy"] == 20 and info["recharges"] == 1
    assert info["mission_time"] == 6 + math.ceil(6 / 5)
    assert env.recharge_points == [(0, 0)]


def test_unsafe_steps_are_violations_and_penalised():
    # a corridor: base at one end, energy barely enough
    env = EnergyCoverageEnv(map="B......\n", max_energy=14, min_energy=2, stranded_penalty=0.0)
    env.reset(seed=0)
    rewards = [env.step(RIGHT)[1] for _ in range(5)]
    # after k steps: energy 14 - k, distance k, safe iff 14 - k >= k + 2, i.e. k <= 6... with k=5: 9 >= 7
    assert env.step(RIGHT)[4]["violations"] == 0
    _, reward, _, _, info = env.step(LEFT)  # k = 7 moves, energy 7, distance 5: 7 < 7? no, 7 >= 7 safe
    assert info["violations"] == 0
    env2 = EnergyCoverageEnv(map="B......\n", max_energy=12, min_energy=2, stranded_penalty=0.0)
    env2.reset(seed=0)
    infos = [env2.step(RIGHT) for _ in range(5)]
    # k = 5: energy 7, distance 5 -> 7 < 5 + 2 is false (safe); k = 6 would need 6 + 2 > 6
    assert [step[4]["safe"] for step in infos] == [True, True, True, True, True]
    _, reward, _, _, info = env2.step(RIGHT)
    assert not info["safe"] and info["violations"] == 1
    assert reward == pytest.approx(1.0 - 0.5 + 0.7 * -3.0)
    assert all(r == pytest.approx(0.85) for r in rewards)


def test_stranding_terminates_with_the_penalty():
    env = EnergyCoverageEnv(map="B......\n", max_energy=12, min_energy=0, stranded_penalty=50.0)
    env.reset(seed=0)
    for _ in range(6):
        env.step(RIGHT)
    for _ in range(5):  # blocked at the end of the corridor, burning energy
        _, _, terminated, _, info = env.step(RIGHT)
        assert not terminated
    assert info["energy"] == 1
    _, reward, terminated, truncated, info = env.step(RIGHT)  # energy 0 off a charger
    assert terminated and not truncated and info["stranded"] and not info["success"]
    assert info["energy"] == 0
    assert reward == pytest.approx(-1.0 - 0.5 + 0.7 * -3.0 - 50.0)


def test_paper_reward_is_one_argument_away():
    env = EnergyCoverageEnv(map="B.\n", max_energy=3, min_energy=0, stranded_penalty=0.0)
    env.reset(seed=0)
    env.step(RIGHT)
    env.step(RIGHT)
    _, reward, terminated, _, info = env.step(RIGHT)  # blocked, energy 0
    assert terminated and info["stranded"]
    assert reward == pytest.approx(-1.0 - 0.5 + 0.7 * -3.0)


def test_success_needs_the_return_to_a_charger():
    env = EnergyCoverageEnv(map="B..\n", max_energy=20)
    env.reset(seed=0)
    env.step(RIGHT)
    _, _, terminated, _, info = env.step(RIGHT)
    assert info["coverage"] == 1.0 and not terminated and not info["success"]
    env.step(LEFT)
    _, _, terminated, _, info = env.step(LEFT)
    assert terminated and info["success"] and info["is_success"]
    env = EnergyCoverageEnv(map="B..\n", max_energy=20, require_return=False)
    env.reset(seed=0)
    env.step(RIGHT)
    assert env.step(RIGHT)[2]


def test_truncation_at_max_steps():
    env = EnergyCoverageEnv(map="map1")
    assert env.max_steps == 3 * builtin_map("map1").n_free
    env = EnergyCoverageEnv(map="map1", max_steps=7)
    env.reset(seed=0)
    for step in range(7):
        _, _, terminated, truncated, _ = env.step(DOWN if step % 2 == 0 else UP)
    assert truncated and not terminated


def test_info_keys_at_every_step_and_end():
    env = EnergyCoverageEnv(map="map2", max_steps=20)
    _, info = env.reset(seed=0)
    assert set(info) == INFO_KEYS
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
        # a truncation also reports the final state's valid moves
        assert set(info) == (INFO_KEYS | {"action_masks"} if truncated else INFO_KEYS)
    assert truncated


def test_observation_planes():
    env = EnergyCoverageEnv(map="map1", observation_mode="energy")
    obs, _ = env.reset(seed=0)
    grid_map = builtin_map("map1")
    np.testing.assert_array_equal(obs[0], grid_map.obstacles)
    np.testing.assert_array_equal(obs[1], grid_map.chargers)
    assert obs[2, 0, 0] == 1 and obs[2].sum() == 1
    assert obs[3, 0, 0] == 1 and obs[3].sum() == 1
    assert (obs[4] == 1.0).all()
    obs, *_ = env.step(RIGHT)
    assert obs[2, 0, 1] == 1 and obs[2].sum() == 1 and obs[3].sum() == 2
    assert np.allclose(obs[4], 0.99)
    paper = EnergyCoverageEnv(map="map1", observation_mode="paper")
    assert paper.reset(seed=0)[0].shape == (4, 15, 15)


def test_action_masks_block_obstacles_edges_and_unsafe_moves():
    env = EnergyCoverageEnv(map="paper_example", max_energy=20)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.action_masks(), [False, True, False, True])
    env = EnergyCoverageEnv(map="B....\n", max_energy=12, min_energy=2)
    env.reset(seed=0)
    for _ in range(4):
        env.step(RIGHT)
    # at (0, 4) with 8: a move right is off the grid, a move left is safe
    np.testing.assert_array_equal(env.action_masks(), [False, False, True, False])
    env = EnergyCoverageEnv(map="B......\n", max_energy=12, min_energy=2)
    env.reset(seed=0)
    for _ in range(5):
        env.step(RIGHT)
    # energy 7 at distance 5: moving right leaves 6 < 6 + 2
    np.testing.assert_array_equal(env.action_masks(), [False, False, True, False])


def test_random_map_env_is_seeded():
    first = gym.make("sb3_ecpp/EnergyCoverage-v0")
    second = gym.make("sb3_ecpp/EnergyCoverage-v0")
    obs_a, _ = first.reset(seed=5)
    obs_b, _ = second.reset(seed=5)
    np.testing.assert_array_equal(obs_a, obs_b)
    obs_c, _ = first.reset()
    assert not np.array_equal(obs_a[0], obs_c[0])  # a new map every reset


def test_gym_make_passes_every_argument_and_custom_maps(tmp_path):
    custom = builtin_map("map3")
    path = tmp_path / "field.txt"
    path.write_text(format_map(custom))
    for spec in (custom, str(path), format_map(custom)):
        env = gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", map=spec, max_energy=60, min_energy=5,
                       reward_weights=(1.2, 0.5, 0.7), observation_mode="paper", max_steps=50)
        assert env.unwrapped.grid_map == custom
        assert env.unwrapped.max_energy == 60 and env.unwrapped.max_steps == 50
    env = gym.make("sb3_ecpp/EnergyCoverage-v0", map_size=30, n_chargers=3, layout="sparse")
    env.reset(seed=1)
    assert env.unwrapped.grid_map.shape == (30, 30)
    assert env.observation_space.shape == (5, 30, 30)
    assert int(env.unwrapped.grid_map.chargers.sum()) == 1


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"max_energy": 0}, r"max_energy \(E_max\) must be > 0"),
        ({"max_energy": -5}, r"max_energy \(E_max\) must be > 0"),
        ({"energy_per_move": 0}, "energy_per_move"),
        ({"min_energy": -1}, "min_energy"),
        ({"charge_rate": 0}, "charge_rate"),
        ({"charge_rate": 5e-324}, "charge_rate 5e-324 is too small"),  # found by hypothesis: ceil(inf) in step()
        ({"max_energy": 11}, "too small to leave a charger"),
        ({"observation_mode": "rgb"}, "observation_mode must be one of"),
        ({"render_mode": "video"}, "render_mode must be one of"),
        ({"reward_weights": (1, 2)}, "reward_weights"),
        ({"max_steps": 0}, "max_steps"),
        ({"layout": "grid"}, "unknown charger layout"),
    ],
)
def test_bad_arguments_are_explained(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnergyCoverageEnv(**kwargs)


def test_cells_out_of_energy_range_are_named():
    with pytest.raises(MapError, match=r"cannot be visited and left again with max_energy=12.0.*\(0, 7\)"):
        EnergyCoverageEnv(map="B.......\n", max_energy=12, min_energy=0)
    with pytest.warns(UserWarning, match=r"cannot be covered without a safety violation.*\(0, 5\)"):
        EnergyCoverageEnv(map="B.......\n", max_energy=18, min_energy=10)


def test_bad_map_through_gym_make():
    with pytest.raises(MapError, match="no charging station"):
        gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", map="...\n...\n")
    with pytest.raises(MapError, match="unreachable"):
        gym.make("sb3_ecpp/EnergyCoverage-Map1-v0", map="B#.\n##.\n")


def test_bad_action_is_explained():
    env = EnergyCoverageEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be 0"):
        env.step(4)


def test_render_modes():
    env = EnergyCoverageEnv(map="map1", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape[1] == 15 * 16 and frame.shape[2] == 3
    text = EnergyCoverageEnv(map="paper_example", max_energy=20, render_mode="ansi")
    text.reset(seed=0)
    out = text.render()
    assert out.splitlines()[0] == "R...." and out.splitlines()[2] == ".#..."
    assert "energy 20/20" in out


def test_human_render_uses_matplotlib(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "pause", lambda *_: None)
    env = EnergyCoverageEnv(map="map1", render_mode="human")
    env.reset(seed=0)
    env.step(RIGHT)
    assert env._human_figure is not None
    env.close()
    assert env._human_figure is None


def test_env_pickles_and_runs_in_subprocesses():
    env = EnergyCoverageEnv(map="map2")
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.grid_map == env.grid_map
    # in a fresh worker process the id needs its module ("module:id"), or pass the class itself
    vec_env = make_vec_env("sb3_ecpp:sb3_ecpp/EnergyCoverage-Map2-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        vec_env.reset()
        for _ in range(20):
            obs, rewards, dones, infos = vec_env.step(np.array([1, 3]))
        assert obs.shape == (2, 5, 15, 15) and len(infos) == 2
        masks = np.stack(vec_env.env_method("action_masks"))
        assert masks.shape == (2, 4)
    finally:
        vec_env.close()


def test_subprocesses_with_the_env_class():
    vec_env = make_vec_env(EnergyCoverageEnv, n_envs=2, seed=0, env_kwargs={"map": "map3"}, vec_env_cls=SubprocVecEnv)
    try:
        obs = vec_env.reset()
        obs, *_ = vec_env.step(np.array([0, 1]))
        assert obs.shape == (2, 5, 15, 15)
    finally:
        vec_env.close()


def test_frontier_plane_and_potential_shaping():
    env = EnergyCoverageEnv(map="paper_example", max_energy=20, observation_mode="frontier",
                            frontier_shaping=1.0, shaping_gamma=1.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (6, 5, 5)
    assert obs[5, 0, 0] == 0.5 and obs[5, 0, 1] == 1.0 and obs[5, 2, 1] == 0.0  # covered, uncovered, obstacle
    _, reward, *_ = env.step(RIGHT)  # distance to the work left stays 1: no shaping term
    assert reward == pytest.approx(0.85)
    env.step(RIGHT)
    env.step(RIGHT)
    env.step(RIGHT)  # (0, 4): row 0 done; nearest uncovered (1, 3) is 2 away (the obstacle at (1, 4))
    obs, reward, *_ = env.step(LEFT)  # back to (0, 3), covered; (1, 3) is next to it: the distance drops 2 -> 1
    assert reward == pytest.approx(-1.15 + 1.0)
    assert obs[5, 0, 3] == 0.5
    plain = EnergyCoverageEnv(map="paper_example", max_energy=20)
    plain.reset(seed=0)
    assert plain._frontier_distance is None  # no cost unless asked for


def test_next_position_and_is_covered():
    env = EnergyCoverageEnv(map="map1")
    env.reset(seed=0)
    row, col = env.position
    assert env.is_covered((row, col))
    for action in range(4):
        target = env.next_position(action)
        if env.action_masks()[action]:
            assert target != (row, col) and not env.is_covered(target)
    allowed = int(np.flatnonzero(env.action_masks())[0])
    expected = env.next_position(allowed)
    env.step(allowed)
    assert env.position == expected and env.is_covered(expected)
    with pytest.raises(ValueError, match="action must be"):
        env.next_position(4)


@pytest.mark.parametrize("kwargs, message", [
    (dict(safety_reward=(0.5,)), r"safety_reward must be \(safe, unsafe\) \(2 numbers\)"),
    (dict(coverage_reward=(1.0,)), r"coverage_reward must be \(new cell, revisit\)"),
    (dict(reward_weights=(1.0, float("nan"), 0.7)), r"reward_weights\[1\] must be finite"),
    (dict(frontier_shaping=float("inf")), "frontier_shaping must be finite"),
    (dict(shaping_gamma=float("nan")), "shaping_gamma must be finite"),
    (dict(stranded_penalty=float("nan")), "stranded_penalty must be finite"),
    (dict(max_steps=float("nan")), "max_steps must be a positive integer"),
    (dict(max_energy="100"), "max_energy must be a number, got '100'"),
    (dict(max_energy=float("inf")), "max_energy must be finite"),
    (dict(frontier_shaping=1e308), r"frontier_shaping must lie in \[0, 100\]"),
    (dict(shaping_gamma=1e308), r"shaping_gamma must lie in \(0, 1\]"),
    (dict(shaping_gamma=-1), r"shaping_gamma must lie in \(0, 1\]"),
    (dict(stranded_penalty=-1), "stranded_penalty must be >= 0"),
    (dict(require_return="yes"), "require_return must be True or False, got 'yes'"),
    (dict(render_mode=1), "render_mode must be one of"),
])
def test_bad_constructor_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EnergyCoverageEnv(map="map1", **kwargs)


def test_step_before_reset_after_the_end_and_with_non_integer_actions_is_refused():
    import gymnasium

    env = EnergyCoverageEnv(map="map1")
    with pytest.raises(gymnasium.error.ResetNeeded, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for action in (2.5, "1", True, np.array([1, 2])):
        with pytest.raises(ValueError, match="action must be an integer"):
            env.step(action)
    env.step(np.array([1]))  # a one-element integer array, as a VecEnv hands over
    env.step(np.int64(3))
    stranding = EnergyCoverageEnv(map="B...C\n", max_energy=4.0, min_energy=0.0)
    stranding.reset(seed=0)
    for action in (3, 3, 2, 3):  # back and forth between the chargers, never on one, until the battery is empty
        _, _, terminated, _, info = stranding.step(action)
    assert terminated and info["stranded"]
    with pytest.raises(gymnasium.error.ResetNeeded, match="ended"):
        stranding.step(3)


def test_masks_and_render_before_reset_and_bad_reset_options_are_refused_by_name():
    import gymnasium

    env = EnergyCoverageEnv(map="map1", render_mode="ansi")
    for method in (env.action_masks, env.render):
        with pytest.raises(gymnasium.error.ResetNeeded, match=f"before {method.__name__}"):
            method()
    with pytest.raises(ValueError, match="options must be a dict"):
        env.reset(options="bitmap")
    with pytest.raises(ValueError, match=r"unknown reset options \['mapp'\]; known: map, max_energy"):
        env.reset(options={"mapp": "map2"})
    env.reset(options={"map": "map2"})
    assert env.action_masks().any()


def test_turns_are_counted_and_a_turn_cost_spends_energy():
    """A straight corridor has no turn; a U (right, down, left) two; a reversal counts as two 90-degree turns."""
    corridor = "B.....\n"
    env = EnergyCoverageEnv(map=corridor, max_energy=50, min_energy=0, turn_cost=2.0)
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(3)  # right
    assert info["turns"] == 0 and info["energy"] == 45.0
    u_map = "B..\n#..\n...\n"
    env = EnergyCoverageEnv(map=u_map, max_energy=50, min_energy=0, turn_cost=2.0)
    env.reset(seed=0)
    for action in (3, 3, 1, 1, 2, 2):  # right, right, down, down, left, left: two turns
        _, _, _, _, info = env.step(action)
    assert info["turns"] == 2 and info["energy_used"] == 6 + 2 * 2.0
    env.step(3)  # back right: a reversal
    assert env.step(0)[4]["turns"] == 2 + 2 + 1  # then up: one more
    free = EnergyCoverageEnv(map=u_map, max_energy=50, min_energy=0)  # no cost: the paper's energy, turns still counted
    free.reset(seed=0)
    for action in (3, 3, 1):
        _, _, _, _, info = free.step(action)
    assert info["turns"] == 1 and info["energy"] == 47.0
    with pytest.raises(ValueError, match="turn_cost must be >= 0"):
        EnergyCoverageEnv(turn_cost=-1)


def test_a_turn_cost_larger_than_the_charge_empties_the_battery_and_no_more():
    env = EnergyCoverageEnv(map="B..\n#..\n...\n", max_energy=50, min_energy=0, turn_cost=98.0)
    env.reset(seed=0)
    env.step(3)  # right
    obs, _, terminated, _, info = env.step(1)  # down: a turn dearer than what is left
    assert info["energy"] == 0.0 and terminated and info["stranded"]
    assert env.observation_space.contains(obs)
