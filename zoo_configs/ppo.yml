# RL Zoo hyperparameters for ppo on the sb3-ecpp environments.
# PPO cannot read action masks: it trains behind the SafetyShield.
# Run: python -m sb3_ecpp.zoo train --algo ppo --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/ppo.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: !!float 2e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: !!float 1e6
  policy: 'CnnPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  normalize: "dict(norm_obs=False, norm_reward=True)"
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

