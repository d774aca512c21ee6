# FD-PPO: the critic learns the frequency-decomposition value V_FD (eq. 8-10).
defaults:
  - base_algo
  - _self_

name: fdppo
k: 2.0
num_segments: 6
weights: sqrt
critic: shared
