# PPO whose critic regresses symlog(return) (DreamerV3); GAE reads symexp of its output.
defaults:
  - ppo
  - _self_

value_norm: symlog
