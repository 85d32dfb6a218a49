kind: learned_planner
n_candidates: 8
env_kwargs: {}
battery:
- 35.0
- 100.0
timesteps: 0
seed: 0
pretrain_steps: 20000
dagger_rounds: 1
dagger_episodes: 40
demonstrations: 840
demonstration_seconds: 379.1
train_seconds: 0.0
hyperparameters:
  learning_rate: 0.0003
  buffer_size: 200000
  learning_starts: 2000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  target_entropy_ratio: 0.1
  use_masking: true
  bc_coef: 1.0
  policy_kwargs:
    net_arch:
    - 256
    - 256
spaces:
  observation_shape:
  - 113
  low: -1.0
  high: 1.0
  n_actions: 9
