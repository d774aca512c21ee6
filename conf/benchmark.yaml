# python -m uav_rl.benchmark [checkpoint=PATH | checkpoint=[A,B]] [suite=heldout|paper|DIR] [episodes=100]
# Stopped by SIGTERM / Ctrl-C: the same overrides and hydra.run.dir=RUN fly only the maps its benchmark.json lacks.
defaults:
  - base_benchmark
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_benchmark
