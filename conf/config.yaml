# python -m uav_rl.train [overrides]; every field is documented in uav_rl/config/train.py.
defaults:
  - base_train
  - env: mixed
  - algo: fdppo
  - logger: wandb
  - collector: auto
  - _self_
  - experiment: null

seed: 0
device: auto
total_frames: 100000
num_threads: 1
env:
  reward:
    shaping_gamma: ${algo.gamma}  # potential-based shaping must discount as the learner does

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}_s${seed}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        # The layout (collector, eval.background) is left out of a sweep's run dir names, which must stay within a
        # file name (bench/study pins collector=single eval.background=false for every stage); overrides.yaml has it.
        exclude_keys: [checkpoint.resume, collector, eval.background]
