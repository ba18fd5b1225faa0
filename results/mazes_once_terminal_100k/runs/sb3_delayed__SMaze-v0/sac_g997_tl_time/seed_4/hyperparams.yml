sb3_delayed/SMaze-v0:
  env_kwargs:
    goal_payment: once_terminal
  env_wrapper:
  - rl_zoo3.wrappers.TimeFeatureWrapper
  gamma: 0.997
  learning_starts: 1000
  n_timesteps: 100000.0
  policy: MlpPolicy
  replay_buffer_kwargs:
    handle_timeout_termination: false
