# The training env stepped in the trainer's process (TorchRL's Collector): exact mid-episode resume.
defaults:
  - base_collector
  - _self_

kind: single
