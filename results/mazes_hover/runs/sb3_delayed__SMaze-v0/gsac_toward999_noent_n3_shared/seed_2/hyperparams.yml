sb3_delayed/SMaze-v0:
  backup_entropy: false
  critic_layout: shared
  delay: 3
  delay_weights:
  - 0.990991
  - 0.00892785
  - 8.04311e-05
  - 7.24604e-07
  entropy_scale: mass
  env_kwargs:
    goal_payment: once_terminal
  gammas:
  - 0.99
  - 0.99
  - 0.99
  - 0.99
  learning_starts: 1000
  n_steps: 3
  n_timesteps: 100000.0
  policy: MlpPolicy
