"""DiscreteSAC against the contracts SB3 tests its own off-policy algorithms on, parametrised the way SB3 does.

What is covered here: observation spaces, save/load on every device option with the same predictions, parameters
in and out, train/eval mode, custom policy architectures, VecNormalize, HER on BitFlipping, several envs of both
VecEnv kinds (with invalid-action masks too), train_freq in episodes, gradient_steps=-1, n_critics, shared
extractors, a custom logger. The update
math, masks, schedules and the replay buffer are in test_discrete_sac.py.
"""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, IdentityEnv, IdentityEnvMultiBinary
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from sb3_ecpp import DiscreteSAC

TINY = dict(learning_starts=20, batch_size=16, buffer_size=500, policy_kwargs=dict(net_arch=[16]))


class MultiBinaryObservation(IdentityEnv):
    """IdentityEnv's Discrete actions, observed as a MultiBinary vector (SB3's test_spaces does the same)."""

    def __init__(self):
        super().__init__(dim=3)
        self.observation_space = spaces.MultiBinary(3)

    def reset(self, *, seed=None, options=None):
        _, info = super().reset(seed=seed)
        return np.eye(3, dtype=np.int8)[self.state], info

    def step(self, action):
        _, reward, terminated, truncated, info = super().step(action)
        return np.eye(3, dtype=np.int8)[self.state], reward, terminated, truncated, info


@pytest.mark.parametrize("make_env", [lambda: IdentityEnv(4), MultiBinaryObservation,
                                      lambda: make_vec_env("CartPole-v1", n_envs=1)],
                         ids=["discrete-obs", "multibinary-obs", "box-obs"])
def test_learns_and_predicts_on_each_observation_space(make_env):
    model = DiscreteSAC("MlpPolicy", make_env(), seed=0, **TINY).learn(60)
    obs = model.env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1,) and model.action_space.contains(int(action[0]))


@pytest.mark.parametrize("device", ["cpu", "auto"])
def test_save_load_keeps_predictions_on_each_device_option(tmp_path, device):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, device=device, **TINY).learn(100)
    obs = np.random.default_rng(0).normal(size=(20, 4)).astype(np.float32)
    before, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "model.zip")
    loaded = DiscreteSAC.load(tmp_path / "model.zip", device=device)
    after, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before, after)
    for name, tensor in model.policy.state_dict().items():
        th.testing.assert_close(tensor.cpu(), loaded.policy.state_dict()[name].cpu())


def test_get_and_set_parameters_round_trip():
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **TINY)
    other = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=1, **TINY)
    other.set_parameters(model.get_parameters(), exact_match=True)
    for name, tensor in model.policy.state_dict().items():
        th.testing.assert_close(tensor, other.policy.state_dict()[name])
    with pytest.raises(ValueError, match="nope is an invalid object name"):
        other.set_parameters({"nope": {}}, exact_match=True)


def test_training_mode_is_on_in_updates_and_off_for_predict():
    class Recorder(th.nn.Module):
        modes = []

        def forward(self, x):
            self.modes.append(self.training)
            return x

    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **TINY)
    model.actor.logits_net.append(Recorder())
    model.learn(40)
    assert True in Recorder.modes  # the actor loss runs in training mode
    Recorder.modes.clear()
    model.predict(np.zeros((1, 4), dtype=np.float32))
    assert Recorder.modes == [False]


@pytest.mark.parametrize("net_arch", [[8], [16, 16], dict(pi=[16], qf=[8, 8])], ids=["one", "two", "pi-qf"])
def test_custom_network_architectures(net_arch):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **{**TINY, "policy_kwargs": dict(net_arch=net_arch)})
    model.learn(40)
    pi = net_arch["pi"] if isinstance(net_arch, dict) else net_arch
    qf = net_arch["qf"] if isinstance(net_arch, dict) else net_arch
    actor_linear = [m.out_features for m in model.actor.modules() if isinstance(m, th.nn.Linear)]
    critic_linear = [m.out_features for m in model.critic.q_networks[0].modules() if isinstance(m, th.nn.Linear)]
    assert actor_linear == pi + [2] and critic_linear == qf + [2]


@pytest.mark.parametrize("n_critics", [1, 3])
@pytest.mark.parametrize("share", [False, True])
def test_n_critics_and_shared_extractor(n_critics, share):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **{**TINY, "policy_kwargs": dict(
        net_arch=[16], n_critics=n_critics, share_features_extractor=share)})
    model.learn(60)
    assert len(model.critic.q_networks) == n_critics
    assert (model.critic.features_extractor is model.actor.features_extractor) == share


def test_vec_normalize_trains_and_its_statistics_are_used():
    env = VecNormalize(make_vec_env("CartPole-v1", n_envs=1, seed=0), norm_obs=True, norm_reward=True)
    model = DiscreteSAC("MlpPolicy", env, seed=0, **TINY).learn(100)
    assert env.obs_rms.count > 90
    sample = model.replay_buffer.sample(16, env=model.get_vec_normalize_env())
    assert th.isfinite(sample.rewards).all() and sample.rewards.abs().max() < 20  # normalised rewards


@pytest.mark.parametrize("vec_env_class", [DummyVecEnv, SubprocVecEnv])
def test_several_envs_of_both_vec_env_kinds(vec_env_class):
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0, vec_env_cls=vec_env_class)
    model = DiscreteSAC("MlpPolicy", env, seed=0, **TINY).learn(80)
    assert model.num_timesteps >= 80 and model.replay_buffer.n_envs == 2
    env.close()


class HalfMaskedIdentity(IdentityEnv):
    """IdentityEnv(4) whose actions 0 and 1 are never allowed (the state is drawn from 2 and 3)."""

    def __init__(self):
        super().__init__(dim=4)
        self.invalid_taken = 0

    def _choose_next_state(self):
        self.state = int(self.np_random.integers(2, 4))

    def action_masks(self):
        return np.array([False, False, True, True])

    def step(self, action):
        self.invalid_taken += int(action < 2)
        return super().step(action)


@pytest.mark.parametrize("vec_env_class", [DummyVecEnv, SubprocVecEnv])
def test_invalid_action_masks_reach_the_buffer_from_both_vec_env_kinds(vec_env_class):
    kwargs = dict(start_method="fork") if vec_env_class is SubprocVecEnv else {}
    env = vec_env_class([HalfMaskedIdentity, HalfMaskedIdentity], **kwargs)
    model = DiscreteSAC("MlpPolicy", env, seed=0, use_masking=True, **TINY).learn(200)
    buffer = model.replay_buffer
    stored = buffer.action_masks[: buffer.size()]
    assert not stored[..., :2].any() and stored[..., 2:].all()  # each env's masks, from its own process
    assert (buffer.actions[: buffer.size()] >= 2).all()  # and no action outside them, exploration included
    assert sum(env.get_attr("invalid_taken")) == 0
    env.close()


@pytest.mark.parametrize("train_freq, gradient_steps", [((1, "episode"), 1), (4, -1), (2, 3)])
def test_train_frequency_and_gradient_steps(train_freq, gradient_steps):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, train_freq=train_freq, gradient_steps=gradient_steps,
                        **TINY).learn(120)
    assert model._n_updates > 0


def test_her_on_bit_flipping():
    env = BitFlippingEnv(n_bits=4, continuous=False, max_steps=4)
    model = DiscreteSAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"), seed=0,
                        **{**TINY, "learning_starts": 40})
    model.learn(200)
    assert model._n_updates > 0
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))


@pytest.mark.slow
@pytest.mark.parametrize("remedy", [dict(critic_entropy="centred"), dict(munchausen_coef=0.9),
                                    dict(munchausen_coef=0.9, policy_kwargs=dict(critic_layer_norm=True)),
                                    dict(critic_entropy="centred", exploration="epsilon_greedy")],
                         ids=["centred_entropy_bonus", "munchausen_term", "munchausen_term_layer_norm",
                              "centred_entropy_bonus_epsilon_greedy"])
def test_sb3s_current_her_performance_test_with_a_remedy(remedy):
    """SB3's ``test_performance_her`` as of April 2026 (DQN's settings: 2 envs, learning rate 2e-3, 1 500 steps), its
    bar: over 90 % success in the last training episodes. DiscreteSAC passes it with ``critic_entropy="centred"``
    (the critics' entropy bonus less its batch mean; also with DQN's epsilon-greedy exploration on the critics) or
    with the Munchausen term (``munchausen_coef=0.9``, with or without layer-normed critics); at its default it does
    not yet (docs/discrete_sac.md, "Why it unlearned"). With
    the bonus on the actor only (``critic_entropy=False``) seed 0 passed on one machine and reached 0.78 on another:
    the float paths of two CPUs differ, and that seed sits near the bar."""
    env = make_vec_env(lambda: BitFlippingEnv(n_bits=10, continuous=False), n_envs=2)
    model = DiscreteSAC("MultiInputPolicy", env, replay_buffer_class=HerReplayBuffer,
                        replay_buffer_kwargs=dict(n_sampled_goal=5, goal_selection_strategy="future"),
                        learning_rate=2e-3, train_freq=1, gradient_steps=2, learning_starts=20, seed=0,
                        batch_size=32, buffer_size=int(1e5), stats_window_size=50, **remedy)
    model.learn(total_timesteps=1500, log_interval=50)
    assert np.mean(model.ep_success_buffer) > 0.90


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="undirected exploration: the right action is never tried in about 13 % of "
                                       "the states in 2 048 steps (docs/discrete_sac.md); 83.1 on this seed, and "
                                       "MaskablePPO itself meets 90 on 3 seeds of 11")
def test_sb3_contribs_current_masked_identity_test():
    """sb3-contrib's ``test_identity`` for MaskablePPO as of April 2026 (commit 0ca7fdd), with its settings and its
    bar: InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55), gamma 0.1, seed 32, 2 048 steps, then 20 masked
    evaluation episodes with a mean reward of at least 90. DiscreteSAC does not reach it yet: strict, so the day it
    passes this test says so."""
    from sb3_contrib.common.envs import InvalidActionEnvDiscrete
    from sb3_contrib.common.maskable.evaluation import evaluate_policy

    env = InvalidActionEnvDiscrete(dim=70, n_invalid_actions=55)
    model = DiscreteSAC("MlpPolicy", env, gamma=0.1, seed=32, use_masking=True)
    model.learn(2048)
    evaluate_policy(model, env, n_eval_episodes=20, reward_threshold=90, warn=False)


def test_a_custom_logger_receives_the_training_keys(tmp_path):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **TINY)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    for key in ("train/actor_loss", "train/critic_loss", "train/ent_coef", "train/n_updates", "time/total_timesteps"):
        assert key in header, key


def test_multibinary_identity_env_is_refused_as_an_action_space():
    with pytest.raises(AssertionError):
        DiscreteSAC("MlpPolicy", IdentityEnvMultiBinary(3), **TINY)
