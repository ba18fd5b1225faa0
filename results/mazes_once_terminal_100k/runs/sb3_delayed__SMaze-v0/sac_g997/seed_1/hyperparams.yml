sb3_delayed/SMaze-v0:
  env_kwargs:
    goal_payment: once_terminal
  gamma: 0.997
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
