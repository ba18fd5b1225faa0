sb3_delayed/UMaze-v0:
  delay: 1
  delay_weights:
  - 0.0
  - 1.0
  entropy_scale: mass
  env_kwargs:
    goal_payment: once_terminal
  gammas:
  - 0.99
  - 0.99
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
