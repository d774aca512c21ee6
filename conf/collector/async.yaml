# The training env stepped in one process of its own (TorchRL's MultiAsyncCollector, one worker): it collects batch
# k + 1 while the learner updates on batch k, with the weights the learner had when batch k was handed over (every
# batch but the first one update stale; train/policy_lag and train/ratio_std say how much). Same-seed runs
# reproduce; a resume restores the learner exactly and starts the env's episodes afresh, seeded seed + frames.
# CPU only. docs/guide/whole-machine.md
#   python -m uav_rl.train collector=async
defaults:
  - base_collector
  - _self_

kind: async
num_workers: 1
