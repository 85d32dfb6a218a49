# RL Zoo hyperparameters for dqn on the sb3-ecpp environments.
# DQN cannot read action masks: it trains behind the SafetyShield.
# Run: python -m sb3_ecpp.zoo train --algo dqn --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/dqn.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: !!float 2e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  learning_rate: !!float 3e-4
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  learning_starts: 1000
  exploration_fraction: 0.3
  target_update_interval: 1000
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False, net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  learning_rate: !!float 3e-4
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  learning_starts: 1000
  exploration_fraction: 0.3
  target_update_interval: 1000
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False, net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  learning_rate: !!float 3e-4
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  learning_starts: 1000
  exploration_fraction: 0.3
  target_update_interval: 1000
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False, net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: !!float 1e6
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  learning_rate: !!float 3e-4
  gamma: 0.98
  buffer_size: 50000
  batch_size: 64
  learning_starts: 1000
  exploration_fraction: 0.3
  target_update_interval: 1000
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False, net_arch=[128])"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

