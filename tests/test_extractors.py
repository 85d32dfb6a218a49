import gymnasium as gym
import numpy as np
import pytest
import torch as th
from sb3_contrib import MaskablePPO
from stable_baselines3 import DQN

from sb3_ecpp import DiscreteSAC
from sb3_ecpp.envs import EnergyCoverageEnv, FrameHistory
from sb3_ecpp.extractors import CoverageAttentionLSTMExtractor


def space(channels, size=15):
    return gym.spaces.Box(0, 1, (channels, size, size), np.float32)


@pytest.mark.parametrize("attention", ["full", "pooled"])
@pytest.mark.parametrize("frame_channels", [4, 5])
@pytest.mark.parametrize("history", [1, 4])
def test_output_shape_and_dtype(attention, frame_channels, history):
    extractor = CoverageAttentionLSTMExtractor(space(frame_channels * history), history=history, attention=attention)
    assert extractor.frame_channels == frame_channels and extractor.features_dim == 128
    features = extractor(th.rand(3, frame_channels * history, 15, 15))
    assert features.shape == (3, 128) and features.dtype == th.float32


def test_history_inferred_from_frame_channels_and_sizes_are_arguments():
    extractor = CoverageAttentionLSTMExtractor(space(20), frame_channels=5, conv_channels=8, n_heads=2,
                                               kernel_size=3, lstm_hidden=32)
    assert extractor.history == 4 and extractor.features_dim == 32
    assert extractor(th.rand(2, 20, 15, 15)).shape == (2, 32)
    odd = CoverageAttentionLSTMExtractor(space(5, size=9))
    assert odd(th.rand(2, 5, 9, 9)).shape == (2, 128)


@pytest.mark.parametrize("attention", ["full", "pooled"])
def test_gradients_reach_every_parameter(attention):
    extractor = CoverageAttentionLSTMExtractor(space(10), history=2, attention=attention)
    extractor(th.rand(4, 10, 15, 15)).pow(2).sum().backward()
    for name, param in extractor.named_parameters():
        assert param.grad is not None and param.grad.abs().sum() > 0, name


def test_the_lstm_sees_time():
    extractor = CoverageAttentionLSTMExtractor(space(10), history=2)
    frames = th.rand(1, 10, 15, 15)
    swapped = th.cat([frames[:, 5:], frames[:, :5]], dim=1)
    assert not th.allclose(extractor(frames), extractor(swapped))


def test_attention_knows_positions():
    extractor = CoverageAttentionLSTMExtractor(space(5))
    with th.no_grad():
        features = extractor.conv1(th.rand(1, 5, 15, 15))
        attended = extractor.attention(features)
        shifted = extractor.attention(th.roll(features, 1, dims=3))
    # without a positional encoding, attention would be shift-equivariant
    assert not th.allclose(th.roll(attended, 1, dims=3), shifted, atol=1e-5)


def test_bad_observations_are_explained():
    with pytest.raises(ValueError, match="channels-first"):
        CoverageAttentionLSTMExtractor(gym.spaces.Box(0, 1, (10,), np.float32))
    with pytest.raises(ValueError, match="not history=3 frames"):
        CoverageAttentionLSTMExtractor(space(10), history=3)
    with pytest.raises(ValueError, match="divisible by n_heads"):
        CoverageAttentionLSTMExtractor(space(5), conv_channels=10, n_heads=4)
    with pytest.raises(ValueError, match="attention must be one of"):
        CoverageAttentionLSTMExtractor(space(5), attention="sparse")
    extractor = CoverageAttentionLSTMExtractor(space(5))
    with pytest.raises(ValueError, match=r"expected observations of shape \(batch, 5, 15, 15\)"):
        extractor(th.rand(2, 4, 15, 15))


def _env(history):
    env = EnergyCoverageEnv(map="map1", max_steps=60)
    return FrameHistory(env, history) if history > 1 else env


@pytest.mark.parametrize("attention, history", [pytest.param("full", 1, marks=pytest.mark.slow), ("pooled", 4)])
def test_discrete_sac_coverage_policy_trains_and_reloads(tmp_path, attention, history):
    kwargs = dict(features_extractor_kwargs=dict(attention=attention, history=history), net_arch=[64])
    model = DiscreteSAC("CoveragePolicy", _env(history), learning_starts=440, batch_size=16, buffer_size=1_000,
                        policy_kwargs=kwargs, use_masking=True, seed=0)
    assert isinstance(model.actor.features_extractor, CoverageAttentionLSTMExtractor)
    model.learn(500)
    obs = np.stack([_env(history).reset(seed=s)[0] for s in range(3)])
    expected, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "sac.zip")
    loaded = DiscreteSAC.load(tmp_path / "sac.zip")
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)


def test_dqn_trains_and_reloads_with_the_extractor(tmp_path):
    kwargs = dict(features_extractor_class=CoverageAttentionLSTMExtractor,
                  features_extractor_kwargs=dict(attention="pooled"), normalize_images=False, net_arch=[64])
    model = DQN("CnnPolicy", _env(1), learning_starts=400, batch_size=16, buffer_size=1_000, policy_kwargs=kwargs,
                seed=0)
    model.learn(500)
    model.save(tmp_path / "dqn.zip")
    loaded = DQN.load(tmp_path / "dqn.zip")
    assert isinstance(loaded.q_net.features_extractor, CoverageAttentionLSTMExtractor)


def test_maskable_ppo_trains_and_reloads_with_the_extractor(tmp_path):
    kwargs = dict(features_extractor_class=CoverageAttentionLSTMExtractor,
                  features_extractor_kwargs=dict(attention="pooled"), normalize_images=False)
    model = MaskablePPO("CnnPolicy", _env(1), n_steps=128, batch_size=32, n_epochs=1, policy_kwargs=kwargs, seed=0)
    model.learn(500)
    model.save(tmp_path / "ppo.zip")
    loaded = MaskablePPO.load(tmp_path / "ppo.zip")
    assert isinstance(loaded.policy.features_extractor, CoverageAttentionLSTMExtractor)


def test_cnn_policy_is_sb3s_and_the_papers_extractor_has_its_own_name():
    from stable_baselines3.common.torch_layers import NatureCNN

    from stable_baselines3.common.envs import FakeImageEnv  # an image env without box2d or Atari

    images = FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=True)
    model = DiscreteSAC("CnnPolicy", images, buffer_size=100)
    assert isinstance(model.actor.features_extractor, NatureCNN) and model.policy.normalize_images
    coverage = DiscreteSAC("CoveragePolicy", _env(1), buffer_size=100,
                           policy_kwargs=dict(features_extractor_kwargs=dict(features_dim=64, attention="pooled")))
    extractor = coverage.actor.features_extractor
    assert isinstance(extractor, CoverageAttentionLSTMExtractor) and extractor.features_dim == 64
    assert not coverage.policy.normalize_images
    assert not extractor.lstm.weight_hh_l0.requires_grad  # history 1: one step from a zero state
