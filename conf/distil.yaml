# python -m uav_rl.distil [checkpoint=NAME|PATH] [iterations=10] [refine_slack=3]
# Stopped by SIGTERM / Ctrl-C: the same overrides and resume=RUN/checkpoints/last.pt go on from where it stopped.
defaults:
  - base_distil
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_distil
