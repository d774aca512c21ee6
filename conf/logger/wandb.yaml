# Weights & Biases, offline by default (no network needed): `wandb sync` the run dir later,
# or pass logger.mode=online.
defaults:
  - base_logger
  - _self_

backend: wandb
mode: offline
