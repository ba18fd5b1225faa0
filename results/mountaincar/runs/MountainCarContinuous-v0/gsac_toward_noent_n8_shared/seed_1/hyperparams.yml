MountainCarContinuous-v0:
  backup_entropy: false
  batch_size: 512
  buffer_size: 50000
  critic_layout: shared
  delay: 3
  delay_weights:
  - 0.99991
  - 8.99928e-05
  - 8.09943e-09
  - 7.28956e-13
  ent_coef: 0.1
  entropy_scale: mass
  gamma: 0.9999
  gammas:
  - 0.9999
  - 0.9999
  - 0.9999
  - 0.9999
  gradient_steps: 32
  learning_rate: 0.0003
  learning_starts: 0
  n_steps: 8
  n_timesteps: 50000.0
  policy: MlpPolicy
  policy_kwargs: dict(log_std_init=-3.67, net_arch=[64, 64], use_expln=True)
  tau: 0.01
  train_freq: 32
  use_sde: true
