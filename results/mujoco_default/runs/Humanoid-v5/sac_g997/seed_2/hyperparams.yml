Humanoid-v5:
  gamma: 0.997
  learning_starts: 10000
  n_timesteps: 2000000.0
  policy: MlpPolicy
