# The conditions of the sensed-maps study (python -m bench.study.sensed): each is a set of env overrides applied to
# the flown policy's stored config (and to the env the hybrid-A* pilots fly). prior: the share of the static
# obstacles known before the flight (1: the whole map, the full-knowledge flight bit for bit).
prior_0:
  label: sensed, prior 0
  overrides: {env.map_knowledge: sensed, env.sensing.prior: 0.0}
prior_half:
  label: sensed, prior 0.5
  overrides: {env.map_knowledge: sensed, env.sensing.prior: 0.5}
full:
  label: full map (prior 1)
  overrides: {env.map_knowledge: full}
