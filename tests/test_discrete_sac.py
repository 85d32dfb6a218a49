"""DiscreteSAC: the SB3 contract (save/load, predict, determinism, callbacks, schedules) and the update math."""

import csv
import math

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

from sb3_ecpp import DiscreteSAC
from sb3_ecpp.paper import PAPER_HYPERPARAMETERS
from sb3_ecpp.discrete_sac.discrete_sac import entropy, soft_state_value, soft_td_target
from sb3_ecpp.discrete_sac.policies import masked_categorical

SMALL = dict(learning_starts=50, batch_size=32, buffer_size=2_000, policy_kwargs=dict(net_arch=[32]))


def small_model(env="CartPole-v1", **kwargs):
    return DiscreteSAC("MlpPolicy", env, **{**SMALL, **kwargs})


# ---------------------------------------------------------------- the math
def test_soft_target_on_the_corrected_paper_example():
    # The paper's step 4: r = 0.85, gamma = 0.98, a' = Up with pi = 0.2, min Q = 1.7, alpha = 0.1.
    # The soft value is Q - alpha * log pi = 1.7 + 0.161 (the paper subtracts 0.16, a sign error).
    probs = th.tensor([[1.0, 0.0, 0.0, 0.0]])  # the single-sample view of the example
    log_probs = th.tensor([[math.log(0.2), 0.0, 0.0, 0.0]])
    q = th.min(th.tensor([[1.7, 0.0, 0.0, 0.0]]), th.tensor([[1.8, 0.0, 0.0, 0.0]]))
    value = soft_state_value(probs, log_probs, q, th.tensor(0.1))
    target = soft_td_target(th.tensor([[0.85]]), th.tensor([[0.0]]), 0.98, value)
    assert value.item() == pytest.approx(1.7 - 0.1 * math.log(0.2))
    assert target.item() == pytest.approx(2.6737, abs=1e-3)
    assert (th.tensor(2.1) - target).pow(2).item() == pytest.approx((2.1 - 2.6737) ** 2, abs=1e-3)


def test_soft_value_is_the_exact_expectation():
    probs = th.tensor([[0.15, 0.25, 0.30, 0.30]])
    log_probs = probs.log()
    q = th.tensor([[1.0, 2.0, -1.0, 0.5]])
    alpha = th.tensor(0.2)
    expected = sum(p * (qa - 0.2 * math.log(p)) for p, qa in zip([0.15, 0.25, 0.30, 0.30], [1.0, 2.0, -1.0, 0.5]))
    assert soft_state_value(probs, log_probs, q, alpha).item() == pytest.approx(expected, rel=1e-6)
    done = soft_td_target(th.tensor([[1.0]]), th.tensor([[1.0]]), 0.98, th.tensor([[expected]]))
    assert done.item() == pytest.approx(1.0)


def test_masked_entropy_and_probabilities():
    logits = th.tensor([[0.0, 0.0, 0.0, 0.0], [1.0, 5.0, 2.0, 3.0]])
    masks = th.tensor([[True, True, False, False], [False, True, False, False]])
    probs, log_probs = masked_categorical(logits, masks)
    np.testing.assert_allclose(probs[0].numpy(), [0.5, 0.5, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(probs[1].numpy(), [0.0, 1.0, 0.0, 0.0], atol=1e-7)
    assert th.isfinite(log_probs).all()
    h = entropy(probs, log_probs)
    assert h[0].item() == pytest.approx(math.log(2)) and h[1].item() == pytest.approx(0.0, abs=1e-6)
    # unmasked: uniform over 4 has entropy log 4
    p, lp = masked_categorical(th.zeros(1, 4))
    assert entropy(p, lp).item() == pytest.approx(math.log(4))


def test_masked_target_entropy_follows_the_valid_actions():
    model = small_model(target_entropy_ratio=0.5)
    masks = th.tensor([[True, True], [True, False]])
    np.testing.assert_allclose(model._target_entropy(masks, 2).squeeze(1).numpy(), [0.5 * math.log(2), 0.0], atol=1e-7)
    fixed = small_model(target_entropy=-0.3)
    assert fixed._target_entropy(None, 3).flatten().tolist() == pytest.approx([-0.3] * 3)


def test_target_entropy_ratio_follows_a_schedule_and_is_logged(tmp_path):
    from stable_baselines3.common.utils import LinearSchedule

    model = small_model(target_entropy_ratio=LinearSchedule(0.9, 0.1, 0.5), learning_starts=10, seed=0)
    model._current_progress_remaining = 1.0
    assert model._target_entropy(None, 1).item() == pytest.approx(0.9 * math.log(2))
    model._current_progress_remaining = 0.75  # a quarter of training: half way down
    assert model._target_entropy(None, 1).item() == pytest.approx(0.5 * math.log(2))
    model._current_progress_remaining = 0.2
    assert model.current_target_entropy_ratio == pytest.approx(0.1)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, log_interval=1)  # a dump at every episode's end: whatever their length, some are logged
    logged = (tmp_path / "progress.csv").read_text().splitlines()
    column = logged[0].split(",").index("train/target_entropy_ratio")
    assert 0.1 <= float(logged[-1].split(",")[column]) < 0.9
    model.save(tmp_path / "model")
    assert DiscreteSAC.load(tmp_path / "model").current_target_entropy_ratio == pytest.approx(0.1)
    with pytest.raises(ValueError, match="target_entropy_ratio must lie in"):
        small_model(target_entropy_ratio=LinearSchedule(1.5, 0.1, 0.5))


@pytest.mark.parametrize("critic_entropy, target_q", [(True, "min"), (False, "min"), (True, "mean"), ("centred", "min")])
def test_the_critics_target_value(critic_entropy, target_q):
    model = small_model(critic_entropy=critic_entropy, target_q=target_q)
    obs = th.as_tensor(np.random.default_rng(0).normal(size=(5, 4)), dtype=th.float32)
    for critic in model.critic_target.q_networks:  # make the two target critics differ
        th.nn.init.normal_(critic[-1].weight)
    alpha = th.tensor(0.3)
    with th.no_grad():
        value, next_entropy = model._next_state_value(obs, None, alpha)
        probs, log_probs = model.actor.action_probs(obs)
        q1, q2 = model.critic_target(obs)
    assert not th.allclose(q1, q2)
    q = (q1 + q2) / 2 if target_q == "mean" else th.minimum(q1, q2)
    entropies = -(probs * log_probs).sum(dim=1, keepdim=True)
    bonus = {True: alpha * entropies, False: 0.0, "centred": alpha * (entropies - entropies.mean())}[critic_entropy]
    th.testing.assert_close(value, (probs * q).sum(dim=1, keepdim=True) + bonus)
    th.testing.assert_close(next_entropy, entropies)
    if critic_entropy == "centred":  # no bonus on average over the batch
        th.testing.assert_close((value - (probs * q).sum(dim=1, keepdim=True)).mean(), th.tensor(0.0))
    with pytest.raises(ValueError, match="target_q must be 'min' or 'mean'"):
        small_model(target_q="max")
    with pytest.raises(ValueError, match="critic_entropy must be True, False or 'centred'"):
        small_model(critic_entropy="centered")


def test_default_target_entropy_ratio_and_paper_hyperparameters():
    model = small_model()
    assert model.target_entropy_ratio == 0.1
    assert model._target_entropy(None, 1).item() == pytest.approx(0.1 * math.log(2))
    paper = DiscreteSAC("MlpPolicy", "CartPole-v1", **PAPER_HYPERPARAMETERS)
    assert paper.actor.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)
    assert paper.critic.optimizer.param_groups[0]["lr"] == pytest.approx(3e-3)
    assert paper.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    assert (paper.gamma, paper.buffer_size, paper.batch_size, paper.tau) == (0.98, 50_000, 64, 0.005)


def test_rejects_continuous_actions_and_bad_ratio():
    with pytest.raises(AssertionError, match="only supports"):
        DiscreteSAC("MlpPolicy", "Pendulum-v1")
    with pytest.raises(ValueError, match="target_entropy_ratio"):
        small_model(target_entropy_ratio=1.5)


# ---------------------------------------------------------------- the SB3 contract
def test_logger_keys_and_default_tb_log_name(tmp_path):
    model = small_model(tensorboard_log=str(tmp_path))
    model.learn(200)
    keys = set(model.logger.name_to_value)
    for key in ("train/actor_loss", "train/critic_loss", "train/ent_coef", "train/ent_coef_loss", "train/entropy"):
        assert key in keys
    assert (tmp_path / "DiscreteSAC_1").is_dir()


def test_save_load_round_trip_and_continue(tmp_path):
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0)
    model = small_model(env, seed=0)
    model.learn(300)
    obs = np.stack([env.observation_space.sample() for _ in range(16)])
    before, _ = model.predict(obs, deterministic=True)
    params = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.save(tmp_path / "model.zip")
    del model
    loaded = DiscreteSAC.load(tmp_path / "model.zip", env=env)
    after, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before, after)
    for key, value in loaded.policy.state_dict().items():
        th.testing.assert_close(value, params[key])
    assert loaded.policy.share_features_extractor is False
    loaded.learn(200, reset_num_timesteps=False)
    assert loaded.num_timesteps >= 500


def test_critic_layer_norm_is_in_the_critics_only_and_survives_save_load(tmp_path):
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", seed=0, **{**SMALL, "policy_kwargs": dict(
        net_arch=[32, 16], critic_layer_norm=True)})

    def norms(module):
        return [m.normalized_shape for m in module.modules() if isinstance(m, th.nn.LayerNorm)]

    # one after each hidden layer of each of the two Q-networks, in the critics and their targets
    assert norms(model.policy.critic) == norms(model.policy.critic_target) == [(32,), (16,)] * 2
    assert norms(model.policy.actor) == []
    model.learn(120)
    q_values = model.policy.critic(th.zeros(5, 4))[0]
    # a layer norm bounds what the last layer sees: its input's norm is at most max|gain| * sqrt(width) + |shift|
    last, norm = model.policy.critic.qf0[-1], model.policy.critic.qf0[-3]  # Linear, ... LayerNorm, ReLU, Linear
    seen = norm.weight.abs().max() * math.sqrt(16) + norm.bias.norm()
    bound = last.weight.norm(dim=1) * seen + last.bias.abs()
    assert (q_values.abs() <= bound + 1e-5).all()
    model.save(tmp_path / "model.zip")
    loaded = DiscreteSAC.load(tmp_path / "model.zip")
    assert norms(loaded.policy.critic) == [(32,), (16,)] * 2 and loaded.policy.critic_layer_norm
    th.testing.assert_close(loaded.policy.critic(th.zeros(5, 4))[0], q_values)
    plain = small_model(seed=0)
    assert norms(plain.policy.critic) == [] and not plain.policy.critic_layer_norm


def test_predict_shapes_and_per_sample_argmax():
    model = small_model(IdentityEnv(4))
    single, _ = model.predict(np.array(2), deterministic=True)
    assert np.shape(single) == ()
    batch, _ = model.predict(np.arange(4), deterministic=True)
    assert batch.shape == (4,)
    with th.no_grad():
        probs, _ = model.actor.action_probs(model.policy.obs_to_tensor(np.arange(4))[0])
    np.testing.assert_array_equal(batch, probs.argmax(dim=1).numpy())
    masks = np.array([[False, False, True, False]] * 4)
    masked, _ = model.predict(np.arange(4), deterministic=False, action_masks=masks)
    assert (masked == 2).all()


def test_replay_buffer_save_load(tmp_path):
    model = small_model(seed=1)
    model.learn(150)
    model.save_replay_buffer(tmp_path / "buffer.pkl")
    size = model.replay_buffer.size()
    observations = model.replay_buffer.observations.copy()
    model.replay_buffer = None
    model.load_replay_buffer(tmp_path / "buffer.pkl")
    assert model.replay_buffer.size() == size
    np.testing.assert_array_equal(model.replay_buffer.observations, observations)
    model.learn(50, reset_num_timesteps=False)


def test_policy_save_load(tmp_path):
    model = small_model()
    obs = np.stack([model.observation_space.sample() for _ in range(8)])
    expected, _ = model.policy.predict(obs, deterministic=True)
    model.policy.save(tmp_path / "policy.pth")
    policy = type(model.policy).load(tmp_path / "policy.pth")
    actual, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_array_equal(expected, actual)


def test_learned_ent_coef_survives_reload_and_keeps_changing(tmp_path):
    model = small_model(seed=0)
    start = model.log_ent_coef.item()
    model.learn(300)
    learned = model.log_ent_coef.item()
    assert learned != start
    model.save(tmp_path / "model.zip")
    loaded = DiscreteSAC.load(tmp_path / "model.zip", env=gym.make("CartPole-v1"))
    assert loaded.log_ent_coef.item() == pytest.approx(learned)
    loaded.learn(200)
    assert loaded.log_ent_coef.item() != pytest.approx(learned)


def test_fixed_ent_coef_stays_fixed(tmp_path):
    model = small_model(ent_coef=0.05)
    model.learn(200)
    assert model.ent_coef_optimizer is None and model.ent_coef_tensor.item() == pytest.approx(0.05)
    assert model.logger.name_to_value["train/ent_coef"] == pytest.approx(0.05)
    model.save(tmp_path / "model.zip")
    loaded = DiscreteSAC.load(tmp_path / "model.zip", env=gym.make("CartPole-v1"))
    loaded.learn(100)
    assert loaded.ent_coef_tensor.item() == pytest.approx(0.05)


def test_deterministic_with_a_seed():
    results = []
    for _ in range(2):
        model = small_model(seed=3)
        model.learn(300)
        obs = np.stack([np.linspace(-0.1, 0.1, 4)] * 3)
        results.append((model.predict(obs, deterministic=True)[0], model.actor.logits_net[0].weight.detach().clone()))
    np.testing.assert_array_equal(results[0][0], results[1][0])
    th.testing.assert_close(results[0][1], results[1][1])


def test_target_network_polyak_update_counted_across_train_calls():
    model = small_model(learning_starts=0, target_update_interval=3, tau=1.0, train_freq=1, gradient_steps=1)
    model.learn(2)  # two gradient steps: no target update yet
    critic = th.nn.utils.parameters_to_vector(model.critic.parameters())
    target = th.nn.utils.parameters_to_vector(model.critic_target.parameters())
    assert not th.allclose(critic, target)
    model.learn(1, reset_num_timesteps=False)  # the third gradient step copies (tau = 1)
    critic = th.nn.utils.parameters_to_vector(model.critic.parameters())
    target = th.nn.utils.parameters_to_vector(model.critic_target.parameters())
    th.testing.assert_close(critic, target)
    # target networks are separate modules with no shared parameters
    assert not {id(p) for p in model.critic.parameters()} & {id(p) for p in model.critic_target.parameters()}


def test_every_optimizer_obeys_its_schedule():
    model = small_model(
        learning_rate=lambda progress: 1e-3 * progress,
        critic_learning_rate=lambda progress: 2e-3 * progress,
        ent_coef_learning_rate=lambda progress: 4e-3 * progress,
        learning_starts=0,
    )
    model.learn(100)
    progress = model._current_progress_remaining
    assert model.actor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * progress)
    assert model.critic.optimizer.param_groups[0]["lr"] == pytest.approx(2e-3 * progress)
    assert model.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(4e-3 * progress)
    assert progress < 0.05


def test_multi_env_progress_bar_n_steps_and_callbacks(tmp_path):
    env = make_vec_env("CartPole-v1", n_envs=2, seed=0)
    eval_callback = EvalCallback(make_vec_env("CartPole-v1", n_envs=1), eval_freq=100, n_eval_episodes=2)
    checkpoint = CheckpointCallback(save_freq=100, save_path=str(tmp_path), name_prefix="sac")
    model = small_model(env, n_steps=3, max_grad_norm=1.0, policy_kwargs=dict(net_arch=[32], share_features_extractor=True))
    model.learn(400, callback=[eval_callback, checkpoint], progress_bar=True)
    assert eval_callback.last_mean_reward > 0
    assert list(tmp_path.glob("sac_*_steps.zip"))
    assert model.replay_buffer.__class__.__name__ == "NStepReplayBuffer"


# ---------------------------------------------------------------- learning
@pytest.mark.slow  # 30 s: a learning check
def test_learns_identity_env():
    env = IdentityEnv(4)
    model = DiscreteSAC("MlpPolicy", env, seed=0, learning_starts=100, policy_kwargs=dict(net_arch=[64]), learning_rate=1e-3)
    model.learn(2_000)
    mean_reward, _ = evaluate_policy(model, IdentityEnv(4), n_eval_episodes=10, warn=False)
    assert mean_reward >= 90


class PenalisedInvalidActionEnv(gym.Env):
    """Observation: a one-hot of the only valid action among 4; any other action costs -10."""

    observation_space = spaces.Box(0, 1, (4,), np.float32)
    action_space = spaces.Discrete(4)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._steps = 0
        return self._draw(), {}

    def _draw(self):
        self._valid = self.np_random.integers(2, 4, size=1)[0]  # actions 2 or 3; 0 and 1 never valid
        self._mask = np.zeros(4, dtype=bool)
        self._mask[[2, 3]] = True
        obs = np.zeros(4, np.float32)
        obs[self._valid] = 1.0
        return obs

    def action_masks(self):
        return self._mask.copy()

    def step(self, action):
        self._steps += 1
        self.invalid_taken = getattr(self, "invalid_taken", 0) + int(not self._mask[action])
        reward = -10.0 if not self._mask[action] else (1.0 if action == self._valid else 0.0)
        return self._draw(), reward, False, self._steps >= 20, {}


def test_masked_run_never_takes_an_invalid_action():
    env = PenalisedInvalidActionEnv()
    model = DiscreteSAC("MlpPolicy", env, use_masking=True, seed=0, learning_starts=50, policy_kwargs=dict(net_arch=[32]))
    model.learn(800)
    assert env.invalid_taken == 0
    assert model.replay_buffer.__class__.__name__ == "MaskableReplayBuffer"
    assert model.replay_buffer.action_masks[: model.replay_buffer.size(), 0, :2].sum() == 0
    unmasked = DiscreteSAC("MlpPolicy", PenalisedInvalidActionEnv(), seed=0, learning_starts=50,
                           policy_kwargs=dict(net_arch=[32]))
    unmasked.learn(200)
    assert unmasked.env.envs[0].unwrapped.invalid_taken > 0


def test_use_masking_needs_action_masks():
    model = DiscreteSAC("MlpPolicy", "CartPole-v1", use_masking=True)
    with pytest.raises(ValueError, match="action_masks"):
        model.learn(10)


def test_maskable_buffer_n_step_returns_and_masks():
    from sb3_ecpp.discrete_sac.buffers import MaskableReplayBuffer, with_masks

    obs_space = spaces.Box(-10, 10, (1,), np.float32)
    buffer = MaskableReplayBuffer(10, obs_space, spaces.Discrete(3), device="cpu", n_steps=3, gamma=0.5)
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0]
    dones = [False, False, True, False, False]
    for t, (r, d) in enumerate(zip(rewards, dones)):
        mask = np.array([[True, t % 2 == 0, True]])
        next_mask = np.array([[True, t >= 3, True]])
        buffer.add(np.array([[t]]), np.array([[t + 1]]), np.array([[t % 3]]), np.array([r]), np.array([d]),
                   with_masks([{}], mask, next_mask))
    samples = buffer._get_samples(np.array([0, 1, 2, 3, 4]))
    # from t=0: 1 + 0.5*2 + 0.25*4, stops at the done at t=2; from t=3: 8 + 0.5*16, stops at the newest transition
    np.testing.assert_allclose(samples.rewards.squeeze(1).numpy(), [3.0, 4.0, 4.0, 16.0, 16.0])
    np.testing.assert_allclose(samples.discounts.squeeze(1).numpy(), [0.125, 0.25, 0.5, 0.25, 0.5])
    np.testing.assert_array_equal(samples.dones.squeeze(1).numpy(), [1, 1, 1, 0, 0])
    np.testing.assert_array_equal(samples.next_observations.squeeze(1).numpy(), [3, 3, 3, 5, 5])
    np.testing.assert_array_equal(samples.action_masks[:, 1].numpy(), [True, False, True, False, True])
    np.testing.assert_array_equal(samples.next_action_masks[:, 1].numpy(), [False, False, False, True, True])
    # an add() without masks (learning with use_masking=False for a while) stores every action as valid
    buffer.add(np.array([[0]]), np.array([[1]]), np.array([[0]]), np.array([0.0]), np.array([False]), [{}])
    assert buffer.action_masks[(buffer.pos - 1) % buffer.buffer_size].all()
    assert buffer.next_action_masks[(buffer.pos - 1) % buffer.buffer_size].all()


def test_compressed_observations_halve_the_buffer_and_sample_float32():
    from sb3_ecpp.discrete_sac.buffers import MaskableReplayBuffer, with_masks
    from sb3_ecpp.envs import EnergyCoverageEnv

    env = EnergyCoverageEnv(map="map1")
    plain = MaskableReplayBuffer(100, env.observation_space, env.action_space, device="cpu")
    small = MaskableReplayBuffer(100, env.observation_space, env.action_space, device="cpu", compress_observations=True)
    assert small.observations.nbytes * 2 == plain.observations.nbytes
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        next_obs, reward, *_ = env.step(3)
        for buffer in (plain, small):
            buffer.add(obs[None], next_obs[None], np.array([[3]]), np.array([reward]), np.array([False]),
                       with_masks([{}], np.ones((1, 4), bool), np.ones((1, 4), bool)))
        obs = next_obs
    a, b = plain._get_samples(np.arange(5)), small._get_samples(np.arange(5))
    assert b.observations.dtype == th.float32
    th.testing.assert_close(a.observations, b.observations, atol=1e-3, rtol=0)
    model = DiscreteSAC("MlpPolicy", env, use_masking=True, learning_starts=20, buffer_size=200, seed=0,
                        replay_buffer_kwargs={"compress_observations": True}, policy_kwargs=dict(net_arch=[16]))
    model.learn(60)
    assert model.replay_buffer.observations.dtype == np.float16


# ---------------------------------------------------------------- SB3's contracts (issue: DiscreteSAC first-class)
@pytest.mark.parametrize("how", ["load_kwarg", "custom_objects"])
def test_a_new_learning_rate_reaches_critics_and_temperature(tmp_path, how):
    model = small_model(learning_rate=1e-3, learning_starts=0)
    model.learn(20)
    model.save(tmp_path / "m.zip")
    kwargs = {"learning_rate": 5e-5} if how == "load_kwarg" else {"custom_objects": {"learning_rate": 5e-5}}
    loaded = DiscreteSAC.load(tmp_path / "m.zip", env=model.env, **kwargs)
    loaded.learn(20, reset_num_timesteps=False)
    for optimizer in (loaded.actor.optimizer, loaded.critic.optimizer, loaded.ent_coef_optimizer):
        assert optimizer.param_groups[0]["lr"] == pytest.approx(5e-5)
    loaded.lr_schedule = lambda progress: 7e-5  # a new schedule is followed too
    loaded.learn(20, reset_num_timesteps=False)
    assert loaded.critic.optimizer.param_groups[0]["lr"] == pytest.approx(7e-5)
    assert loaded.ent_coef_optimizer.param_groups[0]["lr"] == pytest.approx(7e-5)


def test_predict_explains_the_gym_reset_tuple_and_refuses_bad_masks_and_nan():
    model = small_model()
    env = gym.make("CartPole-v1")
    reset = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"tuple \(observation, info\)"):
        model.predict(reset)
    with pytest.raises(ValueError, match="mixing Gym API"):  # SB3's own words, which its tests look for
        model.predict(reset)
    obs = reset[0]
    with pytest.raises(ValueError, match="NaN or infinite"):
        model.predict(np.full_like(obs, np.nan))
    with pytest.raises(ValueError, match=r"action_masks must have shape .* n_actions = 2, got \(3,\)"):
        model.predict(obs, action_masks=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="allow no action"):
        model.predict(obs, action_masks=np.zeros(2, dtype=bool))


def test_learning_without_masks_on_a_masked_model_stores_every_action_as_valid():
    from sb3_ecpp.envs import EnergyCoverageEnv

    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="paper_example", max_energy=28.0), use_masking=True,
                        learning_starts=10, policy_kwargs=dict(net_arch=[16]), seed=0)
    model.learn(30, use_masking=False)
    assert model.replay_buffer.action_masks[:30].all()
    model.learn(30, use_masking=True, reset_num_timesteps=False)
    assert not model.replay_buffer.action_masks[30:60].all()  # the env's masks again


def test_masks_on_subproc_envs_without_action_masks_are_refused_cleanly():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env("CartPole-v1", n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        model = DiscreteSAC("MlpPolicy", venv, use_masking=True)
        with pytest.raises(ValueError, match="needs envs with an action_masks"):
            model.learn(10)
        assert venv.env_method("reset")  # the workers are still alive
    finally:
        venv.close()


def test_a_user_given_masked_buffer_gets_the_algorithms_n_steps_and_gamma():
    from sb3_ecpp.discrete_sac.buffers import MaskableReplayBuffer
    from sb3_ecpp.envs import EnergyCoverageEnv

    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1"), replay_buffer_class=MaskableReplayBuffer,
                        n_steps=3, gamma=0.9, use_masking=True)
    assert (model.replay_buffer.n_steps, model.replay_buffer.gamma) == (3, 0.9)


def test_truncated_transitions_bootstrap_over_the_final_states_valid_actions():
    from sb3_ecpp.envs import EnergyCoverageEnv

    env = EnergyCoverageEnv(map="map1", max_steps=1)  # every step truncates, one move from the corner base
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(3)
    assert truncated and not terminated
    np.testing.assert_array_equal(info["action_masks"], env.action_masks())
    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1", max_steps=1), use_masking=True, learning_starts=50,
                        policy_kwargs=dict(net_arch=[16]), seed=0)
    model.learn(20)
    stored = model.replay_buffer.next_action_masks[:20, 0]
    assert model.replay_buffer.timeouts[:20].all()
    assert not stored.all(axis=1).any()  # never all-True: from (0, 1) or (1, 0) one move is off the grid


class DictGridWithMasks(gym.Env):
    """A Dict-observation env with action masks: walk on a line, only moves that stay on it are allowed."""

    def __init__(self):
        self.observation_space = spaces.Dict({"position": spaces.Box(0, 1, (5,)), "steps": spaces.Box(0, 1, (1,))})
        self.action_space = spaces.Discrete(3)  # left, stay, right
        self.invalid_taken = 0

    def _obs(self):
        return {"position": np.eye(5, dtype=np.float32)[self.pos], "steps": np.array([self.t / 20], np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos, self.t = 2, 0
        return self._obs(), {}

    def action_masks(self):
        return np.array([self.pos > 0, True, self.pos < 4])

    def step(self, action):
        self.invalid_taken += int(not self.action_masks()[action])
        self.pos = int(np.clip(self.pos + int(action) - 1, 0, 4))
        self.t += 1
        return self._obs(), float(self.pos == 4), self.pos == 4, self.t >= 20, {}


def test_masks_with_dict_observations():
    from sb3_ecpp.discrete_sac.buffers import MaskableDictReplayBuffer

    model = DiscreteSAC("MultiInputPolicy", DictGridWithMasks(), use_masking=True, learning_starts=50,
                        policy_kwargs=dict(net_arch=[16]), seed=0)
    assert isinstance(model.replay_buffer, MaskableDictReplayBuffer)
    model.learn(300)
    assert model.env.envs[0].unwrapped.invalid_taken == 0
    assert not model.replay_buffer.action_masks[:300, 0].all()  # the walls were recorded
    with pytest.raises(ValueError, match="n-step returns with action masks need Box observations"):
        DiscreteSAC("MultiInputPolicy", DictGridWithMasks(), use_masking=True, n_steps=3)


def test_the_learned_temperature_is_bounded_above():
    # a temperature far above its bound (as a saturated actor drives it) is brought back to it at the first update
    model = small_model(ent_coef="auto_100000.0", max_ent_coef=10.0)
    model.learn(model.learning_starts + 5)
    assert 9.0 < float(th.exp(model.log_ent_coef.detach())) <= 10.0 + 1e-4  # at the bound, then a few small steps
    with pytest.raises(ValueError, match="max_ent_coef must be a finite number > 0"):
        small_model(max_ent_coef=0.0)


def test_the_learned_temperature_is_bounded_below_when_asked():
    # a temperature far below its bound (as an actor that cannot follow its critics drives it) is raised to it
    model = small_model(ent_coef="auto_1e-9", min_ent_coef=0.01)
    model.learn(model.learning_starts + 5)
    assert 0.01 - 1e-7 <= float(th.exp(model.log_ent_coef.detach())) < 0.02
    unbounded = small_model(ent_coef="auto_1e-9")
    unbounded.learn(unbounded.learning_starts + 5)
    assert float(th.exp(unbounded.log_ent_coef.detach())) < 1e-6
    for bad in (-1.0, float("nan"), 2e3):
        with pytest.raises(ValueError, match="min_ent_coef"):
            small_model(min_ent_coef=bad)


def test_the_actor_and_temperature_wait_for_actor_learning_starts_while_the_critics_learn():
    model = small_model(actor_learning_starts=120, seed=0)
    actor = [p.detach().clone() for p in model.actor.parameters()]
    critic = [p.detach().clone() for p in model.critic.parameters()]
    temperature = float(model.log_ent_coef.detach())
    model.learn(100)  # 50 updates, all before step 120
    assert all(th.equal(a, p) for a, p in zip(actor, model.actor.parameters()))
    assert float(model.log_ent_coef.detach()) == temperature
    assert not all(th.equal(c, p) for c, p in zip(critic, model.critic.parameters()))
    assert model.logger.name_to_value.get("train/actor_loss") is None
    model.learn(60, reset_num_timesteps=False)  # past step 120: the actor learns
    assert not all(th.equal(a, p) for a, p in zip(actor, model.actor.parameters()))
    assert float(model.log_ent_coef.detach()) != temperature
    for bad in (-1, 2.5):
        with pytest.raises(ValueError, match="actor_learning_starts"):
            small_model(actor_learning_starts=bad)


def test_the_munchausen_term_adds_the_scaled_clipped_log_probability_of_the_replayed_action(tmp_path):

    # at a fixed temperature of 1 the near-uniform first actor over CartPole's 2 actions has log pi = log 0.5, so the
    # term is about 0.9 * -0.69; a clip at -0.5 caps it at 0.9 * -0.5
    for clip, low, high in ((-1.0, -0.9 * 0.8, -0.9 * 0.6), (-0.5, -0.9 * 0.5 - 1e-6, -0.9 * 0.45)):
        model = small_model(ent_coef=1.0, munchausen_coef=0.9, munchausen_clip=clip, seed=0)
        model.set_logger(configure(str(tmp_path / str(clip)), ["csv"]))
        model.learn(model.learning_starts + 60, log_interval=1)
        # rows are written as episodes end: where none ends after the updates start, the last updates' values are
        # still unwritten (an unseeded CI run once found no training key), so write them
        model.logger.dump(model.num_timesteps)
        with open(tmp_path / str(clip) / "progress.csv", newline="") as f:
            logged = [row["train/munchausen_term"] for row in csv.DictReader(f) if row.get("train/munchausen_term")]
        term = float(logged[-1])
        assert low <= term <= high, (clip, term)
    for bad in (dict(munchausen_coef=-0.1), dict(munchausen_coef=1.5), dict(munchausen_clip=0.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            small_model(**bad)


# ---------------------------------------------------------------- contract defects found with SB3's tests
def test_masking_with_a_buffer_that_stores_no_masks_is_refused_at_construction():
    from stable_baselines3.common.buffers import ReplayBuffer

    from sb3_ecpp.envs import EnergyCoverageEnv

    with pytest.raises(ValueError, match="ReplayBuffer stores none"):
        DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="map1"), replay_buffer_class=ReplayBuffer, use_masking=True)


def test_an_action_space_that_does_not_start_at_zero_is_refused():
    env = IdentityEnv(space=spaces.Discrete(3, start=1))
    with pytest.raises(ValueError, match="starts at 1"):
        small_model(env)


def test_a_loaded_run_keeps_its_target_update_schedule(tmp_path):
    model = small_model(target_update_interval=3, learning_starts=10, seed=0).learn(15)
    due = model._n_target_updates_due
    assert due % 3 != 0  # mid-way between two target updates
    model.save(tmp_path / "m.zip")
    loaded = DiscreteSAC.load(tmp_path / "m.zip", env=gym.make("CartPole-v1"))
    assert loaded._n_target_updates_due == due


# ---------------------------------------------------------------- diagnostics
def test_the_update_logs_what_shows_its_stability(tmp_path):

    from sb3_ecpp.discrete_sac.discrete_sac import DIAGNOSTIC_KEYS
    from sb3_ecpp.envs import EnergyCoverageEnv

    model = DiscreteSAC("MlpPolicy", EnergyCoverageEnv(map="paper_example", max_energy=28.0), use_masking=True,
                        learning_starts=20, batch_size=16, policy_kwargs=dict(net_arch=[16]), seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(120, log_interval=1)
    rows = (tmp_path / "progress.csv").read_text().splitlines()
    header = rows[0].split(",")
    for key in DIAGNOSTIC_KEYS:
        assert f"train/{key}" in header, key
    last = dict(zip(header, rows[-1].split(",")))
    assert float(last["train/critic_grad_norm"]) > 0 and float(last["train/actor_grad_norm"]) > 0
    assert 0.0 <= float(last["train/masked_action_prob"]) <= 1.0


def test_discounted_returns():
    from sb3_ecpp.discrete_sac.diagnostics import discounted_returns

    np.testing.assert_allclose(discounted_returns(np.array([1.0, 1.0, 1.0]), 0.5), [1.75, 1.5, 1.0])


def test_critic_bias_compares_the_critics_with_the_returns_that_followed(tmp_path):

    from sb3_ecpp.discrete_sac.diagnostics import CriticBiasCallback

    # IdentityEnv: reward 1 for naming the state, episodes of 5 steps that end by truncation
    model = small_model(IdentityEnv(dim=2, ep_length=5), learning_starts=10, gamma=0.5, ent_coef=0.0, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    callback = CriticBiasCallback(window=5, max_tail_weight=0.1)
    model.learn(200, callback=callback, log_interval=1)
    history = callback.history
    assert len(history["q_bias"]) == 5
    # with gamma 0.5 the first two of the 5 steps have tail weights (1/32, 1/16) <= 0.1; returns lie in [0, 2]
    assert all(0.0 <= r <= 2.0 for r in history["mc_return"])
    np.testing.assert_allclose(np.array(history["q_estimate"]) - np.array(history["mc_return"]),
                               np.array(history["q_bias"]), atol=1e-9)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0]
    assert "diagnostics/q_bias" in header and "diagnostics/q_bias_relative" in header


def test_exploring_on_the_critics_acts_on_their_values_and_keeps_to_the_masks():
    with pytest.raises(ValueError, match="exploration"):
        small_model(exploration="critic")
    # a temperature near 0: the critics' greedy action among the valid ones, the actor not consulted
    env = PenalisedInvalidActionEnv()
    model = DiscreteSAC("MlpPolicy", env, use_masking=True, seed=0, learning_starts=50, ent_coef=1e-9,
                        exploration="critics", policy_kwargs=dict(net_arch=[32]))
    model.learn(300)
    assert env.invalid_taken == 0
    obs = np.eye(4, dtype=np.float32)[[2, 3, 2, 3]]
    masks = np.tile(np.array([False, False, True, True]), (4, 1))
    with th.no_grad():
        q = th.min(th.stack(model.critic(th.as_tensor(obs))), dim=0).values.numpy()
    q[~masks] = -np.inf
    assert (model._critics_boltzmann_actions(obs, masks) == q.argmax(axis=1)).all()
    # a high temperature: every valid action drawn, never a masked one
    hot = DiscreteSAC("MlpPolicy", PenalisedInvalidActionEnv(), use_masking=True, seed=0, ent_coef=1e6,
                      exploration="critics", policy_kwargs=dict(net_arch=[8]))
    drawn = np.concatenate([hot._critics_boltzmann_actions(obs, masks) for _ in range(50)])
    assert set(drawn.tolist()) == {2, 3}


def test_epsilon_greedy_exploration_follows_dqns_schedule_and_keeps_to_the_masks(tmp_path):
    for bad in (dict(exploration_fraction=1.5), dict(exploration_initial_eps=-0.1), dict(exploration_final_eps=2.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            small_model(exploration="epsilon_greedy", **bad)
    env = PenalisedInvalidActionEnv()
    model = DiscreteSAC("MlpPolicy", env, use_masking=True, seed=0, learning_starts=50, exploration="epsilon_greedy",
                        exploration_fraction=0.5, exploration_initial_eps=1.0, exploration_final_eps=0.0,
                        policy_kwargs=dict(net_arch=[32]))
    # DQN's linear schedule: 1 at the start, halfway at a quarter of training, the final value from half on
    assert model.exploration_schedule(1.0) == 1.0
    assert model.exploration_schedule(0.75) == pytest.approx(0.5)
    assert model.exploration_schedule(0.5) == model.exploration_schedule(0.1) == 0.0
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(300, log_interval=1)
    assert env.invalid_taken == 0
    assert model.exploration_rate == 0.0
    assert "rollout/exploration_rate" in (tmp_path / "progress.csv").read_text().splitlines()[0]
    obs = np.eye(4, dtype=np.float32)[[2, 3, 2, 3]]
    masks = np.tile(np.array([False, False, True, True]), (4, 1))
    with th.no_grad():
        q = th.min(th.stack(model.critic(th.as_tensor(obs))), dim=0).values.numpy()
    q[~masks] = -np.inf
    # epsilon 0: the critics' greedy valid action, the actor not consulted
    assert (model._epsilon_greedy_actions(obs, masks) == q.argmax(axis=1)).all()
    # epsilon 1: every valid action drawn, never a masked one
    model.exploration_rate = 1.0
    drawn = np.concatenate([model._epsilon_greedy_actions(obs, masks) for _ in range(50)])
    assert set(drawn.tolist()) == {2, 3}
