# RL Zoo hyperparameters for discrete_sac on the classic control tasks, one entry per task as the Zoo gives DQN
# its own: the task's DQN entry for the settings both algorithms share, and the DiscreteSAC variant that came
# closest to DQN on the task (benchmarks/results/discrete_sac_classic.md, its last table; per task:
#   CartPole-v1: centred_epsilon_greedy_buffer_100k
#   Acrobot-v1: centred_epsilon_greedy_buffer_100k
#   MountainCar-v0: centred_epsilon_greedy_buffer_100k_mean_q
#   LunarLander-v3: munchausen_critic_layer_norm_epsilon_greedy
# ). Written by `python benchmarks/discrete_sac_classic.py --write-zoo-config`; a test fails if it drifts.
# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env CartPole-v1 --conf-file zoo_configs/discrete_sac_classic.yml

CartPole-v1:
  n_timesteps: 50000.0
  policy: MlpPolicy
  learning_rate: 0.0023
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  train_freq: 256
  gradient_steps: 128
  exploration_fraction: 0.16
  exploration_final_eps: 0.04
  critic_entropy: centred
  exploration: epsilon_greedy
  policy_kwargs: dict(net_arch=[256, 256])
  target_entropy_ratio: 0.1
Acrobot-v1:
  n_timesteps: 100000.0
  policy: MlpPolicy
  learning_rate: 0.00063
  batch_size: 128
  buffer_size: 100000
  learning_starts: 0
  gamma: 0.99
  train_freq: 4
  gradient_steps: -1
  exploration_fraction: 0.12
  exploration_final_eps: 0.1
  critic_entropy: centred
  exploration: epsilon_greedy
  policy_kwargs: dict(net_arch=[256, 256])
  target_entropy_ratio: 0.1
MountainCar-v0:
  n_timesteps: 120000.0
  policy: MlpPolicy
  learning_rate: 0.004
  batch_size: 128
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.98
  train_freq: 16
  gradient_steps: 8
  exploration_fraction: 0.2
  exploration_final_eps: 0.07
  critic_entropy: centred
  exploration: epsilon_greedy
  target_q: mean
  policy_kwargs: dict(net_arch=[256, 256])
  target_entropy_ratio: 0.1
LunarLander-v3:
  n_timesteps: 100000.0
  policy: MlpPolicy
  learning_rate: 0.00063
  batch_size: 128
  buffer_size: 50000
  learning_starts: 0
  gamma: 0.99
  train_freq: 4
  gradient_steps: -1
  exploration_fraction: 0.12
  exploration_final_eps: 0.1
  munchausen_coef: 0.9
  exploration: epsilon_greedy
  policy_kwargs: dict(net_arch=[256, 256], critic_layer_norm=True)
  target_entropy_ratio: 0.1
