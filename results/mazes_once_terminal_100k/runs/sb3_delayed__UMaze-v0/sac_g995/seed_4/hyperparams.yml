sb3_delayed/UMaze-v0:
  env_kwargs:
    goal_payment: once_terminal
  gamma: 0.995
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
