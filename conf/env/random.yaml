# The generalist's training set (uav_rl/env/maps.py): a new random layout every episode, goals 250-450 m away
# in any direction the bounds allow, 0-12 circles, 0-5 boxes and 0-2 concave structures (U-shapes, dead-end
# corridors, walls with one gap). Training uses the sensor observation (body-frame goal bearing and a 16-ray
# range finder); env.observation=sensor_geodesic adds the geodesic distance-to-goal cue.
defaults:
  - base_env
  - _self_

map: random
num_envs: 128
observation: sensor
random:
  num_circles: [0, 12]
  num_rectangles: [0, 5]
  num_structures: [0, 2]
  goal_distance: [250.0, 450.0]
  goal_angle: [0.0, 6.283185307179586]
