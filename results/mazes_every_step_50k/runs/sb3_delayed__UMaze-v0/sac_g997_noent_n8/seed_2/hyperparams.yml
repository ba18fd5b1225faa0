sb3_delayed/UMaze-v0:
  backup_entropy: false
  delay: 0
  entropy_scale: mass
  env_kwargs:
    goal_payment: every_step
  gammas:
  - 0.997
  learning_starts: 1000
  n_steps: 8
  n_timesteps: 100000.0
  policy: MlpPolicy
