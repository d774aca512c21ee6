# @package _global_
# A generalist for maps it has to discover (issue #33): the shield-trained recipe (shield=true, a charge of 2 per
# decision) on random maps flown with env.map_knowledge=sensed: each episode knows a prior share of the obstacles
# drawn uniformly in [0, 1] (from none to all), the rest only as the cells its 64-beam, 150 m mapping lidar has
# seen; the geodesic field and the shield read that known map. The field on the generalist's 10 m cells (a 5 m field
# costs ~4x the marching, which a sensed map repeats whenever a new cell blocks the way).
#   python -m uav_rl.train experiment=generalist_sensed [seed=N]
defaults:
  - generalist
  - override /collector: single  # as the shipped generalist_sensed was made (one process)
  - _self_

seed: 0
shield: true
eval:
  background: false
env:
  map_knowledge: sensed
  sensing:
    prior: 0.0
    prior_max: 1.0
  reward:
    step_cost: -2.0
