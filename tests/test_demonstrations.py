"""Planner demonstrations: what is recorded, how DiscreteSAC takes them, and a cheap imitation check."""

import numpy as np
import pytest

from sb3_ecpp import DiscreteSAC
from sb3_ecpp.planners import GreedyPlanner
from sb3_ecpp.planners.demonstrator import collect_demonstrations
from sb3_ecpp.envs import EnergyCoverageEnv
from sb3_ecpp.evaluation import evaluate
from sb3_ecpp.training import TrainedPolicy, train_model
from sb3_ecpp.recipe import TrainConfig, make_env_factory

EGOCENTRIC_MAP1 = make_env_factory({"map": "map1", "observation_mode": "frontier"}, view="egocentric")


def greedy_path_length(map_name: str) -> float:
    result = evaluate(GreedyPlanner(EnergyCoverageEnv(map=map_name)), lambda: EnergyCoverageEnv(map=map_name),
                      n_episodes=1)
    return float(result.summary["path_length"].mean)


def test_demonstrations_record_the_policy_view_of_the_planner_episode():
    demos = collect_demonstrations(EGOCENTRIC_MAP1, n_episodes=2, seed=3)
    env = EGOCENTRIC_MAP1()
    assert demos.observations.shape[1:] == env.observation_space.shape == demos.next_observations.shape[1:]
    assert len(demos) == sum(e["path_length"] for e in demos.episodes)  # map 1 has no walls to bump into
    assert [e["coverage"] for e in demos.episodes] == [1.0, 1.0]
    assert demos.episodes[0]["path_length"] == greedy_path_length("map1")
    assert demos.dones.sum() == 2 and demos.dones[-1] and not demos.timeouts.any()
    assert demos.action_masks[np.arange(len(demos)), demos.actions].all()  # the planner's moves are all safe
    assert demos.next_action_masks[demos.dones].all()
    # the observation after a step is the next step's observation
    episode_end = int(np.flatnonzero(demos.dones)[0])
    np.testing.assert_array_equal(demos.next_observations[:episode_end], demos.observations[1 : episode_end + 1])
    # rewards are the env's: a new cell each step but the last ones (the way home is over covered cells)
    assert demos.rewards[0] == pytest.approx(1.0 - 0.5 + 0.7 * 0.5)


def test_demonstrations_need_the_energy_coverage_env():
    import gymnasium as gym

    with pytest.raises(TypeError, match="EnergyCoverageEnv"):
        collect_demonstrations(lambda: gym.make("CartPole-v1"), n_episodes=1)
    with pytest.raises(ValueError, match="n_episodes"):
        collect_demonstrations(EGOCENTRIC_MAP1, n_episodes=0)


def test_add_demonstrations_fills_the_buffer_and_checks_the_shape():
    demos = collect_demonstrations(EGOCENTRIC_MAP1, n_episodes=1)
    env = EGOCENTRIC_MAP1()
    model = DiscreteSAC("MlpPolicy", env, use_masking=True, n_steps=3, seed=0)
    model.add_demonstrations(demos)
    assert model.replay_buffer.size() == len(demos)
    np.testing.assert_array_equal(model.replay_buffer.actions[: len(demos), 0, 0], demos.actions)
    np.testing.assert_array_equal(model.replay_buffer.action_masks[: len(demos), 0], demos.action_masks)
    samples = model.replay_buffer.sample(32)
    assert samples.observations.shape == (32, *env.observation_space.shape)

    global_model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1"), use_masking=True)
    with pytest.raises(ValueError, match="shape"):
        global_model.add_demonstrations(demos)
    with pytest.raises(ValueError, match="add_demonstrations"):
        global_model.pretrain_actor(10)
    with pytest.raises(ValueError, match="bc_coef"):
        DiscreteSAC("MlpPolicy", env, bc_coef=-1.0)


def test_behaviour_cloning_fits_the_planner_actions():
    demos = collect_demonstrations(EGOCENTRIC_MAP1, n_episodes=1)
    model = DiscreteSAC("MlpPolicy", EGOCENTRIC_MAP1(), use_masking=True, seed=0)
    model.add_demonstrations(demos, to_replay_buffer=False)
    assert model.replay_buffer.size() == 0
    first = model.pretrain_actor(1)
    last = model.pretrain_actor(300)
    assert last < 0.5 * first
    actions, _ = model.predict(demos.observations, deterministic=True, action_masks=demos.action_masks)
    assert np.mean(actions == demos.actions) >= 0.9


def test_bc_term_is_trained_and_logged_and_the_model_saves_without_it(tmp_path):
    model, config = train_model(TrainConfig.bare("discrete_sac", env={"map": "map1"}, timesteps=300, demonstrations=1,
                                                 overrides=dict(bc_coef=1.0, learning_starts=100, batch_size=16)),
                                out=tmp_path)
    assert config["demonstrations"]["transitions"] == greedy_path_length("map1")
    assert config["demonstrations"]["coverage_pct"] == 100.0
    assert model.logger.name_to_value["train/bc_loss"] > 0.0
    loaded = DiscreteSAC.load(tmp_path / "model.zip")
    assert loaded.demonstrations is None and loaded.bc_coef == 1.0
    with pytest.raises(ValueError, match="discrete_sac"):
        TrainConfig.bare("maskable_ppo", demonstrations=1)
    with pytest.raises(ValueError, match="must be >= 0"):
        TrainConfig.bare("discrete_sac", demonstrations=-1)
    with pytest.raises(ValueError, match="demonstrations >= 1"):
        train_model(TrainConfig.bare("discrete_sac", pretrain_steps=10))
    with pytest.raises(TypeError, match="config must be a TrainConfig"):
        train_model("discrete_sac")


@pytest.mark.slow  # 15 s: a learning check
def test_warm_started_policy_follows_the_planner_on_its_map():
    """Cheap learning check: 1 500 cloning steps on one greedy episode give a policy with the planner's path."""
    model, config = train_model(TrainConfig.bare("discrete_sac", env={"map": "map1"}, timesteps=200, demonstrations=1,
                                                 pretrain_steps=1_500, overrides=dict(bc_coef=1.0, learning_starts=200)))
    trained = TrainedPolicy(model, config)
    result = evaluate(model, trained.env_factory({"map": "map1"}), n_episodes=1, seed=0, deterministic=True)
    assert result.summary["coverage_pct"].mean >= 97.0
    assert result.summary["path_length"].mean <= 1.15 * greedy_path_length("map1")
    assert result.summary["violations"].mean == 0.0


def test_planner_observation_is_the_energy_planes_whatever_the_policy_sees():
    paper = EnergyCoverageEnv(map="map2", observation_mode="paper")
    energy = EnergyCoverageEnv(map="map2", observation_mode="energy")
    for env in (paper, energy):
        env.reset(seed=0)
        for action in (1, 1, 3):
            env.step(action)
    np.testing.assert_array_equal(paper.planner_observation(), energy.planner_observation())
    obs = energy.step(2)[0]
    np.testing.assert_array_equal(energy.planner_observation(), obs)


def test_demonstrations_save_and_load_round_trip(tmp_path):
    demos = collect_demonstrations(EGOCENTRIC_MAP1, n_episodes=1, seed=0)
    demos.save(tmp_path / "demos.npz")
    loaded = type(demos).load(tmp_path / "demos.npz")
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts", "action_masks",
                 "next_action_masks"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(demos, name))
        assert getattr(loaded, name).dtype == getattr(demos, name).dtype
    assert loaded.episodes == demos.episodes
    (tmp_path / "other.npz").write_bytes(b"not an archive")
    with pytest.raises(ValueError, match="other.npz"):
        type(demos).load(tmp_path / "other.npz")
