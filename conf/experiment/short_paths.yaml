# @package _global_
# Short paths on a paper map (not the paper's reward): the geodesic cue, geodesic potential-based shaping and a
# charge of 1 per decision (per 15 m flown), 200k frames. The paper's reward scores the detour round the whole field
# higher than the short way; this charge changes which path is optimal. Measured over 5 seeds
# (docs/studies/path-optimality.md, stage paper_paths_length): dense 100 % success, 458.7 m, 1.223x hybrid A*;
# mixed 100 %, 425.1 m, 1.040x.
#   python -m uav_rl.train env=dense algo=fdppo experiment=short_paths
env:
  observation: sensor_geodesic
  reward:
    shaping: geodesic
    step_cost: -1.0
total_frames: 200000
