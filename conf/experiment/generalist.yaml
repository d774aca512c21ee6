# @package _global_
# The first shipped generalist's recipe (uav_rl/pretrained/generalist.pt is this run's checkpoints/best.pt): the
# env=random defaults (the geodesic cue with a 10 m margin and a 5 x 5 patch, geodesic shaping, no a / d1 term,
# the near-obstacle charge within 5 m), seed 0, 300k frames, ~90 s on 2 cores; run 0 of the generalist_berth
# stage in docs/studies/generalist.md.
#   python -m uav_rl.train experiment=generalist [seed=N]
defaults:
  - override /env: random

seed: 0
total_frames: 300000
eval:
  episodes: 100
  interval_frames: 32768
