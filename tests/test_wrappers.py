import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecFrameStack

import sb3_ecpp  # noqa: F401
from sb3_ecpp.envs import (EgocentricView, EnergyCoverageEnv, FrameHistory, SafetyShield, builtin_map, plot_episode,
                           plot_maps)

RIGHT, LEFT = 3, 2


def test_shield_replaces_unsafe_actions_and_counts_them():
    env = SafetyShield(EnergyCoverageEnv(map="B.....\n", max_energy=12, min_energy=2))
    env.reset(seed=0)
    for _ in range(5):
        _, _, _, _, info = env.step(RIGHT)
    # at (0, 5), the end: a further RIGHT is blocked, so the shield turns it into LEFT
    assert info["shielded"] == 0
    _, _, _, _, info = env.step(RIGHT)
    assert info["shield_active"] and info["shielded"] == 1
    assert env.unwrapped.position == (0, 4) and info["collisions"] == 0


def test_shield_keeps_any_policy_safe():
    env = SafetyShield(gym.make("sb3_ecpp/EnergyCoverage-Map2-v0", max_energy=40))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(int(rng.integers(4)))
        done = terminated or truncated
    assert info["violations"] == 0 and not info["stranded"] and info["collisions"] == 0
    assert info["shielded"] > 0


def test_shield_passes_safe_actions_through():
    env = SafetyShield(EnergyCoverageEnv(map="map1"))
    env.reset(seed=0)
    _, _, _, _, info = env.step(RIGHT)
    assert not info["shield_active"] and env.unwrapped.position == (0, 1)


def test_frame_history_stacks_oldest_first():
    env = FrameHistory(EnergyCoverageEnv(map="map1"), history=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (15, 15, 15) and env.observation_space.shape == (15, 15, 15)
    np.testing.assert_array_equal(obs[:5], obs[10:])
    obs, *_ = env.step(RIGHT)
    assert obs[12, 0, 1] == 1 and obs[7, 0, 0] == 1  # newest frame last, previous one before it
    assert env.observation_space.contains(obs)
    assert env.get_wrapper_attr("action_masks")().shape == (4,)


def test_frame_history_matches_vec_frame_stack():
    venv = VecFrameStack(make_vec_env(EnergyCoverageEnv, n_envs=1, seed=0), 2, channels_order="first")
    wrapped = FrameHistory(EnergyCoverageEnv(), history=2)
    first_vec, first = venv.reset(), wrapped.reset(seed=0)[0]
    np.testing.assert_array_equal(first_vec[0, 5:], first[5:])
    second_vec, *_ = venv.step(np.array([RIGHT]))
    second, *_ = wrapped.step(RIGHT)
    np.testing.assert_array_equal(second_vec[0], second)


def test_frame_history_rejects_bad_arguments():
    with pytest.raises(ValueError, match="history must be >= 1"):
        FrameHistory(EnergyCoverageEnv(), history=0)
    with pytest.raises(ValueError, match=r"needs a \(C, H, W\) Box"):
        FrameHistory(gym.make("CartPole-v1"))


def test_episode_and_map_pictures(tmp_path):
    env = EnergyCoverageEnv(map="map1", max_energy=40)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(120):
        env.step(int(rng.choice(np.flatnonzero(env.action_masks()))))
    path = tmp_path / "episode.png"
    plot_episode(env.grid_map, env.trajectory, str(path), covered=env.covered,
                 recharge_points=env.recharge_points, title="random safe")
    assert path.stat().st_size > 5_000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    maps = tmp_path / "maps.png"
    plot_maps([builtin_map(n) for n in ("map1", "map2", "map3")], str(maps))
    assert maps.read_bytes()[:4] == b"\x89PNG"


def test_egocentric_view_centres_the_robot_and_pads_with_obstacles():
    env = EgocentricView(EnergyCoverageEnv(map="map1"), radius=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 7, 7)  # obstacles, chargers, coverage, energy: the position plane is dropped
    assert env.observation_space.contains(obs)
    row, col = env.unwrapped.position
    world = env.unwrapped.grid_map
    for dr in range(-3, 4):
        for dc in range(-3, 4):
            r, c = row + dr, col + dc
            inside = 0 <= r < world.shape[0] and 0 <= c < world.shape[1]
            expected = world.obstacles[r, c] if inside else 1.0
            assert obs[0, 3 + dr, 3 + dc] == expected
    assert obs[2, 3, 3] == 1.0  # the base cell under the robot is covered
    np.testing.assert_allclose(obs[3], 1.0)  # a full battery everywhere in the energy plane


def test_egocentric_view_moves_with_the_robot():
    env = EgocentricView(EnergyCoverageEnv(map="map1"), radius=2)
    env.reset(seed=0)
    mask = env.unwrapped.action_masks()
    action = int(np.flatnonzero(mask)[0])
    obs, *_ = env.step(action)
    row, col = env.unwrapped.position
    np.testing.assert_array_equal(obs[1], _window(env.unwrapped.grid_map.chargers, row, col, 2))
    assert obs[3, 0, 0] == pytest.approx(env.unwrapped.energy / env.unwrapped.max_energy)


def test_egocentric_frontier_plane_points_at_uncovered_cells():
    env = EgocentricView(EnergyCoverageEnv(map="map1", observation_mode="frontier"), radius=4)
    obs, _ = env.reset(seed=0)
    frontier = obs[4]
    assert frontier[4, 4] == 0.0  # the robot's own cell is the reference
    assert frontier.min() >= -1.0 and frontier.max() <= 1.0
    # The base is covered, so every uncovered neighbour is one step closer to the work left than the robot.
    for action, (dr, dc) in enumerate([(-1, 0), (1, 0), (0, -1), (0, 1)]):
        if env.unwrapped.action_masks()[action]:
            assert frontier[4 + dr, 4 + dc] == pytest.approx(0.25)


def test_moving_up_the_egocentric_frontier_covers_the_map():
    env = EgocentricView(EnergyCoverageEnv(map="map1", observation_mode="frontier"), radius=4)
    obs, _ = env.reset(seed=0)
    neighbours = [(3, 4), (5, 4), (4, 3), (4, 5)]
    done, info = False, {}
    while not done:
        mask = env.unwrapped.action_masks()
        action = int(np.argmax([obs[4][cell] if mask[a] else -np.inf for a, cell in enumerate(neighbours)]))
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    assert info["success"] and info["violations"] == 0


def test_egocentric_view_rejects_bad_arguments():
    with pytest.raises(ValueError, match="radius"):
        EgocentricView(EnergyCoverageEnv(map="map1"), radius=0)
    with pytest.raises(ValueError, match="planes"):
        EgocentricView(gym.make("CartPole-v1"))


def _window(plane, row, col, radius):
    padded = np.pad(plane.astype(np.float32), radius)
    return padded[row : row + 2 * radius + 1, col : col + 2 * radius + 1]
