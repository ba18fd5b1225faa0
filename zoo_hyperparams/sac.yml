# SAC hyperparameters for rl_zoo3 (sb3-delayed train --algo sac).
#
# sac.yml and gsac.yml hold the same entries and differ only by the delay keys of gsac
# (delay, gammas, and entropy_scale in the maze entries; D = 1 with gamma_0 = gamma_1 = 0.99 as in the
# paper's continuous-control table):
# edit both files together to keep the comparison fair.
# MuJoCo entries are rl_zoo3's tuned SAC settings (its hyperparams/sac.yml, v4 entries) on the v5 tasks.

default:
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'

Pendulum-v1:
  n_timesteps: 20000
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3

HalfCheetah-v5: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_starts: 10000

Ant-v5:
  <<: *mujoco-defaults

Hopper-v5:
  <<: *mujoco-defaults

Walker2d-v5:
  <<: *mujoco-defaults

Humanoid-v5:
  <<: *mujoco-defaults
  n_timesteps: !!float 2e6

# Continuous deceptive mazes (sparse reward: best goal 1.0 far away, deceptive goal 0.8 near)
sb3_delayed/SMaze-v0: &maze-defaults
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_starts: 1000

sb3_delayed/UMaze-v0:
  <<: *maze-defaults

# gymnasium-robotics' goal-conditioned PointMaze (sparse: 1 at every step within 0.45 of the goal, the
# episode goes on; 600 steps for Medium), with HER as rl-zoo's robotics entries (FetchReach-v1) use it,
# without observation normalisation. Needs --gym-packages gymnasium_robotics.
PointMaze_Medium-v3:
  n_timesteps: !!float 2e5
  policy: 'MultiInputPolicy'
  learning_starts: 1000
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(goal_selection_strategy='future', n_sampled_goal=4)"
