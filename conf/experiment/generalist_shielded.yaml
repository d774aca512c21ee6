# @package _global_
# The shipped shield-trained generalist, from which the default policy was distilled (uav_rl/pretrained/generalist_shielded.pt is this run's
# checkpoints/best.pt): the first shipped generalist's recipe trained inside the lookahead shield (shield=true: the
# training env flies the shield's yaw rate, PPO learns from the policy's own), with a charge of 2 per decision
# (env.reward.step_cost=-2, i.e. per 15 m flown) and the geodesic field marched on 5 m cells (not 10), its front
# slowing to 0.25 (not 0.1) within 2.5 m (not 10) of an obstacle; seed 0, 300k frames; run 0 of the
# generalist_shielded_finer stage in docs/studies/shield.md, remade bit for bit (362 s on a 2-core AMD VM). Flown inside
# the shield by default (it was trained so).
#   python -m uav_rl.train experiment=generalist_shielded [seed=N]
defaults:
  - generalist
  - _self_

seed: 0
shield: true
env:
  reward:
    step_cost: -2.0
  geodesic:
    resolution: 5.0
    inflation: 2.5
    inflation_speed: 0.25
