# The default: the env in the trainer's process (collector=single), with evaluations in a process of their own
# where the machine has a core beside the learner's num_threads (eval.background=null). collector=async is asked
# for, never picked: its one-update-stale batches cost FD-PPO more frames to 97.5 % than they save.
# summary.json's layout says which one ran. docs/guide/whole-machine.md
defaults:
  - base_collector
  - _self_

kind: auto
