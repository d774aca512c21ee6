# @package _global_
# The shipped shield-trained generalist (uav_rl/pretrained/generalist_shielded.pt is this run's checkpoints/best.pt):
# the shipped generalist's recipe trained inside the lookahead shield (shield=true: the training env flies the
# shield's yaw rate, PPO learns from the policy's own), with a charge of 2 per decision (env.reward.step_cost=-2,
# i.e. per 15 m flown) and the field's slow margin at 7.5 m (not 10), seed 3, 300k frames, ~6 min on 2 cores; run 3
# of the generalist_shielded_berth stage in docs/RESULTS.md. Flown inside the shield by default (it was trained so).
#   python -m uav_rl.train experiment=generalist_shielded [seed=N]
defaults:
  - generalist
  - _self_

seed: 3
shield: true
env:
  reward:
    step_cost: -2.0
  geodesic:
    inflation: 7.5
