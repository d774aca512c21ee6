# python -m uav_rl.plan env=mixed env.initial_heading=0.785 [planner.batch_size=1]
defaults:
  - base_plan
  - env: mixed
  - _self_

env:
  initial_heading: 0.0

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_plan
