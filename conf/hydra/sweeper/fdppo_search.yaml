# Optuna (TPE) over FD-PPO's knobs; the objective is the final evaluation's success rate, ties broken by
# frames to 97.5 % (uav_rl.run_state.objective). The study lives in SQLite, in the sweep dir
# (hydra.sweep.dir/fdppo_search.db); to resume a search or share it between machines, give them one storage
# URL (and the same study_name): hydra.sweeper.storage=sqlite:////path/to/fdppo_search.db.
#   pip install "uav-rl[search]"
#   python -m uav_rl.train -m hydra/sweeper=fdppo_search [hydra.sweeper.n_trials=40] [hydra.sweeper.n_jobs=2]
defaults:
  - optuna
  - _self_

sampler:
  seed: 0
direction: maximize
study_name: fdppo_search
storage:  # the study file in the sweep dir (its folder made first: uav_rl.cli.sqlite_storage)
  _target_: uav_rl.cli.sqlite_storage
  path: ${hydra.sweep.dir}/fdppo_search.db
n_trials: 20
n_jobs: 1
params:
  algo.fd.k: interval(1.5, 4.0)
  algo.fd.weights: choice(geometric, uniform, sqrt)
  algo.lr_actor: tag(log, interval(1e-4, 1e-3))
  algo.gamma: interval(0.95, 0.995)
  algo.lmbda: interval(0.8, 1.0)
  algo.minibatch_size: choice(128, 256, 512)
