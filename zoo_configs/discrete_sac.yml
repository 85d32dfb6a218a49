# RL Zoo hyperparameters for discrete_sac on the sb3-ecpp environments.
# The paper's Table 1 values; action masks on; the fast (pooled-attention) extractor for CPUs.
# Run: python -m sb3_ecpp.zoo train --algo discrete_sac --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/discrete_sac.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: !!float 2e5
  policy: 'CoveragePolicy'
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-3
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  policy_kwargs: "dict(features_extractor_kwargs=dict(attention='pooled'), net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: !!float 3e5
  policy: 'CoveragePolicy'
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-3
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  policy_kwargs: "dict(features_extractor_kwargs=dict(attention='pooled'), net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: !!float 3e5
  policy: 'CoveragePolicy'
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-3
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  policy_kwargs: "dict(features_extractor_kwargs=dict(attention='pooled'), net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: !!float 1e6
  policy: 'CoveragePolicy'
  learning_rate: !!float 3e-4
  critic_learning_rate: !!float 3e-3
  ent_coef_learning_rate: !!float 1e-3
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  tau: 0.005
  learning_starts: 1000
  use_masking: True
  n_steps: 3
  policy_kwargs: "dict(features_extractor_kwargs=dict(attention='pooled'), net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

