# The default: collector=async where the machine has a core beside the learner's num_threads and the run is on
# the CPU, collector=single elsewhere (one core, num_threads using every core, a GPU, env.compile).
# summary.json's layout says which one ran. docs/guide/whole-machine.md
defaults:
  - base_collector
  - _self_

kind: auto
