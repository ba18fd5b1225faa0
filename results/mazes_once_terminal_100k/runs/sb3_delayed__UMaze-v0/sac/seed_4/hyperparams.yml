sb3_delayed/UMaze-v0:
  env_kwargs:
    goal_payment: once_terminal
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
