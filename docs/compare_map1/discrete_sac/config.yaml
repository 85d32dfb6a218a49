status: complete
arguments:
  algo: discrete_sac
  env_kwargs:
    observation_mode: frontier
    map: map1
    max_energy: 100.0
    min_energy: 10.0
    frontier_shaping: 0.0
  timesteps: 6000
  seed: 0
  extractor: mlp
  history: 1
  paper: false
  overrides:
    bc_coef: 1.0
  view: egocentric
  eval_freq: 2000
  eval_episodes: 3
  deterministic_eval: false
  demonstrations: 1
  pretrain_steps: 2000
algo: discrete_sac
env_kwargs:
  observation_mode: frontier
  map: map1
  max_energy: 100.0
  min_energy: 10.0
  frontier_shaping: 0.0
timesteps: 6000
seed: 0
extractor: mlp
history: 1
paper: false
shield: false
view: egocentric
train_seconds: 62.5
deterministic_eval: false
demonstrations:
  episodes: 1
  transitions: 202
  pretrain_steps: 2000
  coverage_pct: 100.0
  path_length: 202.0
  pretrain_loss: 7.971288141561672e-05
hyperparameters:
  policy: MlpPolicy
  policy_kwargs:
    net_arch:
    - 256
    - 256
  learning_rate: 0.0003
  critic_learning_rate: 0.0003
  ent_coef_learning_rate: 0.001
  gamma: 0.9
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  use_masking: true
  learning_starts: 1000
  n_steps: 3
  target_entropy_ratio: 0.1
  replay_buffer_kwargs:
    compress_observations: true
  bc_coef: 1.0
checkpoint:
  eval_freq: 2000
  eval_episodes: 3
  best_step: 6000
  best_coverage_pct: 100.0
  best_return: 169.7000048160553
  last_coverage_pct: 100.0
  last_path_length: 202.0
