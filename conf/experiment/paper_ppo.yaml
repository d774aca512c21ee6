# @package _global_
# The paper's set-up for ppo: its observation s = [s_p, s_o, s_g] and its template's hyper-parameters.
#   python -m uav_rl.train experiment=paper_ppo env=mixed
defaults:
  - override /algo: ppo_paper

env:
  observation: paper
total_frames: 300000
eval:
  interval_frames: 20000
