# best trial 173 of study 'tune-weights-map1': values [98.71287128712872]
sb3_ecpp/EnergyCoverage-Map1-v0:
  env_kwargs: dict(reward_weights=(0.989, 0.627, 1.086))
