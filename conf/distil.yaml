# python -m uav_rl.distil [checkpoint=NAME|PATH] [iterations=10] [refine_slack=3]
defaults:
  - base_distil
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_distil
