# @package _global_
# The shipped shield-trained generalist (uav_rl/pretrained/generalist_shielded.pt is this run's checkpoints/best.pt):
# the shipped generalist's recipe trained inside the lookahead shield (shield=true: the training env flies the
# shield's yaw rate, PPO learns from the policy's own), with a charge of 2 per decision (env.reward.step_cost=-2,
# i.e. per 15 m flown) and the geodesic field marched on 5 m cells (not 10) with its slow margin at 5 m (not 10),
# seed 2, 300k frames (600 s on a 2-core AMD VM shared with two other runs); run 2 of the generalist_shielded_fine
# stage in docs/RESULTS.md, remade bit for bit.
# Flown inside the shield by default (it was trained so).
#   python -m uav_rl.train experiment=generalist_shielded [seed=N]
defaults:
  - generalist
  - _self_

seed: 2
shield: true
env:
  reward:
    step_cost: -2.0
  geodesic:
    resolution: 5.0
    inflation: 5.0
