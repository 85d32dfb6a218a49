# RL Zoo hyperparameters for ppo_lstm on the sb3-ecpp environments.
# RecurrentPPO (sb3-contrib): its own LSTM on top of our extractor; behind the SafetyShield.
# Run: python -m sb3_ecpp.zoo train --algo ppo_lstm --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/ppo_lstm.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: !!float 2e5
  policy: 'CnnLstmPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnLstmPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: !!float 3e5
  policy: 'CnnLstmPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: !!float 1e6
  policy: 'CnnLstmPolicy'
  env_wrapper: sb3_ecpp.envs.wrappers.SafetyShield
  n_envs: 4
  n_steps: 256
  batch_size: 64
  n_epochs: 4
  gamma: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.01
  policy_kwargs: "dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled'), normalize_images=False)"
  monitor_kwargs: "dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))"
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback

