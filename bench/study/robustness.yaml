# The conditions of the robustness study (python -m bench.study.robustness): each is a set of env overrides
# applied to the flown policy's stored config (and to the env the hybrid-A* pilots fly). The pilots plan with the
# nominal model: they know the body radius, not the disturbance. shield_margin: the planner's shield keeps that many
# metres beyond the body (its lookahead predicts without the wind).
nominal:
  label: nominal (point UAV, no disturbance)
  overrides: {}
calm:
  label: no wind (a policy trained in wind flown in still air)
  overrides: {env.disturbance.wind: 0.0, env.disturbance.gust: 0.0}
radius_1:
  label: body radius 1 m
  overrides: {env.uav_radius: 1.0}
radius_2:
  label: body radius 2 m
  overrides: {env.uav_radius: 2.0}
wind:
  label: wind 5 m/s, gusts 2 m/s
  overrides: {env.disturbance.wind: 5.0, env.disturbance.gust: 2.0}
wind_margin:
  label: wind 5 m/s, gusts 2 m/s, shield margin 7 m
  overrides: {env.disturbance.wind: 5.0, env.disturbance.gust: 2.0}
  shield_margin: 7.0  # (wind + gust) x dt: one decision's drift
wind_drift:
  label: wind 5 m/s, gusts 2 m/s, the shield predicting in the measured drift
  overrides: {env.disturbance.wind: 5.0, env.disturbance.gust: 2.0}
  shield_drift: true  # the mean drift measured along the track (the steady wind's estimate), held over the lookahead
wind_drift_margin:
  label: wind 5 m/s, gusts 2 m/s, measured drift and a 3 m shield margin
  overrides: {env.disturbance.wind: 5.0, env.disturbance.gust: 2.0}
  shield_drift: true
  shield_margin: 3.0  # the next gust, unknown: up to gust x dt over one decision
wind_drift_margin_2:
  label: wind 5 m/s, gusts 2 m/s, measured drift and a 2 m shield margin
  overrides: {env.disturbance.wind: 5.0, env.disturbance.gust: 2.0}
  shield_drift: true
  shield_margin: 2.0
lidar:
  label: range noise 1 m, 10 % dropout
  overrides: {env.disturbance.range_noise: 1.0, env.disturbance.dropout: 0.1}
delay:
  label: one decision of command delay
  overrides: {env.disturbance.delay: 1}
radius_1_margin_1:
  label: body radius 1 m, shield margin 1 m
  overrides: {env.uav_radius: 1.0}
  shield_margin: 1.0  # the clearance kept beyond the body: the patrols' 5th percentile at >= 1 m
