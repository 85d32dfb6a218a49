# RL Zoo hyperparameters for discrete_sac with the package's recipe (what `sb3-ecpp train` runs): the
# egocentric 9x9 window of the frontier planes read by an MLP, action masks, 3-step returns, gamma 0.9,
# critic learning rate 3e-4, target-entropy ratio 0.1 (benchmarks/results/recipe_ablation.md).
# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/discrete_sac_egocentric.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: !!float 3e4
  policy: 'MlpPolicy'
  env_wrapper:
    - sb3_ecpp.envs.wrappers.EgocentricView:
        radius: 4
  env_kwargs:
    observation_mode: frontier
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-4
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.9
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  target_entropy_ratio: 0.1
  replay_buffer_kwargs: "dict(compress_observations=True)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: !!float 3e4
  policy: 'MlpPolicy'
  env_wrapper:
    - sb3_ecpp.envs.wrappers.EgocentricView:
        radius: 4
  env_kwargs:
    observation_mode: frontier
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-4
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.9
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  target_entropy_ratio: 0.1
  replay_buffer_kwargs: "dict(compress_observations=True)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: !!float 3e4
  policy: 'MlpPolicy'
  env_wrapper:
    - sb3_ecpp.envs.wrappers.EgocentricView:
        radius: 4
  env_kwargs:
    observation_mode: frontier
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-4
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.9
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  target_entropy_ratio: 0.1
  replay_buffer_kwargs: "dict(compress_observations=True)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  env_wrapper:
    - sb3_ecpp.envs.wrappers.EgocentricView:
        radius: 4
  env_kwargs:
    observation_mode: frontier
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-4
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.9
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  target_entropy_ratio: 0.1
  replay_buffer_kwargs: "dict(compress_observations=True)"
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
