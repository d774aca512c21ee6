# The generalist's training set (uav_rl/env/generator.py): a new random layout every episode, goals 250-450 m
# away in any direction the bounds allow, 0-12 circles, 0-5 boxes and 0-2 concave structures (U-shapes,
# dead-end corridors, walls with one gap). The generalist observes the sensor (body-frame goal bearing, 16 rays)
# and the geodesic cue (distance to the goal around the obstacles, its descent direction, and its slope on a
# 5 x 5 body-frame patch 15 m apart), from a field whose front slows to 0.1 within 10 m of an obstacle, and learns
# with geodesic potential-based shaping, without eq. (14)'s a / d1 (which pays every step spent near the goal:
# policies that see the patch learn to orbit the goal for it) and with eq. (11)'s near-obstacle charge within
# 5 m of an obstacle (not 10). The best of the variants compared in docs/studies/generalist.md.
# observation=sensor, reward.shaping=none, reward.a=10, reward.d_obs=10 is the reactive baseline with the
# paper's reward.
defaults:
  - base_env
  - _self_

map: random
num_envs: 128
observation: sensor_geodesic
reward:
  shaping: geodesic
  a: 0.0
  d_obs: 5.0
geodesic:
  inflation: 10.0
  inflation_speed: 0.1
  patch: 5
random:
  num_circles: [0, 12]
  num_rectangles: [0, 5]
  num_structures: [0, 2]
  goal_distance: [250.0, 450.0]
  goal_angle: [0.0, 6.283185307179586]
