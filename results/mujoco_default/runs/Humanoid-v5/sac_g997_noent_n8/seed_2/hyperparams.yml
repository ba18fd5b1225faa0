Humanoid-v5:
  backup_entropy: false
  delay: 0
  delay_weights:
  - 1.0
  gammas:
  - 0.997
  learning_starts: 10000
  n_steps: 8
  n_timesteps: 2000000.0
  policy: MlpPolicy
