import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecFrameStack

import sb3_ecpp  # noqa: F401
from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory, SafetyShield, builtin_map, plot_episode, plot_maps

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
