# env.num_envs UAVs split over num_workers processes (TorchRL's MultiSyncCollector); worker w is seeded
# seed + w * 1000003. A resume restores the learner exactly and starts the workers' episodes afresh.
#   python -m uav_rl.train collector=multi_sync collector.num_workers=2
defaults:
  - base_collector
  - _self_

kind: multi_sync
num_workers: 2
