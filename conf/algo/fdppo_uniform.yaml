# FD-PPO with the paper's uniform segment weights (shared critic).
defaults:
  - fdppo
  - _self_

fd:
  weights: uniform
