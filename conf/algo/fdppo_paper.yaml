# The paper's template (see ppo_paper.yaml) with the paper's FD-PPO: uniform segment weights.
defaults:
  - ppo_paper
  - _self_

name: fdppo
fd:
  k: 2.0
  num_segments: 6
  weights: uniform
  critic_heads: shared
