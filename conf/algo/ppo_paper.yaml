# @package _global_
# The paper's template ("PPO-PyTorch"): Monte-Carlo returns (lmbda = 1), K = 80 full-batch epochs, an
# update every 800 frames, lr_actor 3e-4, lr_critic 1e-3, Gaussian std 0.6 decayed by 0.05 every 250k
# frames to 0.1. Deviations: the template standardises the Monte-Carlo returns (the critic target); here
# the returns stay raw and ClipPPOLoss standardises the advantages per minibatch; its actor mean ends in a
# Tanh, ours is linear (the env clamps the yaw rate); the value loss is MSE x critic_coeff 0.5 as in the
# template; gradients are not clipped (max_grad_norm 1e9).
# Its 800-frame update as 32 envs x 25 steps (the package line lets this preset set env.num_envs: 800 is no
# multiple of the default 128).
defaults:  # the algo fields' defaults come from the TrainConfig schema (a _global_ preset cannot take base_algo)
  - _self_

algo:
  name: ppo
  lmbda: 1.0
  epochs: 80
  frames_per_batch: 800
  minibatch_size: 800
  lr_actor: 3.0e-4
  lr_critic: 1.0e-3
  entropy_coeff: 0.01
  critic_coeff: 0.5
  max_grad_norm: 1.0e9
  policy: gaussian
  action_std_init: 0.6
  action_std_decay: 0.05
  action_std_decay_frames: 250000
  action_std_min: 0.1
env:
  num_envs: 32
