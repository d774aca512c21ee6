# The dense map (uav_rl/env/maps/builtin.py). Training uses the sensor observation (body-frame goal bearing and
# a 16-ray range finder): it learns in a fraction of the frames the paper observation needs.
defaults:
  - base_env
  - _self_

map: dense
num_envs: 128
observation: sensor
