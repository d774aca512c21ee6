# @package _global_
# A generalist that flies safely without the shield (issue #35): the first generalist's recipe (no shield, no charge
# per decision, geodesic shaping) on random maps with 0-4 patrols, observing the 4 nearest within ray range (their
# body-frame offset, velocity and radius: what a tracking sensor gives, not their future paths), 600k frames.
# It keeps a wide berth: paths ~1.4x the lower bound where the shield-reliant default flies ~1.06x.
#   python -m uav_rl.train experiment=generalist_patrols [seed=N]
defaults:
  - generalist
  - _self_

total_frames: 600000
env:
  observed_moving: 4
  random:
    num_moving: [0, 4]
