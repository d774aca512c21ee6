# FD-PPO: PPO whose critic learns the frequency-decomposition value V_FD (eq. 8-10).
defaults:
  - ppo
  - _self_

name: fdppo
fd:
  k: 2.0
  num_segments: 6
  weights: sqrt
  critic_heads: shared
