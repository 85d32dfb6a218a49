# RL Zoo hyperparameters for discrete_sac: the package's recipe (PRESETS['recipe']): the egocentric window read by an MLP.
# Written from sb3_ecpp/recipe.py by `python -m sb3_ecpp.recipe`; a test fails if it drifts from it.
# The Zoo cannot start from planner episodes: the recipe's demonstrations are left out.
# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/discrete_sac_egocentric.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: 30000.0
  policy: MlpPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.EgocentricView:
      radius: 4
  env_kwargs:
    observation_mode: frontier
  policy_kwargs: dict(net_arch=[256, 256])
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
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: 30000.0
  policy: MlpPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.EgocentricView:
      radius: 4
  env_kwargs:
    observation_mode: frontier
  policy_kwargs: dict(net_arch=[256, 256])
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
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: 30000.0
  policy: MlpPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.EgocentricView:
      radius: 4
  env_kwargs:
    observation_mode: frontier
  policy_kwargs: dict(net_arch=[256, 256])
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
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: 100000.0
  policy: MlpPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.EgocentricView:
      radius: 4
  env_kwargs:
    observation_mode: frontier
  policy_kwargs: dict(net_arch=[256, 256])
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
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
