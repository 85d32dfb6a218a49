# RL Zoo hyperparameters for ppo: the whole field read by the pooled-attention extractor, behind the SafetyShield (PPO cannot read masks).
# Written from sb3_ecpp/recipe.py by `python -m sb3_ecpp.recipe`; a test fails if it drifts from it.
# Run: python -m sb3_ecpp.zoo train --algo ppo --env sb3_ecpp/EnergyCoverage-Map1-v0 --conf-file zoo_configs/ppo.yml

sb3_ecpp/EnergyCoverage-Map1-v0:
  n_timesteps: 200000.0
  policy: CnnPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.SafetyShield
  policy_kwargs: dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled',
    history=1), normalize_images=False)
  learning_rate: 0.0003
  gamma: 0.95
  n_steps: 512
  batch_size: 64
  n_epochs: 4
  ent_coef: 0.01
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map2-v0:
  n_timesteps: 300000.0
  policy: CnnPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.SafetyShield
  policy_kwargs: dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled',
    history=1), normalize_images=False)
  learning_rate: 0.0003
  gamma: 0.95
  n_steps: 512
  batch_size: 64
  n_epochs: 4
  ent_coef: 0.01
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-Map3-v0:
  n_timesteps: 300000.0
  policy: CnnPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.SafetyShield
  policy_kwargs: dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled',
    history=1), normalize_images=False)
  learning_rate: 0.0003
  gamma: 0.95
  n_steps: 512
  batch_size: 64
  n_epochs: 4
  ent_coef: 0.01
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
sb3_ecpp/EnergyCoverage-v0:
  n_timesteps: 1000000.0
  policy: CnnPolicy
  env_wrapper:
  - sb3_ecpp.envs.wrappers.SafetyShield
  policy_kwargs: dict(features_extractor_class=CoverageAttentionLSTMExtractor, features_extractor_kwargs=dict(attention='pooled',
    history=1), normalize_images=False)
  learning_rate: 0.0003
  gamma: 0.95
  n_steps: 512
  batch_size: 64
  n_epochs: 4
  ent_coef: 0.01
  monitor_kwargs: dict(info_keywords=('coverage', 'violations', 'stranded', 'success'))
  callback: sb3_ecpp.callbacks.CoverageMetricsCallback
