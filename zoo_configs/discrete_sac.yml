# RL Zoo hyperparameters for discrete_sac: the whole field read by the pooled-attention extractor (fast on CPUs), with the recipe's masks and 3-step returns.
# Written from sb3_ecpp/recipe.py by `python -m sb3_ecpp.recipe`; a test fails if it drifts from it.
# The Zoo cannot start from planner episodes: the recipe's demonstrations are left out.
# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/discrete_sac.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: 200000.0
  policy: CoveragePolicy
  policy_kwargs: dict(features_extractor_kwargs=dict(attention='pooled', history=1), net_arch=[128])
  learning_rate: 0.0003
  critic_learning_rate: 0.003
  ent_coef_learning_rate: 0.001
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  use_masking: true
  learning_starts: 1000
  n_steps: 3
  target_entropy_ratio: 0.5
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: 300000.0
  policy: CoveragePolicy
  policy_kwargs: dict(features_extractor_kwargs=dict(attention='pooled', history=1), net_arch=[128])
  learning_rate: 0.0003
  critic_learning_rate: 0.003
  ent_coef_learning_rate: 0.001
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  use_masking: true
  learning_starts: 1000
  n_steps: 3
  target_entropy_ratio: 0.5
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: 300000.0
  policy: CoveragePolicy
  policy_kwargs: dict(features_extractor_kwargs=dict(attention='pooled', history=1), net_arch=[128])
  learning_rate: 0.0003
  critic_learning_rate: 0.003
  ent_coef_learning_rate: 0.001
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  use_masking: true
  learning_starts: 1000
  n_steps: 3
  target_entropy_ratio: 0.5
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: 1000000.0
  policy: CoveragePolicy
  policy_kwargs: dict(features_extractor_kwargs=dict(attention='pooled', history=1), net_arch=[128])
  learning_rate: 0.0003
  critic_learning_rate: 0.003
  ent_coef_learning_rate: 0.001
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  use_masking: true
  learning_starts: 1000
  n_steps: 3
  target_entropy_ratio: 0.5
  replay_buffer_kwargs: dict(compress_observations=True)
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
