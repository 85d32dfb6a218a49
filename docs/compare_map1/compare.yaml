env_kwargs:
  map: map1
  max_energy: 100.0
  min_energy: 10.0
  frontier_shaping: 0.0
timesteps: 6000
training_kwargs:
  demonstrations: 1
  pretrain_steps: 2000
  overrides:
    bc_coef: 1.0
  seed: 0
  extractor: mlp
  history: 1
  paper: false
  view: egocentric
  eval_freq: 2000
  deterministic_eval: null
  tensorboard_log: null
  device: auto
  progress_bar: true
episodes: 20
sac_episodes: 5
seed: 0
map_label: map1
argv:
- compare
- --out
- docs/compare_map1
- --overwrite
