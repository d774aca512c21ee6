# @package _global_
# A generalist for wind (issue #35): the shield-trained recipe (shield=true, a charge of 2 per decision, the 5 m field)
# trained in a steady wind whose speed each episode draws uniformly in [0, 5] m/s (a third of the airspeed at most),
# with gusts up to 2 m/s every decision; the policy observes the wind it has measured along its own track
# (env.observe_drift: the mean drift of the decisions flown, in the body frame) and the shield predicts in it
# (shield_drift). Flown in still air it sees no drift.
#   python -m uav_rl.train experiment=generalist_wind [seed=N]
defaults:
  - generalist_shielded
  - _self_

shield_drift: true
env:
  observe_drift: true
  disturbance:
    wind: 5.0
    wind_low: 0.0
    gust: 2.0
