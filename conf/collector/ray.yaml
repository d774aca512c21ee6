# env.num_envs UAVs split over num_workers Ray actors (TorchRL's RayCollector, one Collector per actor, sampled
# in sync); worker w is seeded seed + w * 1000003. A local Ray instance by default; join a cluster with
# collector.ray_address=auto (or HOST:6379, ray://HOST:10001). Needs pip install 'uav-rl[cluster]'. A resume
# restores the learner exactly and starts the workers' episodes afresh.
#   python -m uav_rl.train collector=ray collector.num_workers=2
defaults:
  - base_collector
  - _self_

kind: ray
num_workers: 2
