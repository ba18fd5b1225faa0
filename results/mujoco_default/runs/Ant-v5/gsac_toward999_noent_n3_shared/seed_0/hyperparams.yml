Ant-v5:
  backup_entropy: false
  critic_layout: shared
  delay: 3
  delay_weights:
  - 0.990991
  - 0.00892785
  - 8.04311e-05
  - 7.24604e-07
  entropy_scale: mass
  gammas:
  - 0.99
  - 0.99
  - 0.99
  - 0.99
  learning_starts: 10000
  n_steps: 3
  n_timesteps: 1000000.0
  policy: MlpPolicy
