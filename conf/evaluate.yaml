# python -m uav_rl.evaluate checkpoint=PATH [env=dense] [eval.episodes=200] [eval.render=png|gif]
# Values come from the checkpoint's stored config; only what you override here replaces them.
defaults:
  - base_evaluate
  - env: mixed
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_evaluate
