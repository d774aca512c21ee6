# python -m uav_rl.export [checkpoint=NAME|RUN|FILE] format=onnx|pt2 out=DIR
defaults:
  - base_export
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_export
