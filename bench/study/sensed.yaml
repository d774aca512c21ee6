# The conditions of the sensed-maps study (python -m bench.study.sensed): each is a set of env overrides given to
# the benchmark (they replace the flown policy's stored settings). prior / prior_max: the share of the static
# obstacles known before the flight, fixed here (a policy trained on shares drawn in [0, 1] flies one share).
prior_0:
  label: sensed, prior 0
  overrides: {env.map_knowledge: sensed, env.sensing.prior: 0.0, env.sensing.prior_max: 0.0}
prior_half:
  label: sensed, prior 0.5
  overrides: {env.map_knowledge: sensed, env.sensing.prior: 0.5, env.sensing.prior_max: 0.5}
full:
  label: full map
  overrides: {env.map_knowledge: full}
