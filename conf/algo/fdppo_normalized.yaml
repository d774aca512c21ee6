# FD-PPO with one critic head per segment, each regressing its target divided by the largest value the
# decomposition allows (every target in [-1, 1], as Spectral DQN's critic).
defaults:
  - fdppo
  - _self_

fd:
  critic_heads: per_segment
  normalize_segments: true
