# PPO whose critic regresses returns standardised by their running mean and std (uav_rl.value_norm).
defaults:
  - ppo
  - _self_

value_norm: returns
