# PPO: GAE(gamma, lmbda) on the raw heuristic reward.
defaults:
  - base_algo
  - _self_

name: ppo
