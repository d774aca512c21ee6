# The mixed map with four patrols (moving circles, 4-8 m/s) across the start-goal diagonal (uav_rl/env/maps/builtin.py).
# The sensor observation sees them with its rays and, as NavRL does, lists the 4 nearest within ray range
# (body-frame offset and relative velocity, radius).
defaults:
  - base_env
  - _self_

map: mixed_moving
num_envs: 128
observation: sensor
observed_moving: 4
