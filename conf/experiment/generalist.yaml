# @package _global_
# The generalist recipe: the env=random defaults (the geodesic cue with a 10 m margin, geodesic shaping) with
# 32 rays and 128x128 networks, 300k frames: the best group of generalist_cue / generalist_capacity in
# docs/RESULTS.md ("The generalist"), ~3 min on 2 cores.
#   python -m uav_rl.train experiment=generalist [seed=N]
defaults:
  - override /env: random

env:
  n_rays: 32
algo:
  hidden_sizes: [128, 128]
total_frames: 300000
eval:
  episodes: 100
  interval_frames: 32768
