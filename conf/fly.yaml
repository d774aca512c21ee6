# python -m uav_rl.fly map=FILE [heading=RAD] [checkpoint=PATH]
defaults:
  - base_fly
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_fly
