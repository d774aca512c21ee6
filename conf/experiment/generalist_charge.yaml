# @package _global_
# The shipped short-path generalist (uav_rl/pretrained/generalist_charge.pt is this run's checkpoints/best.pt): the
# shipped generalist's recipe with a charge of 2 per decision (env.reward.step_cost=-2, i.e. per 15 m flown), seed 0,
# 300k frames, ~1 min on 2 cores; run 0 of the generalist_charge_more stage in docs/studies/generalist.md. It flies shorter
# paths and crashes far more often than the generalist: fly it inside the lookahead shield (shield=true).
#   python -m uav_rl.train experiment=generalist_charge [seed=N]
defaults:
  - generalist
  - _self_

env:
  reward:
    step_cost: -2.0
