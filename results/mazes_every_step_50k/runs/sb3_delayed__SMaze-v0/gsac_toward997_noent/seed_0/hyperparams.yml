sb3_delayed/SMaze-v0:
  backup_entropy: false
  delay: 3
  delay_weights:
  - 0.992979
  - 0.00697177
  - 4.89492e-05
  - 3.43676e-07
  entropy_scale: mass
  env_kwargs:
    goal_payment: every_step
  gammas:
  - 0.99
  - 0.99
  - 0.99
  - 0.99
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
