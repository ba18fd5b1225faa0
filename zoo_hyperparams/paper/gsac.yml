# GSAC with the paper's settings (sb3-delayed train --algo gsac --conf-file paper).
#
# The paper's continuous-control table, the same for SAC and GSAC apart from the delay keys:
# one hidden layer of 256 units (ReLU) for the actor and every critic, Adam with learning rate 3e-4,
# batch 256, gamma_0 = gamma_1 = 0.99, fixed entropy coefficient 0.2 (no automatic tuning),
# one gradient step and one soft target update per environment step, and the Polyak coefficient
# 0.95 of the table written in SB3's convention (target <- (1 - tau) * target + tau * online): tau = 0.05.
# The table gives no warm-up: learning_starts and the budgets follow rl_zoo3's MuJoCo entries.
# Use with: sb3-delayed train --algo gsac --env Hopper-v5 --conf-file paper

default: &paper-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  batch_size: 256
  gamma: 0.99
  tau: 0.05
  ent_coef: 0.2
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 1
  learning_starts: 10000
  policy_kwargs: "dict(net_arch=[256])"
  delay: 1
  gammas: [0.99, 0.99]
  delayed_update_ratio: 1
  # the paper's criterion L_1 = Phi_1 (GSAC's default is Phi_0 + 0.1 Phi_1, delay_weights [1, 0.1])
  delay_weights: [0.0, 1.0]
  # the paper's actor loss alpha log pi - Q_D (GSAC's default is entropy_scale "mass")
  entropy_scale: 'step'

Pendulum-v1:
  <<: *paper-defaults
  n_timesteps: 20000
  learning_starts: 100

HalfCheetah-v5:
  <<: *paper-defaults

Ant-v5:
  <<: *paper-defaults

Hopper-v5:
  <<: *paper-defaults

Walker2d-v5:
  <<: *paper-defaults

Humanoid-v5:
  <<: *paper-defaults
  n_timesteps: !!float 2e6

sb3_delayed/SMaze-v0: &maze-defaults
  <<: *paper-defaults
  n_timesteps: !!float 1e5
  learning_starts: 1000

sb3_delayed/UMaze-v0:
  <<: *maze-defaults
