# PPO with PopArt: standardised returns, the critic's output layer rescaled to preserve its values.
defaults:
  - ppo
  - _self_

value_norm: popart
