# best trial 2 of study 'tune-weights-map1': values [66.53465346534654]
sb3_ecpp/EnergyCoverage-Map1-v0:
  env_kwargs: dict(reward_weights=(0.954, 0.481, 1.004))
