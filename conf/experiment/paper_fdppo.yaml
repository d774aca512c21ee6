# @package _global_
# The paper's set-up for fdppo: its observation s = [s_p, s_o, s_g] and its template's hyper-parameters.
#   python -m uav_rl.train experiment=paper_fdppo env=mixed
defaults:
  - override /algo: fdppo_paper

env:
  observation: paper
total_frames: 300000
eval:
  interval_frames: 20000
