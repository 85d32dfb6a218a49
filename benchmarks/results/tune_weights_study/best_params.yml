# best trial 51 of study 'tune-weights-map1': values [98.91089108910892]
sb3_ecpp/EnergyCoverage-Map1-v0:
  env_kwargs: dict(reward_weights=(0.861, 0.566, 1.270))
